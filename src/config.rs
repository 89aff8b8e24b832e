//! The configuration file (TOML): parsed strictly (unknown keys are errors),
//! then checked (units, ranges) before anything runs. Flags override it through
//! the same checks.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::nav::filter::FilterConfig;
use crate::nav::oscillator::Oscillator;
use crate::nav::wls::SolverConfig;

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

/// The whole file; sections are added by later features.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    pub solver: SolverConfig,
    pub filter: FilterConfig,
    pub daemon: DaemonConfig,
}

/// `[daemon]`: what `coastnav run` reads and where it serves.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DaemonConfig {
    /// `serial:..`, `tcp:..` or `replay:..` (see `daemon::source`); required
    /// unless `--source` is given.
    pub source: Option<String>,
    /// The native Unix socket; `None`: [`DaemonConfig::default_socket`].
    pub socket: Option<PathBuf>,
    /// Permissions of the socket file (owner and group may connect).
    pub socket_mode: u32,
    /// gpsd-compatible TCP listener, `ADDR:PORT`; empty: off.
    pub gpsd: String,
    /// Messages a client may fall behind before it loses the oldest.
    pub queue_depth: usize,
    pub status_interval_s: f64,
    /// Where the raw input is recorded, exactly as received (`daemon::record`).
    pub record_dir: Option<PathBuf>,
    /// A new recording file before one passes this size (MB) or age (s); 0: never.
    pub record_max_mb: f64,
    pub record_max_age_s: f64,
    /// Allow the gpsd listener on a non-loopback address.
    pub listen_any: bool,
    /// NMEA out: `DEVICE[?baud=N]` or `pty:PATH` (see `daemon::nmea_out`).
    pub nmea_out: Option<String>,
}

/// gpsd's own port, on loopback only.
pub const DEFAULT_GPSD: &str = "127.0.0.1:2947";

impl Default for DaemonConfig {
    fn default() -> Self {
        DaemonConfig {
            source: None,
            socket: None,
            socket_mode: 0o660,
            gpsd: DEFAULT_GPSD.into(),
            queue_depth: 256,
            status_interval_s: 60.0,
            record_dir: None,
            record_max_mb: 64.0,
            record_max_age_s: 3600.0,
            listen_any: false,
            nmea_out: None,
        }
    }
}

impl DaemonConfig {
    /// `$XDG_RUNTIME_DIR/coastnav.sock` (per user, cleaned at logout), else `/tmp/coastnav.sock`.
    pub fn default_socket() -> PathBuf {
        std::env::var_os("XDG_RUNTIME_DIR")
            .filter(|d| !d.is_empty())
            .map_or_else(|| PathBuf::from("/tmp"), PathBuf::from)
            .join("coastnav.sock")
    }

    pub fn socket_path(&self) -> PathBuf {
        self.socket.clone().unwrap_or_else(Self::default_socket)
    }

    /// The gpsd listen address, `None` when off.
    pub fn gpsd_addr(&self) -> Result<Option<std::net::SocketAddr>, ConfigError> {
        if self.gpsd.is_empty() {
            return Ok(None);
        }
        let invalid = |why: &str| ConfigError::InvalidText {
            key: "daemon.gpsd",
            value: self.gpsd.clone(),
            why: why.into(),
        };
        let addr: std::net::SocketAddr = self
            .gpsd
            .parse()
            .map_err(|_| invalid("expected IP:PORT (e.g. 127.0.0.1:2947), or \"\" for off"))?;
        if !addr.ip().is_loopback() && !self.listen_any {
            return Err(invalid(
                "not a loopback address: set daemon.listen_any = true to serve other hosts",
            ));
        }
        Ok(Some(addr))
    }

    fn validate(&self) -> Result<(), ConfigError> {
        parses::<crate::daemon::source::SourceSpec>("daemon.source", &self.source)?;
        parses::<crate::daemon::nmea_out::NmeaOutSpec>("daemon.nmea_out", &self.nmea_out)?;
        if self.socket_mode > 0o777 {
            return Err(ConfigError::InvalidText {
                key: "daemon.socket_mode",
                value: format!("{:#o}", self.socket_mode),
                why: "must be permission bits within 0o000..0o777".into(),
            });
        }
        check(
            "daemon.record_max_mb",
            self.record_max_mb,
            self.record_max_mb >= 0.0,
            "must be >= 0 (0: no size rotation)",
        )?;
        check(
            "daemon.record_max_age_s",
            self.record_max_age_s,
            self.record_max_age_s >= 0.0,
            "must be >= 0 (0: no time rotation)",
        )?;
        check(
            "daemon.queue_depth",
            self.queue_depth as f64,
            (1..=1 << 20).contains(&self.queue_depth),
            "must be within 1..1048576 messages",
        )?;
        check(
            "daemon.status_interval_s",
            self.status_interval_s,
            self.status_interval_s > 0.0,
            "must be positive",
        )?;
        self.gpsd_addr().map(|_| ())
    }
}

