//! The gpsd JSON protocol (gpsd_json(5), protocol 3.14): the report objects of one
//! epoch (TPV, SKY, GST, our opt-in INTEGRITY), the responses (VERSION, DEVICES,
//! WATCH, POLL, ERROR) and the parsing of client requests. Pure functions: the
//! server sends `to_line(&object)` and keeps each client's `Watch`.
//!
//! Conventions:
//! - Accuracies (`epx`, `epy`, `epv`, `eph`, `sep`, `ecefpAcc`) are 95% confidence,
//!   gpsd's stated convention (gpsd.h `GPSD_CONFIDENCE`): 1.96 sigma per axis,
//!   2.45 times the horizontal RMS sigma for `eph`, 2.80 times the spherical RMS
//!   sigma for `sep` and `ecefpAcc` (exact for circular/spherical errors).
//! - Heights: `altHAE` above the ellipsoid, `altMSL` above the EGM96 geoid
//!   (`core::gnss::geoid`), `geoidSep` the geoid's height (altHAE - altMSL), and
//!   the deprecated `alt`, which gpsd 3.22 still sends, equal to `altMSL`.
//! - Time: every object of an epoch carries the solution's time, the receiver's
//!   time tag less the solved clock bias (`schema::solution_time`), to the
//!   millisecond. `ept` is its 95% error, 1.96 times the clock bias sigma (gpsd
//!   calls ept "estimated time stamp error", certainty unstated: we use gpsd's
//!   95% convention of the other accuracies).
//! - Velocity (`speed`, `track`, `climb`, `velN`, `velE`, `velD`) from the Dopplers,
//!   present only when the epoch has a velocity. Its accuracies are 95% like the
//!   position's (gpsd_json(5)): `eps` 2.45 times the horizontal RMS sigma (the
//!   speed's error can point any way at low speed, as `eph`), `epc` 1.96 sigma up,
//!   `epd` the half-angle under which the 95% circle of the horizontal velocity is
//!   seen from the origin (180 when that circle holds the origin: any direction).
//! - GST's figures are 1-sigma, as in NMEA GST (shared with `nmea::gst`).
//! - Numbers rounded as the native JSON line rounds them (`json.rs`).

use std::time::SystemTime;

use serde::Serialize;
use serde_json::{Map, Value};

use super::accuracy::{residual_rms_m, ErrorEllipse, CIRCLE_95, NORMAL_95, SPHERE_95};
use coastnav_core::engine::{EpochOutcome, SatReport};
use coastnav_core::gnss::constants::C_MPS;
use coastnav_core::gnss::ephemeris::EphemerisIssue;
use coastnav_core::gnss::geodesy::Lla;
use coastnav_core::gnss::geoid;
use coastnav_core::gnss::sat_id::{Gnss, SatId};
use coastnav_core::gnss::time::iso8601;
use coastnav_core::nav::measurement::Unused;
use coastnav_core::nav::velocity::VelocityFix;
use coastnav_core::obs::UntimedEpoch;
use coastnav_core::schema::{clock_bias_m, integrity as integrity_out, round, solution_time, RowId, Text};

/// The protocol version of gpsd 3.20-3.22 (gpsd.h: `GPSD_PROTO_MAJOR_VERSION` 3,
/// `GPSD_PROTO_MINOR_VERSION` 14), whose objects and fields we emit.
pub const PROTO_MAJOR: u32 = 3;
pub const PROTO_MINOR: u32 = 14;
/// Bytes of a request buffer: gpsd.c reads a client with `recv(fd, buf,
/// sizeof(buf) - 1)` into `char buf[BUFSIZ]` (glibc BUFSIZ 8192) and handles
/// each read as a whole. gpsd_json(5)'s 80 characters (`GPS_JSON_COMMAND_MAX`)
/// bound only libgps's own requests; gpsmon's 114-character WATCH is served.
pub const MAX_REQUEST_BYTES: usize = 8192 - 1;
/// The receivers we read.
pub const DRIVER: &str = "u-blox";
/// DEVICE `flags` bit: GPS data seen (gpsd.h `SEEN_GPS`).
const SEEN_GPS: u32 = 1;
/// TPV `mode`: no fix, 3D fix (gpsd_json(5)).
const MODE_NO_FIX: u8 = 1;
const MODE_3D: u8 = 3;
/// gpsd's `PRN` of a satellite (gpsd_json(5), "NMEA 4.1+ PRN" numbering: GPS
/// 1-32, SBAS 120-158, GLONASS 65-96, QZSS 193-202, Galileo 301-336, BeiDou
/// 401-437), its `gnssid` (u-blox numbering, which gpsd uses) and `svid`.
fn gpsd_ids(sat: SatId) -> (u16, u8, u8) {
    let p = u16::from(sat.prn());
    let prn = match sat.gnss() {
        Gnss::Gps | Gnss::Sbas => p,
        Gnss::Glonass => 64 + p,
        Gnss::Qzss => 192 + p,
        Gnss::Galileo => 300 + p,
        Gnss::Beidou => 400 + p,
    };
    (prn, sat.gnss().ubx_id(), sat.prn())
}
/// SAT `health` (gpsd.h `SAT_HEALTH_OK`, `SAT_HEALTH_BAD`; 0, unknown, is not sent).
const HEALTH_OK: u8 = 1;
const HEALTH_BAD: u8 = 2;

