//! The engine's configuration sections (`[solver]`, `[filter]`): parsed strictly
//! (unknown keys are errors), then checked (units, ranges) before anything runs.
//! The file as a whole is composed by the binary, which adds the daemon's section.

use std::path::PathBuf;

use serde::Deserialize;

use crate::check::check_value;
use crate::integrity::araim::AraimConfig;
use crate::integrity::raim::RaimConfig;
use crate::nav::filter::FilterConfig;
use crate::nav::measurement::ModelConfig;
use crate::nav::oscillator::Oscillator;
use crate::nav::wls::WlsConfig;

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    #[error("{path}: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("filter.oscillator: {message}")]
    Oscillator { message: String },
    #[error("{key} = {value:?}: {why}")]
    InvalidText {
        key: &'static str,
        value: String,
        why: String,
    },
    #[error("{key} = {value}: {why}")]
    Invalid {
        key: &'static str,
        value: f64,
        why: &'static str,
    },
}

/// Settings of the solver.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverConfig {
    pub model: ModelConfig,
    /// Fixes with a larger GDOP are refused (RTKLIB's `MAXGDOP`: 30).
    pub max_gdop: f64,
    /// Carrier-smoothing window, s (DO-229's noise model assumes 100 s); 0 = raw code.
    pub smoothing_window_s: f64,
    /// A satellite's own code step against its carrier beyond this (m at 45 dB-Hz,
    /// wider for weaker signals) sends the raw code out while the average absorbs
    /// it, so that RAIM sees a code fault whole instead of leaking in over the
    /// window; 0 = off. Geodetic receivers' code stays within a few metres of its
    /// carrier (10 m is safe); some u-blox logs step by ~20 m and need it off.
    pub smoothing_step_gate_m: f64,
    /// RAIM probabilities and alert limits.
    pub raim: RaimConfig,
    /// ARAIM (MHSS) fault priors and budgets.
    pub araim: AraimConfig,
}

impl Default for SolverConfig {
    fn default() -> Self {
        SolverConfig {
            model: ModelConfig::default(),
            max_gdop: 30.0,
            smoothing_window_s: 100.0,
            smoothing_step_gate_m: 0.0,
            raim: RaimConfig::default(),
            araim: AraimConfig::default(),
        }
    }
}

impl SolverConfig {
    /// The view the snapshot solve takes.
    pub fn wls(&self) -> WlsConfig<'_> {
        WlsConfig {
            model: &self.model,
            max_gdop: self.max_gdop,
        }
    }
    /// Range checks of every number, naming the key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let s = self;
        let m = &s.model;
        let e = &m.error;
        check(
            "solver.model.elevation_mask_deg",
            m.elevation_mask_deg,
            (-90.0..=90.0).contains(&m.elevation_mask_deg),
            "must be within -90..90 degrees",
        )?;
        check("solver.max_gdop", s.max_gdop, s.max_gdop > 0.0, "must be positive")?;
        check(
            "solver.smoothing_window_s",
            s.smoothing_window_s,
            s.smoothing_window_s >= 0.0,
            "must be >= 0 (0 disables smoothing)",
        )?;
        check(
            "solver.smoothing_step_gate_m",
            s.smoothing_step_gate_m,
            s.smoothing_step_gate_m >= 0.0,
            "must be >= 0 (0 disables the gate)",
        )?;
        let r = &s.raim;
        check(
            "solver.raim.p_fa",
            r.p_fa,
            r.p_fa > 0.0 && r.p_fa < 0.5,
            "must be within 0..0.5",
        )?;
        check(
            "solver.raim.p_md",
            r.p_md,
            r.p_md > 0.0 && r.p_md < 0.5,
            "must be within 0..0.5",
        )?;
        check("solver.raim.hal_m", r.hal_m, r.hal_m > 0.0, "must be positive")?;
        check("solver.raim.val_m", r.val_m, r.val_m > 0.0, "must be positive")?;
        check(
            "solver.raim.max_exclusions",
            r.max_exclusions as f64,
            r.max_exclusions <= 2,
            "must be 0, 1 or 2",
        )?;
        check(
            "solver.raim.exclusion_hold_s",
            r.exclusion_hold_s,
            r.exclusion_hold_s >= 0.0,
            "must be >= 0",
        )?;
        check(
            "solver.model.sigma_iono_uncorrected_vert_m",
            m.sigma_iono_uncorrected_vert_m,
            m.sigma_iono_uncorrected_vert_m > 0.0,
            "must be positive",
        )?;
        check(
            "solver.model.error.sigma_noise_m",
            e.sigma_noise_m,
            e.sigma_noise_m > 0.0,
            "must be positive",
        )?;
        check(
            "solver.model.error.cno_ref_dbhz",
            e.cno_ref_dbhz,
            e.cno_ref_dbhz > 0.0 && e.cno_ref_dbhz < 100.0,
            "must be within 0..100 dB-Hz",
        )?;
        if let Some(u) = e.sigma_ura_m {
            check("solver.model.error.sigma_ura_m", u, u > 0.0, "must be positive")?;
        }
        Ok(())
    }
}

/// Range checks of `[filter]`, naming the key.
pub fn validate_filter(f: &FilterConfig) -> Result<(), ConfigError> {
    check(
        "filter.random_walk_m_per_sqrt_s",
        f.random_walk_m_per_sqrt_s,
        f.random_walk_m_per_sqrt_s > 0.0,
        "must be positive",
    )?;
    check(
        "filter.jump_tolerance_m",
        f.jump_tolerance_m,
        f.jump_tolerance_m > 0.0 && f.jump_tolerance_m < 1.5e5,
        "must be within 0..150 km (half a millisecond)",
    )?;
    check(
        "filter.error_correlation_s",
        f.error_correlation_s,
        f.error_correlation_s >= 0.0,
        "must be 0 (white errors) or positive",
    )?;
    check(
        "filter.white_error_fraction",
        f.white_error_fraction,
        f.white_error_fraction > 0.0 && f.white_error_fraction <= 1.0,
        "must be within 0..1 (0 excluded: some noise is always white)",
    )?;
    check(
        "filter.anomaly_sigmas",
        f.anomaly_sigmas,
        f.anomaly_sigmas > 1.0,
        "must be above 1",
    )?;
    Oscillator::resolve(&f.oscillator).map_err(|e| ConfigError::Oscillator { message: e.to_string() })?;
    Ok(())
}

fn check(key: &'static str, value: f64, ok: bool, why: &'static str) -> Result<(), ConfigError> {
    check_value(key, value, ok, why, |key, value, why| ConfigError::Invalid {
        key,
        value,
        why,
    })
}
