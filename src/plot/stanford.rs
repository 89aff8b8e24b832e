//! The Stanford(-ESA) diagram as MAAST draws it: error (x) against protection
//! level (y) on equal, square axes to a fixed multiple of the alert limit, the
//! epochs binned into a 2-D histogram coloured by log count (with its colour
//! bar), the PL = error diagonal and the AL lines, and each region labelled with
//! its count. Epochs beyond the axes are counted (in their regions too), not
//! drawn at the edge.

use std::collections::BTreeMap;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::colour_bar::{self, Band, Tick};
use super::{plot_err, PlotError};
use crate::report::stanford::{Region, RegionCounts};
use crate::report::{quantile, Axis, Source, StanfordPoint};

/// The axes run to this multiple of the alert limit (MAAST's diagrams show
/// 0..~2 AL on both axes: the AL lines cross in the middle, the four regions
/// around them get equal room).
pub const AL_MULTIPLE: f64 = 2.0;
/// Without an alert limit (a horizontal-only profile's vertical axis) the axes
/// run to this multiple of the 99th percentile of max(error, PL), rounded up to
/// a round number ([`nice_ceil`]): the bulk of the epochs, the outliers counted beyond.
pub const NO_AL_MULTIPLE: f64 = 1.25;
/// Cells per axis of the histogram.
pub const GRID: usize = 140;

/// The square's side and the alert limit the diagram is drawn for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    pub range_m: f64,
    /// `None`: the profile has no alert limit on this axis.
    pub al_m: Option<f64>,
}

impl Frame {
    pub fn of(points: &[StanfordPoint]) -> Frame {
        // the session's alert limit is a configuration constant: the first one stands for all
        let al_m = points.first().map(|p| p.al_m).filter(|a| a.is_finite() && *a > 0.0);
        let range_m = match al_m {
            Some(al) => AL_MULTIPLE * al,
            None => {
                let top: Vec<f64> = points.iter().map(|p| p.err_m.max(p.pl_m)).collect();
                nice_ceil(NO_AL_MULTIPLE * quantile(&top, 0.99).unwrap_or(1.0))
            }
        };
        Frame { range_m, al_m }
    }

    /// On the axes, the edge included (to a rounding: an error of exactly 2 AL
    /// computed through ECEF and back is drawn, in the last cell).
    fn inside(&self, p: &StanfordPoint) -> bool {
        let edge_m = self.range_m * (1.0 + 1e-9);
        p.err_m <= edge_m && p.pl_m <= edge_m
    }
}

/// The smallest of 1, 1.2, 1.5, 2, 2.5, 3, 4, 5, 6 or 8 x 10^k at or above `x`
/// (x > 0; else 1): axes that end on a round number without doubling the range.
pub fn nice_ceil(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return 1.0;
    }
    let decade = 10f64.powf(x.log10().floor());
    [1.0, 1.2, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0]
        .into_iter()
        .map(|m| m * decade)
        .find(|v| *v >= x * (1.0 - 1e-12))
        .unwrap_or(10.0 * decade)
}

/// The histogram: occupied cells (cell, count) in cell order, so the same epochs
/// always give the same file, and the number of points beyond the axes.
pub fn bin(points: &[StanfordPoint], frame: &Frame) -> (BTreeMap<(usize, usize), u32>, usize) {
    let cell = |v: f64| ((v / frame.range_m * GRID as f64) as usize).min(GRID - 1);
    let mut cells = BTreeMap::new();
    let mut outside = 0;
    for p in points {
        if frame.inside(p) {
            *cells.entry((cell(p.err_m), cell(p.pl_m))).or_insert(0) += 1;
        } else {
            outside += 1;
        }
    }
    (cells, outside)
}

/// Position 0..1 of a count on the log colour scale topped by `max`.
fn log_position(n: f64, max: u32) -> f64 {
    if max > 1 {
        n.ln() / f64::from(max).ln()
    } else {
        1.0
    }
}

/// Where each region's label goes, in units of the AL (x = error, y = PL):
/// inside its region, clear of the lines.
fn label_spot(r: Region) -> (f64, f64) {
    match r {
        Region::Normal => (0.4, 0.82),
        Region::Misleading => (0.68, 0.16),
        Region::HazardouslyMisleading => (1.5, 0.5),
        Region::Unavailable => (0.75, 1.72),
        Region::UnavailableMisleading => (1.7, 1.22),
    }
}

