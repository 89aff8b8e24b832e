//! Replaying a recorded session: the file opened as a source, the navigation
//! files loaded, every epoch through the [`Session`]. Used by `coastnav replay`,
//! the tests and the benchmarks alike.

use std::fmt;
use std::path::{Path, PathBuf};

use crate::config::SolverConfig;
use crate::engine::Engine;
use crate::gnss::ephemeris::NavStore;
use crate::gnss::time::GpsTime;
use crate::ingest::recording::{self, FileKind, RecordingError, UbxFile};
use crate::ingest::rinex::nav::{parse_nav, NavSkipCounts};
use crate::ingest::rinex::obs::ObsReader;
use crate::ingest::rinex::RinexError;
use crate::nav::filter::FilterConfig;
use crate::nav::oscillator::OscillatorError;
use crate::obs::IngestEvent;
use crate::session::{Session, Solution};

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReplayError {
    #[error(transparent)]
    Recording(#[from] RecordingError),
    #[error(transparent)]
    Rinex(#[from] RinexError),
    #[error("{0}: is a RINEX navigation file; give it with --nav and an observation file or UBX log as FILE")]
    NavAsObservations(PathBuf),
    #[error("{0}: is not a RINEX navigation file")]
    NotNav(PathBuf),
    #[error("{0}: RINEX observations carry no ephemerides: give the navigation file with --nav")]
    NoNavigation(PathBuf),
    #[error(transparent)]
    Oscillator(#[from] OscillatorError),
    #[error("writing output: {0}")]
    Output(#[from] std::io::Error),
}

#[derive(Debug, Clone, Default)]
pub struct ReplayOptions {
    pub solver: SolverConfig,
    pub filter: FilterConfig,
}

/// Counters for the end-of-run summary.
#[derive(Debug, Clone, Default)]
pub struct Summary {
    pub epochs: u64,
    pub fixes: u64,
    pub ephemerides: usize,
    pub first: Option<GpsTime>,
    pub last: Option<GpsTime>,
    pub leap_s: i32,
    pub skipped: Skipped,
    /// The error that ended reading before the end of the file (a truncated RINEX
    /// epoch, a read error); everything before it was solved.
    pub stopped_early: Option<String>,
}

/// Skips by kind, only the non-zero ones.
#[derive(Debug, Clone, Default)]
pub struct Skipped(pub Vec<(&'static str, u64)>);

impl fmt::Display for Skipped {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.0.is_empty() {
            return write!(f, "nothing");
        }
        let parts: Vec<String> = self.0.iter().map(|(k, n)| format!("{k} {n}")).collect();
        write!(f, "{}", parts.join(", "))
    }
}

enum Input {
    Ubx(Box<UbxFile>),
    Rinex(Box<ObsReader>),
}

pub struct Replay {
    input: Input,
    session: Session,
    /// Navigation-file records and header values outside their ICD ranges.
    nav_skipped: NavSkipCounts,
}

impl Replay {
    pub fn open(file: &Path, navs: &[PathBuf], opts: &ReplayOptions) -> Result<Replay, ReplayError> {
        let mut nav = NavStore::new();
        let mut leap_hint = None;
        let mut nav_skipped = NavSkipCounts::default();
        for p in navs {
            // opened once, like the observations: a FIFO or `-` works here too
            let opened = recording::open(p)?;
            if opened.kind != FileKind::RinexNav {
                return Err(ReplayError::NotNav(p.clone()));
            }
            let data = parse_nav(opened.reader, &p.display().to_string())?;
            nav_skipped.out_of_range += data.skipped.out_of_range;
            nav_skipped.header_out_of_range += data.skipped.header_out_of_range;
            leap_hint = leap_hint.or(data.leap_s);
            data.load_into(&mut nav);
        }
        let opened = recording::open(file)?;
        let input = match opened.kind {
            FileKind::Ubx => Input::Ubx(Box::new(UbxFile::from_reader(opened.reader, file))),
            FileKind::RinexObs if navs.is_empty() => return Err(ReplayError::NoNavigation(file.to_path_buf())),
            FileKind::RinexObs => {
                let r = ObsReader::from_reader(opened.reader, &file.display().to_string())?;
                leap_hint = r.header().leap_s.or(leap_hint);
                Input::Rinex(Box::new(r))
            }
            FileKind::RinexNav => return Err(ReplayError::NavAsObservations(file.to_path_buf())),
        };
        let engine = Engine::from_config(opts.solver, &opts.filter)?;
        let mut session = Session::new(engine, nav);
        session.leap_s_hint = leap_hint;
        Ok(Replay {
            input,
            session,
            nav_skipped,
        })
    }

    /// Run to the end of the file, handing each epoch's solution to `sink`.
    pub fn run(&mut self, mut sink: impl FnMut(&Solution) -> std::io::Result<()>) -> Result<Summary, ReplayError> {
        let mut summary = Summary::default();
        // by reference: an epoch's solution is 9 kB, not moved once more
        let mut emit = |sol: &Solution, summary: &mut Summary| -> std::io::Result<()> {
            summary.first.get_or_insert(sol.outcome.time);
            summary.last = Some(sol.outcome.time);
            summary.leap_s = sol.leap_s;
            sink(sol)
        };
        let mut ready = Vec::with_capacity(2);
        loop {
            let ev = match self.next_event() {
                Some(Ok(ev)) => ev,
                Some(Err(e)) => {
                    // what was read stays valid: say why the file ended early
                    tracing::debug!("{e}");
                    summary.stopped_early = Some(e.to_string());
                    break;
                }
                None => break,
            };
            self.session.push_into(ev, &mut ready);
            for sol in &ready {
                emit(sol, &mut summary)?;
            }
            ready.clear();
        }
        for sol in self.session.finish() {
            emit(&sol, &mut summary)?;
        }
        summary.epochs = self.session.epochs;
        summary.fixes = self.session.fixes;
        summary.ephemerides = self.session.nav().len();
        summary.skipped.0.extend(self.skipped());
        Ok(summary)
    }

    fn next_event(&mut self) -> Option<Result<IngestEvent, ReplayError>> {
        match &mut self.input {
            Input::Ubx(u) => u.next().map(|r| r.map_err(ReplayError::from)),
            Input::Rinex(r) => r
                .next()
                .map(|r| r.map(IngestEvent::Observations).map_err(ReplayError::from)),
        }
    }

    fn skipped(&self) -> Vec<(&'static str, u64)> {
        let all: Vec<(&'static str, u64)> = match &self.input {
            Input::Ubx(u) => {
                let c = u.counts();
                vec![
                    ("non-UBX bytes", c.non_ubx_bytes),
                    ("bad checksum", c.bad_checksum),
                    ("bad length", c.bad_length),
                    ("truncated bytes", c.truncated_bytes),
                    ("RAWX without time", c.rawx_no_time),
                    ("LNAV rejected", c.lnav_rejected),
                    ("LNAV before week known", c.lnav_no_week),
                ]
            }
            Input::Rinex(r) => {
                let c = r.skipped();
                vec![
                    ("event records", c.event_records),
                    ("malformed epochs", c.malformed_epochs),
                    ("unparsed lines", c.skipped_lines),
                    ("GPS records without C1", c.missing_code),
                    ("duplicate satellites", c.duplicate_sats),
                    ("over-long lines", c.long_lines),
                ]
            }
        };
        // refused by the reader (navigation files) or by the store (any source)
        let eph_out = self.nav_skipped.out_of_range as u64 + self.session.nav().rejected();
        let nav = [
            ("ephemerides out of range", eph_out),
            (
                "nav header values out of range",
                self.nav_skipped.header_out_of_range as u64,
            ),
        ];
        all.into_iter().chain(nav).filter(|(_, n)| *n > 0).collect()
    }
}
