//! The simulator's scenario file (TOML): what sky, receiver, clock, errors and
//! faults to generate. Parsed strictly (unknown keys are errors), then checked.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use coastnav_core::gnss::time::{parse_gpst, GpsTime};

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ScenarioError {
    #[error("{path}: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("scenario {key}: {why}")]
    Invalid { key: &'static str, why: String },
}

/// A whole scenario.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Seeds every random process: same scenario + seed = same bytes.
    pub seed: u64,
    /// Start of the first epoch, GPST calendar time "YYYY-MM-DDTHH:MM:SS".
    pub start: String,
    pub duration_s: f64,
    #[serde(default = "one")]
    pub rate_hz: f64,
    #[serde(default)]
    pub constellation: ConstellationSpec,
    pub receiver: ReceiverSpec,
    pub oscillator: OscillatorSpec,
    #[serde(default)]
    pub errors: ErrorSpec,
    #[serde(default)]
    pub faults: Vec<FaultSpec>,
    #[serde(default)]
    pub outages: Vec<OutageSpec>,
}

fn one() -> f64 {
    1.0
}

/// Which satellites exist.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConstellationSpec {
    /// A RINEX navigation file (relative to the scenario file) whose orbits replace the
    /// SPS baseline 24-slot constellation.
    pub nav: Option<PathBuf>,
    /// PRNs to leave out (weak geometry).
    #[serde(default)]
    pub remove: Vec<u8>,
    /// Broadcast Klobuchar coefficients; default: the 2004-01-01 broadcast set.
    pub klobuchar_alpha: Option<[f64; 4]>,
    pub klobuchar_beta: Option<[f64; 4]>,
}

/// Where the receiver is.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReceiverSpec {
    /// Start (or static) position.
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub height_m: f64,
    /// Further points [lat_deg, lon_deg, height_m] visited in order at `speed_mps`.
    #[serde(default)]
    pub waypoints: Vec<[f64; 3]>,
    #[serde(default)]
    pub speed_mps: f64,
    /// GPS - UTC announced in RAWX, s.
    #[serde(default = "leap")]
    pub leap_s: i32,
}

fn leap() -> i32 {
    18
}

/// The receiver oscillator.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OscillatorSpec {
    /// A preset of config/oscillators/ (tcxo-low, ocxo, csac, rubidium, ...) ...
    pub preset: Option<String>,
    /// ... or explicit power-law coefficients.
    pub h0: Option<f64>,
    pub h_minus_1: Option<f64>,
    pub h_minus_2: Option<f64>,
    #[serde(default)]
    pub initial_bias_s: f64,
    #[serde(default)]
    pub initial_drift_s_per_s: f64,
    /// Whole-millisecond clock steps with the RAWX clkReset flag, as u-blox receivers do.
    #[serde(default)]
    pub jumps: Vec<JumpSpec>,
    /// Frequency steps the clock model does not predict (a clock fault).
    #[serde(default)]
    pub frequency_steps: Vec<FrequencyStepSpec>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JumpSpec {
    pub at_s: f64,
    pub ms: i32,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrequencyStepSpec {
    pub at_s: f64,
    pub step_s_per_s: f64,
}

/// The error budget added to each pseudorange (docs/measurement-model.md).
/// Correlated terms are first-order Gauss-Markov processes with the given time constants.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ErrorSpec {
    /// White code noise per epoch, m.
    pub code_noise_m: f64,
    /// Carrier noise, m.
    pub carrier_noise_m: f64,
    /// Elevation-dependent multipath with DO-229's sigma 0.13 + 0.53 exp(-el/10 deg), m.
    pub multipath: bool,
    pub multipath_tau_s: f64,
    /// Signal-in-space (orbit and clock) error, m.
    pub sis_sigma_m: f64,
    pub sis_tau_s: f64,
    /// Broadcast Klobuchar delay applied, plus a residual (vertical, times obliquity), m.
    pub iono: bool,
    pub iono_residual_vert_m: f64,
    pub iono_tau_s: f64,
    /// MOPS troposphere applied, plus a residual (zenith, times the mapping), m.
    pub tropo: bool,
    pub tropo_residual_zenith_m: f64,
    pub tropo_tau_s: f64,
    /// The receiver tracks satellites above this elevation, deg.
    pub elevation_mask_deg: f64,
    /// Blocked sky: below `min_el_deg` between the two azimuths (urban canyon).
    pub azimuth_masks: Vec<AzimuthMask>,
}

