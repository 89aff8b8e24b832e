//! The native output: one JSON object per epoch (schema in README.md, stable:
//! fields are added, never renamed). Numbers are rounded to fixed precision so
//! output is identical on every platform and diffs stay readable.
//!
//! These types are the one definition of the line, written by the replay and
//! the daemon and read back (`serde_json::from_str::<Line>`) by `report`,
//! `watch` and the tests. Text fields are `Cow<'static, str>`: the writer
//! borrows its constants, a reader owns what it parsed.

mod number;

use std::borrow::Cow;

use serde::{Deserialize, Serialize};

use crate::engine::{EpochOutcome, SatReport};
use crate::gnss::constants::C_MPS;
use crate::gnss::geodesy::Lla;
use crate::gnss::geoid;
use crate::gnss::sat_id::{Gnss, SatId};
use crate::gnss::time::GpsTime;
use crate::integrity::profile::AlertLimits;
use crate::integrity::raim::{Integrity, Suspect};
use crate::nav::velocity::VelocityFix;
use crate::nav::wls::Dop;
use crate::obs::ReceiverFix;

/// Text that the writer borrows and a reader owns.
pub type Text = Cow<'static, str>;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Line {
    pub time: Time,
    /// "3d" or "none".
    pub fix: Text,
    /// "clock-aided" or "snapshot".
    pub mode: Text,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    #[serde(flatten)]
    pub position: Option<Position>,
    /// The receiver clock: the fix's, or the filter's (also while coasting).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub clock: Option<Clock>,
    /// Velocity from the Dopplers, when the epoch has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity: Option<Velocity>,
    pub sats_used: usize,
    pub integrity: IntegrityFlags,
    /// Snapshot RAIM of the same epoch, beside the clock-aided one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub integrity_snapshot: Option<IntegrityFlags>,
    pub sats: Vec<Sat>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub receiver_fix: Option<ReceiverFix>,
}

