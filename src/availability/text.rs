//! `coastnav availability`'s table and CSV.

use std::path::Path;

use super::{area_mean, Point, Tally};

/// Per mode: area-weighted availability, coverage at 99.5% and 99.9%, mean levels.
pub fn table(points: &[Point], oscillator: &str) -> String {
    let mut s = String::from(
        "| mode | availability (area mean) | coverage >= 99.5% | coverage >= 99.9% | mean HPL / VPL (m) |\n",
    );
    s.push_str("|---|---|---|---|---|\n");
    let row = |label: &str, tally: &dyn Fn(&Point) -> Tally| {
        format!(
            "| {label} | {:.1}% | {:.1}% | {:.1}% | {} |\n",
            100.0 * area_mean(points, |p| tally(p).fraction()),
            100.0 * area_mean(points, |p| f64::from(u8::from(tally(p).fraction() >= 0.995))),
            100.0 * area_mean(points, |p| f64::from(u8::from(tally(p).fraction() >= 0.999))),
            mean_levels(points, tally),
        )
    };
    s.push_str(&row("snapshot", &|p| p.snapshot));
    if points.iter().any(|p| p.aided.samples > 0) {
        s.push_str(&row(&format!("clock-aided ({oscillator})"), &|p| p.aided));
    }
    s
}

/// "HPL / VPL": the area mean, over the points with levels, of each point's mean
/// levels; "- / -" when no sample anywhere had levels (a point without any is
/// left out rather than counted as 0 m).
fn mean_levels(points: &[Point], tally: &dyn Fn(&Point) -> Tally) -> String {
    let with: Vec<Point> = points.iter().filter(|p| tally(p).with_pl > 0).copied().collect();
    if with.is_empty() {
        return "- / -".into();
    }
    let mean = |f: &dyn Fn(&Tally) -> f64| area_mean(&with, |p| f(&tally(p)) / tally(p).with_pl as f64);
    format!("{:.1} / {:.1}", mean(&|t| t.hpl_sum_m), mean(&|t| t.vpl_sum_m))
}

pub fn write_csv(path: &Path, points: &[Point]) -> std::io::Result<()> {
    let mut text = String::from("lat_deg,lon_deg,snapshot_availability,clock_aided_availability\n");
    for p in points {
        text.push_str(&format!(
            "{},{},{:.4},{:.4}\n",
            p.lat_deg,
            p.lon_deg,
            p.snapshot.fraction(),
            p.aided.fraction()
        ));
    }
    std::fs::write(path, text)
}