/// Stanford diagram of one axis (see the module doc), written to `path`.
pub fn stanford(
    path: &Path,
    axis: Axis,
    src: Source,
    points: &[StanfordPoint],
    counts: &RegionCounts,
) -> Result<(), PlotError> {
    let err = plot_err(path);
    let frame = Frame::of(points);
    let (cells, outside) = bin(points, &frame);
    let (pl, v) = match axis {
        Axis::Horizontal => ("HPL", "horizontal"),
        Axis::Vertical => ("VPL", "vertical"),
    };
    let al_name = match axis {
        Axis::Horizontal => "HAL",
        Axis::Vertical => "VAL",
    };
    let al_text = frame
        .al_m
        .map_or(format!("no {al_name}"), |a| format!("{al_name} {a:.0} m"));
    let snapshot = if src == Source::Snapshot { ", snapshot RAIM" } else { "" };
    let title = format!("Stanford diagram, {v}{snapshot} ({al_text})");

    let root = SVGBackend::new(path, (1000, 800)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let body = root.titled(&title, ("sans-serif", 22)).map_err(|e| err(&e))?;
    let (_, h) = body.dim_in_pixel();
    // a square plotting area: width - y labels = height - x labels
    let (left, right) = body.split_horizontally(h as i32 - X_LABELS + Y_LABELS);
    let labels = Labels { pl, v, al_name, counts };
    diagram(&left, &frame, &cells, &labels).map_err(|e| err(&e))?;
    side_panel(&right, &frame, &cells, outside, counts).map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))
}

const MARGIN: i32 = 16;
const X_LABELS: i32 = 50;
const Y_LABELS: i32 = 64;

/// What the diagram's text needs.
struct Labels<'a> {
    pl: &'a str,
    v: &'a str,
    al_name: &'a str,
    counts: &'a RegionCounts,
}

type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;
type DrawResult = Result<(), DrawingAreaErrorKind<std::io::Error>>;

fn diagram(area: &Area, frame: &Frame, cells: &BTreeMap<(usize, usize), u32>, labels: &Labels) -> DrawResult {
    let r = frame.range_m;
    let mut chart = ChartBuilder::on(area)
        .margin(MARGIN)
        .x_label_area_size(X_LABELS)
        .y_label_area_size(Y_LABELS)
        .build_cartesian_2d(0.0..r, 0.0..r)?;
    chart
        .configure_mesh()
        .light_line_style(TRANSPARENT)
        .bold_line_style(BLACK.mix(0.08))
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| format!("{y:.0}"))
        .x_desc(format!("{} position error (m)", labels.v))
        .y_desc(format!("{} (m)", labels.pl))
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .draw()?;

    let max_count = cells.values().copied().max().unwrap_or(1);
    let size_m = r / GRID as f64;
    chart.draw_series(cells.iter().map(|(&(i, j), &n)| {
        let (x, y) = (i as f64 * size_m, j as f64 * size_m);
        let c = ViridisRGB::get_color(log_position(f64::from(n), max_count));
        Rectangle::new([(x, y), (x + size_m, y + size_m)], c.filled())
    }))?;
    let line = |pts: Vec<(f64, f64)>, w: u32| PathElement::new(pts, BLACK.stroke_width(w));
    chart.draw_series([line(vec![(0.0, 0.0), (r, r)], 1)])?;
    let regions: &[Region] = match frame.al_m {
        Some(al) => {
            chart.draw_series([line(vec![(0.0, al), (r, al)], 2), line(vec![(al, 0.0), (al, al)], 2)])?;
            &Region::ALL
        }
        // no AL: only "bounded" and "not bounded" exist
        None => &[Region::Normal, Region::Misleading],
    };
    let al = frame.al_m.unwrap_or(r / AL_MULTIPLE);
    let (w_px, _) = chart.plotting_area().dim_in_pixel();
    let m_per_px = r / w_px as f64;
    for &region in regions {
        let (x, y) = label_spot(region);
        let n = labels.counts.get(region);
        let count = format!("{n} epoch{}", if n == 1 { "" } else { "s" });
        region_label(&mut chart, (x * al, y * al), region.label(), &count, m_per_px)?;
    }
    if let Some(al) = frame.al_m {
        let style = ("sans-serif", 14)
            .into_font()
            .color(&BLACK)
            .pos(Pos::new(HPos::Right, VPos::Bottom));
        chart.draw_series([Text::new(
            format!("{} {al:.0} m", labels.al_name),
            (r - 4.0 * m_per_px, al + 3.0 * m_per_px),
            style,
        )])?;
    }
    Ok(())
}

/// A region's name and count, centred at `at`, on a light box so the cells
/// under it do not hide it.
fn region_label<DB: DrawingBackend>(
    chart: &mut ChartContext<
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    at: (f64, f64),
    name: &str,
    count: &str,
    m_per_px: f64,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    const SIZE: f64 = 15.0;
    // sans-serif at 15 px is about 8 px a character
    let half_w = 0.27 * SIZE * name.len().max(count.len()) as f64 * m_per_px + 4.0 * m_per_px;
    let half_h = SIZE * 1.15 * m_per_px;
    let (x, y) = at;
    chart.draw_series([Rectangle::new(
        [(x - half_w, y - half_h), (x + half_w, y + half_h)],
        WHITE.mix(0.75).filled(),
    )])?;
    let centred = |bold: bool| {
        let font = if bold {
            ("sans-serif", SIZE).into_font().style(FontStyle::Bold)
        } else {
            ("sans-serif", SIZE).into_font()
        };
        font.color(&BLACK).pos(Pos::new(HPos::Center, VPos::Center))
    };
    let dy = 0.55 * SIZE * m_per_px;
    chart.draw_series([
        Text::new(name.to_string(), (x, y + dy), centred(true)),
        Text::new(count.to_string(), (x, y - dy), centred(false)),
    ])?;
    Ok(())
}

