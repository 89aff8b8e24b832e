//! The study's nominal constellations: GPS's 24-slot baseline (the simulator's
//! `gps24`) and Galileo's 24/3/1 Walker reference constellation, each satellite
//! with its broadcast-style orbit and its system's `SatId`.

use coastnav_core::gnss::constants::{GPS_PI, OMEGA_E_RADPS};
use coastnav_core::gnss::ephemeris::{GpsEphemeris, SatState};
use coastnav_core::gnss::galileo::{GalEphemeris, GalNavSource, GAL_MU_M3PS2};
use coastnav_core::gnss::kepler::Kepler;
use coastnav_core::gnss::sat_id::{Gnss, SatId};
use coastnav_core::gnss::time::GpsTime;
use coastnav_sim::constellation::gps24;

/// A nominal constellation the study can fly.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Constellation {
    /// The SPS Performance Standard's 24-slot GPS baseline.
    Gps24,
    /// Galileo's 24/3/1 Walker reference constellation (56 deg, 29 600 km).
    Gal24,
}

impl Constellation {
    pub fn gnss(&self) -> Gnss {
        match self {
            Constellation::Gps24 => Gnss::Gps,
            Constellation::Gal24 => Gnss::Galileo,
        }
    }

    /// Its satellites with orbits whose toe is `toe`.
    pub fn satellites(&self, toe: &GpsTime) -> Vec<Satellite> {
        match self {
            Constellation::Gps24 => gps24(toe)
                .into_iter()
                .map(Orbit::Gps)
                .filter_map(Satellite::new)
                .collect(),
            Constellation::Gal24 => gal24(toe)
                .into_iter()
                .map(Orbit::Galileo)
                .filter_map(Satellite::new)
                .collect(),
        }
    }
}

/// A satellite's broadcast orbit and clock, of either system.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Orbit {
    Gps(GpsEphemeris),
    Galileo(GalEphemeris),
}

/// One satellite of the study.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Satellite {
    pub sat: SatId,
    pub orbit: Orbit,
}

impl Satellite {
    /// `None` if the PRN is outside its system's range.
    pub fn new(orbit: Orbit) -> Option<Satellite> {
        let sat = match &orbit {
            Orbit::Gps(e) => SatId::new(Gnss::Gps, e.prn)?,
            Orbit::Galileo(e) => SatId::new(Gnss::Galileo, e.prn)?,
        };
        Some(Satellite { sat, orbit })
    }

    /// Position, velocity and clock at the transmit time of a signal received at
    /// `t_rx` with pseudorange `pr_m`.
    pub fn state_at_transmit(&self, t_rx: &GpsTime, pr_m: f64) -> SatState {
        match &self.orbit {
            Orbit::Gps(e) => e.state_at_transmit(t_rx, pr_m),
            Orbit::Galileo(e) => e.state_at_transmit(t_rx, pr_m),
        }
    }
}

/// The satellites of every constellation named, in order.
pub fn satellites(constellations: &[Constellation], toe: &GpsTime) -> Vec<Satellite> {
    constellations.iter().flat_map(|c| c.satellites(toe)).collect()
}

/// Galileo's reference constellation (Galileo OS Service Definition Document,
/// issue 1.1 2019, section 2.1.1, and the WG-C ARAIM Milestone reports' Galileo
/// baseline): a Walker 24/3/1, i.e. three planes 120 deg apart in node, eight
/// slots 45 deg apart in each, the planes phased by f 360 / T = 15 deg, circular,
/// at 56 deg inclination.
pub const GAL24_PLANES: usize = 3;
pub const GAL24_SLOTS_PER_PLANE: usize = 8;
const GAL24_PHASING_DEG: f64 = 15.0;
/// Nominal semi-major axis, m (OS SDD: 29 600 km; the I/NAV almanac's reference
/// sqrt(A), OS SIS ICD 5.1.10, is sqrt(29 600 000 m)).
pub const GAL24_SEMI_MAJOR_AXIS_M: f64 = 29_600_000.0;
pub const GAL24_INCLINATION_DEG: f64 = 56.0;
/// SISA of each set, m: index 107 (OS SIS ICD Table 89), what Galileo broadcasts
/// today. Only the live measurement model (single frequency) reads it; the
/// dual-frequency study takes the ISM's sigma_URA.
const GAL24_SISA_M: f64 = 3.12;

/// Broadcast-style Galileo sets of the 24 Walker slots (E01-E24: plane A slots 1-8,
/// then B, C), toe at `toe`. The pattern's absolute orientation is this study's
/// own (no published epoch is needed for a geometry study): at `toe`, plane A's
/// node is over 0 deg E and its first slot at the node. Keplerian, no nodal
/// regression (0.04 deg a day from J2: nothing over a day's study).
pub fn gal24(toe: &GpsTime) -> Vec<GalEphemeris> {
    let mut out = Vec::with_capacity(GAL24_PLANES * GAL24_SLOTS_PER_PLANE);
    for plane in 0..GAL24_PLANES {
        // IS-GPS-200 / OS SIS ICD Table 58: Omega_k(toe) = Omega0 - Omega_e toe is the
        // node's Earth-fixed longitude at toe
        let node_lon = (360.0 / GAL24_PLANES as f64 * plane as f64).to_radians();
        for slot in 0..GAL24_SLOTS_PER_PLANE {
            let u_deg = 360.0 / GAL24_SLOTS_PER_PLANE as f64 * slot as f64 + GAL24_PHASING_DEG * plane as f64;
            out.push(GalEphemeris {
                prn: (plane * GAL24_SLOTS_PER_PLANE + slot + 1) as u8,
                source: GalNavSource::Inav,
                week: toe.week,
                toc_s: toe.tow_s,
                iod_nav: 1,
                sisa_m: GAL24_SISA_M,
                kepler: Kepler {
                    toe_s: toe.tow_s,
                    sqrt_a_sqrtm: GAL24_SEMI_MAJOR_AXIS_M.sqrt(),
                    m0_rad: wrap_pi(u_deg.to_radians()),
                    omega0_rad: wrap_pi(node_lon + OMEGA_E_RADPS * toe.tow_s),
                    i0_rad: GAL24_INCLINATION_DEG.to_radians(),
                    ..Kepler::default()
                },
                ..GalEphemeris::default()
            });
        }
    }
    out
}

/// The Keplerian period of the reference orbit, s (14 h 04 min 42 s).
pub fn gal24_period_s() -> f64 {
    2.0 * GPS_PI * (GAL24_SEMI_MAJOR_AXIS_M.powi(3) / GAL_MU_M3PS2).sqrt()
}

fn wrap_pi(a: f64) -> f64 {
    let r = a.rem_euclid(2.0 * GPS_PI);
    if r > GPS_PI {
        r - 2.0 * GPS_PI
    } else {
        r
    }
}