impl Line {
    /// The position, when the epoch has a fix.
    pub fn fixed(&self) -> Option<&Position> {
        self.position.as_ref().filter(|_| self.fix == "3d")
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Time {
    /// The receiver's time tag of the measurements (GPS week, time of week, UTC).
    pub week: u32,
    pub tow_s: f64,
    pub utc: String,
    /// UTC of the solution (the tag less the solved clock bias), as gpsd's TPV
    /// has it; absent without a clock (and in lines written before it was added).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solution_utc: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Position {
    pub ecef_m: [f64; 3],
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub height_m: f64,
    /// Height above mean sea level (the EGM96 geoid); absent in lines written
    /// before it was added.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height_msl_m: Option<f64>,
    pub sigma_enu_m: [f64; 3],
    pub dop: Dop,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Clock {
    pub bias_m: f64,
    pub bias_s: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bias_sigma_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub drift_mps: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub drift_s_per_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub drift_sigma_mps: Option<f64>,
    /// The filter's prediction before this epoch's update.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub predicted_bias_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub predicted_sigma_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub jump_ms: Option<i64>,
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub anomaly: bool,
}

/// The receiver's velocity and clock drift from the epoch's Dopplers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Velocity {
    /// East, north, up, m/s.
    pub enu_mps: [f64; 3],
    pub sigma_enu_mps: [f64; 3],
    /// Horizontal speed, m/s.
    pub speed_mps: f64,
    /// Direction of motion, degrees clockwise from true north, 0..360.
    pub track_deg: f64,
    /// Vertical speed, m/s, positive up.
    pub climb_mps: f64,
    /// Receiver clock drift seen by the Dopplers, m/s (c times s/s), and its sigma.
    pub clock_drift_mps: f64,
    pub clock_drift_sigma_mps: f64,
    pub dopplers_used: usize,
    /// Redundancy, counting the filter's predicted drift when it was a row.
    pub dof: usize,
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub clock_aided: bool,
    /// The Doppler the residual test left out.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub excluded: Option<SatId>,
}

fn velocity(v: &VelocityFix) -> Velocity {
    let mps = |x: f64| round(x, 4);
    let sd = v.sigma_enu_mps();
    Velocity {
        enu_mps: [mps(v.enu_mps.x), mps(v.enu_mps.y), mps(v.enu_mps.z)],
        sigma_enu_mps: [mps(sd.x), mps(sd.y), mps(sd.z)],
        speed_mps: mps(v.speed_mps()),
        track_deg: round(v.track_deg(), 2).rem_euclid(360.0),
        climb_mps: mps(v.climb_mps()),
        clock_drift_mps: mps(v.clock_drift_mps),
        clock_drift_sigma_mps: mps(v.clock_drift_sigma_mps()),
        dopplers_used: v.used.len(),
        dof: v.dof,
        clock_aided: v.clock_aided,
        excluded: v.excluded,
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sat {
    /// Absent in lines written before other systems were read: GPS.
    #[serde(default = "gps")]
    pub gnss: Gnss,
    pub prn: u8,
    pub el_deg: Option<f64>,
    pub az_deg: Option<f64>,
    pub cno_dbhz: f64,
    pub residual_m: Option<f64>,
    pub used: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<Text>,
    /// The signal or iono-free pair measured with (`"L1CA"`, `"L1CA+L2P"`,
    /// `"E1+E5b"`): written in dual-frequency mode only; absent in older lines.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub signal: Option<Text>,
}

fn gps() -> Gnss {
    Gnss::Gps
}

pub fn round(x: f64, decimals: i32) -> f64 {
    let k = 10f64.powi(decimals);
    (x * k).round() / k
}

fn sat(s: &SatReport) -> Sat {
    Sat {
        gnss: s.sat.gnss(),
        prn: s.sat.prn(),
        el_deg: s.el_rad.map(|e| round(e.to_degrees(), 2)),
        az_deg: s.az_rad.map(|a| round(a.to_degrees(), 2)),
        cno_dbhz: round(s.cno_dbhz, 1),
        residual_m: s.residual_m.map(|r| round(r, 3)),
        used: s.unused.is_none(),
        reason: s.unused.map(|u| Text::Borrowed(u.as_str())),
        signal: s.signal.map(Text::Borrowed),
    }
}

/// Build the line of one epoch. `leap_s` is GPS - UTC for the `utc` field.
pub fn line(out: &EpochOutcome, leap_s: i32, receiver_fix: Option<&ReceiverFix>) -> Line {
    let position = out.fix.as_ref().ok().map(|f| {
        let lla = Lla::from_ecef(&f.ecef_m);
        let sd = |i: usize| round(f.cov_enu[(i, i)].max(0.0).sqrt(), 3);
        let d = |x: f64| round(x, 3);
        Position {
            ecef_m: [round(f.ecef_m.x, 4), round(f.ecef_m.y, 4), round(f.ecef_m.z, 4)],
            lat_deg: round(lla.lat_deg(), 9),
            lon_deg: round(lla.lon_deg(), 9),
            height_m: round(lla.height_m, 4),
            height_msl_m: geoid::height_msl_m(&lla).map(|h| round(h, 4)),
            sigma_enu_m: [sd(0), sd(1), sd(2)],
            dop: Dop {
                gdop: d(f.dop.gdop),
                pdop: d(f.dop.pdop),
                hdop: d(f.dop.hdop),
                vdop: d(f.dop.vdop),
                tdop: d(f.dop.tdop),
                xdop: d(f.dop.xdop),
                ydop: d(f.dop.ydop),
            },
        }
    });
    Line {
        time: Time {
            week: out.time.week,
            tow_s: round(out.time.tow_s, 4),
            utc: out.time.utc_rfc3339(leap_s),
            solution_utc: clock_bias_m(out).map(|_| solution_time(out).utc_rfc3339(leap_s)),
        },
        fix: Text::Borrowed(if position.is_some() { "3d" } else { "none" }),
        mode: Text::Borrowed(out.mode.as_str()),
        clock: clock(out),
        velocity: out.velocity.as_ref().ok().map(velocity),
        reason: out.fix.as_ref().err().map(|e| e.to_string()),
        sats_used: out.sats.iter().filter(|s| s.unused.is_none()).count(),
        integrity: integrity(&out.integrity, &out.excluded, &out.held_out),
        integrity_snapshot: out
            .integrity_snapshot
            .as_ref()
            .map(|side| integrity(&side.integrity, &side.excluded, &[])),
        sats: out.sats.iter().map(sat).collect(),
        position,
        receiver_fix: receiver_fix.copied(),
    }
}

/// A row of the integrity test: a satellite (`"G05"`; a bare GPS PRN number in
/// lines written before other systems were read) or the filter's predicted clock
/// (the JSON string "clock").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum RowId {
    Satellite(SatId),
    Clock(ClockTag),
}

/// The string "clock", and nothing else.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ClockTag {
    Clock,
}

impl From<&Suspect> for RowId {
    fn from(s: &Suspect) -> Self {
        match s {
            Suspect::Satellite(sat) => RowId::Satellite(*sat),
            Suspect::Clock => RowId::Clock(ClockTag::Clock),
        }
    }
}

impl std::fmt::Display for RowId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RowId::Satellite(sat) => write!(f, "{sat}"),
            RowId::Clock(_) => f.write_str("clock"),
        }
    }
}