/// The colour bar and what the diagram does not show: epochs beyond the axes,
/// without a PL or without a reference.
fn side_panel(
    area: &Area,
    frame: &Frame,
    cells: &BTreeMap<(usize, usize), u32>,
    outside: usize,
    counts: &RegionCounts,
) -> DrawResult {
    let max_count = cells.values().copied().max().unwrap_or(1);
    let bands: Vec<Band> = (0..64)
        .map(|k| Band {
            lo: k as f64 / 64.0,
            hi: (k + 1) as f64 / 64.0,
            colour: ViridisRGB::get_color((k as f64 + 0.5) / 64.0),
        })
        .collect();
    let mut ticks: Vec<Tick> = std::iter::successors(Some(1u32), |d| d.checked_mul(10))
        .take_while(|d| *d <= max_count)
        .map(|d| Tick {
            at: log_position(f64::from(d), max_count),
            label: d.to_string(),
        })
        .collect();
    // the top is labelled with the maximum unless a power of ten sits (almost) there
    if ticks.last().is_none_or(|t| t.at < 0.9) {
        ticks.push(Tick {
            at: 1.0,
            label: max_count.to_string(),
        });
    }
    let top = MARGIN + 60;
    colour_bar::draw(
        area,
        &["epochs per cell", "(log scale)"],
        &bands,
        &ticks,
        (top, top + 300),
    )?;

    let cell_m = frame.range_m / GRID as f64;
    let mut text = vec![
        format!("cell {cell_m:.2} m x {cell_m:.2} m"),
        match frame.al_m {
            Some(_) => format!("axes to {AL_MULTIPLE} x the AL"),
            None => format!("axes to {NO_AL_MULTIPLE} x the 99th pct"),
        },
        String::new(),
        format!("beyond the axes: {outside}"),
        "  (counted in their regions)".into(),
        format!("no PL: {}", counts.no_pl),
    ];
    if counts.no_reference > 0 {
        text.push(format!("no reference: {}", counts.no_reference));
    }
    if frame.al_m.is_none() {
        text.extend([
            "".into(),
            "no alert limit: HMI and".into(),
            "unavailable undefined".into(),
        ]);
    }
    let style = ("sans-serif", 14).into_font().color(&BLACK);
    for (k, t) in text.into_iter().enumerate() {
        area.draw(&Text::new(t, (12, top + 340 + 19 * k as i32), style.clone()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pt(err_m: f64, pl_m: f64, al_m: f64) -> StanfordPoint {
        StanfordPoint { err_m, pl_m, al_m }
    }

    #[test]
    fn nice_ceil_rounds_up_to_a_round_number() {
        assert_eq!(nice_ceil(0.9), 1.0);
        assert_eq!(nice_ceil(1.0), 1.0);
        assert_eq!(nice_ceil(1.01), 1.2);
        assert_eq!(nice_ceil(37.0), 40.0);
        assert_eq!(nice_ceil(51.0), 60.0);
        assert_eq!(nice_ceil(125.0), 150.0);
        assert_eq!(nice_ceil(0.0), 1.0);
    }

    #[test]
    fn axes_follow_the_al_and_outliers_are_counted() {
        let points = [
            pt(1.0, 50.0, 35.0),
            pt(69.9, 69.9, 35.0),
            pt(160e3, 10.0, 35.0),
            pt(1.0, 70.1, 35.0),
        ];
        let frame = Frame::of(&points);
        assert_eq!(
            frame,
            Frame {
                range_m: 70.0,
                al_m: Some(35.0)
            }
        );
        let (cells, outside) = bin(&points, &frame);
        assert_eq!(outside, 2);
        assert_eq!(cells.values().sum::<u32>(), 2);
        assert_eq!(cells.get(&(GRID - 1, GRID - 1)), Some(&1));
    }

    #[test]
    fn without_an_al_the_axes_follow_the_data() {
        // 99th percentile of max(err, PL) is 62 m: 1.25 x 62 = 77.5, rounded up to 80
        let mut points: Vec<StanfordPoint> = (0..99).map(|_| pt(2.0, 62.0, f64::INFINITY)).collect();
        points.push(pt(160e3, 70.0, f64::INFINITY));
        let frame = Frame::of(&points);
        assert_eq!(
            frame,
            Frame {
                range_m: 80.0,
                al_m: None
            }
        );
        assert_eq!(bin(&points, &frame).1, 1);
    }
}
