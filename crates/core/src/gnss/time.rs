//! GPS time: week + time of week, conversions to calendar time and UTC.

use std::fmt;

use std::time::{SystemTime, UNIX_EPOCH};

use super::constants::WEEK_S;

/// Unix time of the GPS epoch, 1980-01-06 00:00:00 UTC (gpsd.h `GPS_EPOCH`).
const GPS_EPOCH_UNIX_S: f64 = 315_964_800.0;

/// A GPS system time instant: full (unwrapped) week number and seconds of week.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Default, serde::Serialize)]
pub struct GpsTime {
    pub week: u32,
    pub tow_s: f64,
}

/// Days from 1970-01-01 to the GPS epoch 1980-01-06.
const GPS_EPOCH_UNIX_DAYS: i64 = 3657;

impl GpsTime {
    pub fn new(week: u32, tow_s: f64) -> Self {
        GpsTime { week, tow_s }.normalized()
    }

    /// Seconds since the GPS epoch (1980-01-06 00:00:00 GPST).
    pub fn total_s(&self) -> f64 {
        self.week as f64 * WEEK_S + self.tow_s
    }

    /// `self - other` in seconds.
    pub fn diff_s(&self, other: &GpsTime) -> f64 {
        (self.week as f64 - other.week as f64) * WEEK_S + (self.tow_s - other.tow_s)
    }

    pub fn add_s(&self, dt_s: f64) -> GpsTime {
        GpsTime {
            week: self.week,
            tow_s: self.tow_s + dt_s,
        }
        .normalized()
    }

    fn normalized(mut self) -> Self {
        while self.tow_s >= WEEK_S {
            self.tow_s -= WEEK_S;
            self.week += 1;
        }
        while self.tow_s < 0.0 && self.week > 0 {
            self.tow_s += WEEK_S;
            self.week -= 1;
        }
        self
    }

    /// GPS time from a calendar date/time expressed in GPST.
    pub fn from_calendar(y: i32, mo: u32, d: u32, h: u32, mi: u32, s: f64) -> Option<GpsTime> {
        if !(1..=12).contains(&mo) || !(1..=31).contains(&d) || h > 24 || mi > 60 {
            return None;
        }
        let days = days_from_civil(y, mo, d) - GPS_EPOCH_UNIX_DAYS;
        if days < 0 {
            return None;
        }
        let week = (days / 7) as u32;
        let tow = (days % 7) as f64 * 86_400.0 + h as f64 * 3600.0 + mi as f64 * 60.0 + s;
        Some(GpsTime::new(week, tow))
    }

    /// Calendar date/time of this instant shifted by `offset_s` (e.g. -leap seconds for UTC).
    pub fn to_calendar(&self, offset_s: f64) -> Calendar {
        let t = self.total_s() + offset_s;
        let days = (t / 86_400.0).floor();
        let sod = t - days * 86_400.0;
        let (y, mo, d) = civil_from_days(days as i64 + GPS_EPOCH_UNIX_DAYS);
        Calendar {
            year: y,
            month: mo,
            day: d,
            sec_of_day: sod,
        }
    }

    /// RFC 3339 UTC string, given GPS-UTC leap seconds, with millisecond precision.
    pub fn utc_rfc3339(&self, leap_s: i32) -> String {
        self.to_calendar(-(leap_s as f64)).to_string()
    }
}

/// Resolve a 10-bit broadcast week (LNAV) to the full week nearest to `reference_week`.
pub fn resolve_week_10bit(week_mod1024: u32, reference_week: u32) -> u32 {
    let wn = week_mod1024 % 1024;
    let base = reference_week - reference_week % 1024;
    let candidates = [base.saturating_sub(1024) + wn, base + wn, base + 1024 + wn];
    *candidates
        .iter()
        .min_by_key(|c| (**c as i64 - reference_week as i64).abs())
        .expect("three candidates")
}

/// GPS - UTC leap seconds for dates after 2017-01-01 (IERS Bulletin C: none since).
/// Used only when the source gives no leap second count.
pub const DEFAULT_LEAP_S: i32 = 18;

/// A broken-down calendar time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calendar {
    pub year: i32,
    pub month: u32,
    pub day: u32,
    pub sec_of_day: f64,
}

impl fmt::Display for Calendar {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let ms_total = (self.sec_of_day * 1000.0).round() as i64;
        let (mut h, mut m, mut s, ms) = (
            ms_total / 3_600_000,
            ms_total / 60_000 % 60,
            ms_total / 1000 % 60,
            ms_total % 1000,
        );
        if h >= 24 {
            // rounding reached midnight: show 23:59:59.999 rather than an invalid hour
            (h, m, s) = (23, 59, 59);
            return write!(
                f,
                "{:04}-{:02}-{:02}T{h:02}:{m:02}:{s:02}.999Z",
                self.year, self.month, self.day
            );
        }
        write!(
            f,
            "{:04}-{:02}-{:02}T{h:02}:{m:02}:{s:02}.{ms:03}Z",
            self.year, self.month, self.day
        )
    }
}

