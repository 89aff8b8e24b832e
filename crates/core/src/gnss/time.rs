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

/// The last week [`GpsTime::checked`] accepts (some 40 000 years after 1980): far
/// beyond any real date, and small enough that week arithmetic never overflows.
pub const MAX_WEEK: u32 = 1 << 21;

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

    /// A GPS time from a week and a time of week that may lie outside [0, 604800), or
    /// `None` when `tow_s` is not finite or the instant falls outside weeks 0..=[`MAX_WEEK`]
    /// (before the GPS epoch, or some 40 000 years after it): for values read from files.
    pub fn checked(week: u32, tow_s: f64) -> Option<GpsTime> {
        let t = GpsTime { week, tow_s }.normalized();
        (t.tow_s.is_finite() && (0.0..WEEK_S).contains(&t.tow_s) && t.week <= MAX_WEEK).then_some(t)
    }

    /// `tow_s` folded into [0, 604800) by whole weeks, in one division (never a loop).
    /// Results are exactly those of stepping one week at a time: `tow_s - k * WEEK_S` is
    /// exact for |tow_s| < 2^53 s (WEEK_S is an integer), so the one rounding is the last.
    ///
    /// Outside the domain the week saturates and nothing panics: a NaN `tow_s` is kept
    /// as it is; a time before the GPS epoch stays at week 0 with a negative `tow_s` (as
    /// before); a time past week `u32::MAX` (an infinite or absurd `tow_s`) stays at week
    /// `u32::MAX` with the rest of the seconds in `tow_s`. Values read from files go
    /// through [`GpsTime::checked`] or their own range checks first.
    fn normalized(self) -> Self {
        let GpsTime { week, tow_s } = self;
        if (0.0..WEEK_S).contains(&tow_s) || tow_s.is_nan() {
            return self;
        }
        // whole weeks to move, corrected for the rounding of the division
        let mut k = (tow_s / WEEK_S).floor();
        let min_k = -f64::from(week);
        let max_k = f64::from(u32::MAX - week);
        if k > max_k {
            return GpsTime {
                week: u32::MAX,
                tow_s: tow_s - max_k * WEEK_S,
            };
        }
        if k < min_k {
            // before the GPS epoch: week 0, tow negative
            return GpsTime {
                week: 0,
                tow_s: tow_s + f64::from(week) * WEEK_S,
            };
        }
        let mut rest = tow_s - k * WEEK_S;
        if rest < 0.0 && k > min_k {
            k -= 1.0;
            rest = tow_s - k * WEEK_S;
        }
        if rest >= WEEK_S && k < max_k {
            // the division rounded down, or a tiny negative tow_s rounded up to a week
            k += 1.0;
            rest = (tow_s - k * WEEK_S).max(0.0);
        }
        GpsTime {
            // |k| <= u32::MAX: exact, in range by the checks above
            week: (f64::from(week) + k) as u32,
            tow_s: rest,
        }
    }

    /// GPS time from a calendar date/time expressed in GPST.
    /// Lenient as RINEX writers need (hour 24, minute 60, seconds past 59); the seconds
    /// must be finite and within a day, the result in weeks 0..=[`MAX_WEEK`].
    pub fn from_calendar(y: i32, mo: u32, d: u32, h: u32, mi: u32, s: f64) -> Option<GpsTime> {
        if !(1..=12).contains(&mo) || !(1..=31).contains(&d) || h > 24 || mi > 60 || !(0.0..86_400.0).contains(&s) {
            return None;
        }
        let days = days_from_civil(y, mo, d) - GPS_EPOCH_UNIX_DAYS;
        if days < 0 || days / 7 > i64::from(MAX_WEEK) {
            return None;
        }
        let week = (days / 7) as u32;
        let tow = (days % 7) as f64 * 86_400.0 + h as f64 * 3600.0 + mi as f64 * 60.0 + s;
        GpsTime::checked(week, tow)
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

    /// Unix time of this instant in UTC (GPS - UTC = `leap_s`): whole seconds and
    /// nanoseconds, the fraction taken from the time of week (exact to the ns).
    pub fn unix_utc(&self, leap_s: i32) -> (i64, u32) {
        let whole_tow = self.tow_s.floor();
        let mut ns = ((self.tow_s - whole_tow) * 1e9).round() as u32;
        let mut s =
            GPS_EPOCH_UNIX_S as i64 + i64::from(self.week) * WEEK_S as i64 + whole_tow as i64 - i64::from(leap_s);
        if ns >= 1_000_000_000 {
            ns -= 1_000_000_000;
            s += 1;
        }
        (s, ns)
    }

    /// RFC 3339 UTC string, given GPS-UTC leap seconds, with millisecond precision.
    /// UTC to the millisecond, rounded on the GPS time before the calendar so
    /// that 23:59:59.9996 is the next day's 00:00:00.000.
    pub fn utc_rfc3339(&self, leap_s: i32) -> String {
        self.rounded(1e-3).to_calendar(-(leap_s as f64)).to_string()
    }

    /// The time rounded to a whole number of `resolution_s` (1e-3, 1e-2, ...)
    /// within its week.
    pub fn rounded(&self, resolution_s: f64) -> GpsTime {
        let per_s = resolution_s.recip();
        GpsTime::new(self.week, (self.tow_s * per_s).round() / per_s)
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

/// The full week of a toe (seconds of week) broadcast at `tow_now_s` of `week_now`: the
/// one within half a week of the broadcast (the week hand-over of IS-GPS-200 20.3.3.4.3,
/// Galileo OS SIS ICD 5.1.2, BDS ICD 5.2.4.12). None before week 0.
pub fn week_of_toe(toe_s: f64, week_now: u32, tow_now_s: f64) -> Option<u32> {
    match toe_s - tow_now_s {
        d if d > WEEK_S / 2.0 => week_now.checked_sub(1),
        d if d < -WEEK_S / 2.0 => Some(week_now + 1),
        _ => Some(week_now),
    }
}

/// A toc (seconds of week) counted from the start of toe's week: within half a week of
/// toe, so it may leave [0, 604800) when the two straddle a week boundary.
pub fn toc_near_toe_s(toc_s: f64, toe_s: f64) -> f64 {
    match toc_s - toe_s {
        d if d > WEEK_S / 2.0 => toc_s - WEEK_S,
        d if d < -WEEK_S / 2.0 => toc_s + WEEK_S,
        _ => toc_s,
    }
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

/// "YYYY-MM-DDTHH:MM:SS" (GPST) -> GPS time. Strict, unlike [`GpsTime::from_calendar`]:
/// a real date of years 1980-9999, hours 0-23, minutes 0-59, seconds in [0, 60) (GPST
/// has no leap seconds), and not before the GPS epoch.
pub fn parse_gpst(s: &str) -> Option<GpsTime> {
    let (date, time) = s.trim_end_matches('Z').split_once('T')?;
    let d: Vec<&str> = date.split('-').collect();
    let t: Vec<&str> = time.split(':').collect();
    if d.len() != 3 || t.len() != 3 {
        return None;
    }
    let (y, mo, day): (i32, u32, u32) = (d[0].parse().ok()?, d[1].parse().ok()?, d[2].parse().ok()?);
    let (h, mi, sec): (u32, u32, f64) = (t[0].parse().ok()?, t[1].parse().ok()?, t[2].parse().ok()?);
    let real_date = (1980..=9999).contains(&y) && (1..=12).contains(&mo) && day >= 1 && day <= days_in_month(y, mo);
    if !real_date || h > 23 || mi > 59 || !(0.0..60.0).contains(&sec) {
        return None;
    }
    GpsTime::from_calendar(y, mo, day, h, mi, sec)
}

fn days_in_month(y: i32, m: u32) -> u32 {
    const DAYS: [u32; 12] = [31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31];
    let leap = (y % 4 == 0 && y % 100 != 0) || y % 400 == 0;
    DAYS[(m as usize).clamp(1, 12) - 1] + u32::from(leap && m == 2)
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
    fn unix_utc_takes_the_leap_seconds_and_carries_the_nanoseconds() {
        // the GPS epoch itself, and 2025-04-25 06:37:57.996 UTC (GPS week 2363)
        assert_eq!(GpsTime::new(0, 0.0).unix_utc(0), (315_964_800, 0));
        assert_eq!(
            GpsTime::new(2363, 455_895.996).unix_utc(18),
            (1_745_563_077, 996_000_000)
        );
        // a fraction that rounds up to a whole second
        assert_eq!(
            GpsTime::new(2363, 455_895.999_999_999_9).unix_utc(18),
            (1_745_563_078, 0)
        );
    }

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

    /// The old normalisation, one week per step: the reference for normal inputs.
    fn stepped(mut week: u32, mut tow_s: f64) -> (u32, f64) {
        while tow_s >= WEEK_S {
            tow_s -= WEEK_S;
            week += 1;
        }
        while tow_s < 0.0 && week > 0 {
            tow_s += WEEK_S;
            week -= 1;
        }
        (week, tow_s)
    }

    #[test]
    fn normalisation_by_division_matches_stepping() {
        let tows = [
            0.0,
            1e-300,
            0.5,
            604_799.999_999_9,
            604_800.0,
            604_800.25,
            1_209_599.9,
            1_209_600.0,
            3.0e7 + 0.125,
            -1e-3,
            -0.5,
            -604_800.0,
            -604_800.001,
            -1.3e6,
            -7.7e6 + 0.3,
            518_400.0 + 0.075,
            -0.075,
            1e12 + 0.5,
        ];
        for week in [0u32, 1, 2, 13, 2138, 100_000] {
            for &tow in &tows {
                let t = GpsTime::new(week, tow);
                let (w, s) = stepped(week, tow);
                assert_eq!((t.week, t.tow_s.to_bits()), (w, s.to_bits()), "week {week} tow {tow}");
            }
        }
    }

    #[test]
    fn absurd_times_saturate_and_never_hang() {
        let t = GpsTime::new(2138, 1e99);
        assert_eq!(t.week, u32::MAX);
        assert!(t.tow_s > 1e98);
        assert_eq!(GpsTime::new(2138, f64::INFINITY).week, u32::MAX);
        assert_eq!(GpsTime::new(2138, -1e300).week, 0);
        assert_eq!(GpsTime::new(2138, f64::NEG_INFINITY).week, 0);
        assert!(GpsTime::new(2138, f64::NAN).tow_s.is_nan());
        assert_eq!(GpsTime::new(u32::MAX, 1e6).week, u32::MAX);
        assert_eq!(GpsTime::new(2138, 1e16).add_s(-1e300).week, 0);
        // a tiny negative time of week rounds to a whole week: the next week's start
        let t = GpsTime::new(5, -1e-20);
        assert_eq!((t.week, t.tow_s), (5, 0.0));
        assert!(GpsTime::checked(2138, 1e99).is_none());
        assert!(GpsTime::checked(2138, f64::NAN).is_none());
        assert!(GpsTime::checked(0, -1.0).is_none());
        assert!(GpsTime::checked(MAX_WEEK + 1, 0.0).is_none());
        assert_eq!(GpsTime::checked(2138, 604_801.0), Some(GpsTime::new(2139, 1.0)));
    }

    #[test]
    fn calendar_fields_are_checked() {
        assert!(parse_gpst("2024-03-20T12:00:00").is_some());
        for bad in [
            "2024-03-20T24:60:60",
            "2024-03-20T12:00:inf",
            "2024-03-20T12:00:nan",
            "2024-03-20T12:00:-1",
            "2024-02-30T12:00:00",
            "2024-03-20T23:59:60",
            "999999-03-20T12:00:00",
            "1979-03-20T12:00:00",
        ] {
            assert!(parse_gpst(bad).is_none(), "{bad}");
        }
        assert!(GpsTime::from_calendar(2024, 3, 20, 0, 0, f64::INFINITY).is_none());
        assert!(GpsTime::from_calendar(i32::MAX, 3, 20, 0, 0, 0.0).is_none());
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
