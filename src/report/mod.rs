//! `coastnav report`: the JSON lines of `coastnav replay` against a reference
//! position (a truth file or a fixed point) into Stanford plots, a time series and
//! a text summary. Pure apart from reading the inputs and writing `out_dir`.

pub mod stanford;
pub mod stats;

use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};

use nalgebra::Vector3;

use coastnav_core::gnss::geodesy::EnuFrame;
use coastnav_core::integrity::profile::AlertLimits;
pub use coastnav_core::schema::IntegrityFlags;
use coastnav_core::schema::Line;
use coastnav_sim::truth::Truth;
use stanford::{Region, RegionCounts};
pub use stats::{quantile, rms};

const WEEK_S: f64 = 604_800.0;

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReportError {
    #[error("{path}: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("{path}: line {line}: not a solution line: {source}")]
    Line {
        path: PathBuf,
        line: usize,
        source: serde_json::Error,
    },
    #[error("{0}: no epochs")]
    Empty(PathBuf),
    #[error("{path}: not a truth file: {source}")]
    Truth { path: PathBuf, source: serde_json::Error },
    #[error("{0}: the truth file has no position (neither static_ecef_m nor per-epoch ecef_m)")]
    TruthWithoutPosition(PathBuf),
    #[error("cannot write {path}: {source}")]
    Write { path: PathBuf, source: std::io::Error },
    #[error(transparent)]
    Plot(#[from] crate::plot::PlotError),
}

/// One epoch of the solutions, with its error against the reference when both
/// exist.
#[derive(Debug, Clone)]
pub struct Epoch {
    /// GPS time, s since the GPS epoch.
    pub gps_s: f64,
    pub fixed: bool,
    pub sats_used: usize,
    pub error: Option<PositionError>,
    pub integrity: IntegrityFlags,
    pub snapshot: Option<IntegrityFlags>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionError {
    pub h_err_m: f64,
    pub v_err_m: f64,
}

impl PositionError {
    /// Horizontal and vertical error of `p` in the local ENU frame at `reference`.
    pub fn of(p_ecef_m: &Vector3<f64>, reference_ecef_m: &Vector3<f64>) -> Self {
        let enu = EnuFrame::at(*reference_ecef_m).enu_of_point(p_ecef_m);
        PositionError {
            h_err_m: enu.x.hypot(enu.y),
            v_err_m: enu.z.abs(),
        }
    }
}

/// The two directions the protection levels bound.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    Horizontal,
    Vertical,
}

impl Axis {
    pub fn name(self) -> &'static str {
        match self {
            Axis::Horizontal => "horizontal",
            Axis::Vertical => "vertical",
        }
    }

    /// (protection level, alert limit) when RAIM gave both.
    pub fn pl_al_m(self, i: &IntegrityFlags) -> Option<(f64, f64)> {
        match self {
            Axis::Horizontal => i.hpl_m.zip(i.hal_m),
            // a horizontal-only profile has no VAL: the level still bounds the error
            // (MI counts), it is just never unavailable
            Axis::Vertical => i.vpl_m.map(|v| (v, i.val_m.unwrap_or(f64::INFINITY))),
        }
    }

    pub fn err_m(self, e: &PositionError) -> f64 {
        match self {
            Axis::Horizontal => e.h_err_m,
            Axis::Vertical => e.v_err_m,
        }
    }
}

/// Which integrity object of the lines: the one the receiver used, or the
/// snapshot RAIM computed beside it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    Main,
    Snapshot,
}

impl Epoch {
    pub fn integrity_of(&self, src: Source) -> Option<&IntegrityFlags> {
        match src {
            Source::Main => Some(&self.integrity),
            Source::Snapshot => self.snapshot.as_ref(),
        }
    }
}

/// The reference position per epoch.
#[derive(Debug, Clone)]
pub enum Reference {
    Fixed(Vector3<f64>),
    /// Per GPS millisecond (truth epochs of a moving receiver), or one static point.
    Truth {
        static_ecef_m: Option<Vector3<f64>>,
        by_ms: HashMap<i64, Vector3<f64>>,
        epochs: usize,
    },
}

