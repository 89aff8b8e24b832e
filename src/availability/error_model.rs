//! The study's error models: single frequency is the live path's measurement
//! model (`[solver.model]`, DO-229's ionosphere overbound); dual frequency is the
//! ARAIM ADD's model of the iono-free combination (L1/L5, E1/E5a): the ISM's
//! sigma_URA / sigma_URE / b_nom, the MOPS troposphere, the airborne noise and
//! multipath scaled for the combination, no ionosphere term.
//!
//! Sources: EU-US WG-C ARAIM Technical Subgroup, Milestone 3 report (2016,
//! Annex A) and Reference Airborne Algorithm Description Document (ADD) v3.1
//! (2019); Blanch et al., "Baseline Advanced RAIM User Algorithm and Possible
//! Improvements", IEEE TAES 51(1), 2015 (its eq. 57 and Table A.I below). The
//! GPS model and the ISM here reproduce the C_int / C_acc diagonals of the
//! Milestone 3 numerical example (Annex A.IX) to its four printed decimals
//! (tests/availability.rs).

use coastnav_core::gnss::constants::L1_HZ;
use coastnav_core::gnss::sat_id::Gnss;
use coastnav_core::nav::measurement::ErrorModel;

/// Which pseudoranges the study's user forms.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Frequencies {
    /// L1 / E1 alone: the live measurement model with its ionosphere overbound.
    #[default]
    Single,
    /// The iono-free L1/L5 and E1/E5a combinations: the ADD's dual-frequency model.
    Dual,
}

impl Frequencies {
    pub fn as_str(&self) -> &'static str {
        match self {
            Frequencies::Single => "single",
            Frequencies::Dual => "dual",
        }
    }
}

/// GPS L5 and Galileo E5a carrier, Hz (IS-GPS-705 3.3.1.1; Galileo OS SIS ICD 2.3).
const L5_E5A_HZ: f64 = 1_176.45e6;

/// One constellation's nominal-error parameters of the Integrity Support Message.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NominalErrors {
    /// Orbit/clock error sigma for integrity (protection levels), m.
    pub sigma_ura_m: f64,
    /// The same for accuracy and continuity (separation thresholds, EMT), m.
    pub sigma_ure_m: f64,
    /// Nominal bias bound for integrity, m.
    pub b_nom_m: f64,
}

/// The ISM's nominal errors per constellation (the fault priors, P_sat and
/// P_const, are `[solver.araim]`'s: P_sat 1e-5, P_const 1e-8 GPS, 1e-4 Galileo).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ism {
    pub gps: NominalErrors,
    pub galileo: NominalErrors,
}

impl Ism {
    /// The ADD baseline for both systems: sigma_URA 0.75 m, sigma_URE 0.5 m (2/3
    /// of it, the ADD's ratio), b_nom 0.5 m: the ISM of the WG-C numerical
    /// examples for LPV-200 (ADD v3.1 Appendix D; Milestone 3 Annex A.IX; Blanch
    /// et al., ION GNSS 2012, appendix J), with their P_sat 1e-5. The studies'
    /// more conservative sigma_URA 1 m is [`Ism::with_ura`] (`--sigma-ura-m 1`).
    pub const ADD_BASELINE: Ism = Ism {
        gps: NominalErrors {
            sigma_ura_m: 0.75,
            sigma_ure_m: 0.5,
            b_nom_m: 0.5,
        },
        galileo: NominalErrors {
            sigma_ura_m: 0.75,
            sigma_ure_m: 0.5,
            b_nom_m: 0.5,
        },
    };

    /// Both systems' sigma_URA set to `sigma_ura_m`, sigma_URE kept at 2/3 of it
    /// (the ADD's ratio).
    pub fn with_ura(self, sigma_ura_m: f64) -> Ism {
        let set = |n: NominalErrors| NominalErrors {
            sigma_ura_m,
            sigma_ure_m: sigma_ura_m * 2.0 / 3.0,
            ..n
        };
        Ism {
            gps: set(self.gps),
            galileo: set(self.galileo),
        }
    }

    /// The parameters of `gnss` (other systems take GPS's).
    pub fn of(&self, gnss: Gnss) -> &NominalErrors {
        match gnss {
            Gnss::Galileo => &self.galileo,
            _ => &self.gps,
        }
    }
}

impl Default for Ism {
    fn default() -> Self {
        Ism::ADD_BASELINE
    }
}