/// A string key, when set, parses as a `T`; the error names the key.
fn parses<T: std::str::FromStr>(key: &'static str, value: &Option<String>) -> Result<(), ConfigError>
where
    T::Err: std::fmt::Display,
{
    match value {
        Some(v) => v.parse::<T>().map(drop).map_err(|e| ConfigError::InvalidText {
            key,
            value: v.clone(),
            why: e.to_string(),
        }),
        None => Ok(()),
    }
}

impl Config {
    pub fn load(path: &Path) -> Result<Config, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text).map_err(|e| match e {
            ConfigError::Parse { message, .. } => ConfigError::Parse {
                path: path.to_path_buf(),
                message,
            },
            other => other,
        })
    }

    pub fn parse(text: &str) -> Result<Config, ConfigError> {
        let cfg: Config = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: PathBuf::new(),
            message: e.message().to_string(),
        })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Range checks of every number, naming the key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let s = &self.solver;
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
        let f = &self.filter;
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
        if let Some(u) = e.sigma_ura_m {
            check("solver.model.error.sigma_ura_m", u, u > 0.0, "must be positive")?;
        }
        self.daemon.validate()
    }
}

fn check(key: &'static str, value: f64, ok: bool, why: &'static str) -> Result<(), ConfigError> {
    check_value(key, value, ok, why, |key, value, why| ConfigError::Invalid {
        key,
        value,
        why,
    })
}

/// `ok` must hold and `value` be finite (NaN and infinities are never valid);
/// otherwise the error `invalid` makes of the key, the value and why. Shared by
/// every file format's checks.
pub(crate) fn check_value<E>(
    key: &'static str,
    value: f64,
    ok: bool,
    why: &'static str,
    invalid: impl FnOnce(&'static str, f64, &'static str) -> E,
) -> Result<(), E> {
    if value.is_finite() && ok {
        Ok(())
    } else {
        Err(invalid(key, value, why))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_config_parses_to_the_defaults() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/coastnav.toml");
        let cfg = Config::load(&path).unwrap();
        assert_eq!(cfg.solver, SolverConfig::default());
        assert_eq!(cfg.filter, FilterConfig::default());
        assert_eq!(cfg.daemon, DaemonConfig::default());
    }

    #[test]
    fn daemon_keys_are_checked() {
        let named = |text: &str, key: &str| {
            let e = Config::parse(text).unwrap_err().to_string();
            assert!(e.contains(key), "{text}: {e}");
        };
        named("[daemon]\nsockt = \"/tmp/x\"\n", "sockt");
        named("[daemon]\nsocket_mode = 0o1777\n", "daemon.socket_mode");
        named("[daemon]\nqueue_depth = 0\n", "daemon.queue_depth");
        named("[daemon]\ngpsd = \"localhost\"\n", "daemon.gpsd");
        named("[daemon]\ngpsd = \"0.0.0.0:2947\"\n", "listen_any");
        named("[daemon]\nsource = \"usb:x\"\n", "daemon.source");
        named("[daemon]\nnmea_out = \"pty:\"\n", "daemon.nmea_out");
        let cfg = Config::parse("[daemon]\ngpsd = \"0.0.0.0:2947\"\nlisten_any = true\ngpsd_off = 1\n");
        assert!(cfg.unwrap_err().to_string().contains("gpsd_off"));
        let cfg = Config::parse("[daemon]\ngpsd = \"\"\nsocket_mode = 0o600\n").unwrap();
        assert_eq!(cfg.daemon.gpsd_addr().unwrap(), None);
        assert_eq!(cfg.daemon.socket_mode, 0o600);
    }

    #[test]
    fn unknown_keys_and_bad_values_are_named() {
        let e = Config::parse("[solver]\nmax_gdop = 20\nsmoothing = 3\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("smoothing"), "{e}");
        let e = Config::parse("[solver.model]\nelevation_mask_deg = 95.0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("solver.model.elevation_mask_deg"), "{e}");
        let e = Config::parse("[solver]\nmax_gdop = nan\n").unwrap_err().to_string();
        assert!(e.contains("solver.max_gdop"), "{e}");
        let e = Config::parse("[receiver]\n").unwrap_err().to_string();
        assert!(e.contains("receiver"), "{e}");
        assert_eq!(Config::parse("").unwrap().solver, SolverConfig::default());
        let e = Config::parse("[filter]\noscillator = \"quartz\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("filter.oscillator") && e.contains("tcxo-low"), "{e}");
        let e = Config::parse("[filter]\nposition_model = \"walking\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("walking"), "{e}");
    }
}
