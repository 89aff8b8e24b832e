//! `coastnav availability --out`: the world map of availability. Two panels,
//! snapshot above clock-aided; each grid cell coloured by its grid point's
//! availability in bands whose edges are the levels that matter (95, 99, 99.5,
//! 99.9 %), the contour lines at those levels (marching squares, linear between
//! grid points), the coastlines (Natural Earth 110m), a labelled colour scale.

use std::path::Path;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::colour_bar::{self, Band, Tick};
use super::{coastline, contour, plot_err, PlotError};
use crate::availability::{grid_step, Point};

/// The contour levels, percent.
pub const CONTOUR_LEVELS_PCT: [f64; 4] = [95.0, 99.0, 99.5, 99.9];

/// The colour bands: (lower edge %, label, colour). A value falls in the last
/// band whose edge it reaches; 100 % has its own. Colours: ColorBrewer RdYlBu,
/// 8 classes (Brewer, colorbrewer2.org), red for poor availability, blue for good.
const BANDS: [(f64, &str, RGBColor); 8] = [
    (0.0, "< 50 %", RGBColor(0xa5, 0x00, 0x26)),
    (50.0, "50 - 90 %", RGBColor(0xd7, 0x30, 0x27)),
    (90.0, "90 - 95 %", RGBColor(0xf4, 0x6d, 0x43)),
    (95.0, "95 - 99 %", RGBColor(0xfd, 0xae, 0x61)),
    (99.0, "99 - 99.5 %", RGBColor(0xfe, 0xe0, 0x90)),
    (99.5, "99.5 - 99.9 %", RGBColor(0xab, 0xd9, 0xe9)),
    (99.9, "99.9 - <100 %", RGBColor(0x74, 0xad, 0xd1)),
    (100.0, "100 %", RGBColor(0x45, 0x75, 0xb4)),
];

/// The band of an availability in percent.
pub fn band_of(pct: f64) -> usize {
    BANDS.iter().rposition(|b| pct >= b.0).unwrap_or(0)
}

/// A lat x lon grid of one mode's availability, %, with the -180 column repeated
/// at +180 so contours close across the antimeridian.
struct Grid {
    lon_deg: Vec<f64>,
    lat_deg: Vec<f64>,
    pct: Vec<Vec<f64>>,
}

impl Grid {
    fn of(points: &[Point], step: f64, value: impl Fn(&Point) -> f64) -> Grid {
        let n_lat = (180.0 / step).round() as usize + 1;
        let n_lon = (360.0 / step).round() as usize;
        let mut pct = vec![vec![f64::NAN; n_lon + 1]; n_lat];
        for p in points {
            let i = ((p.lat_deg + 90.0) / step).round() as usize;
            let j = ((p.lon_deg + 180.0) / step).round() as usize;
            if i < n_lat && j < n_lon {
                pct[i][j] = 100.0 * value(p);
            }
        }
        for row in &mut pct {
            row[n_lon] = row[0];
        }
        Grid {
            lon_deg: (0..=n_lon).map(|j| -180.0 + j as f64 * step).collect(),
            lat_deg: (0..n_lat).map(|i| -90.0 + i as f64 * step).collect(),
            pct,
        }
    }

    fn contours(&self, level: f64) -> Vec<contour::Segment> {
        contour::segments(&self.pct, &self.lon_deg, &self.lat_deg, level)
    }
}

const MARGIN: i32 = 12;
const X_LABELS: i32 = 36;
const Y_LABELS: i32 = 52;
const PANEL_W: i32 = 960;
const CAPTION_H: i32 = 34;
/// Panel height for a 2:1 (plate carree) plotting area.
const PANEL_H: i32 = (PANEL_W - 2 * MARGIN - Y_LABELS) / 2 + X_LABELS + 2 * MARGIN + CAPTION_H;
const BAR_W: i32 = 190;