/// UTC of the epoch's solution, to the millisecond, as every object of the epoch has it.
fn epoch_utc(out: &EpochOutcome, leap_s: i32) -> String {
    solution_time(out).utc_rfc3339(leap_s)
}

/// A report or response with its gpsd line ending (CR LF, as gpsd sends).
pub fn to_line<T: Serialize>(object: &T) -> String {
    let text = serde_json::to_string(object).unwrap_or_else(|e| {
        serde_json::to_string(&error_object(&format!("serialisation failed: {e}"))).unwrap_or_default()
    });
    text + "\r\n"
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Version {
    pub class: &'static str,
    pub release: &'static str,
    pub rev: String,
    pub proto_major: u32,
    pub proto_minor: u32,
}

/// VERSION: our crate version as the release.
pub fn version() -> Version {
    let release = env!("CARGO_PKG_VERSION");
    Version {
        class: "VERSION",
        release,
        rev: format!("coastnav {release}"),
        proto_major: PROTO_MAJOR,
        proto_minor: PROTO_MINOR,
    }
}

/// How the device is attached: gpsd reports the serial settings only for a tty.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Link {
    /// A serial port at this speed (8N1, as we open it).
    Serial { baud: u32 },
    /// A file replayed (gpsd: a plain file is a sensor whose speed is 0).
    File,
    /// A TCP stream (gpsd: a `tcp://` source is no serial sensor).
    Tcp,
}

/// A number gpsd prints with two decimals (`%lld.%02ld`: `cycle`, `mincycle`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Centis(pub u32);

impl Serialize for Centis {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let text = format!("{}.{:02}", self.0 / 100, self.0 % 100);
        serde_json::value::RawValue::from_string(text)
            .map_err(serde::ser::Error::custom)?
            .serialize(s)
    }
}

/// gpsd's cycle of a device whose rate it never changed: 1 s (gpsd.h `dev.cycle`).
pub const CYCLE: Centis = Centis(100);
/// The u-blox driver's minimum cycle, 25 ms (drivers/driver_ubx.c `min_cycle`),
/// printed as gpsd truncates it: 0.02.
pub const MINCYCLE: Centis = Centis(2);

/// The serial attributes of a DEVICE (gpsd_json.c `json_device_dump`).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct SerialLine {
    /// 1: the device speaks its binary protocol (UBX), not NMEA.
    pub native: u8,
    pub bps: u32,
    pub parity: &'static str,
    pub stopbits: u8,
    pub cycle: Centis,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Device {
    pub class: &'static str,
    pub path: String,
    pub driver: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub activated: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub flags: Option<u32>,
    #[serde(flatten)]
    pub serial: Option<SerialLine>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mincycle: Option<Centis>,
}

/// One DEVICE as gpsd 3.22 dumps it (gpsd_json.c `json_device_dump`): `activated`
/// is the time data last came (gpsd's `online`, "odd, using online, not
/// activated, time"), and it and all that follows are there only while data
/// comes; `native`, `bps`, `parity`, `stopbits` and `cycle` only for a tty
/// (`gpsd_serial_isatty` and a speed); `mincycle` for a sensor whose driver can
/// change its rate (u-blox can), which a file is and a TCP source is not;
/// `flags` once the daemon has read packets of the device (gpsd's `observed`),
/// which the DEVICE notice of its first packets does not have yet.
pub fn device(path: &str, link: Link, online: Option<SystemTime>, packets_read: bool) -> Device {
    let seen = online.is_some();
    Device {
        class: "DEVICE",
        path: path.to_string(),
        driver: DRIVER,
        activated: online.map(iso8601),
        flags: (seen && packets_read).then_some(SEEN_GPS),
        serial: match link {
            Link::Serial { baud } if seen => Some(SerialLine {
                native: 1,
                bps: baud,
                parity: "N",
                stopbits: 1,
                cycle: CYCLE,
            }),
            _ => None,
        },
        mincycle: (seen && link != Link::Tcp).then_some(MINCYCLE),
    }
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Devices {
    pub class: &'static str,
    pub devices: Vec<Device>,
}

/// DEVICES with our one source.
pub fn devices(path: &str, link: Link, online: Option<SystemTime>, packets_read: bool) -> Devices {
    Devices {
        class: "DEVICES",
        devices: vec![device(path, link, online, packets_read)],
    }
}

/// A client's WATCH settings (gpsd's `gps_policy_t`); the WATCH response echoes
/// them in gpsd 3.22's order (gpsd_json.c `json_watch_dump`: `enable`, `json`,
/// `nmea`, `raw`, `scaled`, `timing`, `split24`, `pps`, then `device` when set).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Watch {
    pub class: &'static str,
    pub enable: bool,
    pub json: bool,
    pub nmea: bool,
    pub raw: u8,
    pub scaled: bool,
    pub timing: bool,
    pub split24: bool,
    pub pps: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub device: Option<String>,
    /// Our INTEGRITY reports (opt-in). Echoed only when on, so that a stock gpsd
    /// client, whose parser may refuse unknown attributes, never sees it.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub integrity: bool,
}

