//! `replay:FILE?pace=..`: a recorded UBX byte stream (plain or gzip) sent to the
//! engine as a live receiver would send it. The bytes pass through unchanged;
//! they are only split at UBX frame boundaries so that each epoch can be held
//! back until its measurement time (RXM-RAWX rcvTow) is due.
//!
//! Reading and decompressing a file is blocking work, so the source runs on its
//! own thread and hands chunks to the engine with `blocking_send`.

use std::fs::File;
use std::io::{BufReader, ErrorKind, Read};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use tokio::sync::mpsc;

use crate::source::frames::FrameSplitter;
use crate::source::{Pace, SourceEvent};
use coastnav_core::gnss::time::wrap_week;
use coastnav_core::ingest::gzip::maybe_gz;
use coastnav_core::ingest::recording::RecordingError;

/// Read size, and the most bytes held before they are sent.
const CHUNK: usize = 64 * 1024;
/// The longest wait for one epoch, s: half a week (the most `wrap_week` gives) at the
/// slowest pace factor. A longer one starts the clock again.
const MAX_WAIT_S: f64 = 302_400.0 / crate::source::MIN_PACE_FACTOR;
/// How often a sleeping replay looks at the stop flag.
const STOP_POLL: Duration = Duration::from_millis(50);

/// When each epoch is due: the first epoch anchors measurement time to the wall
/// clock; later ones are due `(tow - tow0) / factor` after it.
#[derive(Debug)]
pub struct Pacer {
    speed: Option<f64>,
    anchor: Option<(f64, Instant)>,
}

impl Pacer {
    pub fn new(pace: Pace) -> Self {
        let speed = match pace {
            Pace::Realtime => Some(1.0),
            Pace::Factor(k) => Some(k),
            Pace::Max => None,
        };
        Pacer { speed, anchor: None }
    }

    /// The instant the epoch measured at `tow_s` is due, or `None` when now.
    pub fn due(&mut self, tow_s: f64, now: Instant) -> Option<Instant> {
        let speed = self.speed?;
        let Some((tow0, t0)) = self.anchor else {
            self.anchor = Some((tow_s, now));
            return None;
        };
        let ahead_s = wrap_week(tow_s - tow0) / speed;
        // any f64 (a NaN tow, a factor that makes a gap of 1e300 s): never a panic
        let due = Duration::try_from_secs_f64(ahead_s)
            .ok()
            .and_then(|d| t0.checked_add(d));
        let Some(due) = due.filter(|_| ahead_s <= MAX_WAIT_S) else {
            // time went back (a receiver restart in the recording) or jumped beyond any
            // wait: start again from here
            self.anchor = Some((tow_s, now));
            return None;
        };
        Some(due).filter(|due| *due > now)
    }
}

/// Open a recording, through the decompressor when it is gzip.
pub fn open(path: &Path) -> Result<Box<dyn Read + Send>, RecordingError> {
    let io = |source| RecordingError::Io {
        path: path.to_path_buf(),
        source,
    };
    Ok(Box::new(
        maybe_gz(BufReader::new(File::open(path).map_err(io)?)).map_err(io)?,
    ))
}

/// Start replaying `reader` on its own thread. It sends `Up`, the bytes and
/// `End`; it stops early (without `End`) when `stop` is set or the engine is gone.
pub fn spawn(
    path: PathBuf,
    reader: Box<dyn Read + Send>,
    pace: Pace,
    tx: mpsc::Sender<SourceEvent>,
    stop: Arc<AtomicBool>,
) -> std::io::Result<JoinHandle<()>> {
    std::thread::Builder::new()
        .name("coastnav-replay".into())
        .spawn(move || {
            let mut replay = Replay {
                tx,
                stop,
                pending: Vec::with_capacity(CHUNK),
            };
            // a panic is reported as the source going down, never as the end of the file
            let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| replay.run(&path, reader, pace)));
            match run {
                Ok(Some(())) => {
                    let _ = replay.tx.blocking_send(SourceEvent::End);
                }
                Ok(None) => {}
                Err(panic) => {
                    let why = panic
                        .downcast_ref::<&str>()
                        .map(|s| s.to_string())
                        .or_else(|| panic.downcast_ref::<String>().cloned())
                        .unwrap_or_default();
                    let _ = replay.tx.blocking_send(SourceEvent::Down(format!(
                        "the replay of {} failed: {why}",
                        path.display()
                    )));
                }
            }
        })
}

