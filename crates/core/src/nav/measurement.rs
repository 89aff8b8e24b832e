//! The GPS L1 C/A measurement model (docs/measurement-model.md):
//! satellite states at transmit time, corrections, line of sight and sigmas.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::check::{ConfigError, Keys};
use crate::gnss::constants::{C_MPS, OMEGA_E_RADPS};
use crate::gnss::corrections::{BroadcastIono, IonoModel, KlobucharParams, MopsZenith};
use crate::gnss::ephemeris::{EphemerisIssue, NavStore, SatState};
use crate::gnss::geodesy::{EnuFrame, Lla};
use crate::gnss::sat_id::SatId;
use crate::gnss::signal::{Pair, Signal};
use crate::gnss::time::{day_of_year, GpsTime};
use crate::nav::iono_field;
use crate::nav::noise::LearningConfig;
use crate::obs::SatObs;

/// Pseudoranges outside this window are not GPS signals (geometric range is
/// 20,000-26,000 km; a receiver clock error of a few ms is allowed for).
const PR_MIN_M: f64 = 1.0e7;
const PR_MAX_M: f64 = 5.0e7;

/// Per-satellite error model: sigma^2 = sigma_URA^2 + sigma_tropo^2 + sigma_iono^2 + sigma_user^2.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ErrorModel {
    /// Receiver noise, m (DO-229 airborne accuracy designator A: 0.36 m).
    pub sigma_noise_m: f64,
    /// Replace the broadcast URA by this value, m (ARAIM studies use 0.75-2 m for GPS).
    pub sigma_ura_m: Option<f64>,
    /// Scale the user term by 10^((ref - C/N0)/20) below `cno_ref_dbhz`, for ground
    /// receivers whose tracking degrades with signal strength.
    pub cno_scaling: bool,
    pub cno_ref_dbhz: f64,
    /// The accuracy (nominal, not overbounding) model that fault detection tests
    /// against: the orbit/clock error as this fraction of the URA (ARAIM ADD v3.1:
    /// sigma_URE = 2/3 sigma_URA) ...
    pub ure_over_ura: f64,
    /// ... and the Klobuchar residual as this fraction of the modelled delay
    /// (Klobuchar removes about half the delay; RTKLIB's ERR_BRDCI = 0.5).
    pub iono_residual_fraction: f64,
    /// Carry that residual as one field over the pierce points (a zenith part and
    /// a north/east gradient shared by all satellites, plus an independent
    /// decorrelation: [`crate::nav::iono_field`]) in the accuracy covariance,
    /// rather than as independent per satellite; the learnt scale leaves the
    /// shared part alone (the residuals cannot see it). The per-satellite sigma
    /// the detection test uses is the same either way. Off by default: sized
    /// from the literature it makes sigma_up too large on every recording we
    /// have (docs/accuracy-and-bounds.md).
    pub iono_field: bool,
    /// Range-rate (Doppler) 1-sigma at `cno_ref_dbhz`, m/s, scaled like the code by
    /// C/N0 when `cno_scaling` is on. Source: the post-fit Doppler residuals of the
    /// static u-blox cold-start log in tests/data (tests/velocity.rs), redundancy
    /// removed: RMS 0.016 m/s at 45-50 dB-Hz, 0.022 at 40-45, 0.051 at 35-40, 0.074 at
    /// 30-35, i.e. 0.02 m/s x the C/N0 factor. 0.03 leaves room for the multipath of
    /// a less benign site than that attenuator-fed antenna.
    pub sigma_doppler_mps: f64,
}

impl Default for ErrorModel {
    fn default() -> Self {
        ErrorModel {
            sigma_noise_m: 0.36,
            sigma_ura_m: None,
            cno_scaling: true,
            cno_ref_dbhz: 45.0,
            ure_over_ura: 2.0 / 3.0,
            iono_residual_fraction: 0.5,
            iono_field: false,
            sigma_doppler_mps: 0.03,
        }
    }
}

impl ErrorModel {
    /// DO-229 airborne multipath, m: 0.13 + 0.53 exp(-el / 10 deg).
    pub fn sigma_multipath_m(el_rad: f64) -> f64 {
        0.13 + 0.53 * (-el_rad.to_degrees() / 10.0).exp()
    }

