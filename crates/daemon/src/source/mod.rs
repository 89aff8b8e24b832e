//! Where the daemon's bytes come from: `serial:/dev/ttyACM0?baud=115200`,
//! `tcp:HOST:PORT` or `replay:FILE?pace=realtime|max|x10`. Every source sends
//! the raw bytes exactly as received (the recorder writes them unchanged), and
//! says when it goes up or down.

pub mod frames;
pub mod replay;
pub mod serial;
pub mod supervise;
pub mod tcp;
pub mod ubx_setup;

use std::path::PathBuf;
use std::str::FromStr;

use crate::source::ubx_setup::{Generation, SetupMode};

/// What a source task sends to the engine thread.
#[derive(Debug, Clone, PartialEq)]
pub enum SourceEvent {
    /// Raw input bytes, exactly as received.
    Bytes(Vec<u8>),
    /// The device or connection is (again) delivering: a human description.
    Up(String),
    /// It stopped (unplugged, closed, silent too long): why. A live source
    /// reconnects by itself; the engine keeps its state across the gap.
    Down(String),
    /// No more data will come (end of a replayed file).
    End,
}

/// How a replay is paced, by the measurement time tags in the stream.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pace {
    /// As the receiver delivered it.
    Realtime,
    /// As fast as the engine takes it.
    Max,
    /// This many times faster than real time.
    Factor(f64),
}

/// A source, parsed from its `--source` / `source` string.
#[derive(Debug, Clone, PartialEq)]
pub enum SourceSpec {
    /// A u-blox receiver on a serial port; a `setup` mode enables RXM-RAWX,
    /// RXM-SFRBX and NAV-PVT on every (re)connection (waiting for ACK-ACK).
    Serial {
        path: PathBuf,
        baud: u32,
        setup: Option<SetupMode>,
    },
    /// A receiver shared over TCP (str2str, ser2net).
    Tcp { addr: String },
    /// A recorded UBX byte stream (plain or gzip) replayed like a live receiver.
    Replay { path: PathBuf, pace: Pace },
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SourceSpecError {
    #[error(
        "source {0:?}: expected serial:DEVICE[?baud=N&setup=auto|f9|m8], tcp:HOST:PORT or replay:FILE[?pace=realtime|max|xN]"
    )]
    Scheme(String),
    #[error("source {spec:?}: {why}")]
    Invalid { spec: String, why: String },
}

impl SourceSpec {
    /// How gpsd would see this source in its DEVICE object.
    pub fn gpsd_link(&self) -> crate::render::gpsd::Link {
        use crate::render::gpsd::Link;
        match self {
            SourceSpec::Serial { baud, .. } => Link::Serial { baud: *baud },
            SourceSpec::Tcp { .. } => Link::Tcp,
            SourceSpec::Replay { .. } => Link::File,
        }
    }
}

impl FromStr for SourceSpec {
    type Err = SourceSpecError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let invalid = |why: String| SourceSpecError::Invalid {
            spec: s.to_string(),
            why,
        };
        let (scheme, rest) = s
            .split_once(':')
            .ok_or_else(|| SourceSpecError::Scheme(s.to_string()))?;
        let (target, query) = rest.split_once('?').unwrap_or((rest, ""));
        if target.is_empty() {
            return Err(invalid("nothing after the scheme".into()));
        }
        let params = parse_query(query).map_err(invalid)?;
        let allow = |keys: &[&str]| -> Result<(), SourceSpecError> {
            match params.iter().find(|(k, _)| !keys.contains(&k.as_str())) {
                Some((k, _)) => Err(invalid(format!("unknown parameter {k:?}"))),
                None => Ok(()),
            }
        };
        let get = |key: &str| params.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str());
        match scheme {
            "serial" => {
                allow(&["baud", "setup"])?;
                let baud = parse_baud(get("baud"), DEFAULT_BAUD).map_err(invalid)?;
                let setup = match get("setup") {
                    None | Some("false") => None,
                    // `true` was the only set-up before generations could be chosen
                    Some("auto" | "true") => Some(SetupMode::Auto),
                    Some("f9") => Some(SetupMode::Only(Generation::F9)),
                    Some("m8") => Some(SetupMode::Only(Generation::M8)),
                    Some(v) => {
                        return Err(invalid(format!(
                            "setup must be auto, f9, m8, true (auto) or false, not {v:?}"
                        )))
                    }
                };
                Ok(SourceSpec::Serial {
                    path: PathBuf::from(target),
                    baud,
                    setup,
                })
            }
            "tcp" => {
                allow(&[])?;
                let ok = target
                    .rsplit_once(':')
                    .is_some_and(|(h, p)| !h.is_empty() && p.parse::<u16>().is_ok());
                if !ok {
                    return Err(invalid("expected HOST:PORT".into()));
                }
                Ok(SourceSpec::Tcp { addr: target.into() })
            }
            "replay" => {
                allow(&["pace"])?;
                let pace = get("pace").map_or(Ok(Pace::Realtime), parse_pace).map_err(invalid)?;
                Ok(SourceSpec::Replay {
                    path: PathBuf::from(target),
                    pace,
                })
            }
            _ => Err(SourceSpecError::Scheme(s.to_string())),
        }
    }
}

