//! The report's time series. Long sessions (86400 epochs a day) are bucketed so
//! the file stays small: per-bucket maxima. (The Stanford diagrams: `stanford`.)

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{plot_err, PlotError};
use crate::report::Epoch;

/// At most this many points per time-series curve (one per bucket of epochs).
const MAX_BUCKETS: usize = 2000;

/// The epochs in at most `MAX_BUCKETS` buckets: (time of the bucket's first epoch
/// from the session's start, the bucket's maximum of `value`), `None` where no
/// epoch of the bucket has a value (a gap the curve must not bridge).
fn bucketed(epochs: &[Epoch], value: impl Fn(&Epoch) -> Option<f64>) -> Series {
    let t0 = epochs.first().map_or(0.0, |e| e.gps_s);
    let per_bucket = epochs.len().div_ceil(MAX_BUCKETS).max(1);
    epochs
        .chunks(per_bucket)
        .map(|c| {
            let max = c.iter().filter_map(&value).reduce(f64::max);
            (c[0].gps_s - t0, max)
        })
        .collect()
}

/// The runs of consecutive values: one path each, so gaps stay gaps.
fn runs(series: &[(f64, Option<f64>)]) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut open = false;
    for &(t, v) in series {
        match v {
            Some(y) if open => out.last_mut().expect("an open run").push((t, y)),
            Some(y) => {
                out.push(vec![(t, y)]);
                open = true;
            }
            None => open = false,
        }
    }
    out
}

type Panel<'a> = DrawingArea<SVGBackend<'a>, Shift>;
/// Bucketed values (see [`bucketed`]).
type Series = Vec<(f64, Option<f64>)>;
/// A labelled curve of the time series.
type Curve<'a> = (&'a str, RGBColor, Series);

/// Errors and protection levels (log scale) above the satellites used.
pub fn timeseries(path: &Path, epochs: &[Epoch]) -> Result<(), PlotError> {
    let err = plot_err(path);
    let root = SVGBackend::new(path, (1000, 720)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let (top, bottom) = root.split_vertically(480);
    let span_s = epochs.last().map_or(0.0, |e| e.gps_s) - epochs.first().map_or(0.0, |e| e.gps_s);
    let x_range = 0.0..span_s.max(1.0);
    let curves: [Curve; 4] = [
        (
            "horizontal error",
            BLUE,
            bucketed(epochs, |e| e.error.map(|x| x.h_err_m)),
        ),
        ("vertical error", RED, bucketed(epochs, |e| e.error.map(|x| x.v_err_m))),
        ("HPL", CYAN, bucketed(epochs, |e| e.integrity.hpl_m)),
        ("VPL", MAGENTA, bucketed(epochs, |e| e.integrity.vpl_m)),
    ];
    let values = || curves.iter().flat_map(|c| c.2.iter().filter_map(|p| p.1));
    // errors can be ~0: the log axis starts at 1 cm
    let y_lo = values().filter(|y| *y > 0.0).fold(f64::INFINITY, f64::min).max(0.01) / 2.0;
    let y_hi = values().fold(y_lo * 4.0, f64::max) * 2.0;
    let y_lo = if y_lo.is_finite() { y_lo } else { 0.01 };
    draw_errors(&top, x_range.clone(), y_lo..y_hi, &curves).map_err(|e| err(&e))?;
    let sats = bucketed(epochs, |e| Some(e.sats_used as f64));
    draw_sats(&bottom, x_range, &sats).map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))
}

type DrawResult = Result<(), DrawingAreaErrorKind<std::io::Error>>;

fn draw_errors(
    area: &Panel,
    x_range: std::ops::Range<f64>,
    y_range: std::ops::Range<f64>,
    curves: &[Curve],
) -> DrawResult {
    let y_lo = y_range.start;
    let mut chart = ChartBuilder::on(area)
        .caption("Position error and protection levels", ("sans-serif", 22))
        .margin(16)
        .x_label_area_size(32)
        .y_label_area_size(64)
        .build_cartesian_2d(x_range, y_range.log_scale())?;
    chart
        .configure_mesh()
        .light_line_style(TRANSPARENT)
        .y_desc("m")
        .y_label_formatter(&|y| format!("{y}"))
        .draw()?;
    for (label, colour, series) in curves {
        let colour = *colour;
        let paths = runs(series)
            .into_iter()
            .map(move |r| PathElement::new(r.into_iter().map(|(t, y)| (t, y.max(y_lo))).collect::<Vec<_>>(), colour));
        chart
            .draw_series(paths)?
            .label(*label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
    }
    super::legend(&mut chart)
}

fn draw_sats(area: &Panel, x_range: std::ops::Range<f64>, sats: &[(f64, Option<f64>)]) -> DrawResult {
    let n_max = sats.iter().filter_map(|s| s.1).fold(4.0, f64::max) + 1.0;
    let mut chart = ChartBuilder::on(area)
        .margin(16)
        .x_label_area_size(40)
        .y_label_area_size(64)
        .build_cartesian_2d(x_range, 0.0..n_max)?;
    chart
        .configure_mesh()
        .light_line_style(TRANSPARENT)
        .x_desc("time from the first epoch (s)")
        .y_desc("satellites used")
        .draw()?;
    chart.draw_series(runs(sats).into_iter().map(|r| PathElement::new(r, BLACK)))?;
    Ok(())
}