    /// Receiver noise + multipath, m.
    pub fn sigma_user_m(&self, el_rad: f64, cno_dbhz: f64) -> f64 {
        self.sigma_noise_m.hypot(Self::sigma_multipath_m(el_rad)) * self.cno_factor(cno_dbhz)
    }

    /// Range-rate (Doppler) 1-sigma, m/s.
    pub fn sigma_doppler_mps(&self, cno_dbhz: f64) -> f64 {
        self.sigma_doppler_mps * self.cno_factor(cno_dbhz)
    }

    /// 10^((ref - C/N0)/20) below `cno_ref_dbhz` (tracking noise goes as 1/sqrt(C/N0)), else 1.
    fn cno_factor(&self, cno_dbhz: f64) -> f64 {
        if self.cno_scaling && cno_dbhz > 0.0 && cno_dbhz < self.cno_ref_dbhz {
            10f64.powf((self.cno_ref_dbhz - cno_dbhz) / 20.0)
        } else {
            1.0
        }
    }

    pub fn sigma_ura_m(&self, broadcast_ura_m: f64) -> f64 {
        self.sigma_ura_m.unwrap_or(broadcast_ura_m)
    }

    /// Range checks, each error naming its full key under `prefix` (`solver.model.error`).
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        let k = Keys(prefix);
        // code noise: decimetres for any receiver after smoothing, metres before
        k.above(
            "sigma_noise_m",
            self.sigma_noise_m,
            0.0,
            100.0,
            "must be within 0..100 m (0 excluded)",
        )?;
        if let Some(u) = self.sigma_ura_m {
            // IS-GPS-200: URA index 14 is 3072-6144 m; above, the satellite is unusable
            k.above("sigma_ura_m", u, 0.0, 6144.0, "must be within 0..6144 m (0 excluded)")?;
        }
        // GPS L1 C/A is tracked at about 20-55 dB-Hz
        k.within(
            "cno_ref_dbhz",
            self.cno_ref_dbhz,
            10.0,
            70.0,
            "must be within 10..70 dB-Hz",
        )?;
        // the URA overbounds the orbit/clock error: the nominal part is at most all of it
        k.above(
            "ure_over_ura",
            self.ure_over_ura,
            0.0,
            1.0,
            "must be within 0..1 (0 excluded; ARAIM ADD: 2/3)",
        )?;
        // a residual above the whole delay would be a correction that adds error
        k.within(
            "iono_residual_fraction",
            self.iono_residual_fraction,
            0.0,
            1.0,
            "must be within 0..1 (RTKLIB: 0.5)",
        )?;
        // carrier tracking gives mm/s to cm/s; above 10 m/s a Doppler says nothing
        k.above(
            "sigma_doppler_mps",
            self.sigma_doppler_mps,
            0.0,
            10.0,
            "must be within 0..10 m/s (0 excluded)",
        )
    }
}

/// Which error model weighs the estimate; both covariances are reported, each the
/// sandwich of that estimator (docs/accuracy-and-bounds.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Weights {
    /// The accuracy model's sigmas.
    Accuracy,
    /// The integrity model's sigmas: its elevation shape (DO-229's ionosphere)
    /// estimates better on every recording we have (vertical RMS 2-11% lower).
    Integrity,
}

/// Settings of the measurement model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelConfig {
    pub elevation_mask_deg: f64,
    pub error: ErrorModel,
    /// Without broadcast Klobuchar coefficients this vertical sigma (m, times the
    /// obliquity) covers the ionosphere, whether or not the fallback model is applied.
    pub sigma_iono_uncorrected_vert_m: f64,
    /// Without broadcast coefficients, correct with [`KlobucharParams::FALLBACK_2004`].
    pub iono_fallback: bool,
    /// Replace DO-229's vertical ionospheric residual sigma (9 / 4.5 / 6 m by
    /// geomagnetic latitude) by this, m (times the obliquity): for a known
    /// environment, e.g. a simulation's configured residual.
    pub sigma_iono_vert_m: Option<f64>,
    /// The error model whose sigmas weigh the estimate.
    pub weights: Weights,
    /// The reported accuracy sigmas' scale learnt from the fixes' residuals.
    pub learning: LearningConfig,
}