/// RAIM of the epoch; `available: false` with the reason when nothing can be said.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct IntegrityFlags {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub method: Option<Text>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rows: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dof: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub statistic: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub threshold: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fault_detected: Option<bool>,
    /// The row most likely at fault.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub suspect: Option<RowId>,
    /// Rows excluded (this epoch, and satellites held out since).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub excluded: Vec<RowId>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hpl_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vpl_m: Option<f64>,
    /// Protection-level method: "mhss" or "wraim".
    #[serde(skip_serializing_if = "Option::is_none")]
    pub protection: Option<Text>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub emt_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sigma_acc_up_m: Option<f64>,
    /// The alert-limit profile `available` is judged for ("npa", "lpv-200", ...),
    /// and its limits; no `val_m` for a horizontal-only profile.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub profile: Option<Text>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hal_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub val_m: Option<f64>,
    pub available: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<Text>,
}

/// `reason` of an epoch whose test failed and no exclusion passed.
pub const FAULT_REASON: &str = "fault detected and not excluded";
/// `reason` of an epoch whose levels exceed the profile's limits.
pub const ABOVE_LIMIT_REASON: &str = "protection level above alert limit";

impl IntegrityFlags {
    /// The same epoch judged against other limits (the protection levels, the
    /// test and the exclusions do not depend on them): `available`, `profile`,
    /// `hal_m`, `val_m` and `reason` as the engine would have written them.
    /// Epochs without levels are returned as they are.
    pub fn judged(&self, limits: &AlertLimits) -> IntegrityFlags {
        let (Some(hpl_m), Some(vpl_m)) = (self.hpl_m, self.vpl_m) else {
            return self.clone();
        };
        // the writer always gives the reason; a line without one (hand-made) by its flag
        let fault = !self.available
            && match self.reason.as_deref() {
                Some(why) => why == FAULT_REASON,
                None => self.fault_detected == Some(true),
            };
        let available = !fault && limits.admit(hpl_m, vpl_m, self.emt_m, self.sigma_acc_up_m);
        IntegrityFlags {
            profile: Some(Text::Borrowed(limits.profile.as_str())),
            hal_m: Some(limits.hal_m),
            val_m: limits.val_m,
            available,
            reason: (!available).then_some(Text::Borrowed(if fault { FAULT_REASON } else { ABOVE_LIMIT_REASON })),
            ..self.clone()
        }
    }
}

pub fn integrity(i: &Integrity, excluded: &[Suspect], held_out: &[SatId]) -> IntegrityFlags {
    let mut rows: Vec<RowId> = excluded.iter().map(RowId::from).collect();
    let held = held_out.iter().filter(|p| !excluded.contains(&Suspect::Satellite(**p)));
    rows.extend(held.map(|p| RowId::Satellite(*p)));
    match i {
        Integrity::Unavailable(why) => IntegrityFlags {
            method: None,
            rows: None,
            dof: None,
            statistic: None,
            threshold: None,
            fault_detected: None,
            suspect: None,
            excluded: rows,
            hpl_m: None,
            vpl_m: None,
            protection: None,
            emt_m: None,
            sigma_acc_up_m: None,
            profile: None,
            hal_m: None,
            val_m: None,
            available: false,
            reason: Some(Text::Borrowed(why)),
        },
        Integrity::Available(r) => IntegrityFlags {
            method: Some(Text::Borrowed(if r.clock_aided {
                "clock-aided RAIM"
            } else {
                "snapshot RAIM"
            })),
            rows: Some(r.rows),
            dof: Some(r.dof),
            statistic: Some(round(r.statistic, 3)),
            threshold: Some(round(r.threshold, 3)),
            // detected at this epoch, before any exclusion
            fault_detected: Some(r.fault_detected || !excluded.is_empty()),
            suspect: r.suspect.as_ref().map(RowId::from),
            excluded: rows,
            hpl_m: Some(round(r.hpl_m, 2)),
            vpl_m: Some(round(r.vpl_m, 2)),
            protection: Some(Text::Borrowed(r.protection.as_str())),
            emt_m: r.emt_m.map(|v| round(v, 2)),
            sigma_acc_up_m: r.sigma_acc_up_m.map(|v| round(v, 3)),
            profile: Some(Text::Borrowed(r.limits.profile.as_str())),
            hal_m: Some(r.limits.hal_m),
            val_m: r.limits.val_m,
            available: r.available(),
            reason: (!r.available()).then_some(Text::Borrowed(if r.fault_detected {
                FAULT_REASON
            } else {
                ABOVE_LIMIT_REASON
            })),
        },
    }
}

