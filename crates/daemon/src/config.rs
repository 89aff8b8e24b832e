//! `[daemon]`: what `coastnav run` reads and where it serves, checked at load.

use std::fmt::Display;
use std::path::PathBuf;
use std::str::FromStr;

use coastnav_core::config::{ConfigError, Keys};
use serde::{Deserialize, Serialize};

use crate::serve::nmea_out::NmeaOutSpec;
use crate::source::SourceSpec;

/// `[daemon]`: what `coastnav run` reads and where it serves.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DaemonConfig {
    /// `serial:..`, `tcp:..` or `replay:..` (see `daemon::source`); required
    /// unless `--source` is given.
    pub source: Option<Spec<SourceSpec>>,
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
    pub nmea_out: Option<Spec<NmeaOutSpec>>,
}

/// A string key parsed once, when the file is read (or the flag given), and
/// kept with its text: the gpsd DEVICE path is the source as written.
#[derive(Debug, Clone, PartialEq)]
pub struct Spec<T> {
    pub text: String,
    pub value: T,
}

impl<T: FromStr> FromStr for Spec<T> {
    type Err = T::Err;

    fn from_str(s: &str) -> Result<Self, T::Err> {
        Ok(Spec {
            text: s.to_string(),
            value: s.parse()?,
        })
    }
}

impl<T: FromStr> Spec<T>
where
    T::Err: Display,
{
    /// A flag's value, parsed as the key `key` would be; the error names the key.
    pub fn parse_as(key: &str, text: &str) -> Result<Self, ConfigError> {
        text.parse().map_err(|e: T::Err| ConfigError::InvalidText {
            key: key.to_string(),
            value: text.to_string(),
            why: e.to_string(),
        })
    }
}

impl<'de, T: FromStr> Deserialize<'de> for Spec<T>
where
    T::Err: Display,
{
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        String::deserialize(d)?.parse().map_err(serde::de::Error::custom)
    }
}

impl<T> Serialize for Spec<T> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.text)
    }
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
            key: "daemon.gpsd".into(),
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

    /// Range checks, each error naming its full key under `prefix` (`daemon`);
    /// `source` and `nmea_out` were parsed when read.
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        let k = Keys(prefix);
        if self.socket_mode > 0o777 {
            return Err(ConfigError::InvalidText {
                key: k.key("socket_mode"),
                value: format!("{:#o}", self.socket_mode),
                why: "must be permission bits within 0o000..0o777".into(),
            });
        }
        // a terabyte per file at most
        k.within(
            "record_max_mb",
            self.record_max_mb,
            0.0,
            1e6,
            "must be within 0..1000000 MB (0: no size rotation)",
        )?;
        k.within(
            "record_max_age_s",
            self.record_max_age_s,
            0.0,
            31.0 * 86400.0,
            "must be within 0..2678400 s (0: no time rotation; at most 31 days)",
        )?;
        k.check(
            "queue_depth",
            self.queue_depth as f64,
            (1..=1 << 20).contains(&self.queue_depth),
            "must be within 1..1048576 messages",
        )?;
        // a status line at least once a day
        k.above(
            "status_interval_s",
            self.status_interval_s,
            0.0,
            86400.0,
            "must be within 0..86400 s (0 excluded)",
        )?;
        self.gpsd_addr().map(|_| ())
    }
}