impl Default for ModelConfig {
    fn default() -> Self {
        ModelConfig {
            elevation_mask_deg: 5.0,
            error: ErrorModel::default(),
            // Klobuchar removes about half of a typical 5-15 m vertical delay; with no
            // correction the whole delay is error (IS-GPS-200 20.3.3.5.2.5 rationale).
            sigma_iono_uncorrected_vert_m: 10.0,
            iono_fallback: true,
            sigma_iono_vert_m: None,
            weights: Weights::Integrity,
            learning: LearningConfig::default(),
        }
    }
}

impl ModelConfig {
    /// Range checks, each error naming its full key under `prefix` (`solver.model`).
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        let k = Keys(prefix);
        k.within(
            "elevation_mask_deg",
            self.elevation_mask_deg,
            -90.0,
            90.0,
            "must be within -90..90 degrees",
        )?;
        // the vertical delay itself is 1-15 m typically, under 100 m in the worst storms
        k.above(
            "sigma_iono_uncorrected_vert_m",
            self.sigma_iono_uncorrected_vert_m,
            0.0,
            100.0,
            "must be within 0..100 m (0 excluded)",
        )?;
        if let Some(v) = self.sigma_iono_vert_m {
            // 0: no ionospheric residual (a simulation, or a dual-frequency user)
            k.within("sigma_iono_vert_m", v, 0.0, 100.0, "must be within 0..100 m")?;
        }
        self.learning.validate(&k.key("learning"))?;
        self.error.validate(&k.key("error"))
    }
}

/// Why an observed satellite is not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unused {
    Ephemeris(EphemerisIssue),
    InvalidPseudorange,
    BelowMask,
    /// Not enough satellites for the whole epoch (reported on every satellite).
    NoSolution,
    /// Excluded by RAIM (this epoch, or held out since).
    Excluded,
    /// Its system is not in `solver.constellations`.
    NotEnabled,
    /// Its signal group's receiver bias is still being learnt
    /// ([`crate::nav::signal_bias`]).
    SignalBiasUnknown,
}

impl Unused {
    pub fn as_str(&self) -> &'static str {
        match self {
            Unused::Ephemeris(e) => e.as_str(),
            Unused::InvalidPseudorange => "invalid pseudorange",
            Unused::BelowMask => "below elevation mask",
            Unused::NoSolution => "no solution",
            Unused::Excluded => "excluded by RAIM",
            Unused::NotEnabled => "constellation not enabled",
            Unused::SignalBiasUnknown => "signal bias being learnt",
        }
    }
}

/// A satellite's measurement ready for linearisation: the position and clock at
/// transmit time do not depend on the receiver position, so they are computed once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prepared {
    pub sat: SatId,
    /// The signal of the pseudorange (the first of an iono-free pair).
    pub signal: Signal,
    pub pseudorange_m: f64,
    pub cno_dbhz: f64,
    /// The receiver's own 1-sigma of this pseudorange, m, when it reports one.
    pub pr_sigma_m: Option<f64>,
    pub state: SatState,
    /// The iono-free pair the pseudorange and clock are of (`nav::iono_free`);
    /// `None`: L1 C/A or E1 alone.
    pub iono_free: Option<Pair>,
}

/// Select the ephemeris and compute the satellite state for one observation.
pub fn prepare(obs: &SatObs, t_rx: &GpsTime, nav: &NavStore) -> Result<Prepared, Unused> {
    let pr = obs.pseudorange_m;
    if !pr.is_finite() || !(PR_MIN_M..=PR_MAX_M).contains(&pr) {
        return Err(Unused::InvalidPseudorange);
    }
    let state = nav
        .state_at_transmit(obs.sat, obs.signal, t_rx, pr)
        .map_err(Unused::Ephemeris)?;
    Ok(Prepared {
        sat: obs.sat,
        signal: obs.signal,
        pseudorange_m: pr,
        cno_dbhz: obs.cno_dbhz,
        pr_sigma_m: obs.pr_sigma_m,
        state,
        iono_free: None,
    })
}

/// The receiver-side context of one linearisation: where we think we are, and when.
#[derive(Debug, Clone, Copy)]
pub struct Receiver {
    pub ecef_m: Vector3<f64>,
    pub lla: Lla,
    pub enu: EnuFrame,
    pub tow_s: f64,
    /// The troposphere's zenith delay here today (MOPS), mapped per satellite.
    pub tropo: MopsZenith,
}

