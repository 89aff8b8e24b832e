//! Simulated GPS constellations: the SPS Performance Standard's baseline 24-slot
//! constellation, or the orbits of a RINEX navigation file; either re-epoched into
//! the 2-hourly broadcast sets a satellite would upload.

use coastnav_core::gnss::constants::{GPS_PI, MU_M3PS2, OMEGA_E_RADPS};
use coastnav_core::gnss::ephemeris::GpsEphemeris;
use coastnav_core::gnss::time::GpsTime;

/// Baseline 24-slot constellation, GPS SPS Performance Standard (2001 ed. Table 3-1,
/// repeated in the 2008 and 2020 editions): per plane A-F the RAAN (deg) and the
/// four slots' arguments of latitude (deg), FK5/J2000, at 1993-07-01 00:00 UTC.
const SLOTS: [(f64, [f64; 4]); 6] = [
    (272.847, [268.126, 161.786, 11.676, 41.806]),
    (332.847, [80.956, 173.336, 309.976, 204.376]),
    (32.847, [111.876, 11.796, 339.666, 241.556]),
    (92.847, [135.226, 265.446, 35.156, 167.356]),
    (152.847, [197.046, 302.596, 66.066, 333.686]),
    (212.847, [238.886, 345.226, 105.206, 135.346]),
];
/// Reference orbit of the same table: semi-major axis (m), inclination (deg).
const SEMI_MAJOR_AXIS_M: f64 = 26_559_700.0;
const INCLINATION_DEG: f64 = 55.0;
/// Nodal regression of the reference almanac (SPS PS 2001 Table A-2-1: -4.4874e-7 deg/s).
const RAAN_RATE_RADPS: f64 = -4.4874e-7 * std::f64::consts::PI / 180.0;
/// Greenwich hour angle at the table's epoch: 18h 36m 14.4s (SPS PS 2001 Table 3-1).
const GHA_EPOCH_RAD: f64 = (18.0 + 36.0 / 60.0 + 14.4 / 3600.0) * 15.0 * std::f64::consts::PI / 180.0;
/// Eccentricity within the standard's 0-0.02 tolerance: realistic, and it makes the
/// relativistic clock term non-zero.
const ECCENTRICITY: f64 = 0.01;
/// Broadcast sets are uploaded every 2 h (toe on the even hour), with a 4-h fit.
pub const UPLOAD_INTERVAL_S: f64 = 7200.0;

/// The table's epoch, 1993-07-01 00:00 UTC, in GPST (GPS - UTC was 9 s).
fn table_epoch() -> GpsTime {
    GpsTime::from_calendar(1993, 7, 1, 0, 0, 9.0).expect("valid date")
}

/// Broadcast-style ephemerides of the 24 slots (PRN = slot index 1..24, A1 = 1) with
/// toe at `toe`, the slots propagated from the table epoch with Keplerian motion.
pub fn gps24(toe: &GpsTime) -> Vec<GpsEphemeris> {
    let dt = toe.diff_s(&table_epoch());
    let n = (MU_M3PS2 / SEMI_MAJOR_AXIS_M.powi(3)).sqrt();
    let gha = GHA_EPOCH_RAD + OMEGA_E_RADPS * dt;
    let mut out = Vec::with_capacity(24);
    for (plane, (raan_deg, slots)) in SLOTS.iter().enumerate() {
        for (k, u_deg) in slots.iter().enumerate() {
            let raan = raan_deg.to_radians() + RAAN_RATE_RADPS * dt;
            // Omega_0 so that IS-GPS-200's Omega_k(toe) is the Earth-fixed node longitude
            let omega0 = raan - gha + OMEGA_E_RADPS * toe.tow_s;
            let m0 = u_deg.to_radians() + n * dt;
            out.push(GpsEphemeris {
                prn: (plane * 4 + k + 1) as u8,
                week: toe.week,
                toe_s: toe.tow_s,
                toc_s: toe.tow_s,
                af0_s: slot_clock_offset_s(plane * 4 + k),
                af1_s_per_s: 1.0e-12 * ((plane * 4 + k) as f64 - 12.0) / 12.0,
                af2_s_per_s2: 0.0,
                tgd_s: -4.0e-9,
                iode: 1,
                iodc: 1,
                sqrt_a_sqrtm: SEMI_MAJOR_AXIS_M.sqrt(),
                e: ECCENTRICITY,
                m0_rad: wrap_pi(m0),
                delta_n_radps: 0.0,
                omega0_rad: wrap_pi(omega0),
                i0_rad: INCLINATION_DEG.to_radians(),
                omega_rad: 0.0,
                omega_dot_radps: RAAN_RATE_RADPS,
                idot_radps: 0.0,
                cuc_rad: 0.0,
                cus_rad: 0.0,
                crc_m: 0.0,
                crs_m: 0.0,
                cic_rad: 0.0,
                cis_rad: 0.0,
                ura_m: 2.4,
                health: 0,
                fit_interval_h: 4.0,
            });
        }
    }
    out
}

