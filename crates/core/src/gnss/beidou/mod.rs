//! BeiDou broadcast navigation data (BDS SIS ICD B1I v3.0, 2019; B3I v1.0 has the same
//! D1/D2 messages): the ephemeris + clock set, BeiDou Time, the GEO orbit frame, and the
//! per-PRN store. The D1/D2 bit decoder is [`d1d2`].
//!
//! The orbit is the shared [`Kepler`] model with CGCS2000's mu and Earth rotation rate;
//! GEO satellites' elements are in a frame tilted by 5 deg ([`NodeFrame::BdsGeo`]).

pub mod d1d2;
pub mod iono;

use nalgebra::Vector3;

use super::ephemeris::{check_accuracy, check_bounds, check_finite, EphemerisIssue, OutOfRange, SatState};
use super::kepler::{Broadcast, Kepler, NodeFrame, OrbitConstants};
use super::store::{SetStore, StoredSet};
use super::time::{wrap_week, GpsTime};

/// CGCS2000 Earth gravitational constant, m^3/s^2 (BDS ICD B1I 3.0, 3.2).
pub const BDS_MU_M3PS2: f64 = 3.986_004_418e14;
/// CGCS2000 Earth rotation rate, rad/s (BDS ICD B1I 3.0, 3.2).
pub const BDS_OMEGA_E_RADPS: f64 = 7.292_115_0e-5;
/// F = -2 sqrt(mu) / c^2, s/m^0.5 (BDS ICD B1I 3.0, 5.2.4.10).
pub const BDS_F_REL_S_PER_SQRT_M: f64 = -4.442_807_309e-10;
/// BDT week 0 starts 2006-01-01 00:00:00 UTC = GPS week 1356 (BDS ICD 3.3).
pub const BDT_GPS_WEEK_OFFSET: u32 = 1356;
/// BDT is 14 s behind GPS time: GPST - BDT = 14 s (the leap seconds of 1980-2006).
pub const GPST_MINUS_BDT_S: f64 = 14.0;
/// Highest BeiDou PRN (BDS-3 to C63).
pub const MAX_BDS_PRN: u8 = 63;
/// How far from toe a set is used: 2 h. Sets are uploaded hourly (toe on the hour, as in
/// the ESBC 2020-06-25 file); two update periods cover a missed upload. RTKLIB allows 6 h
/// (MAXDTOE_CMP), the ICD states no fit interval.
pub const BDS_VALIDITY_S: f64 = 7200.0;

/// The BeiDou constants for the shared orbit code.
pub const BDS_ORBIT: OrbitConstants = OrbitConstants {
    mu_m3ps2: BDS_MU_M3PS2,
    omega_e_radps: BDS_OMEGA_E_RADPS,
    f_rel_s_per_sqrt_m: BDS_F_REL_S_PER_SQRT_M,
};

/// GEO satellites (D2 message, the tilted element frame): PRN 1-5 and 59-63 (BDS ICD
/// B1I 3.0, 4.2 and the BDS-3 GEO numbering; RTKLIB's rule).
pub fn is_geo(prn: u8) -> bool {
    matches!(prn, 1..=5 | 59..=63)
}

/// A BeiDou Time instant: BDT week (0 = 2006-01-01) and seconds of week.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Default)]
pub struct BdtTime {
    pub week: u32,
    pub sow_s: f64,
}

impl BdtTime {
    /// The same instant in GPS time: 1356 weeks and 14 s on.
    pub fn to_gps(&self) -> GpsTime {
        GpsTime::new(self.week + BDT_GPS_WEEK_OFFSET, self.sow_s + GPST_MINUS_BDT_S)
    }

    /// The BDT of a GPS time, `None` before BDT week 0.
    pub fn from_gps(t: &GpsTime) -> Option<BdtTime> {
        let b = t.add_s(-GPST_MINUS_BDT_S);
        Some(BdtTime {
            week: b.week.checked_sub(BDT_GPS_WEEK_OFFSET)?,
            sow_s: b.tow_s,
        })
    }
}