/// Below this distance from the geocentre the position is not yet a place on
/// Earth: no elevation, no mask, no atmosphere (first Gauss-Newton steps).
const MIN_PLACE_RADIUS_M: f64 = 6.0e6;

impl Receiver {
    pub fn new(ecef_m: Vector3<f64>, t: &GpsTime) -> Self {
        let lla = Lla::from_ecef(&ecef_m);
        let cal = t.to_calendar(0.0);
        let doy = day_of_year(cal.year, cal.month, cal.day) as f64;
        Receiver {
            ecef_m,
            lla,
            enu: EnuFrame::at_lla(ecef_m, &lla),
            tow_s: t.tow_s,
            tropo: MopsZenith::new(lla.lat_rad, lla.height_m, doy),
        }
    }

    fn is_placed(&self) -> bool {
        self.ecef_m.norm() > MIN_PLACE_RADIUS_M
    }
}

/// One linearised pseudorange: y = prefit_m, design row [-los^T, 1].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    pub sat: SatId,
    /// Unit vector receiver -> satellite, ECEF.
    pub los: Vector3<f64>,
    /// Observed minus computed, m, excluding the receiver clock.
    pub prefit_m: f64,
    /// Integrity and accuracy sigmas (see [`Atmosphere`]), m.
    pub sigma_m: f64,
    pub sigma_acc_m: f64,
    /// The sigma the estimate weighs the row with (one of the two), m.
    pub sigma_w_m: f64,
    /// The accuracy error split for the covariance: the part independent of the
    /// other rows, m, and the slant ionospheric residual sigma carried as the
    /// shared field ([`crate::nav::iono_field`]; 0 when none), m.
    pub sigma_acc_indep_m: f64,
    pub iono_corr_m: f64,
    pub az_rad: f64,
    pub el_rad: f64,
    pub iono_m: f64,
    pub tropo_m: f64,
}

/// The time derivative of [`sagnac_range_m`]'s Earth-rotation term, m/s:
/// d/dt [OMEGA_E/c (x_s y_r - y_s x_r)] with both ends moving in the Earth-fixed frame.
pub fn sagnac_rate_mps(
    sat_ecef_m: &Vector3<f64>,
    sat_vel_mps: &Vector3<f64>,
    rx_ecef_m: &Vector3<f64>,
    rx_vel_mps: &Vector3<f64>,
) -> f64 {
    let (s, vs, r, vr) = (sat_ecef_m, sat_vel_mps, rx_ecef_m, rx_vel_mps);
    OMEGA_E_RADPS * (vs.x * r.y + s.x * vr.y - vs.y * r.x - s.y * vr.x) / C_MPS
}

/// Geometric range with the Earth-rotation (Sagnac) correction, m: the satellite
/// position is in the ECEF frame of transmit time (IS-GPS-200 20.3.3.4.3.4).
pub fn sagnac_range_m(sat_ecef_m: &Vector3<f64>, rx_ecef_m: &Vector3<f64>) -> (f64, Vector3<f64>) {
    let d = sat_ecef_m - rx_ecef_m;
    let rho = d.norm();
    let sagnac = OMEGA_E_RADPS * (sat_ecef_m.x * rx_ecef_m.y - sat_ecef_m.y * rx_ecef_m.x) / C_MPS;
    (rho + sagnac, d / rho)
}

/// The position-dependent but slowly varying part of a measurement: direction,
/// atmosphere and sigma. It changes by millimetres over metres of receiver motion,
/// so the solver computes it once per epoch near convergence, not every iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Atmosphere {
    pub az_rad: f64,
    pub el_rad: f64,
    pub iono_m: f64,
    pub tropo_m: f64,
    /// Integrity sigma (an overbound: protection levels) ...
    pub sigma_m: f64,
    /// ... and accuracy sigma (the nominal error: reported sigmas, fault
    /// detection), m ...
    pub sigma_acc_m: f64,
    /// ... and the one the estimate weighs with ([`Weights`]), m.
    pub sigma_w_m: f64,
    /// The accuracy error's part independent of the other satellites and its
    /// ionospheric part carried as a field, m (see [`Row`]).
    pub sigma_acc_indep_m: f64,
    pub iono_corr_m: f64,
}

