//! NMEA 0183 out to a serial port or a pty, for chart plotters and autopilots:
//! `nmea_out = "/dev/ttyUSB1?baud=4800"` or `"pty:/run/coastnav/nmea"` (a new
//! pseudo-terminal, its slave reachable through a symlink at that path). The
//! sentences are those the gpsd NMEA watchers get (RMC, VTG, GGA, GSA, GSV, GST, GBS,
//! ZDA each epoch, `publish::nmea`), written through a bounded outbox like any
//! client's, but of [`NMEA_OUT_QUEUE`] epochs: a port too slow for them (4800
//! baud carries 480 bytes/s, an epoch of 10 satellites ~640 bytes) loses the
//! oldest, counted, rather than send a plotter positions minutes old, and
//! never holds up the engine.
//!
//! A serial device missing at start is an error naming it; one that goes away
//! later (unplugged) is logged and reopened every second until it is back, the
//! epochs of the gap skipped (a plotter wants where the ship is now).

use std::io;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::Arc;
use std::time::Duration;

use serialport::{SerialPort, TTYPort};
use tracing::{info, warn};

use crate::serve::publisher::{Published, Subscription};
use crate::serve::{forward_epochs, run_client, stopped, Outbox, Shutdown};
use crate::source::serial::{check_device, DeviceError, SerialStream};
use crate::source::{parse_baud, parse_query};

/// NMEA 0183's own rate (IEC 61162-1); 38400 for "high speed" talkers.
pub const DEFAULT_NMEA_BAUD: u32 = 4800;
/// Epochs waiting for the port, at most: a plotter wants the latest position.
pub const NMEA_OUT_QUEUE: usize = 8;
/// Between attempts to reopen a device that went away.
const REOPEN_INTERVAL: Duration = Duration::from_secs(1);