struct Replay {
    tx: mpsc::Sender<SourceEvent>,
    stop: Arc<AtomicBool>,
    pending: Vec<u8>,
}

impl Replay {
    /// `None` when stopped before the end.
    fn run(&mut self, path: &Path, mut reader: Box<dyn Read + Send>, pace: Pace) -> Option<()> {
        self.send(SourceEvent::Up(format!("replay of {}", path.display())))?;
        let mut splitter = FrameSplitter::default();
        let mut pacer = Pacer::new(pace);
        let mut buf = vec![0; CHUNK];
        loop {
            let n = match reader.read(&mut buf) {
                Ok(0) => break,
                Ok(n) => n,
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                Err(e) => {
                    // what was read stays valid, as in `coastnav replay`
                    self.flush()?;
                    self.send(SourceEvent::Down(format!("{}: {e}", path.display())))?;
                    break;
                }
            };
            splitter.push(&buf[..n]);
            while let Some(piece) = splitter.next_piece() {
                if let Some(due) = piece.rawx_tow_s.and_then(|tow| pacer.due(tow, Instant::now())) {
                    self.flush()?;
                    self.sleep_until(due)?;
                }
                self.pending.extend_from_slice(&piece.bytes);
                if self.pending.len() >= CHUNK {
                    self.flush()?;
                }
            }
        }
        self.pending.extend(splitter.finish());
        self.flush()
    }

    fn flush(&mut self) -> Option<()> {
        if self.pending.is_empty() {
            return Some(());
        }
        let bytes = std::mem::replace(&mut self.pending, Vec::with_capacity(CHUNK));
        self.send(SourceEvent::Bytes(bytes))
    }

    fn send(&self, ev: SourceEvent) -> Option<()> {
        if self.stop.load(Ordering::Relaxed) {
            return None;
        }
        self.tx.blocking_send(ev).ok()
    }

    /// Sleep in short steps, so that a shutdown is not held up by a long gap.
    fn sleep_until(&self, due: Instant) -> Option<()> {
        loop {
            if self.stop.load(Ordering::Relaxed) {
                return None;
            }
            let now = Instant::now();
            if now >= due {
                return Some(());
            }
            std::thread::sleep((due - now).min(STOP_POLL));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pacing_follows_measurement_time() {
        let t0 = Instant::now();
        let mut p = Pacer::new(Pace::Factor(10.0));
        assert_eq!(p.due(100.0, t0), None);
        assert_eq!(p.due(101.0, t0), Some(t0 + Duration::from_millis(100)));
        assert_eq!(p.due(101.0, t0 + Duration::from_millis(200)), None);
        // a step back restarts the clock
        assert_eq!(p.due(50.0, t0), None);
        assert_eq!(p.due(51.0, t0), Some(t0 + Duration::from_millis(100)));
        let mut p = Pacer::new(Pace::Realtime);
        p.due(604_799.0, t0);
        assert_eq!(p.due(0.0, t0), Some(t0 + Duration::from_secs(1)), "week rollover");
        // no f64 panics: tiny factors, NaN and huge times of week restart the clock
        for (factor, tows) in [
            (1e-300, [100.0, 101.0]),
            (1.0, [100.0, f64::NAN]),
            (1.0, [f64::NAN, 100.0]),
            (1.0, [100.0, 1e300]),
            (f64::MIN_POSITIVE, [0.0, 302_400.0]),
        ] {
            let mut p = Pacer::new(Pace::Factor(factor));
            assert_eq!(p.due(tows[0], t0), None);
            assert_eq!(p.due(tows[1], t0), None, "{factor} {tows:?}");
        }
        let mut p = Pacer::new(Pace::Max);
        assert_eq!(p.due(1.0, t0), None);
        assert_eq!(p.due(2.0, t0), None);
    }
}
