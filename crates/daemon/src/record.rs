//! The raw recorder: every input byte, exactly as received, into rotating files
//! `coastnav-YYYYMMDDTHHMMSSZ.ubx` (UTC start time) in `record.dir`. A recording
//! replays with `replay:FILE` like the receiver it came from.
//!
//! Synchronous (`std::fs` + `BufWriter`): meant for the engine thread, which
//! already owns every chunk in order. At u-blox rates (a few kB/s) a write is a
//! memory copy and a flush one small `write(2)` a second, so the engine never
//! waits on the disk for long. Time is passed in (`now`) so rotation and the
//! flush deadline are testable without sleeping.
//!
//! Guarantees: bytes reach the OS within [`FLUSH_INTERVAL_S`] of the first call
//! (write or tick) after that interval; a file is flushed and synced before the
//! next one starts and on [`Recorder::close`] / drop; an existing file is never
//! overwritten; errors are returned, never a panic.

use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime};

use tracing::{info, warn};

use coastnav_core::gnss::time::iso8601;

/// Buffered bytes are written out at least this often (with a tick at least as
/// often): a crash or power cut loses at most about a second of recording.
pub const FLUSH_INTERVAL_S: f64 = 1.0;

/// `BufWriter` capacity: a few seconds of RAWX+SFRBX at 1 Hz.
const BUFFER_BYTES: usize = 64 * 1024;

/// Where and how to record (`[record]` in the configuration).
#[derive(Debug, Clone, PartialEq)]
pub struct RecordConfig {
    pub dir: PathBuf,
    /// Start a new file before one would grow past this (a single larger chunk
    /// still goes whole into one file).
    pub max_bytes: Option<u64>,
    /// Start a new file with the first write after a file is this old.
    pub max_age_s: Option<f64>,
}