impl Default for Watch {
    fn default() -> Self {
        Watch {
            class: "WATCH",
            enable: false,
            json: false,
            nmea: false,
            raw: 0,
            scaled: false,
            timing: false,
            split24: false,
            pps: false,
            device: None,
            integrity: false,
        }
    }
}

impl Watch {
    /// The settings after a WATCH request, as gpsd's `json_watch_read`
    /// (libgps/shared_json.c) reads it into the client's policy: `json`, `nmea`
    /// and `raw` (`.nodefault`) keep their value when absent; every other key
    /// takes its default when absent: `enable` true, `scaled`, `timing`,
    /// `split24` and `pps` false, `device` none. So `{"enable":true}` alone
    /// turns no format on, and a WATCH without `enable` enables. Our
    /// `integrity` is kept like `json`, whose reports it extends.
    pub fn apply(&mut self, u: &WatchUpdate) {
        self.enable = u.enable.unwrap_or(true);
        self.json = u.json.unwrap_or(self.json);
        self.nmea = u.nmea.unwrap_or(self.nmea);
        self.raw = u.raw.unwrap_or(self.raw);
        self.scaled = u.scaled.unwrap_or(false);
        self.timing = u.timing.unwrap_or(false);
        self.split24 = u.split24.unwrap_or(false);
        self.pps = u.pps.unwrap_or(false);
        self.device.clone_from(&u.device);
        self.integrity = u.integrity.unwrap_or(self.integrity);
    }

    /// gpsd's `subscribed()`: watching, and all devices or this one.
    pub fn subscribed(&self, path: &str) -> bool {
        self.enable && self.device.as_deref().is_none_or(|d| d == path)
    }

    /// The client wants TPV/SKY/GST objects of the device at `path`.
    pub fn wants_json(&self, path: &str) -> bool {
        self.subscribed(path) && self.json
    }

    /// The client wants NMEA sentences of the device at `path`.
    pub fn wants_nmea(&self, path: &str) -> bool {
        self.subscribed(path) && self.nmea
    }

    /// The client opted in to INTEGRITY objects.
    pub fn wants_integrity(&self, path: &str) -> bool {
        self.wants_json(path) && self.integrity
    }
}

/// The keys a WATCH request set; `None` where absent.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct WatchUpdate {
    pub enable: Option<bool>,
    pub json: Option<bool>,
    pub nmea: Option<bool>,
    pub raw: Option<u8>,
    pub scaled: Option<bool>,
    pub timing: Option<bool>,
    pub split24: Option<bool>,
    pub pps: Option<bool>,
    pub device: Option<String>,
    pub integrity: Option<bool>,
}

/// The keys of a `?DEVICE={...}` request we look at: which device. Its changes
/// (`bps`, `parity`, `stopbits`, `native`, `cycle`, `hexdata`) are checked for
/// their types and otherwise not honoured.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct DeviceConfig {
    pub path: Option<String>,
}

/// One client request.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Request {
    /// `?WATCH={...}`.
    Watch(WatchUpdate),
    /// `?WATCH;`: the settings, unchanged.
    WatchQuery,
    /// `?DEVICE;`.
    DeviceQuery,
    /// `?DEVICE={...}`.
    DeviceConfig(DeviceConfig),
    Poll,
    Devices,
    Version,
}

/// Why a request was refused; its text is the ERROR object's message.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RequestError {
    /// gpsd.c `handle_request`'s catch-all: the rest of the line, trailing
    /// white space stripped.
    #[error("Unrecognized request '{0}'")]
    Unrecognized(String),
    #[error("Invalid {command}: {reason}")]
    Invalid { command: &'static str, reason: String },
}

