//! `coastnav calibrate`: a recorded session in, the oscillator's power-law
//! coefficients out (an Allan deviation table and fit on stdout, optionally a
//! preset file and an SVG plot).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{anyhow, bail, Context};
use plotters::prelude::*;

use crate::calibrate::{solver_config, AdevEstimate, CalibrateOptions, Calibration, ClockSample, Coefficient};
use coastnav_core::gnss::constants::C_MPS;
use coastnav_core::nav::filter::FilterConfig;
use coastnav_core::replay::{Replay, ReplayOptions};

#[derive(clap::Args)]
pub struct CalibrateArgs {
    /// UBX log, or RINEX observation file (2.x/3.x, Hatanaka .crx and .gz accepted).
    session: PathBuf,
    /// RINEX navigation file(s) with GPS ephemerides (needed for RINEX observations).
    #[arg(long = "nav", value_name = "NAV")]
    nav: Vec<PathBuf>,
    /// Write the fitted oscillator as a preset (the config/oscillators/ format).
    #[arg(long, value_name = "FILE.toml")]
    out_preset: Option<PathBuf>,
    /// Write a log-log plot of the Allan deviation and the fitted model (SVG).
    #[arg(long, value_name = "FILE.svg")]
    plot: Option<PathBuf>,
    /// The preset's name (default: the preset file's stem).
    #[arg(long, value_name = "NAME")]
    name: Option<String>,
}

/// The file name without its extensions (`static-tcxo.ubx.gz` -> `static-tcxo`).
fn stem(p: &Path) -> String {
    let name = p
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    name.split('.').next().unwrap_or_default().to_string()
}