/// The epoch's receiver clock bias and its 1-sigma, m: the filter's (also
/// while coasting without a fix), else the fix's.
pub fn clock_bias_m(out: &EpochOutcome) -> Option<(f64, f64)> {
    match (&out.clock, &out.fix) {
        (Some(c), _) => Some((c.state.bias_m, c.state.bias_sigma_m)),
        (None, Ok(f)) => Some((f.clock_bias_m, f.cov[(3, 3)].max(0.0).sqrt())),
        (None, Err(_)) => None,
    }
}

/// The GPS time of the epoch's solution: the receiver's time tag less the
/// solved clock bias (a receiver clock ahead by dt tags the instant t as
/// t + dt). The tag itself when no clock was solved or the bias is not finite.
pub fn solution_time(out: &EpochOutcome) -> GpsTime {
    match clock_bias_m(out) {
        Some((bias_m, _)) if bias_m.is_finite() => out.time.add_s(-bias_m / C_MPS),
        _ => out.time,
    }
}

fn clock(out: &EpochOutcome) -> Option<Clock> {
    let s_of = |m: f64| round(m / C_MPS, 13);
    match (&out.clock, &out.fix) {
        (Some(c), _) => {
            let st = &c.state;
            Some(Clock {
                bias_m: round(st.bias_m, 4),
                bias_s: s_of(st.bias_m),
                bias_sigma_m: Some(round(st.bias_sigma_m, 4)),
                drift_mps: Some(round(st.drift_mps, 5)),
                drift_s_per_s: Some(round(st.drift_mps / C_MPS, 16)),
                drift_sigma_mps: Some(round(st.drift_sigma_mps, 5)),
                predicted_bias_m: Some(round(st.predicted_bias_m, 4)),
                predicted_sigma_m: Some(round(st.predicted_sigma_m, 4)),
                jump_ms: c.jump_ms,
                anomaly: c.anomaly,
            })
        }
        (None, Ok(f)) => Some(Clock {
            bias_m: round(f.clock_bias_m, 4),
            bias_s: s_of(f.clock_bias_m),
            bias_sigma_m: Some(round(f.cov[(3, 3)].max(0.0).sqrt(), 4)),
            drift_mps: None,
            drift_s_per_s: None,
            drift_sigma_mps: None,
            predicted_bias_m: None,
            predicted_sigma_m: None,
            jump_ms: None,
            anomaly: false,
        }),
        (None, Err(_)) => None,
    }
}

/// Room for one line: ZIMM's are 1.7 kB, a 32-satellite sky's about 4 kB.
pub const LINE_CAPACITY: usize = 4096;

/// Append the JSON text of one epoch and its `\n` to `buf`: the writers' path
/// (the replay's reused buffer, the daemon's line), with no intermediate text.
pub fn write_line(buf: &mut Vec<u8>, out: &EpochOutcome, leap_s: i32, receiver_fix: Option<&ReceiverFix>) {
    let start = buf.len();
    let mut ser = serde_json::Serializer::with_formatter(&mut *buf, number::LineFormatter);
    if let Err(e) = line(out, leap_s, receiver_fix).serialize(&mut ser) {
        // only a serializer error can get here (writing to a Vec does not fail)
        buf.truncate(start);
        buf.extend_from_slice(format!("{{\"error\":\"{e}\"}}").as_bytes());
    }
    buf.push(b'\n');
}

/// The JSON text of one epoch and its `\n`, in a buffer sized once (the daemon's line).
pub fn to_line_string(out: &EpochOutcome, leap_s: i32, receiver_fix: Option<&ReceiverFix>) -> String {
    let mut buf = Vec::with_capacity(LINE_CAPACITY);
    write_line(&mut buf, out, leap_s, receiver_fix);
    // serde_json writes UTF-8 only
    String::from_utf8(buf).unwrap_or_else(|e| String::from_utf8_lossy(e.as_bytes()).into_owned())
}

/// The JSON text of one epoch (no trailing newline).
pub fn to_string(out: &EpochOutcome, leap_s: i32, receiver_fix: Option<&ReceiverFix>) -> String {
    let mut text = to_line_string(out, leap_s, receiver_fix);
    text.pop();
    text
}