/// One BeiDou ephemeris + clock set (D1 or D2, or a RINEX `C` record), SI units.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BdsEphemeris {
    pub prn: u8,
    /// Full BDT week of toe (13 bits broadcast: no rollover before 2163).
    pub week_bdt: u32,
    /// toc, seconds of `week_bdt` (BDT); toe is `kepler.toe_s` (BDT).
    pub toc_s: f64,
    pub af0_s: f64,
    pub af1_s_per_s: f64,
    pub af2_s_per_s2: f64,
    /// Equipment group delays B1I and B2I relative to B3I, s (ICD 5.2.4.8).
    pub tgd1_s: f64,
    pub tgd2_s: f64,
    /// Age of data, ephemeris and clock (5 bits each, ICD 5.2.4.6 / 5.2.4.11). A RINEX
    /// record holds what its writer put: the broadcast AODE (Septentrio) or RTKLIB's
    /// IODE = (toc / 720) mod 240.
    pub aode: u16,
    pub aodc: u16,
    /// User range accuracy, m (from the URA index, the GPS table: ICD 5.2.4.5).
    pub ura_m: f64,
    /// Autonomous satellite health flag SatH1: 0 healthy (ICD 5.2.4.4).
    pub sat_h1: u8,
    pub kepler: Kepler,
}

impl BdsEphemeris {
    pub fn toe_bdt(&self) -> BdtTime {
        BdtTime {
            week: self.week_bdt,
            sow_s: self.kepler.toe_s,
        }
    }

    /// toe as a GPS time instant.
    pub fn toe(&self) -> GpsTime {
        self.toe_bdt().to_gps()
    }

    pub fn toc(&self) -> GpsTime {
        BdtTime {
            week: self.week_bdt,
            sow_s: self.toc_s,
        }
        .to_gps()
    }

    pub fn is_geo(&self) -> bool {
        is_geo(self.prn)
    }

    /// Values finite and inside what D1/D2 can broadcast (toe 17 bits x 8 s, sqrt(A) 32 bits
    /// x 2^-19 of which MEO..GEO use 5100-6500, e 32 bits x 2^-33 of which < 0.1 is used).
    pub fn check_ranges(&self) -> Result<(), OutOfRange> {
        let k = &self.kepler;
        check_bounds(&[
            ("toe", k.toe_s, 0.0, 604_792.0),
            ("toc", self.toc_s, -604_800.0, 2.0 * 604_800.0),
            ("sqrt(A)", k.sqrt_a_sqrtm, 4000.0, 8192.0),
            ("e", k.e, 0.0, 0.5),
            ("af0", self.af0_s, -2f64.powi(-10), 2f64.powi(-10)), // 24 bits x 2^-33 s
            ("week", f64::from(self.week_bdt), 0.0, 8191.0),
        ])?;
        check_finite("rate or harmonic term", &k.rates_and_harmonics())?;
        check_finite(
            "angle, clock or TGD term",
            &[
                k.m0_rad,
                k.omega0_rad,
                k.i0_rad,
                k.omega_rad,
                self.af1_s_per_s,
                self.af2_s_per_s2,
                self.tgd1_s,
                self.tgd2_s,
            ],
        )?;
        check_accuracy("URA", self.ura_m)
    }

    /// Usable at `t`: SatH1 = 0 and |t - toe| within [`BDS_VALIDITY_S`].
    pub fn check_at(&self, t: &GpsTime) -> Result<(), EphemerisIssue> {
        if wrap_week(t.diff_s(&self.toe())).abs() > BDS_VALIDITY_S {
            return Err(EphemerisIssue::OutsideFit);
        }
        if self.sat_h1 != 0 {
            return Err(EphemerisIssue::Unhealthy);
        }
        Ok(())
    }

    /// ECEF (CGCS2000) position at GPS time `t` (ICD 5.2.4.12, the GEO rotation included).
    pub fn position_ecef_m(&self, t: &GpsTime) -> Vector3<f64> {
        self.orbit_at(t).pos_ecef_m
    }

    /// ECEF velocity at GPS time `t`, m/s.
    pub fn velocity_ecef_mps(&self, t: &GpsTime) -> Vector3<f64> {
        self.orbit_at(t).vel_ecef_mps
    }