/// Direction, corrections and sigma of one measurement seen from `rx`; the mask applies.
pub fn atmosphere(
    p: &Prepared,
    rx: &Receiver,
    iono: BroadcastIono<'_>,
    cfg: &ModelConfig,
) -> Result<Atmosphere, Unused> {
    let sigma_ura_m = cfg.error.sigma_ura_m(p.state.ura_m);
    let sigma_ure_m = sigma_ura_m * cfg.error.ure_over_ura;
    // an iono-free row: the ARAIM ADD's dual-frequency airborne noise and multipath,
    // both signals' scaled by the combination's factor
    let combination = p.iono_free.map_or(1.0, |pair| pair.noise_factor());
    let user_m = |el: f64| (cfg.error.sigma_user_m(el, p.cno_dbhz) * combination).max(p.pr_sigma_m.unwrap_or(0.0));
    if !rx.is_placed() {
        let el = std::f64::consts::FRAC_PI_2;
        let acc = sigma_ure_m.hypot(user_m(el));
        return Ok(Atmosphere::new(
            (0.0, el),
            (0.0, 0.0),
            sigma_ura_m.hypot(user_m(el)),
            (acc, acc, 0.0),
            cfg.weights,
        ));
    }
    let (az, el) = rx.enu.az_el(&p.state.pos_ecef_m);
    if el < cfg.elevation_mask_deg.to_radians() {
        return Err(Unused::BelowMask);
    }
    // L1's delay and its sigma, scaled to the satellite's own signal (B1I: 1.8 % more,
    // B3I 54 %)
    let iono_factor = p.signal.iono_factor();
    let klobuchar = |m: IonoModel| {
        let mut d = m.delay_l1(rx.lla.lat_rad, rx.lla.lon_rad, az, el, rx.tow_s);
        d.delay_m *= iono_factor;
        d.sigma_m *= iono_factor;
        d
    };
    let uncorrected_sigma_m = cfg.sigma_iono_uncorrected_vert_m * obliquity(el) * iono_factor;
    let known = cfg.sigma_iono_vert_m.map(|v| v * obliquity(el));
    // (delay, integrity sigma, accuracy sigma, whether the residual is the
    // broadcast model's, a field over the pierce points)
    // broadcast model: the satellite's own system's, else the other one known
    let (iono_m, sigma_iono_m, sigma_iono_acc_m, modelled) = match iono.for_system(p.sat.gnss()) {
        // no ionosphere left to model or to bound (higher orders: centimetres)
        _ if p.iono_free.is_some() => (0.0, 0.0, 0.0, false),
        Some(m) => {
            let d = klobuchar(m);
            let acc = d.delay_m.abs() * cfg.error.iono_residual_fraction;
            (d.delay_m, known.unwrap_or(d.sigma_m), known.unwrap_or(acc), true)
        }
        // without the broadcast coefficients the whole delay is the error: as
        // independent per satellite as before (a conservative, large sigma)
        None if cfg.iono_fallback => {
            let d = klobuchar(IonoModel::Gps(&KlobucharParams::FALLBACK_2004));
            let sigma = d.sigma_m.max(uncorrected_sigma_m);
            (d.delay_m, sigma, sigma, false)
        }
        None => (0.0, uncorrected_sigma_m, uncorrected_sigma_m, false),
    };
    let tropo = rx.tropo.slant(el);
    let common2 = tropo.sigma_m.powi(2) + user_m(el).powi(2);
    let sigma_m = (sigma_ura_m.powi(2) + sigma_iono_m.powi(2) + common2).sqrt();
    let sigma_acc_m = (sigma_ure_m.powi(2) + sigma_iono_acc_m.powi(2) + common2).sqrt();
    let field = modelled && cfg.error.iono_field;
    let (indep_iono_m, iono_corr_m) = if field {
        (iono_field::DECORRELATION_VERT_M * obliquity(el), sigma_iono_acc_m)
    } else {
        (sigma_iono_acc_m, 0.0)
    };
    let sigma_acc_indep_m = (sigma_ure_m.powi(2) + indep_iono_m.powi(2) + common2).sqrt();
    Ok(Atmosphere::new(
        (az, el),
        (iono_m, tropo.delay_m),
        sigma_m,
        (sigma_acc_m, sigma_acc_indep_m, iono_corr_m),
        cfg.weights,
    ))
}