/// The map of both modes, written to `path`. `profile`: the alert-limit profile
/// availability was judged for (the captions).
pub fn world_map(path: &Path, points: &[Point], oscillator: &str, profile: &str) -> Result<(), PlotError> {
    let err = plot_err(path);
    let root = SVGBackend::new(path, ((PANEL_W + BAR_W) as u32, (2 * PANEL_H) as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let (maps, bar) = root.split_horizontally(PANEL_W);
    let (top, bottom) = maps.split_vertically(PANEL_H);
    let step = grid_step(points);
    let coast = coastline::polylines();
    let modes: [(String, &Area, Grid); 2] = [
        (
            "snapshot".into(),
            &top,
            Grid::of(points, step, |p| p.snapshot.fraction()),
        ),
        (
            format!("clock-aided ({oscillator})"),
            &bottom,
            Grid::of(points, step, |p| p.aided.fraction()),
        ),
    ];
    for (title, area, grid) in &modes {
        let caption = format!("{profile} availability, {title}");
        panel(
            area,
            &caption,
            points,
            step,
            grid,
            &coast,
            title.starts_with("snapshot"),
        )
        .map_err(|e| err(&e))?;
    }
    legend(&bar, step).map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))
}

type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;
type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;
type DrawResult = Result<(), DrawingAreaErrorKind<std::io::Error>>;

/// Meridians and parallels every 10 degrees, darker and labelled every 30 (the
/// default mesh would label every 50), and the frame.
fn graticule(chart: &mut Chart) -> DrawResult {
    let line = |d: i32| if d % 30 == 0 { BLACK.mix(0.3) } else { BLACK.mix(0.1) };
    let lons = (-180..=180).step_by(10);
    let lats = (-90..=90).step_by(10);
    chart.draw_series(lons.clone().map(|d| {
        let x = f64::from(d);
        PathElement::new(vec![(x, -90.0), (x, 90.0)], line(d))
    }))?;
    chart.draw_series(lats.clone().map(|d| {
        let y = f64::from(d);
        PathElement::new(vec![(-180.0, y), (180.0, y)], line(d))
    }))?;
    chart.draw_series([Rectangle::new([(-180.0, -90.0), (180.0, 90.0)], BLACK.stroke_width(1))])?;
    let font = ("sans-serif", 13).into_font().color(&BLACK);
    let below = font.pos(Pos::new(HPos::Center, VPos::Top));
    let left = font.pos(Pos::new(HPos::Right, VPos::Center));
    // labels outside the frame: an anchor on its edge, the text offset in pixels
    chart.draw_series(lons.filter(|d| d % 30 == 0).map(|d| {
        EmptyElement::at((f64::from(d), -90.0)) + Text::new(degrees(f64::from(d), "E", "W"), (0, 6), below.clone())
    }))?;
    chart.draw_series(lats.filter(|d| d % 30 == 0).map(|d| {
        EmptyElement::at((-180.0, f64::from(d))) + Text::new(degrees(f64::from(d), "N", "S"), (-6, 0), left.clone())
    }))?;
    Ok(())
}

fn degrees(v: f64, pos: &str, neg: &str) -> String {
    match v {
        v if v > 0.0 => format!("{v:.0}°{pos}"),
        v if v < 0.0 => format!("{:.0}°{neg}", -v),
        _ => "0°".into(),
    }
}

fn panel(
    area: &Area,
    caption: &str,
    points: &[Point],
    step: f64,
    grid: &Grid,
    coast: &[Vec<(f64, f64)>],
    snapshot: bool,
) -> DrawResult {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 20))
        .margin(MARGIN)
        .x_label_area_size(X_LABELS)
        .y_label_area_size(Y_LABELS)
        .build_cartesian_2d(-180.0..180.0, -90.0..90.0)?;
    let value = |p: &Point| {
        100.0
            * if snapshot {
                p.snapshot.fraction()
            } else {
                p.aided.fraction()
            }
    };
    // a cell a grid point, clipped to the map; the -180 column again at +180
    let cell = |p: &Point, lon: f64| {
        let (x0, y0) = ((lon - step / 2.0).max(-180.0), (p.lat_deg - step / 2.0).max(-90.0));
        let (x1, y1) = ((lon + step / 2.0).min(180.0), (p.lat_deg + step / 2.0).min(90.0));
        Rectangle::new([(x0, y0), (x1, y1)], BANDS[band_of(value(p))].2.filled())
    };
    chart.draw_series(points.iter().map(|p| cell(p, p.lon_deg)))?;
    chart.draw_series(points.iter().filter(|p| p.lon_deg == -180.0).map(|p| cell(p, 180.0)))?;
    graticule(&mut chart)?;
    chart.draw_series(
        coast
            .iter()
            .map(|l| PathElement::new(l.clone(), RGBColor(0x30, 0x30, 0x30).stroke_width(1))),
    )?;
    contours(&mut chart, grid)
}