impl RequestError {
    /// The ERROR object the server sends back.
    pub fn to_object(&self) -> ErrorObject {
        error_object(&self.to_string())
    }
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ErrorObject {
    pub class: &'static str,
    pub message: String,
}

/// gpsd's ERROR object.
pub fn error_object(message: &str) -> ErrorObject {
    ErrorObject {
        class: "ERROR",
        message: message.to_string(),
    }
}

/// gpsd.c `handle_request`'s answer to a WATCH enabling a device it has not.
pub fn no_such_device(path: &str) -> ErrorObject {
    error_object(&format!("No such device as {path}"))
}

/// gpsd.c `handle_request`'s answer to a DEVICE naming a device it cannot open.
pub fn cannot_open(path: &str) -> ErrorObject {
    error_object(&format!("Can't open {path}."))
}

/// The requests of one line, in order, as gpsd.c reads a client's buffer
/// (`handle_gpsd_request`, `handle_request`): nothing unless the line begins
/// with `?`; then, white space skipped between them, `?DEVICES;`, `?WATCH;`,
/// `?WATCH={...}` (the `;` after the object optional), `?DEVICE;`,
/// `?DEVICE={...}`, `?POLL;`, `?VERSION;`. Anything else is unrecognized and
/// ends the line, as does an argument that is no JSON object.
pub fn parse_requests(line: &str) -> Vec<Result<Request, RequestError>> {
    let mut out = Vec::new();
    if !line.starts_with('?') {
        return out;
    }
    let mut rest = line.trim_start();
    while !rest.is_empty() {
        let (request, after) = parse_one(rest);
        out.push(request);
        rest = after.trim_start();
    }
    out
}

/// The first request of `buf` and what follows it.
fn parse_one(buf: &str) -> (Result<Request, RequestError>, &str) {
    let simple = [
        ("?DEVICES;", Request::Devices),
        ("?WATCH;", Request::WatchQuery),
        ("?DEVICE;", Request::DeviceQuery),
        ("?POLL;", Request::Poll),
        ("?VERSION;", Request::Version),
    ];
    for (prefix, request) in simple {
        if let Some(rest) = buf.strip_prefix(prefix) {
            return (Ok(request), rest);
        }
    }
    if let Some(arg) = buf.strip_prefix("?WATCH=") {
        return object_argument(arg, "WATCH", |m| watch_update(m).map(Request::Watch));
    }
    if let Some(arg) = buf.strip_prefix("?DEVICE=") {
        return object_argument(arg, "DEVICE", |m| device_config(m).map(Request::DeviceConfig));
    }
    (Err(RequestError::Unrecognized(buf.trim_end().to_string())), "")
}

/// A JSON object at the start of `arg`, read by `read`; what follows it (one
/// `;` skipped). No object: the error, and nothing follows (gpsd.c: `end` is
/// NULL, the buffer is consumed).
fn object_argument<'a>(
    arg: &'a str,
    command: &'static str,
    read: impl Fn(&Map<String, Value>) -> Result<Request, String>,
) -> (Result<Request, RequestError>, &'a str) {
    let invalid = |reason: String| RequestError::Invalid { command, reason };
    let mut objects = serde_json::Deserializer::from_str(arg).into_iter::<Map<String, Value>>();
    match objects.next() {
        Some(Ok(map)) => {
            let rest = &arg[objects.byte_offset()..];
            (read(&map).map_err(invalid), rest.strip_prefix(';').unwrap_or(rest))
        }
        Some(Err(e)) => (Err(invalid(e.to_string())), ""),
        None => (Err(invalid("no JSON object".into())), ""),
    }
}

/// An optional boolean key.
fn flag(map: &Map<String, Value>, key: &str) -> Result<Option<bool>, String> {
    match map.get(key) {
        None => Ok(None),
        Some(Value::Bool(b)) => Ok(Some(*b)),
        Some(_) => Err(format!("'{key}' must be true or false")),
    }
}

/// An optional string key.
fn text(map: &Map<String, Value>, key: &str) -> Result<Option<String>, String> {
    match map.get(key) {
        None => Ok(None),
        Some(Value::String(s)) => Ok(Some(s.clone())),
        Some(_) => Err(format!("'{key}' must be a string")),
    }
}

/// The keys of a WATCH argument; unknown keys are ignored, as gpsd 3.22 does
/// (shared_json.c: `{"", t_ignore}`, "for cross-version compatibility").
fn watch_update(map: &Map<String, Value>) -> Result<WatchUpdate, String> {
    // gpsd's raw is 0, 1 or 2; clients also send true/false
    let raw = match map.get("raw") {
        None => None,
        Some(Value::Bool(b)) => Some(u8::from(*b)),
        Some(Value::Number(n)) if n.as_u64().is_some_and(|r| r <= 2) => n.as_u64().map(|r| r as u8),
        Some(_) => return Err("'raw' must be 0, 1 or 2".into()),
    };
    Ok(WatchUpdate {
        enable: flag(map, "enable")?,
        json: flag(map, "json")?,
        nmea: flag(map, "nmea")?,
        raw,
        scaled: flag(map, "scaled")?,
        timing: flag(map, "timing")?,
        split24: flag(map, "split24")?,
        pps: flag(map, "pps")?,
        device: text(map, "device")?,
        integrity: flag(map, "integrity")?,
    })
}