/// Howard Hinnant's days_from_civil: days since 1970-01-01 of a proleptic Gregorian date.
fn days_from_civil(y: i32, m: u32, d: u32) -> i64 {
    let y = if m <= 2 { y as i64 - 1 } else { y as i64 };
    let era = if y >= 0 { y } else { y - 399 } / 400;
    let yoe = y - era * 400;
    let mp = (m as i64 + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d as i64 - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// Inverse of [`days_from_civil`].
fn civil_from_days(z: i64) -> (i32, u32, u32) {
    let z = z + 719_468;
    let era = if z >= 0 { z } else { z - 146_096 } / 146_097;
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    ((if m <= 2 { y + 1 } else { y }) as i32, m, d)
}

/// Day of the year (1 = 1 January) of a Gregorian date.
pub fn day_of_year(y: i32, m: u32, d: u32) -> u32 {
    const CUM: [u32; 12] = [0, 31, 59, 90, 120, 151, 181, 212, 243, 273, 304, 334];
    let leap = (y % 4 == 0 && y % 100 != 0) || y % 400 == 0;
    CUM[(m as usize).clamp(1, 12) - 1] + d + u32::from(leap && m > 2)
}

/// Fold a time difference into +-half a week (IS-GPS-200 20.3.3.4.3: tk crossover).
pub fn wrap_week(dt_s: f64) -> f64 {
    if dt_s > WEEK_S / 2.0 {
        dt_s - WEEK_S
    } else if dt_s < -WEEK_S / 2.0 {
        dt_s + WEEK_S
    } else {
        dt_s
    }
}

/// "YYYY-MM-DDTHH:MM:SS" (GPST) -> GPS time.
pub fn parse_gpst(s: &str) -> Option<GpsTime> {
    let (date, time) = s.trim_end_matches('Z').split_once('T')?;
    let d: Vec<&str> = date.split('-').collect();
    let t: Vec<&str> = time.split(':').collect();
    if d.len() != 3 || t.len() != 3 {
        return None;
    }
    GpsTime::from_calendar(
        d[0].parse().ok()?,
        d[1].parse().ok()?,
        d[2].parse().ok()?,
        t[0].parse().ok()?,
        t[1].parse().ok()?,
        t[2].parse().ok()?,
    )
}

/// ISO 8601 UTC with milliseconds of a system time (Unix time has no leap seconds,
/// so it maps to the calendar directly).
pub fn iso8601(t: SystemTime) -> String {
    let unix_s = match t.duration_since(UNIX_EPOCH) {
        Ok(d) => d.as_secs_f64(),
        Err(e) => -e.duration().as_secs_f64(),
    };
    let since_gps_epoch_s = unix_s - GPS_EPOCH_UNIX_S;
    let week = (since_gps_epoch_s / WEEK_S).floor().max(0.0);
    GpsTime::new(week as u32, since_gps_epoch_s - week * WEEK_S).utc_rfc3339(0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn iso8601_of_system_times() {
        // 2024-03-20T12:00:00Z is Unix 1710936000
        let t = UNIX_EPOCH + Duration::from_millis(1_710_936_000_250);
        assert_eq!(iso8601(t), "2024-03-20T12:00:00.250Z");
        assert_eq!(
            iso8601(UNIX_EPOCH + Duration::from_secs(315_964_800)),
            "1980-01-06T00:00:00.000Z"
        );
    }

    #[test]
    fn calendar_round_trip_and_known_week() {
        // 2021-01-01 00:00:00 GPST is GPS week 2138, day 5 (Friday): tow 432000.
        let t = GpsTime::from_calendar(2021, 1, 1, 0, 0, 0.0).unwrap();
        assert_eq!(t.week, 2138);
        assert_eq!(t.tow_s, 432_000.0);
        let c = t.to_calendar(0.0);
        assert_eq!((c.year, c.month, c.day), (2021, 1, 1));
        assert_eq!(t.utc_rfc3339(18), "2020-12-31T23:59:42.000Z");
    }

    #[test]
    fn week_rollover_resolution() {
        // LNAV week 2138 % 1024 = 90; receiver says 2138 -> 2138.
        assert_eq!(resolve_week_10bit(90, 2138), 2138);
        // Near a rollover: broadcast 1023 while the receiver is already at 2048.
        assert_eq!(resolve_week_10bit(1023, 2048), 2047);
        assert_eq!(resolve_week_10bit(0, 2047), 2048);
        // First rollover era (1999-08-22).
        assert_eq!(resolve_week_10bit(1, 1024), 1025);
    }

    #[test]
    fn diff_across_week() {
        let a = GpsTime::new(2000, 604_799.0);
        let b = a.add_s(2.0);
        assert_eq!(b.week, 2001);
        assert!((b.tow_s - 1.0).abs() < 1e-9);
        assert!((b.diff_s(&a) - 2.0).abs() < 1e-9);
    }
}
