//! `[daemon]`: what `coastnav run` reads and where it serves, checked at load.

use std::path::PathBuf;

use coastnav_core::check::check_value;
use coastnav_core::config::ConfigError;
use serde::Deserialize;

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

    pub fn validate(&self) -> Result<(), ConfigError> {
        parses::<crate::source::SourceSpec>("daemon.source", &self.source)?;
        parses::<crate::serve::nmea_out::NmeaOutSpec>("daemon.nmea_out", &self.nmea_out)?;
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

fn check(key: &'static str, value: f64, ok: bool, why: &'static str) -> Result<(), ConfigError> {
    check_value(key, value, ok, why, |key, value, why| ConfigError::Invalid {
        key,
        value,
        why,
    })
}
