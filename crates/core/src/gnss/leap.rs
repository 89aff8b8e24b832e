//! GPS - UTC leap seconds by date, for sources that do not say (RINEX without a
//! LEAP SECONDS line). Table: IERS Bulletin C, as GPS time at which each applies.

use super::time::GpsTime;

/// (year, month, day) from which GPS - UTC equals the count.
const LEAPS: [(i32, u32, u32, i32); 18] = [
    (1981, 7, 1, 1),
    (1982, 7, 1, 2),
    (1983, 7, 1, 3),
    (1985, 7, 1, 4),
    (1988, 1, 1, 5),
    (1990, 1, 1, 6),
    (1991, 1, 1, 7),
    (1992, 7, 1, 8),
    (1993, 7, 1, 9),
    (1994, 7, 1, 10),
    (1996, 1, 1, 11),
    (1997, 7, 1, 12),
    (1999, 1, 1, 13),
    (2006, 1, 1, 14),
    (2009, 1, 1, 15),
    (2012, 7, 1, 16),
    (2015, 7, 1, 17),
    (2017, 1, 1, 18),
];

/// GPS - UTC at GPS time `t`, s (the table's last value after 2017: no leap second
/// has been announced since, IERS Bulletin C 72).
pub fn leap_seconds_at(t: &GpsTime) -> i32 {
    let mut leap = 0;
    for &(y, m, d, n) in &LEAPS {
        match GpsTime::from_calendar(y, m, d, 0, 0, n as f64) {
            Some(start) if t.diff_s(&start) >= 0.0 => leap = n,
            _ => break,
        }
    }
    leap
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_dates() {
        assert_eq!(
            leap_seconds_at(&GpsTime::from_calendar(2005, 4, 2, 0, 0, 0.0).unwrap()),
            13
        );
        assert_eq!(
            leap_seconds_at(&GpsTime::from_calendar(2021, 1, 1, 0, 0, 0.0).unwrap()),
            18
        );
        assert_eq!(
            leap_seconds_at(&GpsTime::from_calendar(2016, 12, 31, 23, 59, 59.0).unwrap()),
            17
        );
        assert_eq!(
            leap_seconds_at(&GpsTime::from_calendar(1980, 1, 6, 0, 0, 0.0).unwrap()),
            0
        );
    }
}
