//! The configuration file (TOML): the engine's sections (`[solver]`,
//! `[filter]`, owned by coastnav-core) and the daemon's (`[daemon]`, owned by
//! coastnav-daemon), parsed strictly (unknown keys are errors), then each
//! section checked by its owner before anything runs. Flags override it
//! through the same checks.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

pub use coastnav_core::config::{ConfigError, SolverConfig};
use coastnav_core::nav::filter::FilterConfig;
pub use coastnav_daemon::config::{DaemonConfig, Spec, DEFAULT_GPSD};

/// The whole file.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    pub solver: SolverConfig,
    pub filter: FilterConfig,
    pub daemon: DaemonConfig,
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

    /// The TOML syntax first, then the sections from the table, so that a value
    /// of the wrong type (or a string key that does not parse) names its full key.
    pub fn parse(text: &str) -> Result<Config, ConfigError> {
        let table: toml::Table = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: PathBuf::new(),
            message: e.message().to_string(),
        })?;
        let cfg: Config = serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
            let key = e.path().to_string();
            let message = e.inner().message().to_string();
            if key.is_empty() || key == "." {
                ConfigError::Parse {
                    path: PathBuf::new(),
                    message,
                }
            } else {
                ConfigError::Key { key, message }
            }
        })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Range checks of every section, each by the section that owns it, naming the full key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.solver.validate("solver")?;
        self.filter.validate("filter")?;
        self.daemon.validate("daemon")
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
