//! `coastnav calibrate --plot`: the Allan deviation of the session's clock, log-log:
//! the measured points with their 1-sigma bars, each fitted power-law term as its
//! own line and their sum, and a preset's (datasheet) deviation to compare with.

use std::path::Path;

use plotters::coord::combinators::BindKeyPoints;
use plotters::prelude::*;

use super::{legend_at, plot_err, PlotError};
use crate::calibrate::{basis, AdevEstimate, Calibration, Coefficient, NoiseFit};
use coastnav_core::nav::oscillator::Oscillator;

/// One fitted power-law term: its name, its coefficient, its colour.
pub struct Term {
    pub name: &'static str,
    pub coefficient: Coefficient,
    /// Index into [`basis`].
    index: usize,
    colour: RGBColor,
}

impl Term {
    /// The term's Allan deviation at `tau_s`: sqrt(basis * coefficient).
    pub fn deviation(&self, tau_s: f64) -> f64 {
        (basis(tau_s)[self.index] * self.coefficient.value).sqrt()
    }
}

/// The four terms of the fit, in [`basis`] order: white PM (the solution's
/// measurement noise, `a`), white FM (h0), flicker FM (h-1), random-walk FM (h-2).
pub fn terms(f: &NoiseFit) -> [Term; 4] {
    let term = |name, coefficient, index, colour| Term {
        name,
        coefficient,
        index,
        colour,
    };
    [
        term("white PM (measurement), a", f.a, 0, RGBColor(0xd6, 0x27, 0x28)),
        term("white FM, h0", f.h0, 1, RGBColor(0x2c, 0xa0, 0x2c)),
        term("flicker FM, h-1", f.h_minus_1, 2, RGBColor(0x94, 0x67, 0xbd)),
        term("random-walk FM, h-2", f.h_minus_2, 3, RGBColor(0xff, 0x7f, 0x0e)),
    ]
}

/// A coefficient as the legend shows it: the value (the line drawn) with its
/// standard error, or with its 2-sigma bound when the data do not resolve it.
fn coefficient_text(c: &Coefficient) -> String {
    if c.resolved() {
        format!("{:.2e} +- {:.1e}", c.value, c.std_err)
    } else {
        format!("{:.1e}, not resolved: < {:.1e} (2 sigma)", c.value, c.upper_bound())
    }
}

/// 1, 2 and 5 x 10^k within lo..hi: the labels of a log axis spanning a few
/// decades (plotters labels only the decades then).
fn one_two_five(lo: f64, hi: f64) -> Vec<f64> {
    let first = lo.log10().floor() as i32;
    (first..=hi.log10().ceil() as i32)
        .flat_map(|k| [1.0, 2.0, 5.0].map(|m| m * 10f64.powi(k)))
        .filter(|v| (lo..=hi).contains(v))
        .collect()
}

/// The plot, written to `path`; `session` names the recording in the caption;
/// `preset`: an oscillator whose model deviation is drawn dashed beside the fit.
pub fn allan(path: &Path, session: &Path, cal: &Calibration, preset: Option<&Oscillator>) -> Result<(), PlotError> {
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
    // room below the points for the terms that the sum hides
    let (y_lo, y_hi) = (y_min / 6.0, y_max * 2.0);
    // a term far below the sum leaves the frame: keep its part inside it
    let inside =
        |c: Vec<(f64, f64)>| -> Vec<(f64, f64)> { c.into_iter().filter(|(_, y)| (y_lo..=y_hi).contains(y)).collect() };

    let root = SVGBackend::new(path, (960, 680)).into_drawing_area();
    let err = plot_err(path);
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
        .build_cartesian_2d(
            (t_lo..t_hi).log_scale(),
            (y_lo..y_hi).log_scale().with_key_points(one_two_five(y_lo, y_hi)),
        )
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .light_line_style(TRANSPARENT)
        .bold_line_style(BLACK.mix(0.1))
        .x_desc("tau (s)")
        .y_desc("sigma_y(tau)")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| format!("{y:.0e}"))
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .draw()
        .map_err(|e| err(&e))?;
    for t in terms(f) {
        let label = format!("{}: {}", t.name, coefficient_text(&t.coefficient));
        let line = inside(curve(&|tau| t.deviation(tau)));
        let style = t.colour.stroke_width(2);
        let legend_entry = move |(x, y): (i32, i32)| PathElement::new(vec![(x, y), (x + 20, y)], style);
        if line.is_empty() {
            // not drawn (zero or out of frame) but still named, with its bound
            chart
                .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())
                .map_err(|e| err(&e))?
                .label(format!("{label} [not drawn]"))
                .legend(legend_entry);
        } else {
            chart
                .draw_series([PathElement::new(line, style)])
                .map_err(|e| err(&e))?
                .label(label)
                .legend(legend_entry);
        }
    }
    if let Some(osc) = preset {
        let style = BLACK.stroke_width(2);
        chart
            .draw_series(DashedLineSeries::new(
                inside(curve(&|t| osc.allan_deviation(t))),
                8,
                6,
                style,
            ))
            .map_err(|e| err(&e))?
            .label(format!(
                "preset {} (h0 {:.1e}, h-1 {:.1e}, h-2 {:.1e})",
                osc.name, osc.h0, osc.h_minus_1, osc.h_minus_2
            ))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
    }
    chart
        .draw_series(LineSeries::new(model, BLUE.stroke_width(3)))
        .map_err(|e| err(&e))?
        .label("sum of the fitted terms")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(3)));
    // each bar draws its point (a dot) too
    chart
        .draw_series(pts.iter().map(|p| {
            let (lo, hi) = (lower(p), p.adev + p.sigma);
            ErrorBar::new_vertical(p.tau_s, lo, p.adev, hi, BLACK.filled(), 8)
        }))
        .map_err(|e| err(&e))?
        .label("overlapping ADEV, bars +-1 sigma = adev / sqrt(2 edf) (chi-square, NIST SP 1065 edf)")
        .legend(|(x, y)| Circle::new((x + 10, y), 4, BLACK.filled()));
    // the deviation of a clock falls, then rises with tau: the lower right stays clear
    legend_at(&mut chart, SeriesLabelPosition::LowerRight).map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_term_line_is_its_coefficient_through_the_basis() {
        let c = |value| Coefficient { value, std_err: 0.0 };
        let fit = NoiseFit {
            a: c(1e-18),
            h0: c(2e-19),
            h_minus_1: c(7e-21),
            h_minus_2: c(2e-20),
            chi2: 0.0,
            dof: 1,
            error_scale: 1.0,
        };
        let [wpm, wfm, ffm, rwfm] = terms(&fit);
        let tau = 100.0;
        assert!((wpm.deviation(tau) - 1e-9 / tau).abs() < 1e-24);
        assert!((wfm.deviation(tau) - (2e-19 / (2.0 * tau)).sqrt()).abs() < 1e-24);
        assert!((ffm.deviation(tau) - (2.0 * std::f64::consts::LN_2 * 7e-21).sqrt()).abs() < 1e-24);
        let rw = (2.0 * std::f64::consts::PI.powi(2) / 3.0 * 2e-20 * tau).sqrt();
        assert!((rwfm.deviation(tau) - rw).abs() < 1e-22);
        // the terms add, in variance, to the model
        let sum: f64 = terms(&fit).iter().map(|t| t.deviation(tau).powi(2)).sum();
        assert!((sum.sqrt() - fit.allan_deviation(tau)).abs() < 1e-22);
    }
}
