//! A vertical colour bar with its title and labelled ticks, shared by the
//! Stanford diagram (log count) and the availability map (banded percent).

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// One band of the bar: from `lo` to `hi` in bar position (0 bottom, 1 top).
pub struct Band {
    pub lo: f64,
    pub hi: f64,
    pub colour: RGBColor,
}

/// A tick: bar position and its label.
pub struct Tick {
    pub at: f64,
    pub label: String,
}

/// The bar's strip is this wide (px); the labels go to its right.
const STRIP_W: i32 = 28;

/// Draws the bar in `area`: the title on top, the strip below it from `top_px`
/// to `bottom_px` (within the area), ticks and labels on its right.
pub fn draw<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &[&str],
    bands: &[Band],
    ticks: &[Tick],
    (top_px, bottom_px): (i32, i32),
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let x0 = 12;
    let title_style = ("sans-serif", 15)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Bottom));
    for (k, line) in title.iter().enumerate() {
        let y = top_px - 12 - 18 * (title.len() - 1 - k) as i32;
        area.draw(&Text::new(line.to_string(), (x0, y), title_style.clone()))?;
    }
    let y_of = |p: f64| bottom_px - ((bottom_px - top_px) as f64 * p.clamp(0.0, 1.0)).round() as i32;
    for b in bands {
        // one pixel over the next band: no seams between them when rendered
        let top = (y_of(b.hi) - 1).max(top_px);
        area.draw(&Rectangle::new(
            [(x0, top), (x0 + STRIP_W, y_of(b.lo))],
            b.colour.filled(),
        ))?;
    }
    area.draw(&Rectangle::new(
        [(x0, top_px), (x0 + STRIP_W, bottom_px)],
        BLACK.stroke_width(1),
    ))?;
    let label_style = ("sans-serif", 14)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    for t in ticks {
        let y = y_of(t.at);
        area.draw(&PathElement::new(vec![(x0 + STRIP_W, y), (x0 + STRIP_W + 6, y)], BLACK))?;
        area.draw(&Text::new(t.label.clone(), (x0 + STRIP_W + 9, y), label_style.clone()))?;
    }
    Ok(())
}