pub fn run(args: CalibrateArgs) -> anyhow::Result<ExitCode> {
    // the snapshot clock: a filter's clock would carry its own model into the estimate
    let opts = ReplayOptions {
        solver: solver_config(),
        filter: FilterConfig {
            oscillator: "none".into(),
            ..Default::default()
        },
    };
    let mut replay = Replay::open(&args.session, &args.nav, &opts)?;
    let mut samples = Vec::new();
    let mut clock_sigma_m = Vec::new();
    let mut first = None;
    let summary = replay.run(|sol| {
        if let Ok(fix) = &sol.outcome.fix {
            let t0 = *first.get_or_insert(sol.outcome.time);
            samples.push(ClockSample {
                time_s: sol.outcome.time.diff_s(&t0),
                bias_s: fix.clock_bias_m / C_MPS,
            });
            clock_sigma_m.push(fix.cov[(3, 3)].sqrt());
        }
        Ok(())
    })?;
    if summary.epochs == 0 {
        bail!("{}: no GPS observation epochs found", args.session.display());
    }
    let cal = Calibration::from_samples(&samples, &CalibrateOptions::default())
        .with_context(|| format!("{}: {} fixed epochs", args.session.display(), samples.len()))?;
    clock_sigma_m.sort_by(f64::total_cmp);
    let median_sigma = clock_sigma_m.get(clock_sigma_m.len() / 2).copied().unwrap_or(f64::NAN);
    print!(
        "{}",
        report(&args.session, summary.epochs, samples.len(), median_sigma, &cal)
    );

    if let Some(path) = &args.out_preset {
        let name = args.name.clone().unwrap_or_else(|| stem(path));
        let text = cal.preset_toml(&name, &args.session.display().to_string());
        std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))?;
        eprintln!("wrote preset {} to {}", name, path.display());
    }
    if let Some(path) = &args.plot {
        plot(path, &args.session, &cal).with_context(|| format!("cannot write {}", path.display()))?;
        eprintln!("wrote plot {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// A coefficient as `value +- error`, or `< bound` when the data cannot see it.
fn coef_text(c: &Coefficient) -> String {
    if c.resolved() {
        format!("{:.3e} +- {:.2e}", c.value, c.std_err)
    } else {
        format!(
            "< {:.3e}  (2-sigma upper bound; fitted {:.2e} +- {:.2e})",
            c.upper_bound(),
            c.value,
            c.std_err
        )
    }
}

/// The text report: data summary, Allan deviation table, fitted values.
pub fn report(session: &Path, epochs: u64, fixes: usize, median_sigma_m: f64, cal: &Calibration) -> String {
    let s = &cal.series;
    let f = &cal.fit;
    let mut t = format!(
        "session {}: {} epochs, {} fixed\n\
         tau0 {} s; {} segments, longest {:.0} s, total {:.0} s; {} samples in runs too short to use\n",
        session.display(),
        epochs,
        fixes,
        s.tau0_s,
        s.segments.len(),
        s.longest_s(),
        s.total_s(),
        s.unused_samples
    );
    t.push_str(&format!("clock resets removed: {}", s.resets.len()));
    for r in &s.resets {
        t.push_str(&format!(" [{:+} ms at +{:.0} s]", r.ms, r.time_s));
    }
    t.push('\n');
    t.push_str(&format!(
        "mean frequency offset {:.3e} (RMS over segments {:.3e}); solver's clock sigma (median) {:.2} m\n\n",
        s.mean_frequency(),
        s.rms_frequency(),
        median_sigma_m
    ));
    t.push_str("overlapping Allan deviation, pooled over segments (uncertainty adev / sqrt(2 edf))\n");
    t.push_str(&format!(
        "{:>9} {:>11} {:>10} {:>9} {:>10} {:>11} {:>11}\n",
        "tau_s", "adev", "1-sigma", "terms", "edf", "model", "oscillator"
    ));
    for p in &cal.adev {
        t.push_str(&format!(
            "{:>9} {:>11.3e} {:>10.2e} {:>9} {:>10.1} {:>11.3e} {:>11.3e}\n",
            p.tau_s,
            p.adev,
            p.sigma,
            p.n_terms,
            p.edf,
            f.allan_deviation(p.tau_s),
            f.oscillator_deviation(p.tau_s)
        ));
    }
    t.push_str(&format!(
        "\nfit sigma_y^2 = a/tau^2 + h0/(2 tau) + 2 ln2 h_-1 + (2 pi^2/3) h_-2 tau: chi2 {:.2}, dof {}{}\n",
        f.chi2,
        f.dof,
        if f.error_scale > 1.0 {
            format!(", errors scaled by {:.2}", f.error_scale)
        } else {
            String::new()
        }
    ));
    t.push_str(&format!("measurement noise, m  {}\n", f.measurement_noise_text()));
    t.push_str(&format!("h0         {}\n", coef_text(&f.h0)));
    t.push_str(&format!("h_minus_1  {}\n", coef_text(&f.h_minus_1)));
    t.push_str(&format!("h_minus_2  {}\n", coef_text(&f.h_minus_2)));
    t.push_str(&format!("frequency_accuracy {:.3e}\n", cal.frequency_accuracy));
    t
}

/// Log-log plot: the points with 1-sigma error bars, the fitted model and its
/// oscillator and measurement parts.
fn plot(path: &Path, session: &Path, cal: &Calibration) -> anyhow::Result<()> {
    let pts: &[AdevEstimate] = &cal.adev;
    let f = &cal.fit;
    let (t_lo, t_hi) = (pts[0].tau_s / 1.5, pts[pts.len() - 1].tau_s * 1.5);
    let curve = |g: &dyn Fn(f64) -> f64| -> Vec<(f64, f64)> {
        (0..=200)
            .map(|i| {
                let tau = t_lo * (t_hi / t_lo).powf(i as f64 / 200.0);
                (tau, g(tau))
            })
            .filter(|(_, y)| y.is_finite() && *y > 0.0)
            .collect()
    };
    let lower = |p: &AdevEstimate| (p.adev - p.sigma).max(p.adev / 3.0);
    let model = curve(&|t| f.allan_deviation(t));
    let ys = pts
        .iter()
        .flat_map(|p| [lower(p), p.adev + p.sigma])
        .chain(model.iter().map(|(_, y)| *y));
    let (y_min, y_max) = ys.fold((f64::INFINITY, 0.0f64), |(a, b), y| (a.min(y), b.max(y)));
    let (y_lo, y_hi) = (y_min / 2.0, y_max * 2.0);
    // the parts may leave the frame: keep them inside it
    let inside =
        |c: Vec<(f64, f64)>| -> Vec<(f64, f64)> { c.into_iter().filter(|(_, y)| (y_lo..=y_hi).contains(y)).collect() };
    let osc = inside(curve(&|t| f.oscillator_deviation(t)));
    let meas = inside(curve(&|t| f.measurement_deviation(t)));

    let root = SVGBackend::new(path, (900, 640)).into_drawing_area();
    let err = |e: &dyn std::fmt::Display| anyhow!("plot: {e}");
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "Allan deviation, {}",
                session.file_name().unwrap_or_default().to_string_lossy()
            ),
            ("sans-serif", 22),
        )
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(80)
        .build_cartesian_2d((t_lo..t_hi).log_scale(), (y_lo..y_hi).log_scale())
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .light_line_style(TRANSPARENT)
        .x_desc("tau (s)")
        .y_desc("sigma_y(tau)")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| format!("{y:.0e}"))
        .draw()
        .map_err(|e| err(&e))?;
    let h = |c: &Coefficient| {
        if c.resolved() {
            format!("{:.2e}", c.value)
        } else {
            format!("<{:.1e}", c.upper_bound())
        }
    };
    chart
        .draw_series(LineSeries::new(model, BLUE.stroke_width(2)))
        .map_err(|e| err(&e))?
        .label(format!(
            "model: h0 {}, h-1 {}, h-2 {}",
            h(&f.h0),
            h(&f.h_minus_1),
            h(&f.h_minus_2)
        ))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
    chart
        .draw_series(LineSeries::new(osc, GREEN.stroke_width(1)))
        .map_err(|e| err(&e))?
        .label("oscillator part")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], GREEN));
    chart
        .draw_series(LineSeries::new(meas, RED.stroke_width(1)))
        .map_err(|e| err(&e))?
        .label(format!(
            "measurement noise part ({:.2} m white PM)",
            f.measurement_noise_m().value
        ))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
    // Error bars drawn as paths (plotters' ErrorBar needs its "errorbar" feature):
    // the bar and caps 3% either side in tau.
    let bars = pts.iter().flat_map(|p| {
        let (lo, hi, t) = (lower(p), p.adev + p.sigma, p.tau_s);
        [
            vec![(t, lo), (t, hi)],
            vec![(t / 1.03, lo), (t * 1.03, lo)],
            vec![(t / 1.03, hi), (t * 1.03, hi)],
        ]
    });
    chart
        .draw_series(bars.map(|path| PathElement::new(path, BLACK)))
        .map_err(|e| err(&e))?;
    chart
        .draw_series(pts.iter().map(|p| Circle::new((p.tau_s, p.adev), 3, BLACK.filled())))
        .map_err(|e| err(&e))?
        .label("overlapping ADEV +- 1 sigma")
        .legend(|(x, y)| Circle::new((x + 10, y), 3, BLACK.filled()));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}
