//! `coastnav calibrate`: a recorded session in, the oscillator's power-law
//! coefficients out (an Allan deviation table and fit on stdout, optionally a
//! preset file and an SVG plot).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context};

use coastnav::calibrate::{solver_config, CalibrateOptions, Calibration, ClockSample};
use coastnav_core::gnss::constants::C_MPS;
use coastnav_core::nav::filter::FilterConfig;
use coastnav_core::nav::oscillator::Oscillator;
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
    /// Draw this oscillator's model (a preset of config/oscillators/ or a preset
    /// file: its datasheet figures) on the plot beside the fit.
    #[arg(long, value_name = "PRESET|FILE")]
    compare: Option<String>,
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
    // a bad --compare is an error before the replay, not after it
    let preset = args.compare.as_deref().map(Oscillator::resolve).transpose()?.flatten();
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
        coastnav::calibrate::text::report(&args.session, summary.epochs, samples.len(), median_sigma, &cal)
    );

    if let Some(path) = &args.out_preset {
        let name = args.name.clone().unwrap_or_else(|| stem(path));
        let text = cal.preset_toml(&name, &args.session.display().to_string());
        std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))?;
        eprintln!("wrote preset {} to {}", name, path.display());
    }
    if let Some(path) = &args.plot {
        coastnav::plot::allan::allan(path, &args.session, &cal, preset.as_ref())
            .with_context(|| format!("cannot write {}", path.display()))?;
        eprintln!("wrote plot {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}