/// u-blox USB/UART default rate.
pub const DEFAULT_BAUD: u32 = 115_200;

/// A `baud=` value (`None`: `default`).
pub(crate) fn parse_baud(v: Option<&str>, default: u32) -> Result<u32, String> {
    v.map_or(Some(default), |b| b.parse::<u32>().ok().filter(|b| *b > 0))
        .ok_or_else(|| "baud must be a positive integer".into())
}

pub(crate) fn parse_query(q: &str) -> Result<Vec<(String, String)>, String> {
    q.split('&')
        .filter(|p| !p.is_empty())
        .map(|p| {
            p.split_once('=')
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .ok_or_else(|| format!("parameter {p:?} is not key=value"))
        })
        .collect()
}

/// The slowest and fastest replay factors: a thousand times slower than real time
/// (a 1 s epoch gap is a 17 min wait) to a million times faster (a day in 0.09 s;
/// beyond that, `max`).
pub const MIN_PACE_FACTOR: f64 = 1e-3;
pub const MAX_PACE_FACTOR: f64 = 1e6;

fn parse_pace(v: &str) -> Result<Pace, String> {
    match v {
        "realtime" => Ok(Pace::Realtime),
        "max" => Ok(Pace::Max),
        _ => v
            .strip_prefix('x')
            .and_then(|f| f.parse::<f64>().ok())
            .filter(|f| (MIN_PACE_FACTOR..=MAX_PACE_FACTOR).contains(f))
            .map(Pace::Factor)
            .ok_or_else(|| {
                format!(
                    "pace must be realtime, max or xN with N within {MIN_PACE_FACTOR}..{MAX_PACE_FACTOR}, not {v:?}"
                )
            }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse() {
        assert_eq!(
            "serial:/dev/ttyACM0?baud=9600&setup=true"
                .parse::<SourceSpec>()
                .unwrap(),
            SourceSpec::Serial {
                path: "/dev/ttyACM0".into(),
                baud: 9600,
                setup: Some(SetupMode::Auto)
            }
        );
        for (query, setup) in [
            ("setup=auto", Some(SetupMode::Auto)),
            ("setup=f9", Some(SetupMode::Only(Generation::F9))),
            ("setup=m8", Some(SetupMode::Only(Generation::M8))),
            ("setup=false", None),
        ] {
            assert_eq!(
                format!("serial:/dev/ttyACM0?{query}").parse::<SourceSpec>().unwrap(),
                SourceSpec::Serial {
                    path: "/dev/ttyACM0".into(),
                    baud: DEFAULT_BAUD,
                    setup
                },
                "{query}"
            );
        }
        assert_eq!(
            "serial:/dev/ttyUSB1".parse::<SourceSpec>().unwrap(),
            SourceSpec::Serial {
                path: "/dev/ttyUSB1".into(),
                baud: DEFAULT_BAUD,
                setup: None
            }
        );
        assert_eq!(
            "tcp:127.0.0.1:2101".parse::<SourceSpec>().unwrap(),
            SourceSpec::Tcp {
                addr: "127.0.0.1:2101".into()
            }
        );
        assert_eq!(
            "replay:replay/static-tcxo.ubx.gz?pace=x10"
                .parse::<SourceSpec>()
                .unwrap(),
            SourceSpec::Replay {
                path: "replay/static-tcxo.ubx.gz".into(),
                pace: Pace::Factor(10.0)
            }
        );
        assert_eq!(
            "replay:a.ubx?pace=max".parse::<SourceSpec>().unwrap(),
            SourceSpec::Replay {
                path: "a.ubx".into(),
                pace: Pace::Max
            }
        );
    }

    #[test]
    fn bad_specs_name_the_problem() {
        for bad in [
            "ttyACM0",
            "usb:/dev/x",
            "serial:",
            "serial:/dev/x?baud=fast",
            "serial:/dev/x?baud=0",
            "serial:/dev/x?parity=odd",
            "serial:/dev/x?setup=yes",
            "serial:/dev/x?setup=m10",
            "tcp:localhost",
            "tcp:localhost:99999",
            "replay:f.ubx?pace=x0",
            "replay:f.ubx?pace=x1e-300",
            "replay:f.ubx?pace=x1e-14",
            "replay:f.ubx?pace=x1e7",
            "replay:f.ubx?pace=xnan",
            "replay:f.ubx?pace=xinf",
            "replay:f.ubx?pace=slow",
            "replay:f.ubx?pace",
        ] {
            let e = bad.parse::<SourceSpec>().unwrap_err();
            assert!(e.to_string().contains(bad), "{bad}: {e}");
        }
    }
}
