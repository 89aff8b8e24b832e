//! `coastnav sim`: a scenario in, a UBX session and its truth out.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;

use coastnav_sim::generate::simulate;
use coastnav_sim::scenario::Scenario;

#[derive(clap::Args)]
pub struct SimArgs {
    /// Scenario file (TOML; see config/scenarios/ and the README).
    #[arg(long, value_name = "FILE.toml")]
    scenario: PathBuf,
    /// The session: the UBX byte stream a u-blox receiver would have sent
    /// (gzip-compressed when the name ends in .gz).
    #[arg(long, value_name = "SESSION.ubx")]
    out: PathBuf,
    /// The truth: receiver position, true clock per epoch, injected faults and jumps
    /// (gzip-compressed when the name ends in .gz).
    #[arg(long, value_name = "SESSION.truth.json")]
    truth: PathBuf,
}

/// Write `bytes`, gzip-compressed when the name ends in `.gz`.
fn write(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let data = if path.extension().is_some_and(|e| e == "gz") {
        coastnav_core::ingest::gzip::gzip(bytes)
    } else {
        bytes.to_vec()
    };
    std::fs::write(path, data).with_context(|| format!("cannot write {}", path.display()))
}

pub fn run(args: SimArgs) -> anyhow::Result<ExitCode> {
    let scenario = Scenario::load(&args.scenario)?;
    let base = args.scenario.parent().map(PathBuf::from).unwrap_or_default();
    let out = simulate(&scenario, &base)?;
    write(&args.out, &out.ubx)?;
    write(&args.truth, (out.truth.to_json() + "\n").as_bytes())?;
    let sats: usize = out.epochs.iter().map(|e| e.sats.len()).sum();
    eprintln!(
        "{}: {} epochs, {:.1} satellites per epoch, {} bytes",
        scenario.name,
        out.epochs.len(),
        sats as f64 / out.epochs.len().max(1) as f64,
        out.ubx.len()
    );
    Ok(ExitCode::SUCCESS)
}