/// The contour lines, black, thicker for the higher levels, each labelled where
/// no label of its level is within 60 degrees and none of another within 15.
fn contours(chart: &mut Chart, grid: &Grid) -> DrawResult {
    let mut placed: Vec<(f64, f64, f64)> = Vec::new();
    for (k, &level) in CONTOUR_LEVELS_PCT.iter().enumerate() {
        let segs = grid.contours(level);
        let style = BLACK.stroke_width(1 + k as u32 / 2);
        chart.draw_series(segs.iter().map(|s| PathElement::new(s.to_vec(), style)))?;
        let text = ("sans-serif", 12)
            .into_font()
            .color(&BLACK)
            .pos(Pos::new(HPos::Center, VPos::Center));
        for s in &segs {
            let mid = ((s[0].0 + s[1].0) / 2.0, (s[0].1 + s[1].1) / 2.0);
            let clear = placed.iter().all(|p| {
                let d = (p.0 - mid.0).hypot(p.1 - mid.1);
                d > if p.2 == level { 60.0 } else { 15.0 }
            });
            if clear && mid.1.abs() < 80.0 && mid.0.abs() < 170.0 {
                placed.push((mid.0, mid.1, level));
                let label = format!("{level}");
                let (hw, hh) = (1.6 * label.len() as f64, 2.6);
                chart.draw_series([Rectangle::new(
                    [(mid.0 - hw, mid.1 - hh), (mid.0 + hw, mid.1 + hh)],
                    WHITE.mix(0.85).filled(),
                )])?;
                chart.draw_series([Text::new(label, mid, text.clone())])?;
            }
        }
    }
    Ok(())
}

/// The colour scale (one band each, labelled) and what the lines are.
fn legend(area: &Area, step: f64) -> DrawResult {
    let n = BANDS.len() as f64;
    let bands: Vec<Band> = BANDS
        .iter()
        .enumerate()
        .map(|(k, b)| Band {
            lo: k as f64 / n,
            hi: (k + 1) as f64 / n,
            colour: b.2,
        })
        .collect();
    let ticks: Vec<Tick> = BANDS
        .iter()
        .enumerate()
        .map(|(k, b)| Tick {
            at: (k as f64 + 0.5) / n,
            label: b.1.to_string(),
        })
        .collect();
    let top = 120;
    colour_bar::draw(
        area,
        &["availability", "(time fraction)"],
        &bands,
        &ticks,
        (top, top + 320),
    )?;
    let levels: Vec<String> = CONTOUR_LEVELS_PCT.iter().map(|l| l.to_string()).collect();
    let text = [
        "black lines: contours".to_string(),
        format!("at {} %", levels.join(", ")),
        "(labelled; linear between".into(),
        "grid points)".into(),
        String::new(),
        format!("cells: {step}° grid points"),
        "grey: coastlines".into(),
        "(Natural Earth 110m)".into(),
    ];
    let style = ("sans-serif", 14).into_font().color(&BLACK);
    for (k, t) in text.into_iter().enumerate() {
        area.draw(&Text::new(t, (12, top + 360 + 19 * k as i32), style.clone()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bands_split_at_the_levels() {
        assert_eq!(band_of(0.0), 0);
        assert_eq!(band_of(94.99), 2);
        assert_eq!(band_of(95.0), 3);
        assert_eq!(band_of(99.49), 4);
        assert_eq!(band_of(99.5), 5);
        assert_eq!(band_of(99.9), 6);
        assert_eq!(band_of(99.999), 6);
        assert_eq!(band_of(100.0), 7);
    }
}