impl Default for ErrorSpec {
    fn default() -> Self {
        ErrorSpec {
            code_noise_m: 0.3,
            carrier_noise_m: 0.003,
            multipath: true,
            multipath_tau_s: 60.0,
            sis_sigma_m: 0.5,
            sis_tau_s: 3600.0,
            iono: true,
            iono_residual_vert_m: 1.0,
            iono_tau_s: 1800.0,
            tropo: true,
            tropo_residual_zenith_m: 0.05,
            tropo_tau_s: 3600.0,
            elevation_mask_deg: 5.0,
            azimuth_masks: Vec::new(),
        }
    }
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AzimuthMask {
    pub from_deg: f64,
    pub to_deg: f64,
    pub min_el_deg: f64,
}

/// A satellite fault on the pseudorange from `start_s` (since the scenario start).
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultSpec {
    pub prn: u8,
    pub kind: FaultKind,
    pub start_s: f64,
    /// End of the fault (none: to the end).
    pub end_s: Option<f64>,
    /// Step size, m.
    #[serde(default)]
    pub size_m: f64,
    /// Ramp rate, m/s.
    #[serde(default)]
    pub rate_mps: f64,
    /// The fault is in the signal (code and carrier alike, e.g. a satellite clock
    /// fault) rather than in the code alone.
    #[serde(default = "yes")]
    pub on_carrier: bool,
}

fn yes() -> bool {
    true
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FaultKind {
    Step,
    Ramp,
}

impl FaultSpec {
    /// The error this fault adds at `t_s` since the start, m.
    pub fn error_m(&self, t_s: f64) -> f64 {
        if t_s < self.start_s || self.end_s.is_some_and(|e| t_s >= e) {
            return 0.0;
        }
        match self.kind {
            FaultKind::Step => self.size_m,
            FaultKind::Ramp => self.rate_mps * (t_s - self.start_s),
        }
    }
}

/// A satellite (or, with no PRN, every satellite) not tracked between two times.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutageSpec {
    pub prn: Option<u8>,
    pub from_s: f64,
    pub to_s: f64,
}

impl Scenario {
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let s: Scenario = toml::from_str(&text).map_err(|e| ScenarioError::Parse {
            path: path.to_path_buf(),
            message: e.message().to_string(),
        })?;
        s.validate()?;
        Ok(s)
    }

    /// The first epoch's GPS time.
    pub fn start_time(&self) -> Result<GpsTime, ScenarioError> {
        parse_gpst(&self.start).ok_or_else(|| ScenarioError::Invalid {
            key: "start",
            why: format!("{:?} is not a GPST time YYYY-MM-DDTHH:MM:SS", self.start),
        })
    }

    pub fn epochs(&self) -> usize {
        (self.duration_s * self.rate_hz).round() as usize
    }

    pub fn validate(&self) -> Result<(), ScenarioError> {
        let bad = |key, why: &str| {
            Err(ScenarioError::Invalid {
                key,
                why: why.to_string(),
            })
        };
        self.start_time()?;
        if !(self.duration_s > 0.0 && self.duration_s <= 7.0 * 86_400.0) {
            return bad("duration_s", "must be within 0..7 days");
        }
        if !(self.rate_hz > 0.0 && self.rate_hz <= 20.0) {
            return bad("rate_hz", "must be within 0..20 Hz");
        }
        let r = &self.receiver;
        if !(r.lat_deg.abs() <= 90.0 && r.lon_deg.abs() <= 180.0 && r.height_m.abs() < 1e5) {
            return bad("receiver", "lat/lon/height out of range");
        }
        if !r.waypoints.is_empty() && !positive(r.speed_mps) {
            return bad("receiver.speed_mps", "waypoints need a positive speed");
        }
        let o = &self.oscillator;
        if o.preset.is_some() == (o.h0.is_some() || o.h_minus_1.is_some() || o.h_minus_2.is_some()) {
            return bad("oscillator", "give either a preset or h0/h_minus_1/h_minus_2");
        }
        let prn_ok = |p: u8| (1..=32).contains(&p);
        if self.faults.iter().any(|f| !prn_ok(f.prn)) || self.constellation.remove.iter().any(|&p| !prn_ok(p)) {
            return bad("faults/remove", "PRNs are 1..32");
        }
        let e = &self.errors;
        let sigmas = [
            e.code_noise_m,
            e.carrier_noise_m,
            e.sis_sigma_m,
            e.iono_residual_vert_m,
            e.tropo_residual_zenith_m,
        ];
        let taus = [e.multipath_tau_s, e.sis_tau_s, e.iono_tau_s, e.tropo_tau_s];
        if sigmas.iter().any(|s| !(s.is_finite() && *s >= 0.0)) || taus.iter().any(|t| !positive(*t)) {
            return bad("errors", "sigmas must be >= 0 and time constants > 0");
        }
        Ok(())
    }
}

fn positive(x: f64) -> bool {
    x.is_finite() && x > 0.0
}