/// The keys of a DEVICE argument (gpsd's `json_device_read`).
fn device_config(map: &Map<String, Value>) -> Result<DeviceConfig, String> {
    for key in ["bps", "stopbits", "native"] {
        if map.get(key).is_some_and(|v| !v.is_u64()) {
            return Err(format!("'{key}' must be an integer"));
        }
    }
    if map.get("cycle").is_some_and(|v| !v.is_number()) {
        return Err("'cycle' must be a number".into());
    }
    text(map, "parity")?;
    text(map, "hexdata")?;
    Ok(DeviceConfig {
        path: text(map, "path")?,
    })
}

/// TPV: time, position, velocity and their 95% accuracies.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Tpv {
    pub class: &'static str,
    pub device: String,
    pub mode: u8,
    /// Absent before the receiver knows the time (gpsd: `fix.time` 0).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub time: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub leapseconds: Option<i32>,
    /// 95% error of `time`, s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ept: Option<f64>,
    #[serde(flatten)]
    pub position: Option<TpvPosition>,
    #[serde(flatten)]
    pub velocity: Option<TpvVelocity>,
}

/// TPV's velocity fields (m/s, degrees) and their 95% accuracies.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct TpvVelocity {
    pub track: f64,
    pub speed: f64,
    pub climb: f64,
    #[serde(rename = "velN")]
    pub vel_n: f64,
    #[serde(rename = "velE")]
    pub vel_e: f64,
    #[serde(rename = "velD")]
    pub vel_d: f64,
    pub eps: f64,
    pub epd: f64,
    pub epc: f64,
    pub ecefvx: f64,
    pub ecefvy: f64,
    pub ecefvz: f64,
    /// 95% sphere of the ECEF velocity, m/s (as `ecefpAcc` is of the position).
    #[serde(rename = "ecefvAcc")]
    pub ecef_v_acc: f64,
}