/// The iono-free combination's noise variance over one frequency's:
/// (f1^4 + f2^4) / (f1^2 - f2^2)^2 (independent noise on both; 6.70 for L1/L5).
pub fn iono_free_variance_factor(f1_hz: f64, f2_hz: f64) -> f64 {
    let (a, b) = (f1_hz * f1_hz, f2_hz * f2_hz);
    (a * a + b * b) / ((a - b) * (a - b))
}

/// GPS airborne noise and multipath of the L1/L5 iono-free combination, m (ADD;
/// Blanch et al. 2015 eq. 57): the DO-229 multipath 0.13 + 0.53 exp(-el/10 deg)
/// and the noise 0.15 + 0.43 exp(-el/6.9 deg), combined and scaled.
pub fn sigma_air_gps_m(el_rad: f64) -> f64 {
    let el_deg = el_rad.to_degrees();
    let noise = 0.15 + 0.43 * (-el_deg / 6.9).exp();
    let multipath = ErrorModel::sigma_multipath_m(el_rad);
    iono_free_variance_factor(L1_HZ, L5_E5A_HZ).sqrt() * noise.hypot(multipath)
}

/// Galileo E1/E5a iono-free airborne noise and multipath, m, at 5, 10, ..., 90 deg
/// (Blanch et al. 2015 Table A.I, from the WG-C Milestone reports).
const GAL_AIR_SIGMA_M: [f64; 18] = [
    0.4529, 0.3553, 0.3063, 0.2638, 0.2593, 0.2555, 0.2504, 0.2438, 0.2396, 0.2359, 0.2339, 0.2302, 0.2295, 0.2278,
    0.2297, 0.2310, 0.2274, 0.2277,
];

/// Galileo's, m: the table interpolated linearly, held at its ends.
pub fn sigma_air_galileo_m(el_rad: f64) -> f64 {
    let x = ((el_rad.to_degrees() - 5.0) / 5.0).clamp(0.0, (GAL_AIR_SIGMA_M.len() - 1) as f64);
    let i = (x as usize).min(GAL_AIR_SIGMA_M.len() - 2);
    let f = x - i as f64;
    GAL_AIR_SIGMA_M[i] + f * (GAL_AIR_SIGMA_M[i + 1] - GAL_AIR_SIGMA_M[i])
}

/// Integrity and accuracy sigmas of one dual-frequency row, m (ADD:
/// C_int = sigma_URA^2 + sigma_tropo^2 + sigma_air^2, C_acc with sigma_URE).
pub fn dual_frequency_sigmas(gnss: Gnss, el_rad: f64, sigma_tropo_m: f64, ism: &Ism) -> (f64, f64) {
    let air = match gnss {
        Gnss::Galileo => sigma_air_galileo_m(el_rad),
        _ => sigma_air_gps_m(el_rad),
    };
    let common2 = sigma_tropo_m.powi(2) + air.powi(2);
    let n = ism.of(gnss);
    (
        (n.sigma_ura_m.powi(2) + common2).sqrt(),
        (n.sigma_ure_m.powi(2) + common2).sqrt(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iono_free_factor_for_l1_l5() {
        // (1575.42^4 + 1176.45^4) / (1575.42^2 - 1176.45^2)^2 = 6.6993...
        assert!((iono_free_variance_factor(L1_HZ, L5_E5A_HZ) - 6.6993).abs() < 1e-3);
    }

    #[test]
    fn air_sigmas_at_the_table_points() {
        // GPS at 90 deg: 2.5883 x hypot(0.15 + 0.43 e^-13.04, 0.13 + 0.53 e^-9)
        let want = 6.6993f64.sqrt() * (0.15f64 + 0.43 * (-90.0f64 / 6.9).exp()).hypot(0.13 + 0.53 * (-9f64).exp());
        assert!((sigma_air_gps_m(90f64.to_radians()) - want).abs() < 1e-4);
        assert!((sigma_air_galileo_m(5f64.to_radians()) - 0.4529).abs() < 1e-12);
        assert!((sigma_air_galileo_m(12.5f64.to_radians()) - 0.5 * (0.3553 + 0.3063)).abs() < 1e-12);
        assert!((sigma_air_galileo_m(90f64.to_radians()) - 0.2277).abs() < 1e-12);
        assert!((sigma_air_galileo_m(2f64.to_radians()) - 0.4529).abs() < 1e-12);
    }
}