fn ms_key(gps_s: f64) -> i64 {
    (gps_s * 1000.0).round() as i64
}

/// A file's bytes, gunzipped when they are gzip.
fn read_maybe_gz(path: &Path) -> Result<Vec<u8>, ReportError> {
    let read_err = |source| ReportError::Read {
        path: path.to_path_buf(),
        source,
    };
    coastnav_core::ingest::gzip::gunzip_if_gzip(std::fs::read(path).map_err(read_err)?).map_err(read_err)
}

impl Reference {
    /// A simulator truth file (`coastnav sim --truth`), plain or gzip.
    pub fn load_truth(path: &Path) -> Result<Self, ReportError> {
        let truth: Truth = serde_json::from_slice(&read_maybe_gz(path)?).map_err(|source| ReportError::Truth {
            path: path.to_path_buf(),
            source,
        })?;
        let week_s = f64::from(truth.start_week) * WEEK_S;
        // truth epochs carry only the time of week: one past the week's end is in the next week
        let by_ms: HashMap<i64, Vector3<f64>> = truth
            .epochs
            .iter()
            .filter_map(|e| {
                let rollover = if e.tow_s < truth.start_tow_s { WEEK_S } else { 0.0 };
                e.ecef_m
                    .map(|p| (ms_key(week_s + rollover + e.tow_s), Vector3::from(p)))
            })
            .collect();
        let static_ecef_m = truth.static_ecef_m.map(Vector3::from);
        if static_ecef_m.is_none() && by_ms.is_empty() {
            return Err(ReportError::TruthWithoutPosition(path.to_path_buf()));
        }
        Ok(Reference::Truth {
            static_ecef_m,
            by_ms,
            epochs: truth.epochs.len(),
        })
    }

    fn at(&self, gps_s: f64) -> Option<Vector3<f64>> {
        match self {
            Reference::Fixed(p) => Some(*p),
            Reference::Truth {
                static_ecef_m, by_ms, ..
            } => by_ms.get(&ms_key(gps_s)).copied().or(*static_ecef_m),
        }
    }
}

/// The solution lines of `path` (plain or gzip). Blank lines are skipped; a line
/// that is not a solution object is an error naming its number.
pub fn read_epochs(path: &Path, reference: &Reference) -> Result<Vec<Epoch>, ReportError> {
    let bytes = read_maybe_gz(path)?;
    let text = String::from_utf8_lossy(&bytes);
    let mut epochs = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        if raw.trim().is_empty() {
            continue;
        }
        let line: Line = serde_json::from_str(raw).map_err(|source| ReportError::Line {
            path: path.to_path_buf(),
            line: i + 1,
            source,
        })?;
        epochs.push(epoch(line, reference));
    }
    if epochs.is_empty() {
        return Err(ReportError::Empty(path.to_path_buf()));
    }
    Ok(epochs)
}

/// Every epoch's integrity (and snapshot integrity) judged against `limits`
/// instead of the profile the lines were written with (`report --profile`).
pub fn rejudge(epochs: &mut [Epoch], limits: &AlertLimits) {
    for e in epochs {
        e.integrity = e.integrity.judged(limits);
        e.snapshot = e.snapshot.as_ref().map(|s| s.judged(limits));
    }
}

fn epoch(line: Line, reference: &Reference) -> Epoch {
    let gps_s = f64::from(line.time.week) * WEEK_S + line.time.tow_s;
    let position = line.fixed().map(|p| Vector3::from(p.ecef_m));
    Epoch {
        gps_s,
        fixed: position.is_some(),
        sats_used: line.sats_used,
        error: position
            .zip(reference.at(gps_s))
            .map(|(p, r)| PositionError::of(&p, &r)),
        integrity: line.integrity,
        snapshot: line.integrity_snapshot,
    }
}

/// A point of the Stanford diagram.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StanfordPoint {
    pub err_m: f64,
    pub pl_m: f64,
    pub al_m: f64,
}

