//! Recorded sessions on disk: format detection and one iterator of events for
//! UBX logs and RINEX observation files alike.

use std::collections::VecDeque;
use std::fs::File;
use std::io::{BufRead, BufReader, Cursor, Read};
use std::path::{Path, PathBuf};

use super::gzip::maybe_gz;
use super::ubx::{UbxCounts, UbxDecoder};
use crate::obs::IngestEvent;

/// Read size for UBX files.
const CHUNK: usize = 64 * 1024;

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecordingError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: {what}")]
    Format { path: PathBuf, what: String },
}

/// What a file holds, judged from its first bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileKind {
    Ubx,
    RinexObs,
    RinexNav,
}

/// The path that means standard input.
pub const STDIN: &str = "-";

/// A recording opened once (so that pipes, FIFOs and `-` for stdin work): its
/// kind, judged from its first bytes, and a reader that still yields every
/// byte, gzip already undone (the peeked head is chained before the rest).
pub struct Opened {
    pub kind: FileKind,
    pub reader: Box<dyn BufRead + Send>,
}

/// Bytes looked at to tell the format (a UBX log may open with NMEA or
/// comment lines before its first frame).
const HEAD: usize = CHUNK;

/// Open `path` (or stdin for `-`), undo gzip, and tell the format from the head.
pub fn open(path: &Path) -> Result<Opened, RecordingError> {
    let io = |source| RecordingError::Io {
        path: path.to_path_buf(),
        source,
    };
    let raw: Box<dyn Read + Send> = if path.as_os_str() == STDIN {
        Box::new(std::io::stdin())
    } else {
        Box::new(File::open(path).map_err(io)?)
    };
    let mut plain = maybe_gz(BufReader::with_capacity(CHUNK, raw)).map_err(io)?;
    let mut head = Vec::with_capacity(HEAD);
    (&mut plain).take(HEAD as u64).read_to_end(&mut head).map_err(io)?;
    let kind = classify(&head).map_err(|what| RecordingError::Format {
        path: path.to_path_buf(),
        what: what.into(),
    })?;
    Ok(Opened {
        kind,
        reader: Box::new(Cursor::new(head).chain(plain)),
    })
}

/// What a file holds, from its first (decompressed) bytes: RINEX (plain or
/// Hatanaka) by its first line, else a UBX stream by a sync pair.
pub fn classify(head: &[u8]) -> Result<FileKind, &'static str> {
    if head.is_empty() {
        return Err("empty file");
    }
    let first_line = head.split(|&b| b == b'\n').next().unwrap_or_default();
    let text = String::from_utf8_lossy(first_line);
    if text.contains("CRINEX VERS") {
        return Ok(FileKind::RinexObs);
    }
    if text.contains("RINEX VERSION") {
        // column 21 holds the file type: O = observation, N/G/M... = navigation
        let kind = first_line.get(20).copied().unwrap_or(b' ');
        return Ok(if kind == b'O' {
            FileKind::RinexObs
        } else {
            FileKind::RinexNav
        });
    }
    if head.windows(2).any(|w| w == crate::ubx::SYNC) {
        return Ok(FileKind::Ubx);
    }
    Err("no UBX frames or RINEX header found")
}

/// A UBX log read in chunks through the streaming decoder.
pub struct UbxFile {
    path: PathBuf,
    reader: Box<dyn Read + Send>,
    decoder: UbxDecoder,
    queue: VecDeque<IngestEvent>,
    scratch: Vec<IngestEvent>,
    buf: Vec<u8>,
    done: bool,
}

impl UbxFile {
    /// A UBX log on disk, plain or gzip.
    pub fn open(path: &Path) -> Result<Self, RecordingError> {
        Ok(Self::from_reader(open(path)?.reader, path))
    }

    /// A UBX stream already opened (decompressed); `path` names it in errors.
    pub fn from_reader(reader: Box<dyn Read + Send>, path: &Path) -> Self {
        UbxFile {
            path: path.to_path_buf(),
            reader,
            decoder: UbxDecoder::new(),
            queue: VecDeque::new(),
            scratch: Vec::new(),
            buf: vec![0; CHUNK],
            done: false,
        }
    }

    pub fn counts(&self) -> &UbxCounts {
        self.decoder.counts()
    }

    fn fill(&mut self) -> Result<(), RecordingError> {
        let n = self.reader.read(&mut self.buf).map_err(|source| RecordingError::Io {
            path: self.path.clone(),
            source,
        })?;
        if n == 0 {
            self.decoder.finish(&mut self.scratch);
            self.queue.extend(self.scratch.drain(..));
            self.done = true;
            return Ok(());
        }
        self.decoder.push(&self.buf[..n], &mut self.scratch);
        self.queue.extend(self.scratch.drain(..));
        Ok(())
    }
}

impl Iterator for UbxFile {
    type Item = Result<IngestEvent, RecordingError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(ev) = self.queue.pop_front() {
                return Some(Ok(ev));
            }
            if self.done {
                return None;
            }
            if let Err(e) = self.fill() {
                self.done = true;
                return Some(Err(e));
            }
        }
    }
}