    /// The af0-af2 polynomial alone, s (ICD 5.2.4.10).
    pub fn clock_poly_s(&self, t: &GpsTime) -> f64 {
        self.clock_poly_at(t)
    }

    /// The B3I clock (the broadcast clock's reference signal) at `t`, s: polynomial +
    /// relativistic term.
    pub fn clock_b3i_s(&self, t: &GpsTime) -> f64 {
        self.reference_clock_at(t)
    }

    /// The B1I single-frequency user's clock at `t`, s: TGD1 removed (ICD 5.2.4.10).
    pub fn clock_b1i_s(&self, t: &GpsTime) -> f64 {
        self.clock_b3i_s(t) - self.tgd1_s
    }

    /// Position, velocity and B1I clock at the transmit time of a signal received at
    /// `t_rx` (GPS time) with raw pseudorange `pr_m`.
    pub fn state_at_transmit(&self, t_rx: &GpsTime, pr_m: f64) -> SatState {
        self.transmit_state(t_rx, pr_m)
    }
}

impl Broadcast for BdsEphemeris {
    fn kepler(&self) -> &Kepler {
        &self.kepler
    }
    fn constants(&self) -> OrbitConstants {
        BDS_ORBIT
    }
    fn node_frame(&self) -> NodeFrame {
        if self.is_geo() {
            NodeFrame::BdsGeo
        } else {
            NodeFrame::Ecef
        }
    }
    fn toe_gps(&self) -> GpsTime {
        self.toe()
    }
    fn toc_gps(&self) -> GpsTime {
        self.toc()
    }
    fn af(&self) -> [f64; 3] {
        [self.af0_s, self.af1_s_per_s, self.af2_s_per_s2]
    }
    fn user_group_delay_s(&self) -> f64 {
        self.tgd1_s
    }
    fn accuracy_m(&self) -> f64 {
        self.ura_m
    }
}

impl StoredSet for BdsEphemeris {
    fn prn(&self) -> u8 {
        self.prn
    }
    fn toe(&self) -> GpsTime {
        BdsEphemeris::toe(self)
    }
    fn same_set(&self, other: &Self) -> bool {
        self.aode == other.aode && self.toe() == other.toe()
    }
    fn check_at(&self, t: &GpsTime) -> Result<(), EphemerisIssue> {
        BdsEphemeris::check_at(self, t)
    }
}

/// BeiDou Klobuchar coefficients (D1 subframe 1, D2 page 1-2; RINEX BDSA/BDSB).
pub type BdsKlobuchar = super::corrections::KlobucharParams;

/// BeiDou sets per PRN (1-63), a day of hourly sets each, beside the GPS store.
pub type BdsStore = SetStore<BdsEphemeris>;