#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("recording directory {dir}: {source}")]
    Dir {
        dir: PathBuf,
        #[source]
        source: io::Error,
    },
    #[error("cannot create recording {path}: {source}")]
    Create {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    #[error("writing recording {path}: {source}")]
    Write {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
}

struct Current {
    path: PathBuf,
    out: BufWriter<File>,
    bytes: u64,
    opened: Instant,
    /// When the oldest byte not yet handed to the OS was written.
    dirty_since: Option<Instant>,
}

pub struct Recorder {
    config: RecordConfig,
    current: Option<Current>,
}

impl Recorder {
    /// Check the directory and start the first file: a bad `record.dir` is an
    /// error at start-up, not at the first byte.
    pub fn open(config: RecordConfig, now: Instant) -> Result<Self, RecordError> {
        check_dir(&config.dir)?;
        let mut recorder = Recorder { config, current: None };
        recorder.start(now)?;
        Ok(recorder)
    }

    /// The file being written, if any.
    pub fn current_path(&self) -> Option<&Path> {
        self.current.as_ref().map(|c| c.path.as_path())
    }

    /// Record `bytes` (rotating first if the current file is full or old), then
    /// flush if due. On a failed rotation the chunk is not recorded and the old
    /// file stays current; the next write tries again.
    pub fn write(&mut self, bytes: &[u8], now: Instant) -> Result<(), RecordError> {
        if self
            .current
            .as_ref()
            .is_none_or(|c| self.is_due_to_rotate(c, bytes.len(), now))
        {
            self.start(now)?;
        }
        let c = self.current.as_mut().expect("started above");
        c.out.write_all(bytes).map_err(|source| RecordError::Write {
            path: c.path.clone(),
            source,
        })?;
        c.bytes += bytes.len() as u64;
        c.dirty_since.get_or_insert(now);
        self.flush_if_due(now)
    }

    /// Flush if buffered bytes have waited [`FLUSH_INTERVAL_S`]; call on a
    /// periodic tick too (a quiet receiver writes nothing that would trigger it).
    pub fn flush_if_due(&mut self, now: Instant) -> Result<(), RecordError> {
        let interval = Duration::from_secs_f64(FLUSH_INTERVAL_S);
        match &mut self.current {
            Some(c)
                if c.dirty_since
                    .is_some_and(|t| now.saturating_duration_since(t) >= interval) =>
            {
                flush(c)
            }
            _ => Ok(()),
        }
    }

    /// Close the current file and start a new one (SIGHUP, after logrotate
    /// moved the files away).
    pub fn reopen(&mut self, now: Instant) -> Result<(), RecordError> {
        self.close()?;
        self.start(now)
    }

    /// Flush, sync and close the current file. A later write starts a new one.
    pub fn close(&mut self) -> Result<(), RecordError> {
        match self.current.take() {
            Some(mut c) => finish(&mut c),
            None => Ok(()),
        }
    }

    fn is_due_to_rotate(&self, c: &Current, incoming: usize, now: Instant) -> bool {
        if c.bytes == 0 {
            return false;
        }
        let full = self.config.max_bytes.is_some_and(|max| c.bytes + incoming as u64 > max);
        let old = self
            .config
            .max_age_s
            .is_some_and(|age_s| now.saturating_duration_since(c.opened).as_secs_f64() >= age_s);
        full || old
    }

    /// Start the next file; the previous one is finished only once the new one
    /// exists, so a failure leaves recording where it was.
    fn start(&mut self, now: Instant) -> Result<(), RecordError> {
        let (path, file) = create_next(&self.config.dir, SystemTime::now())?;
        if let Some(mut old) = self.current.take() {
            if let Err(e) = finish(&mut old) {
                self.current = Some(old);
                let _ = fs::remove_file(&path);
                return Err(e);
            }
        }
        info!("recording to {}", path.display());
        self.current = Some(Current {
            path,
            out: BufWriter::with_capacity(BUFFER_BYTES, file),
            bytes: 0,
            opened: now,
            dirty_since: None,
        });
        Ok(())
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        if let Err(e) = self.close() {
            warn!("closing the recording: {e}");
        }
    }
}

fn check_dir(dir: &Path) -> Result<(), RecordError> {
    let err = |source| RecordError::Dir {
        dir: dir.to_path_buf(),
        source,
    };
    let meta = fs::metadata(dir).map_err(err)?;
    if !meta.is_dir() {
        return Err(err(io::Error::other("not a directory")));
    }
    Ok(())
}

fn flush(c: &mut Current) -> Result<(), RecordError> {
    c.out.flush().map_err(|source| RecordError::Write {
        path: c.path.clone(),
        source,
    })?;
    c.dirty_since = None;
    Ok(())
}

fn finish(c: &mut Current) -> Result<(), RecordError> {
    flush(c)?;
    c.out.get_ref().sync_data().map_err(|source| RecordError::Write {
        path: c.path.clone(),
        source,
    })
}

/// Create the file for a recording started at `t`, never replacing one: in the
/// same second, `_001`, `_002`, ... follow (and sort after) the plain name.
fn create_next(dir: &Path, t: SystemTime) -> Result<(PathBuf, File), RecordError> {
    for seq in 0u32.. {
        let path = dir.join(file_name(t, seq));
        match OpenOptions::new().write(true).create_new(true).open(&path) {
            Ok(file) => return Ok((path, file)),
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => continue,
            Err(source) => return Err(RecordError::Create { path, source }),
        }
    }
    unreachable!("u32 sequence numbers exhausted in one second")
}

/// `coastnav-20261214T193000Z.ubx`, or with `seq` > 0 `coastnav-20261214T193000Z_001.ubx`.
pub fn file_name(t: SystemTime, seq: u32) -> String {
    // "2026-12-14T19:30:00.000Z" -> "20261214T193000"
    let basic: String = iso8601(t)[..19].chars().filter(|c| *c != '-' && *c != ':').collect();
    match seq {
        0 => format!("coastnav-{basic}Z.ubx"),
        n => format!("coastnav-{basic}Z_{n:03}.ubx"),
    }
}

/// The recorder shared by the engine thread (writes) and the flush timer.
pub type SharedRecorder = std::sync::Arc<std::sync::Mutex<Recorder>>;

/// Write under the lock; an error is logged (the session goes on without losing
/// what is already on disk).
pub fn write_shared(r: &SharedRecorder, bytes: &[u8]) {
    with_shared(r, |rec| rec.write(bytes, Instant::now()));
}

/// Run `f` on the locked recorder; a failure is logged. True when it succeeded.
pub fn with_shared(r: &SharedRecorder, f: impl FnOnce(&mut Recorder) -> Result<(), RecordError>) -> bool {
    let result = match r.lock() {
        Ok(mut rec) => f(&mut rec).map_err(|e| e.to_string()),
        Err(_) => Err("recorder lock poisoned".into()),
    };
    if let Err(e) = &result {
        warn!("recording: {e}");
    }
    result.is_ok()
}

/// Ask the recorder to flush every `tick`, so bytes wait at most about a second
/// even when the source falls silent.
pub async fn flush_every(r: SharedRecorder, tick: std::time::Duration) {
    let mut interval = tokio::time::interval(tick);
    loop {
        interval.tick().await;
        with_shared(&r, |rec| rec.flush_if_due(Instant::now()));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::UNIX_EPOCH;

    #[test]
    fn file_names_carry_the_utc_start_and_sort_in_creation_order() {
        // 2026-12-14T19:30:00Z (calendar.timegm)
        let t = UNIX_EPOCH + Duration::from_secs(1_797_276_600);
        assert_eq!(file_name(t, 0), "coastnav-20261214T193000Z.ubx");
        assert_eq!(file_name(t, 1), "coastnav-20261214T193000Z_001.ubx");
        let mut names: Vec<String> = (0..12).map(|s| file_name(t, s)).collect();
        let created = names.clone();
        names.sort();
        assert_eq!(names, created);
    }
}