fn tpv_velocity(v: &VelocityFix) -> TpvVelocity {
    // the ellipse of a velocity covariance: its "_m" figures are m/s here
    let e = ErrorEllipse::from_cov_enu(&v.cov_enu);
    let mps = |x: f64| round(x, 4);
    let radius_95 = CIRCLE_95 * e.horizontal_sigma_m();
    let speed = v.speed_mps();
    let epd = if radius_95 < speed {
        (radius_95 / speed).asin().to_degrees()
    } else {
        180.0
    };
    TpvVelocity {
        track: round(v.track_deg(), 4).rem_euclid(360.0),
        speed: mps(speed),
        climb: mps(v.climb_mps()),
        vel_n: mps(v.enu_mps.y),
        vel_e: mps(v.enu_mps.x),
        vel_d: mps(-v.enu_mps.z),
        eps: mps(radius_95),
        epd: round(epd, 2),
        epc: mps(NORMAL_95 * e.sigma_up_m),
        ecefvx: mps(v.ecef_mps.x),
        ecefvy: mps(v.ecef_mps.y),
        ecefvz: mps(v.ecef_mps.z),
        ecef_v_acc: mps(SPHERE_95 * e.spherical_sigma_m()),
    }
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct TpvPosition {
    pub lat: f64,
    pub lon: f64,
    #[serde(rename = "altHAE")]
    pub alt_hae: f64,
    #[serde(rename = "altMSL", skip_serializing_if = "Option::is_none")]
    pub alt_msl: Option<f64>,
    /// Deprecated in gpsd, still sent by 3.22: altMSL.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub alt: Option<f64>,
    pub ecefx: f64,
    pub ecefy: f64,
    pub ecefz: f64,
    #[serde(rename = "ecefpAcc")]
    pub ecef_p_acc: f64,
    pub epx: f64,
    pub epy: f64,
    pub epv: f64,
    pub eph: f64,
    pub sep: f64,
    #[serde(rename = "geoidSep", skip_serializing_if = "Option::is_none")]
    pub geoid_sep: Option<f64>,
}

pub fn tpv(out: &EpochOutcome, leap_s: i32, device: &str) -> Tpv {
    let position = out.fix.as_ref().ok().map(|f| {
        let lla = Lla::from_ecef(&f.ecef_m);
        let e = ErrorEllipse::from_cov_enu(&f.cov_enu);
        let acc = |x: f64| round(x, 3);
        let sep = acc(SPHERE_95 * e.spherical_sigma_m());
        let geoid_m = geoid::geoid_height_at(&lla);
        let alt_msl = geoid_m.map(|n| round(lla.height_m - n, 4));
        TpvPosition {
            lat: round(lla.lat_deg(), 9),
            lon: round(lla.lon_deg(), 9),
            alt_hae: round(lla.height_m, 4),
            alt_msl,
            alt: alt_msl,
            geoid_sep: geoid_m.map(|n| round(n, 3)),
            ecefx: round(f.ecef_m.x, 4),
            ecefy: round(f.ecef_m.y, 4),
            ecefz: round(f.ecef_m.z, 4),
            ecef_p_acc: sep,
            epx: acc(NORMAL_95 * e.sigma_east_m),
            epy: acc(NORMAL_95 * e.sigma_north_m),
            epv: acc(NORMAL_95 * e.sigma_up_m),
            eph: acc(CIRCLE_95 * e.horizontal_sigma_m()),
            sep,
        }
    });
    Tpv {
        class: "TPV",
        device: device.to_string(),
        mode: if position.is_some() { MODE_3D } else { MODE_NO_FIX },
        time: Some(epoch_utc(out, leap_s)),
        leapseconds: Some(leap_s),
        ept: clock_bias_m(out).map(|(_, sigma_m)| round(NORMAL_95 * sigma_m / C_MPS, 10)),
        // a velocity belongs to a fix; the engine never gives one without
        velocity: position.as_ref().and(out.velocity.as_ref().ok()).map(tpv_velocity),
        position,
    }
}

/// SKY: the satellites tracked and the DOPs.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Sky {
    pub class: &'static str,
    pub device: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub time: Option<String>,
    #[serde(rename = "nSat")]
    pub n_sat: usize,
    #[serde(rename = "uSat")]
    pub u_sat: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gdop: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hdop: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pdop: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tdop: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vdop: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub xdop: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ydop: Option<f64>,
    pub satellites: Vec<Sat>,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Sat {
    #[serde(rename = "PRN")]
    pub prn: u16,
    pub gnssid: u8,
    pub svid: u8,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub el: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub az: Option<f64>,
    pub ss: f64,
    pub used: bool,
    /// Post-fit pseudorange residual, m.
    #[serde(rename = "prRes", skip_serializing_if = "Option::is_none")]
    pub pr_res: Option<f64>,
    /// 1 healthy, 2 unhealthy (the ephemeris health); absent when unknown.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub health: Option<u8>,
}

/// gpsd's satellite health from why a satellite was or was not used: known
/// only where an ephemeris was selected (everything after that check), or
/// refused as unhealthy; unknown without an ephemeris in its fit interval or
/// with a pseudorange refused before the ephemeris was looked at.
fn health(unused: Option<Unused>) -> Option<u8> {
    match unused {
        Some(Unused::Ephemeris(EphemerisIssue::Unhealthy)) => Some(HEALTH_BAD),
        Some(Unused::Ephemeris(_) | Unused::InvalidPseudorange | Unused::NotEnabled) => None,
        None | Some(Unused::BelowMask | Unused::NoSolution | Unused::Excluded | Unused::SignalBiasUnknown) => {
            Some(HEALTH_OK)
        }
    }
}

fn sat(s: &SatReport) -> Sat {
    let (prn, gnssid, svid) = gpsd_ids(s.sat);
    Sat {
        prn,
        gnssid,
        svid,
        el: s.el_rad.map(|e| round(e.to_degrees(), 2)),
        az: s.az_rad.map(|a| round(a.to_degrees().rem_euclid(360.0), 2)),
        ss: round(s.cno_dbhz, 1),
        used: s.unused.is_none(),
        pr_res: s.residual_m.map(|r| round(r, 3)),
        health: health(s.unused),
    }
}

pub fn sky(out: &EpochOutcome, leap_s: i32, device: &str) -> Sky {
    let dop = out.fix.as_ref().ok().map(|f| f.dop);
    let d = |pick: fn(&coastnav_core::nav::wls::Dop) -> f64| dop.as_ref().map(|x| round(pick(x), 3));
    let satellites: Vec<Sat> = out.sats.iter().map(sat).collect();
    Sky {
        class: "SKY",
        device: device.to_string(),
        time: Some(epoch_utc(out, leap_s)),
        n_sat: satellites.len(),
        u_sat: satellites.iter().filter(|s| s.used).count(),
        gdop: d(|x| x.gdop),
        hdop: d(|x| x.hdop),
        pdop: d(|x| x.pdop),
        tdop: d(|x| x.tdop),
        vdop: d(|x| x.vdop),
        xdop: d(|x| x.xdop),
        ydop: d(|x| x.ydop),
        satellites,
    }
}

/// TPV of an epoch without a time: gpsd's `json_tpv_dump` with `mode` 1 and
/// `fix.time` 0 writes class, device and mode only (no `leapseconds` either:
/// not known yet).
pub fn untimed_tpv(device: &str) -> Tpv {
    Tpv {
        class: "TPV",
        device: device.to_string(),
        mode: MODE_NO_FIX,
        time: None,
        leapseconds: None,
        ept: None,
        position: None,
        velocity: None,
    }
}

/// SKY of an epoch without a time: the satellites tracked, none used, no DOPs,
/// no time (gpsd's `json_sky_dump` with `skyview_time` 0).
pub fn untimed_sky(epoch: &UntimedEpoch, device: &str) -> Sky {
    let satellites: Vec<Sat> = epoch
        .sats
        .iter()
        .map(|s| (s, gpsd_ids(s.sat)))
        .map(|(s, (prn, gnssid, svid))| Sat {
            prn,
            gnssid,
            svid,
            el: None,
            az: None,
            ss: round(s.cno_dbhz, 1),
            used: false,
            pr_res: None,
            health: None,
        })
        .collect();
    Sky {
        class: "SKY",
        device: device.to_string(),
        time: None,
        n_sat: satellites.len(),
        u_sat: 0,
        gdop: None,
        hdop: None,
        pdop: None,
        tdop: None,
        vdop: None,
        xdop: None,
        ydop: None,
        satellites,
    }
}

/// GST: 1-sigma errors as NMEA GST has them (`nmea::gst` computes the same).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Gst {
    pub class: &'static str,
    pub device: String,
    pub time: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rms: Option<f64>,
    pub major: f64,
    pub minor: f64,
    pub orient: f64,
    pub lat: f64,
    pub lon: f64,
    pub alt: f64,
}