impl Atmosphere {
    /// From direction (az, el), delays (iono, tropo), the integrity sigma and the
    /// accuracy sigma with its split (independent, field): the nominal error
    /// never above its overbound (where it would be, its split shrinks alike).
    fn new(
        (az_rad, el_rad): (f64, f64),
        (iono_m, tropo_m): (f64, f64),
        sigma_m: f64,
        (sigma_acc_m, sigma_acc_indep_m, iono_corr_m): (f64, f64, f64),
        weights: Weights,
    ) -> Atmosphere {
        let shrink = if sigma_acc_m > sigma_m {
            sigma_m / sigma_acc_m
        } else {
            1.0
        };
        let sigma_acc_m = sigma_acc_m.min(sigma_m);
        Atmosphere {
            sigma_acc_indep_m: sigma_acc_indep_m * shrink,
            iono_corr_m: iono_corr_m * shrink,
            az_rad,
            el_rad,
            iono_m,
            tropo_m,
            sigma_m,
            sigma_acc_m,
            sigma_w_m: match weights {
                Weights::Accuracy => sigma_acc_m,
                Weights::Integrity => sigma_m,
            },
        }
    }
}

/// Linearise one prepared measurement about the receiver position.
pub fn linearise(p: &Prepared, rx_ecef_m: &Vector3<f64>, a: &Atmosphere) -> Row {
    let (range_m, los) = sagnac_range_m(&p.state.pos_ecef_m, rx_ecef_m);
    Row {
        sat: p.sat,
        los,
        prefit_m: p.pseudorange_m + C_MPS * p.state.clock_s - range_m - a.iono_m - a.tropo_m,
        sigma_m: a.sigma_m,
        sigma_acc_m: a.sigma_acc_m,
        sigma_w_m: a.sigma_w_m,
        sigma_acc_indep_m: a.sigma_acc_indep_m,
        iono_corr_m: a.iono_corr_m,
        az_rad: a.az_rad,
        el_rad: a.el_rad,
        iono_m: a.iono_m,
        tropo_m: a.tropo_m,
    }
}

/// Ionospheric obliquity factor of the thin-shell model, F = 1 + 16 (0.53 - E)^3, E in
/// semicircles (IS-GPS-200 20.3.3.5.2.5).
pub fn obliquity(el_rad: f64) -> f64 {
    1.0 + 16.0 * (0.53 - el_rad / crate::gnss::constants::GPS_PI).powi(3)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn multipath_model_and_cno_scaling() {
        let m = ErrorModel::default();
        assert!((ErrorModel::sigma_multipath_m(0.0) - 0.66).abs() < 1e-12);
        assert!((ErrorModel::sigma_multipath_m(90f64.to_radians()) - (0.13 + 0.53 * (-9f64).exp())).abs() < 1e-12);
        let strong = m.sigma_user_m(0.5, 50.0);
        let weak = m.sigma_user_m(0.5, 35.0);
        assert!((weak / strong - 10f64.powf(0.5)).abs() < 1e-9);
        let fixed = ErrorModel {
            cno_scaling: false,
            ..m
        };
        assert_eq!(fixed.sigma_user_m(0.5, 35.0), strong);
    }

    #[test]
    fn sagnac_correction_size() {
        // A satellite due "east" in longitude of the receiver: the Sagnac term reaches tens of m.
        let rx = Vector3::new(6_378_137.0, 0.0, 0.0);
        let sat = Vector3::new(20_000_000.0, 15_000_000.0, 5_000_000.0);
        let (r, los) = sagnac_range_m(&sat, &rx);
        let geo = (sat - rx).norm();
        let expected = OMEGA_E_RADPS * (sat.x * rx.y - sat.y * rx.x) / C_MPS;
        assert!((r - geo - expected).abs() < 1e-9);
        assert!(expected.abs() > 20.0);
        assert!((los.norm() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn day_of_year_leap() {
        assert_eq!(day_of_year(2020, 6, 25), 177);
        assert_eq!(day_of_year(2021, 1, 1), 1);
        assert_eq!(day_of_year(2021, 12, 31), 365);
    }
}