/// Where the sentences go, parsed from the `nmea_out` / `--nmea-out` string.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum NmeaOutSpec {
    /// `DEVICE[?baud=N]` (also `serial:DEVICE[?baud=N]`).
    Serial { path: PathBuf, baud: u32 },
    /// `pty:PATH`: a pty created at start, its slave linked from PATH.
    Pty { link: PathBuf },
}

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum NmeaOutError {
    #[error("nmea_out {spec:?}: {why}")]
    Invalid { spec: String, why: String },
    #[error("nmea_out: {0}")]
    Device(#[from] DeviceError),
    #[error("nmea_out pty: {0}")]
    Pty(#[source] serialport::Error),
    #[error("nmea_out pty link {path}: {why}")]
    Link { path: PathBuf, why: String },
}

impl FromStr for NmeaOutSpec {
    type Err = NmeaOutError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let invalid = |why: String| NmeaOutError::Invalid {
            spec: s.to_string(),
            why,
        };
        if let Some(link) = s.strip_prefix("pty:") {
            if link.is_empty() || link.contains('?') {
                return Err(invalid("expected pty:PATH (the symlink to create)".into()));
            }
            return Ok(NmeaOutSpec::Pty { link: link.into() });
        }
        let rest = s.strip_prefix("serial:").unwrap_or(s);
        let (device, query) = rest.split_once('?').unwrap_or((rest, ""));
        if device.is_empty() {
            return Err(invalid("expected DEVICE[?baud=N] or pty:PATH".into()));
        }
        let params = parse_query(query).map_err(invalid)?;
        if let Some((k, _)) = params.iter().find(|(k, _)| k != "baud") {
            return Err(invalid(format!("unknown parameter {k:?}")));
        }
        let baud = params.iter().find(|(k, _)| k == "baud").map(|(_, v)| v.as_str());
        Ok(NmeaOutSpec::Serial {
            path: device.into(),
            baud: parse_baud(baud, DEFAULT_NMEA_BAUD).map_err(invalid)?,
        })
    }
}

/// The output, opened: a serial device checked to exist, or the pty made and linked.
#[derive(Debug)]
pub struct NmeaOut {
    target: Target,
}

#[derive(Debug)]
enum Target {
    Serial {
        path: PathBuf,
        baud: u32,
    },
    /// The master is written; the slave is held open so that the pty lives
    /// while plotters come and go.
    Pty {
        link: PathBuf,
        master: TTYPort,
        _slave: TTYPort,
    },
}

impl NmeaOut {
    pub fn open(spec: &NmeaOutSpec) -> Result<Self, NmeaOutError> {
        let target = match spec {
            NmeaOutSpec::Serial { path, baud } => {
                check_device(path)?;
                Target::Serial {
                    path: path.clone(),
                    baud: *baud,
                }
            }
            NmeaOutSpec::Pty { link } => {
                let (master, slave) = TTYPort::pair().map_err(NmeaOutError::Pty)?;
                let slave_path = slave.name().ok_or_else(|| NmeaOutError::Link {
                    path: link.clone(),
                    why: "the pty has no name".into(),
                })?;
                make_link(link, Path::new(&slave_path))?;
                info!("nmea_out: {} -> {slave_path}", link.display());
                Target::Pty {
                    link: link.clone(),
                    master,
                    _slave: slave,
                }
            }
        };
        Ok(NmeaOut { target })
    }

    fn label(&self) -> String {
        match &self.target {
            Target::Serial { path, .. } => path.display().to_string(),
            Target::Pty { link, .. } => format!("pty:{}", link.display()),
        }
    }

    fn connect(&self) -> io::Result<SerialStream> {
        match &self.target {
            Target::Serial { path, baud } => SerialStream::open(path, *baud),
            Target::Pty { master, .. } => SerialStream::from_port(master.try_clone_native()?),
        }
    }

    /// Write every epoch published after `sub` was taken until the shutdown,
    /// reopening the device when it goes away.
    /// `profile_txt` (the alert-limit profile's `$GPTXT`) goes out first at every open.
    pub async fn serve(self, mut sub: Subscription, profile_txt: Arc<str>, mut shutdown: Shutdown) {
        let label = self.label();
        let mut last_failure: Option<String> = None;
        loop {
            match self.connect() {
                Ok(port) => {
                    if last_failure.take().is_some() {
                        info!("nmea_out {label}: reopened");
                    }
                    let outbox = Outbox::new(NMEA_OUT_QUEUE);
                    outbox.push(NmeaText::Notice(profile_txt.clone()));
                    let forward = forward_epochs(&mut sub, &outbox, NmeaText::Epoch, &mut shutdown);
                    run_client(&outbox, port, forward).await;
                    if *shutdown.borrow() {
                        return;
                    }
                    warn!("nmea_out {label}: write failed; reopening every {REOPEN_INTERVAL:?}");
                    last_failure = Some("write failed".into());
                }
                Err(e) => {
                    let why = e.to_string();
                    if last_failure.as_deref() != Some(why.as_str()) {
                        warn!("nmea_out {label}: {why}; retrying every {REOPEN_INTERVAL:?}");
                    }
                    last_failure = Some(why);
                }
            }
            tokio::select! {
                () = tokio::time::sleep(REOPEN_INTERVAL) => {}
                () = stopped(&mut shutdown) => return,
            }
            // the epochs of the gap are not worth sending late
            while sub.try_next().is_some() {}
        }
    }
}

impl Drop for NmeaOut {
    fn drop(&mut self) {
        if let Target::Pty { link, .. } = &self.target {
            if let Err(e) = std::fs::remove_file(link) {
                warn!("cannot remove {}: {e}", link.display());
            }
        }
    }
}

/// Point `link` at the pty slave: a new symlink, or one replacing an old symlink
/// (a daemon that died); anything else at that path is not ours to replace.
fn make_link(link: &Path, slave: &Path) -> Result<(), NmeaOutError> {
    let err = |why: String| NmeaOutError::Link {
        path: link.to_path_buf(),
        why,
    };
    match std::fs::symlink_metadata(link) {
        Ok(meta) if meta.file_type().is_symlink() => std::fs::remove_file(link).map_err(|e| err(e.to_string()))?,
        Ok(_) => return Err(err("exists and is not a symlink (not replaced)".into())),
        Err(e) if e.kind() == io::ErrorKind::NotFound => {}
        Err(e) => return Err(err(e.to_string())),
    }
    std::os::unix::fs::symlink(slave, link).map_err(|e| err(e.to_string()))
}

/// What the NMEA output writes: an epoch's sentences, or a notice (the profile's
/// `$GPTXT`); shared, not copied.
#[derive(Debug, Clone)]
enum NmeaText {
    Epoch(Arc<Published>),
    Notice(Arc<str>),
}

impl AsRef<[u8]> for NmeaText {
    fn as_ref(&self) -> &[u8] {
        match self {
            NmeaText::Epoch(p) => p.nmea().as_bytes(),
            NmeaText::Notice(text) => text.as_bytes(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse() {
        assert_eq!(
            "/dev/ttyUSB1?baud=38400".parse::<NmeaOutSpec>().unwrap(),
            NmeaOutSpec::Serial {
                path: "/dev/ttyUSB1".into(),
                baud: 38400
            }
        );
        assert_eq!(
            "serial:/dev/ttyUSB1".parse::<NmeaOutSpec>().unwrap(),
            NmeaOutSpec::Serial {
                path: "/dev/ttyUSB1".into(),
                baud: DEFAULT_NMEA_BAUD
            }
        );
        assert_eq!(
            "pty:/run/coastnav/nmea".parse::<NmeaOutSpec>().unwrap(),
            NmeaOutSpec::Pty {
                link: "/run/coastnav/nmea".into()
            }
        );
        for bad in [
            "",
            "pty:",
            "/dev/x?baud=0",
            "/dev/x?parity=odd",
            "?baud=4800",
            "pty:/x?baud=1",
        ] {
            let e = bad.parse::<NmeaOutSpec>().unwrap_err();
            assert!(e.to_string().contains(&format!("{bad:?}")), "{bad}: {e}");
        }
    }

    #[test]
    fn a_missing_device_is_named() {
        let spec: NmeaOutSpec = "/dev/coastnav-no-such-tty".parse().unwrap();
        let e = NmeaOut::open(&spec).unwrap_err();
        assert!(e.to_string().contains("/dev/coastnav-no-such-tty"), "{e}");
    }

    #[test]
    fn the_pty_link_replaces_only_a_symlink() {
        let dir = tempfile::tempdir().unwrap();
        let link = dir.path().join("nmea");
        std::fs::write(&link, b"not ours").unwrap();
        let e = NmeaOut::open(&NmeaOutSpec::Pty { link: link.clone() }).unwrap_err();
        assert!(e.to_string().contains("not a symlink"), "{e}");
        std::fs::remove_file(&link).unwrap();
        std::os::unix::fs::symlink("/dev/null", &link).unwrap();
        let out = NmeaOut::open(&NmeaOutSpec::Pty { link: link.clone() }).unwrap();
        let target = std::fs::read_link(&link).unwrap();
        assert!(target.starts_with("/dev/pts"), "{}", target.display());
        drop(out);
        assert!(std::fs::symlink_metadata(&link).is_err(), "link left behind");
    }
}
