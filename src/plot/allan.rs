//! `coastnav calibrate --plot`: the Allan deviation of the session's clock.

use std::path::Path;

use plotters::prelude::*;

use super::{legend, plot_err, PlotError};
use crate::calibrate::{AdevEstimate, Calibration, Coefficient};

/// Log-log plot: the points with 1-sigma error bars, the fitted model and its
/// oscillator and measurement parts.
pub fn allan(path: &Path, session: &Path, cal: &Calibration) -> Result<(), PlotError> {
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
    legend(&mut chart).map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}
