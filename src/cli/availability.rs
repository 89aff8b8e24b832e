//! `coastnav availability`: the worldwide LPV-200 availability of snapshot and
//! clock-aided integrity over a day (the paper's GEAS-style study), as a table
//! and a world map.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use plotters::prelude::*;

use crate::availability::{self, area_mean, Point, Study, Tally};
use crate::config::Config;
use coastnav_core::gnss::time::parse_gpst;
use coastnav_core::nav::clock::ClockModel;
use coastnav_core::nav::oscillator::Oscillator;
use coastnav_sim::constellation::gps24;

#[derive(Clone, Copy, clap::ValueEnum)]
enum Constellation {
    /// The SPS Performance Standard's 24-slot GPS baseline.
    Gps24,
}

#[derive(clap::Args)]
pub struct AvailabilityArgs {
    #[arg(long, value_enum, default_value = "gps24")]
    constellation: Constellation,
    /// Grid spacing, degrees of latitude and longitude.
    #[arg(long, default_value_t = 10.0)]
    grid_deg: f64,
    #[arg(long, default_value_t = 24.0)]
    hours: f64,
    /// Sampling interval, s.
    #[arg(long, default_value_t = 300.0)]
    step_s: f64,
    /// Receiver oscillator (preset or file); "none" for snapshot only.
    #[arg(long, default_value = "csac")]
    oscillator: String,
    /// The clock filter's update rate, Hz.
    #[arg(long, default_value_t = 1.0)]
    rate_hz: f64,
    /// First sample, GPST (YYYY-MM-DDTHH:MM:SS).
    #[arg(long, default_value = "2024-03-20T00:00:00")]
    start: String,
    /// Configuration file: error model, elevation mask, alert limits, ARAIM budgets.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Directory for availability.svg and availability.csv (created if missing).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
}

pub fn run(args: AvailabilityArgs) -> anyhow::Result<ExitCode> {
    let cfg = match &args.config {
        Some(p) => Config::load(p)?,
        None => Config::default(),
    };
    let positive = |v: f64| v.is_finite() && v > 0.0;
    if !(positive(args.grid_deg) && positive(args.hours) && positive(args.step_s) && positive(args.rate_hz)) {
        anyhow::bail!("--grid-deg, --hours, --step-s and --rate-hz must be positive");
    }
    let start =
        parse_gpst(&args.start).with_context(|| format!("--start {:?}: not YYYY-MM-DDTHH:MM:SS", args.start))?;
    let clock = Oscillator::resolve(&args.oscillator)?.map(|o| ClockModel::from_oscillator(&o));
    let Constellation::Gps24 = args.constellation;
    let ephemerides = gps24(&start);
    let study = Study {
        start,
        hours: args.hours,
        step_s: args.step_s,
        grid_deg: args.grid_deg,
        rate_hz: args.rate_hz,
        error_correlation_s: cfg.filter.error_correlation_s,
        solver: cfg.solver,
        clock,
    };
    let began = std::time::Instant::now();
    let points = availability::run(&study, &ephemerides);
    tracing::info!(
        seconds = began.elapsed().as_secs_f64(),
        points = points.len(),
        "availability study done"
    );
    print!("{}", table(&points, &args.oscillator));
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).with_context(|| format!("{}", dir.display()))?;
        write_csv(&dir.join("availability.csv"), &points)?;
        world_map(&dir.join("availability.svg"), &points, &args.oscillator)?;
        eprintln!("wrote {}", dir.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// Per mode: area-weighted availability, coverage at 99.5% and 99.9%, mean levels.
fn table(points: &[Point], oscillator: &str) -> String {
    let mut s = String::from(
        "| mode | availability (area mean) | coverage >= 99.5% | coverage >= 99.9% | mean HPL / VPL (m) |\n",
    );
    s.push_str("|---|---|---|---|---|\n");
    let row = |label: &str, tally: &dyn Fn(&Point) -> Tally| {
        let mean_pl = |f: &dyn Fn(&Tally) -> f64| area_mean(points, |p| f(&tally(p)));
        format!(
            "| {label} | {:.1}% | {:.1}% | {:.1}% | {:.1} / {:.1} |\n",
            100.0 * area_mean(points, |p| tally(p).fraction()),
            100.0 * area_mean(points, |p| f64::from(u8::from(tally(p).fraction() >= 0.995))),
            100.0 * area_mean(points, |p| f64::from(u8::from(tally(p).fraction() >= 0.999))),
            mean_pl(&|t| t.hpl_sum_m / t.with_pl.max(1) as f64),
            mean_pl(&|t| t.vpl_sum_m / t.with_pl.max(1) as f64),
        )
    };
    s.push_str(&row("snapshot", &|p| p.snapshot));
    if points.iter().any(|p| p.aided.samples > 0) {
        s.push_str(&row(&format!("clock-aided ({oscillator})"), &|p| p.aided));
    }
    s
}

fn write_csv(path: &Path, points: &[Point]) -> anyhow::Result<()> {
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
    std::fs::write(path, text).with_context(|| format!("{}", path.display()))
}

/// Two panels, snapshot above clock-aided: each grid cell coloured by availability.
fn world_map(path: &Path, points: &[Point], oscillator: &str) -> anyhow::Result<()> {
    let err = |e: &dyn std::fmt::Display| anyhow::anyhow!("{}: {e}", path.display());
    let root = SVGBackend::new(path, (900, 960)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let panels = root.split_evenly((2, 1));
    let step = grid_step(points);
    let modes = [
        ("snapshot".to_string(), false),
        (format!("clock-aided ({oscillator})"), true),
    ];
    for ((title, aided), area) in modes.iter().zip(&panels) {
        let value = |p: &Point| {
            if *aided {
                p.aided.fraction()
            } else {
                p.snapshot.fraction()
            }
        };
        let mut chart = ChartBuilder::on(area)
            .caption(format!("LPV-200 availability, {title}"), ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(48)
            .build_cartesian_2d(-180.0..180.0, -90.0..90.0)
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc("longitude (deg)")
            .y_desc("latitude (deg)")
            .draw()
            .map_err(|e| err(&e))?;
        chart
            .draw_series(points.iter().map(|p| {
                let (x0, y0) = (p.lon_deg - step / 2.0, (p.lat_deg - step / 2.0).max(-90.0));
                let (x1, y1) = (p.lon_deg + step / 2.0, (p.lat_deg + step / 2.0).min(90.0));
                Rectangle::new([(x0, y0), (x1, y1)], ViridisRGB::get_color(value(p)).filled())
            }))
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

/// The grid spacing, from the points themselves.
fn grid_step(points: &[Point]) -> f64 {
    points
        .windows(2)
        .map(|w| (w[1].lon_deg - w[0].lon_deg).abs())
        .filter(|d| *d > 0.0)
        .fold(f64::INFINITY, f64::min)
        .min(180.0)
}