/// GST of a fix; `None` without one.
pub fn gst(out: &EpochOutcome, leap_s: i32, device: &str) -> Option<Gst> {
    let f = out.fix.as_ref().ok()?;
    let e = ErrorEllipse::from_cov_enu(&f.cov_enu);
    let m = |x: f64| round(x, 3);
    Some(Gst {
        class: "GST",
        device: device.to_string(),
        time: epoch_utc(out, leap_s),
        rms: residual_rms_m(out).map(m),
        major: m(e.semi_major_m),
        minor: m(e.semi_minor_m),
        orient: round(e.orient_deg, 1),
        lat: m(e.sigma_north_m),
        lon: m(e.sigma_east_m),
        alt: m(e.sigma_up_m),
    })
}

/// INTEGRITY (ours, not gpsd's): RAIM of the epoch, for clients that opted in.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct IntegrityReport {
    pub class: &'static str,
    pub device: String,
    pub time: String,
    pub available: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub method: Option<Text>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hpl: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vpl: Option<f64>,
    /// The alert-limit profile `available` is judged for; no `val` when horizontal only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub profile: Option<Text>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hal: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub val: Option<f64>,
    pub fault_detected: bool,
    /// The row most likely at fault with a detection: a PRN, or "clock".
    #[serde(skip_serializing_if = "Option::is_none")]
    pub suspect: Option<RowId>,
    /// Excluded at this epoch and held out since: PRNs and/or "clock".
    pub excluded: Vec<RowId>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<Text>,
}

/// The INTEGRITY object: the native line's integrity, in gpsd's short names.
pub fn integrity(out: &EpochOutcome, leap_s: i32, device: &str) -> IntegrityReport {
    let i = integrity_out(&out.integrity, &out.excluded, &out.held_out);
    IntegrityReport {
        class: "INTEGRITY",
        device: device.to_string(),
        time: epoch_utc(out, leap_s),
        available: i.available,
        method: i.method,
        hpl: i.hpl_m,
        vpl: i.vpl_m,
        profile: i.profile,
        hal: i.hal_m,
        val: i.val_m,
        fault_detected: out.fault_detected(),
        suspect: i.suspect,
        excluded: i.excluded,
        reason: i.reason,
    }
}

/// POLL: the latest TPV, GST and SKY of the devices the client watches.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Poll {
    pub class: &'static str,
    pub time: String,
    pub active: usize,
    pub tpv: Vec<Tpv>,
    pub gst: Vec<Gst>,
    pub sky: Vec<Sky>,
}

