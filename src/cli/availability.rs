//! `coastnav availability`: the worldwide availability (for the configured
//! alert-limit profile; the paper's study is `--profile lpv-200`) of snapshot and
//! clock-aided integrity over a day (the paper's GEAS-style study), as a table
//! and a world map.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;

use coastnav::availability::constellation::{satellites, Constellation};
use coastnav::availability::error_model::{Frequencies, Ism};
use coastnav::availability::{self, text, Study};
use coastnav::config::Config;
use coastnav_core::gnss::time::parse_gpst;
use coastnav_core::integrity::profile::Profile;
use coastnav_core::nav::clock::ClockModel;
use coastnav_core::nav::oscillator::Oscillator;

/// Finest grid: 0.1 deg is 6.5 million points, a day's run at 300 s of the
/// order of hours; below it the grid would not fit in memory.
const MIN_GRID_DEG: f64 = 0.1;
/// Samples a point at most: a year at 30 s.
const MAX_SAMPLES: f64 = 1.06e6;
/// u-blox receivers measure at 25 Hz at most (X20: 25 Hz RAWX).
const MAX_RATE_HZ: f64 = 100.0;

#[derive(clap::Args)]
pub struct AvailabilityArgs {
    /// Nominal constellations flown together, comma-separated: gps24 (the SPS
    /// 24-slot baseline), gal24 (Galileo's 24/3/1 Walker).
    #[arg(
        long,
        alias = "constellation",
        value_enum,
        value_delimiter = ',',
        default_value = "gps24"
    )]
    constellations: Vec<Constellation>,
    /// single: L1/E1 with the configured measurement model (its ionosphere
    /// overbound); dual: the ARAIM ADD's iono-free L1/L5, E1/E5a error model.
    #[arg(long, value_enum, default_value = "single")]
    frequencies: Frequencies,
    /// Dual frequency: both systems' ISM sigma_URA, m (default the ADD baseline's
    /// 0.75 m; sigma_URE stays 2/3 of it).
    #[arg(long, value_name = "M")]
    sigma_ura_m: Option<f64>,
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
    /// Alert-limit profile `available` is judged for (overrides solver.raim.profile):
    /// en-route, terminal, npa (default), rnp-0.3, maritime-coastal, apv-i, lpv-200,
    /// custom (hal_m/val_m from the config).
    #[arg(long, value_name = "NAME")]
    profile: Option<Profile>,
    /// Directory for availability.svg and availability.csv (created if missing).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
}

pub fn run(args: AvailabilityArgs) -> anyhow::Result<ExitCode> {
    let mut cfg = match &args.config {
        Some(p) => Config::load(p)?,
        None => Config::default(),
    };
    cfg.set_profile(args.profile);
    cfg.validate().context("command-line options")?;
    let positive = |v: f64| v.is_finite() && v > 0.0;
    if !(positive(args.grid_deg) && positive(args.hours) && positive(args.step_s) && positive(args.rate_hz)) {
        anyhow::bail!("--grid-deg, --hours, --step-s and --rate-hz must be positive");
    }
    if !(MIN_GRID_DEG..=90.0).contains(&args.grid_deg) {
        anyhow::bail!(
            "--grid-deg {}: must be within {MIN_GRID_DEG}..90 degrees",
            args.grid_deg
        );
    }
    let samples = args.hours * 3600.0 / args.step_s;
    if samples > MAX_SAMPLES {
        anyhow::bail!(
            "--hours {} at --step-s {} is {samples:.3e} samples a point: at most {MAX_SAMPLES:e}",
            args.hours,
            args.step_s
        );
    }
    if args.rate_hz > MAX_RATE_HZ {
        anyhow::bail!("--rate-hz {}: at most {MAX_RATE_HZ} Hz", args.rate_hz);
    }
    let start =
        parse_gpst(&args.start).with_context(|| format!("--start {:?}: not YYYY-MM-DDTHH:MM:SS", args.start))?;
    let clock = Oscillator::resolve(&args.oscillator)?.map(|o| ClockModel::from_oscillator(&o));
    let mut ism = Ism::ADD_BASELINE;
    if let Some(u) = args.sigma_ura_m {
        if !(u.is_finite() && u > 0.0 && u <= 100.0) {
            anyhow::bail!("--sigma-ura-m {u}: must be within 0..100 m (0 excluded)");
        }
        if args.frequencies != Frequencies::Dual {
            anyhow::bail!(
                "--sigma-ura-m is the dual-frequency ISM's; single frequency takes solver.model.error.sigma_ura_m"
            );
        }
        ism = ism.with_ura(u);
    }
    // each named once, in the order given
    let mut constellations: Vec<Constellation> = Vec::new();
    for c in &args.constellations {
        if !constellations.contains(c) {
            constellations.push(*c);
        }
    }
    let sats = satellites(&constellations, &start);
    let araim = &cfg.solver.araim;
    if !constellations.contains(&Constellation::Gps24) && araim.p_const_galileo >= araim.p_hmi_vert + araim.p_hmi_hor {
        // the ADD leaves a constellation fault nothing monitors in P_not_monitored
        eprintln!(
            "note: without GPS beside it Galileo's constellation fault (solver.araim.p_const_galileo {:e}) \
             is not monitored; above the integrity budget, no sample has protection levels",
            araim.p_const_galileo
        );
    }
    let study = Study {
        start,
        hours: args.hours,
        step_s: args.step_s,
        grid_deg: args.grid_deg,
        rate_hz: args.rate_hz,
        error_correlation_s: cfg.filter.error_correlation_s,
        solver: cfg.solver,
        clock,
        frequencies: args.frequencies,
        ism,
    };
    let began = std::time::Instant::now();
    let points = availability::run(&study, &sats);
    tracing::info!(
        seconds = began.elapsed().as_secs_f64(),
        points = points.len(),
        "availability study done"
    );
    let limits = cfg.solver.raim.limits();
    let val = limits
        .val_m
        .map_or_else(|| "no VAL".to_string(), |v| format!("VAL {v} m"));
    let systems = constellation_label(&constellations);
    eprintln!(
        "availability for profile {} (HAL {} m, {val}), {systems}, {} frequency",
        limits.profile,
        limits.hal_m,
        args.frequencies.as_str()
    );
    print!("{}", text::table(&points, &args.oscillator));
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).with_context(|| format!("{}", dir.display()))?;
        let csv = dir.join("availability.csv");
        text::write_csv(&csv, &points).with_context(|| format!("{}", csv.display()))?;
        let title = format!(
            "{} ({systems}, {}-frequency)",
            cfg.solver.raim.profile.as_str(),
            args.frequencies.as_str()
        );
        coastnav::plot::map::world_map(&dir.join("availability.svg"), &points, &args.oscillator, &title)?;
        eprintln!("wrote {}", dir.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// "GPS+Galileo" and the like, for the summary and the map's captions.
fn constellation_label(constellations: &[Constellation]) -> String {
    let names: Vec<&str> = constellations
        .iter()
        .map(|c| match c {
            Constellation::Gps24 => "GPS",
            Constellation::Gal24 => "Galileo",
        })
        .collect();
    names.join("+")
}