/// An empty BeiDou store.
pub fn bds_store() -> BdsStore {
    SetStore::new(MAX_BDS_PRN, 48)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    #[test]
    fn bdt_gpst_offsets() {
        // BDT 0 = 2006-01-01 00:00:00 UTC = GPST 2006-01-01 00:00:14 (14 leap seconds)
        let t = BdtTime { week: 0, sow_s: 0.0 }.to_gps();
        assert_eq!((t.week, t.tow_s), (1356, 14.0));
        let cal = t.to_calendar(0.0);
        assert_eq!((cal.year, cal.month, cal.day, cal.sec_of_day), (2006, 1, 1, 14.0));
        // a BDT end of week is the next GPS week's first seconds
        let t = BdtTime {
            week: 755,
            sow_s: 604_795.0,
        }
        .to_gps();
        assert_eq!((t.week, t.tow_s), (2112, 9.0));
        let back = BdtTime::from_gps(&t).unwrap();
        assert_eq!((back.week, back.sow_s), (755, 604_795.0));
        assert!(BdtTime::from_gps(&GpsTime::new(1356, 13.0)).is_none());
    }

    /// ESBC00DNK 2020-06-25 C05 (GEO, 58.75 E) of 00:00 BDT, as the RINEX reader gives it.
    pub(crate) fn c05() -> BdsEphemeris {
        BdsEphemeris {
            prn: 5,
            week_bdt: 755,
            toc_s: 345_600.0,
            af0_s: -5.159442080185e-04,
            af1_s_per_s: -6.710987321412e-11,
            tgd1_s: 1.0e-10,
            tgd2_s: -9.3e-09,
            aode: 1,
            ura_m: 2.0,
            kepler: Kepler {
                toe_s: 345_600.0,
                crs_m: -5.662656250000e+02,
                delta_n_radps: -1.811504027843e-09,
                m0_rad: -5.810297336492e-01,
                cuc_rad: -1.882389187813e-05,
                e: 3.793594660237e-04,
                cus_rad: 5.378387868404e-07,
                sqrt_a_sqrtm: 6.493369304657e+03,
                cic_rad: -3.911554813385e-08,
                omega0_rad: 3.102197701912e+00,
                cis_rad: 6.286427378654e-08,
                i0_rad: 1.114144101831e-01,
                crc_m: -1.862500000000e+01,
                omega_rad: -1.428005199908e+00,
                omega_dot_radps: 2.799759478363e-09,
                idot_radps: 4.578762152394e-10,
            },
            ..BdsEphemeris::default()
        }
    }

    /// The GEO rotation (ICD 5.2.4.12): C05 stays over 58.75 E on the equator within the
    /// ~2 deg its inclination allows; without the -5 deg tilt it would leave by ~5 deg.
    #[test]
    fn geo_rotation_keeps_c05_over_58_75_east() {
        let e = c05();
        assert_eq!(e.check_ranges(), Ok(()));
        for dt in [-3600.0, 0.0, 1800.0, 3600.0] {
            let t = e.toe().add_s(dt);
            let p = e.position_ecef_m(&t);
            let lon = p.y.atan2(p.x).to_degrees();
            let lat = (p.z / p.norm()).asin().to_degrees();
            assert!((p.norm() - 42_164e3).abs() < 30e3, "radius {}", p.norm());
            assert!((lon - 58.75).abs() < 0.5, "lon {lon}");
            assert!(lat.abs() < 2.0, "lat {lat}");
            // the same elements as a MEO set: several degrees off
            let tk = wrap_week(t.diff_s(&e.toe()));
            let meo = e.kepler.orbit(tk, BDS_MU_M3PS2, BDS_OMEGA_E_RADPS, NodeFrame::Ecef);
            assert!((meo.pos_ecef_m - p).norm() > 1000e3, "{}", (meo.pos_ecef_m - p).norm());
            // velocity = derivative of position (+-0.5 s central difference)
            let num = (e.position_ecef_m(&t.add_s(0.5)) - e.position_ecef_m(&t.add_s(-0.5))) / 1.0;
            assert!((num - e.velocity_ecef_mps(&t)).norm() < 1e-3, "{num}");
            // nearly still in ECEF: the ~1.5 deg inclination's daily figure-eight is
            // r Omega_e i = 42164 km x 7.29e-5 rad/s x 0.026 = 80 m/s at most (an MEO: 3 km/s)
            assert!(
                e.velocity_ecef_mps(&t).norm() < 100.0,
                "{}",
                e.velocity_ecef_mps(&t).norm()
            );
        }
    }

    #[test]
    fn clock_and_group_delay() {
        let e = c05();
        let t = e.toc().add_s(100.0);
        let poly = e.clock_poly_s(&t);
        assert!((poly - (e.af0_s + e.af1_s_per_s * 100.0)).abs() < 1e-18);
        assert_eq!(e.clock_b1i_s(&t), e.clock_b3i_s(&t) - 1.0e-10);
        let s = e.state_at_transmit(&t, 38_000e3);
        assert_eq!(s.ura_m, 2.0);
        assert!((s.pos_ecef_m.norm() - 42_164e3).abs() < 30e3);
        assert_eq!(e.check_at(&e.toe().add_s(7200.0)), Ok(()));
        assert_eq!(e.check_at(&e.toe().add_s(7201.0)), Err(EphemerisIssue::OutsideFit));
        let sick = BdsEphemeris { sat_h1: 1, ..e };
        assert_eq!(sick.check_at(&e.toe()), Err(EphemerisIssue::Unhealthy));
    }
}