/// The diagram's points of one axis and integrity source, and the region counts.
pub fn stanford_points(epochs: &[Epoch], axis: Axis, src: Source) -> (Vec<StanfordPoint>, RegionCounts) {
    let mut counts = RegionCounts::default();
    let mut points = Vec::new();
    for e in epochs {
        match (e.integrity_of(src).and_then(|i| axis.pl_al_m(i)), &e.error) {
            (None, _) => counts.no_pl += 1,
            (Some(_), None) => counts.no_reference += 1,
            (Some((pl_m, al_m)), Some(err)) => {
                let err_m = axis.err_m(err);
                counts.add(Region::classify(err_m, pl_m, al_m));
                points.push(StanfordPoint { err_m, pl_m, al_m });
            }
        }
    }
    (points, counts)
}

/// RMS and 95th percentile of one error component.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ErrorStats {
    pub rms_m: Option<f64>,
    pub p95_m: Option<f64>,
}

impl ErrorStats {
    fn of(v: &[f64]) -> Self {
        ErrorStats {
            rms_m: rms(v),
            p95_m: quantile(v, 0.95),
        }
    }
}

/// The figures of one integrity source.
#[derive(Debug, Clone, PartialEq)]
pub struct IntegrityStats {
    /// Epochs with this integrity object.
    pub epochs: usize,
    /// Epochs `available`: PLs within the ALs and no fault detected.
    pub available: usize,
    pub fault_detected: usize,
    /// Epochs where RAIM excluded a satellite or the clock.
    pub excluded: usize,
    pub median_hpl_m: Option<f64>,
    pub median_vpl_m: Option<f64>,
    /// The profiles `available` was judged for, in order of appearance ("npa").
    pub profiles: Vec<String>,
    pub horizontal: RegionCounts,
    pub vertical: RegionCounts,
}

impl IntegrityStats {
    fn of(epochs: &[Epoch], src: Source) -> Self {
        let objs: Vec<&IntegrityFlags> = epochs.iter().filter_map(|e| e.integrity_of(src)).collect();
        let median = |f: fn(&IntegrityFlags) -> Option<f64>| {
            quantile(&objs.iter().filter_map(|i| f(i)).collect::<Vec<_>>(), 0.5)
        };
        IntegrityStats {
            epochs: objs.len(),
            available: objs.iter().filter(|i| i.available).count(),
            fault_detected: objs.iter().filter(|i| i.fault_detected == Some(true)).count(),
            excluded: objs.iter().filter(|i| !i.excluded.is_empty()).count(),
            median_hpl_m: median(|i| i.hpl_m),
            median_vpl_m: median(|i| i.vpl_m),
            profiles: objs
                .iter()
                .filter_map(|i| i.profile.as_deref())
                .fold(Vec::new(), |mut v, p| {
                    if !v.iter().any(|q: &String| q == p) {
                        v.push(p.to_string());
                    }
                    v
                }),
            horizontal: stanford_points(epochs, Axis::Horizontal, src).1,
            vertical: stanford_points(epochs, Axis::Vertical, src).1,
        }
    }