/// A spread of satellite clock offsets (tens of microseconds, as in real broadcasts).
fn slot_clock_offset_s(slot: usize) -> f64 {
    ((slot * 37) % 24) as f64 * 2.0e-5 - 2.3e-4
}

fn wrap_pi(a: f64) -> f64 {
    let two_pi = 2.0 * GPS_PI;
    let r = a.rem_euclid(two_pi);
    if r > GPS_PI {
        r - two_pi
    } else {
        r
    }
}

/// The same orbit and clock expressed with a new toe/toc (IS-GPS-200 Table 20-IV
/// terms carried forward exactly), and the next IODE: what the next upload says.
pub fn re_epoch(e: &GpsEphemeris, toe: &GpsTime, iode: u16) -> GpsEphemeris {
    let d = toe.diff_s(&e.toe());
    let a = e.sqrt_a_sqrtm * e.sqrt_a_sqrtm;
    let n = (MU_M3PS2 / (a * a * a)).sqrt() + e.delta_n_radps;
    let dc = toe.diff_s(&e.toc());
    GpsEphemeris {
        week: toe.week,
        toe_s: toe.tow_s,
        toc_s: toe.tow_s,
        m0_rad: wrap_pi(e.m0_rad + n * d),
        // keeps Omega_k(t) = Omega0 + (OmegaDot - Omega_e) tk - Omega_e toe unchanged
        omega0_rad: wrap_pi(
            e.omega0_rad + (e.omega_dot_radps - OMEGA_E_RADPS) * d + OMEGA_E_RADPS * (toe.tow_s - e.toe_s),
        ),
        i0_rad: e.i0_rad + e.idot_radps * d,
        af0_s: e.af0_s + e.af1_s_per_s * dc + e.af2_s_per_s2 * dc * dc,
        af1_s_per_s: e.af1_s_per_s + 2.0 * e.af2_s_per_s2 * dc,
        iode,
        iodc: iode,
        ..*e
    }
}

/// The upload (toe) in force at `t`: the even two hours at or before it.
pub fn upload_toe(t: &GpsTime) -> GpsTime {
    let k = (t.tow_s / UPLOAD_INTERVAL_S).floor();
    GpsTime::new(t.week, k * UPLOAD_INTERVAL_S)
}

#[cfg(test)]
mod tests {
    use super::*;
    use coastnav_core::gnss::geodesy::Lla;

    #[test]
    fn slots_are_gps_orbits() {
        let t = GpsTime::from_calendar(2024, 6, 1, 0, 0, 0.0).unwrap();
        let sats = gps24(&t);
        assert_eq!(sats.len(), 24);
        for e in &sats {
            let p = e.position_ecef_m(&t);
            assert!((p.norm() - SEMI_MAJOR_AXIS_M).abs() < 0.011 * SEMI_MAJOR_AXIS_M);
            assert!(Lla::from_ecef(&p).lat_deg().abs() <= 55.5);
        }
        // the four satellites of a plane share its node: same (inertial) orbit normal
        let normal = |e: &GpsEphemeris| {
            let p = e.position_ecef_m(&t);
            let q = e.position_ecef_m(&t.add_s(10.0));
            let (s, c) = (OMEGA_E_RADPS * 10.0).sin_cos();
            let q_inertial = nalgebra::Vector3::new(c * q.x - s * q.y, s * q.x + c * q.y, q.z);
            p.cross(&q_inertial).normalize()
        };
        assert!((normal(&sats[0]) - normal(&sats[3])).norm() < 1e-3);
        assert!((normal(&sats[0]) - normal(&sats[4])).norm() > 0.5);
    }

    #[test]
    fn re_epoching_keeps_the_orbit_and_clock() {
        let t = GpsTime::from_calendar(2024, 6, 1, 22, 0, 0.0).unwrap();
        let mut e = gps24(&t)[7];
        e.af2_s_per_s2 = 1e-18;
        e.idot_radps = 1e-10;
        e.delta_n_radps = 4e-9;
        // across the week boundary (2024-06-01 is a Saturday)
        let next = re_epoch(&e, &t.add_s(2.0 * UPLOAD_INTERVAL_S), 2);
        assert_ne!(next.week, e.week);
        for dt in [3600.0, 7200.0, 9000.0] {
            let at = t.add_s(dt);
            assert!(
                (next.position_ecef_m(&at) - e.position_ecef_m(&at)).norm() < 1e-3,
                "{dt}"
            );
            assert!((next.clock_s(&at) - e.clock_s(&at)).abs() < 1e-15);
        }
        assert_eq!(next.iode, 2);
    }

    #[test]
    fn uploads_every_two_hours() {
        let t = GpsTime::new(2300, 7300.0);
        assert_eq!(upload_toe(&t), GpsTime::new(2300, 7200.0));
    }
}
