//! Recorded sessions on disk: format detection and one iterator of events for
//! UBX logs and RINEX observation files alike.

use std::collections::VecDeque;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

use super::gzip::{is_gzip, maybe_gz};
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

/// Look at the start of a file: RINEX (plain, Hatanaka or gzip) or a UBX stream.
pub fn detect(path: &Path) -> Result<FileKind, RecordingError> {
    let io = |source| RecordingError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut head = Vec::with_capacity(CHUNK);
    File::open(path)
        .map_err(io)?
        .take(CHUNK as u64)
        .read_to_end(&mut head)
        .map_err(io)?;
    if head.is_empty() {
        return Err(RecordingError::Format {
            path: path.to_path_buf(),
            what: "empty file".into(),
        });
    }
    if is_gzip(&head) {
        let mut plain = Vec::with_capacity(CHUNK);
        let mut gz = flate2::read::MultiGzDecoder::new(head.as_slice());
        // a gzip member cut by our CHUNK read reports an error after the text we need
        let _ = (&mut gz).take(CHUNK as u64).read_to_end(&mut plain);
        head = plain;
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
    Err(RecordingError::Format {
        path: path.to_path_buf(),
        what: "no UBX frames or RINEX header found".into(),
    })
}

/// A UBX log read in chunks through the streaming decoder.
pub struct UbxFile {
    path: PathBuf,
    reader: Box<dyn Read>,
    decoder: UbxDecoder,
    queue: VecDeque<IngestEvent>,
    scratch: Vec<IngestEvent>,
    buf: Vec<u8>,
    done: bool,
}

impl UbxFile {
    pub fn open(path: &Path) -> Result<Self, RecordingError> {
        let io = |source| RecordingError::Io {
            path: path.to_path_buf(),
            source,
        };
        // a gzip-compressed log (".ubx.gz") is read through the decompressor
        let reader = Box::new(maybe_gz(BufReader::new(File::open(path).map_err(io)?)).map_err(io)?);
        Ok(UbxFile {
            path: path.to_path_buf(),
            reader,
            decoder: UbxDecoder::new(),
            queue: VecDeque::new(),
            scratch: Vec::new(),
            buf: vec![0; CHUNK],
            done: false,
        })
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