    /// Availability in percent of all epochs of the session.
    pub fn available_pct(&self, total_epochs: usize) -> f64 {
        100.0 * self.available as f64 / total_epochs.max(1) as f64
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    pub epochs: usize,
    pub fixes: usize,
    /// Fixed epochs with no reference position (truth gaps).
    pub fixes_without_reference: usize,
    pub horizontal: ErrorStats,
    pub vertical: ErrorStats,
    pub integrity: IntegrityStats,
    pub snapshot: Option<IntegrityStats>,
}

impl Summary {
    pub fn of(epochs: &[Epoch]) -> Self {
        let errors: Vec<&PositionError> = epochs.iter().filter_map(|e| e.error.as_ref()).collect();
        let component = |axis: Axis| ErrorStats::of(&errors.iter().map(|e| axis.err_m(e)).collect::<Vec<_>>());
        let fixes = epochs.iter().filter(|e| e.fixed).count();
        Summary {
            epochs: epochs.len(),
            fixes,
            fixes_without_reference: fixes - errors.len(),
            horizontal: component(Axis::Horizontal),
            vertical: component(Axis::Vertical),
            integrity: IntegrityStats::of(epochs, Source::Main),
            snapshot: Some(IntegrityStats::of(epochs, Source::Snapshot)).filter(|s| s.epochs > 0),
        }
    }
}

fn metres(x: Option<f64>) -> String {
    x.map_or_else(|| "-".into(), |v| format!("{v:.3} m"))
}

fn fmt_integrity(
    f: &mut fmt::Formatter<'_>,
    label: &str,
    s: &IntegrityStats,
    total: usize,
    fixes: usize,
) -> fmt::Result {
    writeln!(
        f,
        "{label}: available {} of {} epochs ({:.2}%; {:.2}% of fixes) under profile {}, fault detected {}, exclusions {}",
        s.available,
        total,
        s.available_pct(total),
        s.available_pct(fixes),
        if s.profiles.is_empty() { "-".to_string() } else { s.profiles.join("+") },
        s.fault_detected,
        s.excluded
    )?;
    writeln!(
        f,
        "  median HPL {}, median VPL {}",
        metres(s.median_hpl_m),
        metres(s.median_vpl_m)
    )?;
    for (name, c) in [("vertical", &s.vertical), ("horizontal", &s.horizontal)] {
        let regions: Vec<String> = Region::ALL
            .iter()
            .map(|r| format!("{} {}", r.label(), c.get(*r)))
            .collect();
        writeln!(
            f,
            "  {name} Stanford regions: {}; no PL {}; no reference {}",
            regions.join(", "),
            c.no_pl,
            c.no_reference
        )?;
    }
    Ok(())
}

impl fmt::Display for Summary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "epochs {}, fixes {}, fixes without reference {}",
            self.epochs, self.fixes, self.fixes_without_reference
        )?;
        for (name, s) in [("horizontal", &self.horizontal), ("vertical", &self.vertical)] {
            writeln!(f, "{name} error: RMS {}, 95% {}", metres(s.rms_m), metres(s.p95_m))?;
        }
        fmt_integrity(f, "integrity", &self.integrity, self.epochs, self.fixes)?;
        if let Some(s) = &self.snapshot {
            fmt_integrity(f, "integrity_snapshot", s, self.epochs, self.fixes)?;
        }
        Ok(())
    }
}

/// What `run` reads and where it writes.
#[derive(Debug, Clone)]
pub struct ReportOptions {
    pub solutions: PathBuf,
    pub reference: Reference,
    pub out_dir: PathBuf,
    /// Judge availability against these limits instead of the lines' own profile.
    pub limits: Option<AlertLimits>,
}

/// The report: reads the solutions, writes the SVGs and `summary.txt` into
/// `out_dir` (created if missing), returns the summary.
pub fn run(opts: &ReportOptions) -> Result<Summary, ReportError> {
    let mut epochs = read_epochs(&opts.solutions, &opts.reference)?;
    if let Some(limits) = &opts.limits {
        rejudge(&mut epochs, limits);
    }
    let summary = Summary::of(&epochs);
    tracing::info!(
        epochs = summary.epochs,
        fixes = summary.fixes,
        "read {}",
        opts.solutions.display()
    );
    let write_err = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ReportError::Write { path, source }
    };
    std::fs::create_dir_all(&opts.out_dir).map_err(write_err(&opts.out_dir))?;
    let sources: &[(Source, &str)] = if summary.snapshot.is_some() {
        &[(Source::Main, ""), (Source::Snapshot, "snapshot_")]
    } else {
        &[(Source::Main, "")]
    };
    for &(src, prefix) in sources {
        for axis in [Axis::Vertical, Axis::Horizontal] {
            let path = opts.out_dir.join(format!("{prefix}stanford_{}.svg", axis.name()));
            let (points, counts) = stanford_points(&epochs, axis, src);
            crate::plot::stanford::stanford(&path, axis, src, &points, &counts)?;
        }
    }
    crate::plot::report::timeseries(&opts.out_dir.join("timeseries.svg"), &epochs)?;
    let path = opts.out_dir.join("summary.txt");
    std::fs::write(&path, summary.to_string()).map_err(write_err(&path))?;
    Ok(summary)
}
