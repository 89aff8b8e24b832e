//! The command line: `main -> ExitCode` calls `run() -> anyhow::Result<ExitCode>`;
//! every failure is one clear line on stderr.

mod availability;
mod calibrate;
mod replay;
mod report;
mod run;
mod sim;
mod watch;
mod watch_client;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "coastnav",
    version,
    about = "GNSS navigation (GPS, Galileo, BeiDou) with a clock-aided filter and RAIM"
)]
struct Cli {
    /// More log output (-v info, -vv debug, -vvv trace); RUST_LOG overrides.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Replay a recorded session (UBX log or RINEX observation file) into one JSON line per epoch.
    Replay(replay::ReplayArgs),
    /// Generate a synthetic u-blox session with known truth from a scenario.
    Sim(sim::SimArgs),
    /// Estimate the oscillator's h0, h_-1, h_-2 from a recorded session (Allan deviation fit).
    Calibrate(calibrate::CalibrateArgs),
    /// Stanford diagrams, a time series and a summary of replayed solutions against a reference.
    Report(report::ReportArgs),
    /// Worldwide availability over a day for an alert-limit profile (--profile lpv-200: the
    /// paper's study), snapshot vs clock-aided (MHSS).
    Availability(availability::AvailabilityArgs),
    /// Run the daemon: a receiver (or a paced replay) in, solutions out on a Unix socket and gpsd TCP.
    Run(run::RunArgs),
    /// Print one line per epoch from a running daemon (native socket or gpsd).
    Watch(watch::WatchArgs),
}

pub fn main() -> ExitCode {
    let cli = Cli::parse();
    init_logging(cli.verbose);
    let result = match cli.command {
        Command::Replay(args) => replay::run(args),
        Command::Sim(args) => sim::run(args),
        Command::Calibrate(args) => calibrate::run(args),
        Command::Report(args) => report::run(args),
        Command::Availability(args) => availability::run(args),
        Command::Run(args) => run::run(args),
        Command::Watch(args) => watch::run(args),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("coastnav: error: {}", one_line(&e));
            ExitCode::FAILURE
        }
    }
}

/// The error and its causes on one line, each cause once (library errors already
/// quote their source in their own message).
fn one_line(e: &anyhow::Error) -> String {
    let mut msg = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if !msg.contains(&text) {
            if !msg.is_empty() {
                msg.push_str(": ");
            }
            msg.push_str(&text);
        }
    }
    msg.replace('\n', " ")
}

fn init_logging(verbose: u8) {
    let level = match verbose {
        0 => "warn",
        1 => "info",
        2 => "debug",
        _ => "trace",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(level));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}
