//! `coastnav watch`: connect to a running daemon and print one line per epoch.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::os::unix::net::UnixStream;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use serde_json::Value;

use super::watch_client::{EpochView, GpsdEpochs, GPSD_WATCH};
use coastnav::config::DaemonConfig;
use coastnav_core::schema::Line;
use serde::de::DeserializeOwned;

#[derive(clap::Args)]
pub struct WatchArgs {
    /// The daemon's native socket (default as `coastnav run`'s).
    #[arg(long, value_name = "PATH", conflicts_with = "gpsd")]
    socket: Option<PathBuf>,
    /// A gpsd-compatible server instead, HOST:PORT.
    #[arg(long, value_name = "HOST:PORT")]
    gpsd: Option<String>,
}

pub fn run(args: WatchArgs) -> anyhow::Result<ExitCode> {
    let mut out = std::io::stdout().lock();
    let mut print = |e: EpochView| writeln!(out, "{e}").and_then(|_| out.flush());
    let result = match args.gpsd {
        Some(addr) => {
            let mut s = TcpStream::connect(&addr).with_context(|| format!("cannot connect to gpsd at {addr}"))?;
            s.write_all(GPSD_WATCH.as_bytes())
                .with_context(|| format!("gpsd at {addr}"))?;
            let mut epochs = GpsdEpochs::default();
            for_each_object(s, |v: Value| epochs.push(&v).into_iter().try_for_each(&mut print))
                .and_then(|_| epochs.finish().map_or(Ok(()), &mut print))
        }
        None => {
            let path = args.socket.unwrap_or_else(DaemonConfig::default_socket);
            let s = UnixStream::connect(&path).with_context(|| format!("cannot connect to {}", path.display()))?;
            for_each_object(s, |line: Line| print(EpochView::from_native(&line)))
        }
    };
    match result {
        Ok(()) => Ok(ExitCode::SUCCESS),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(ExitCode::SUCCESS),
        Err(e) => Err(anyhow::Error::from(e).context("connection lost")),
    }
}

/// Each line that parses as a `T` until the server closes; other lines are skipped.
fn for_each_object<T: DeserializeOwned>(
    stream: impl Read,
    mut f: impl FnMut(T) -> std::io::Result<()>,
) -> std::io::Result<()> {
    for line in BufReader::new(stream).lines() {
        if let Ok(v) = serde_json::from_str::<T>(&line?) {
            f(v)?;
        }
    }
    Ok(())
}