/// The POLL response at `now` (gpsd.c `handle_request`): `active` counts the
/// devices the client is subscribed to that have reported, and only theirs are
/// in the arrays; so before a WATCH, or before the first epoch, `active` is 0
/// and the arrays are empty.
pub fn poll(latest: Option<(&Tpv, Option<&Gst>, &Sky)>, now: SystemTime) -> Poll {
    Poll {
        class: "POLL",
        time: iso8601(now),
        active: usize::from(latest.is_some()),
        tpv: latest.map(|l| l.0.clone()).into_iter().collect(),
        gst: latest.and_then(|l| l.1.cloned()).into_iter().collect(),
        sky: latest.map(|l| l.2.clone()).into_iter().collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PATH: &str = "serial:/dev/ttyACM0";

    fn watch(line: &str) -> WatchUpdate {
        match parse_requests(line).as_slice() {
            [Ok(Request::Watch(u))] => u.clone(),
            other => panic!("{line}: {other:?}"),
        }
    }

    /// gpsd 3.22's json_watch_read: `enable` defaults to true, `json`/`nmea`/`raw`
    /// are kept, the other flags reset when absent.
    #[test]
    fn watch_keys_as_gpsd_reads_them() {
        let mut w = Watch::default();
        w.apply(&watch("?WATCH={\"enable\":true}"));
        assert!(w.enable && !w.wants_json(PATH) && !w.wants_nmea(PATH), "{w:?}");
        // gpsmon's request: enabled, raw 2, no JSON
        w.apply(&watch("?WATCH={\"raw\":2,\"pps\":true}"));
        assert_eq!(
            to_line(&w),
            "{\"class\":\"WATCH\",\"enable\":true,\"json\":false,\"nmea\":false,\"raw\":2,\
             \"scaled\":false,\"timing\":false,\"split24\":false,\"pps\":true}\r\n"
        );
        w.apply(&watch("?WATCH={\"json\":true,\"integrity\":true,\"timing\":true}"));
        assert!(w.wants_json(PATH) && w.wants_integrity(PATH) && w.timing && !w.pps && w.raw == 2);
        w.apply(&watch("?WATCH={\"enable\":false}"));
        assert!(!w.wants_json(PATH) && !w.wants_integrity(PATH) && w.json && !w.timing);
        // another device's watcher gets nothing of ours
        w.apply(&watch("?WATCH={\"device\":\"/dev/ttyUSB9\"}"));
        assert!(w.enable && !w.wants_json(PATH) && w.wants_json("/dev/ttyUSB9"));
        w.apply(&watch(&format!("?WATCH={{\"device\":\"{PATH}\"}}")));
        assert!(w.wants_json(PATH));
    }

    #[test]
    fn device_lines_as_gpsd_dumps_them() {
        let t = SystemTime::UNIX_EPOCH + std::time::Duration::from_millis(1_700_000_000_250);
        assert_eq!(
            to_line(&device(PATH, Link::Serial { baud: 115_200 }, Some(t), true)),
            "{\"class\":\"DEVICE\",\"path\":\"serial:/dev/ttyACM0\",\"driver\":\"u-blox\",\
             \"activated\":\"2023-11-14T22:13:20.250Z\",\"flags\":1,\"native\":1,\"bps\":115200,\
             \"parity\":\"N\",\"stopbits\":1,\"cycle\":1.00,\"mincycle\":0.02}\r\n"
        );
        assert_eq!(
            to_line(&device("replay:x.ubx", Link::File, Some(t), true)),
            "{\"class\":\"DEVICE\",\"path\":\"replay:x.ubx\",\"driver\":\"u-blox\",\
             \"activated\":\"2023-11-14T22:13:20.250Z\",\"flags\":1,\"mincycle\":0.02}\r\n"
        );
        assert_eq!(
            to_line(&device("tcp:h:1", Link::Tcp, Some(t), true)),
            "{\"class\":\"DEVICE\",\"path\":\"tcp:h:1\",\"driver\":\"u-blox\",\
             \"activated\":\"2023-11-14T22:13:20.250Z\",\"flags\":1}\r\n"
        );
        // up, no packet read yet (gpsd's notice of the first packets): no flags
        assert_eq!(
            to_line(&device("tcp:h:1", Link::Tcp, Some(t), false)),
            "{\"class\":\"DEVICE\",\"path\":\"tcp:h:1\",\"driver\":\"u-blox\",\
             \"activated\":\"2023-11-14T22:13:20.250Z\"}\r\n"
        );
        // no data yet: path and driver only
        assert_eq!(
            to_line(&device(PATH, Link::Serial { baud: 9600 }, None, false)),
            "{\"class\":\"DEVICE\",\"path\":\"serial:/dev/ttyACM0\",\"driver\":\"u-blox\"}\r\n"
        );
    }

    #[test]
    fn untimed_epoch_objects() {
        let mut e = UntimedEpoch::default();
        e.sats.push(coastnav_core::obs::SatSeen {
            sat: SatId::gps(7),
            cno_dbhz: 31.0,
        });
        assert_eq!(
            to_line(&untimed_tpv(PATH)),
            "{\"class\":\"TPV\",\"device\":\"serial:/dev/ttyACM0\",\"mode\":1}\r\n"
        );
        assert_eq!(
            to_line(&untimed_sky(&e, PATH)),
            "{\"class\":\"SKY\",\"device\":\"serial:/dev/ttyACM0\",\"nSat\":1,\"uSat\":0,\
             \"satellites\":[{\"PRN\":7,\"gnssid\":0,\"svid\":7,\"ss\":31.0,\"used\":false}]}\r\n"
        );
    }
}
