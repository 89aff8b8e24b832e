//! Residual-based RAIM on the epoch's weighted least squares (docs/
//! integrity.md): the chi-square test of the weighted residuals, with the
//! filter's predicted clock as one more row in clock-aided mode (one more
//! degree of freedom: detection with four satellites), the row most likely at
//! fault, and the weighted-RAIM slope protection levels (Walter & Enge 1995).

use nalgebra::Matrix2;
use serde::{Deserialize, Serialize};

use super::profile::{AlertLimits, Profile};
use super::stats::{chi2_inv_upper, normal_q_inv};
use crate::check::{ConfigError, Keys};
use crate::gnss::sat_id::SatId;
use crate::nav::wls::{clock_design, design_row, isb_prior, unknowns, Prior, UnkVector, WlsFix};
use crate::obs::MAX_SV;

/// Integrity settings, each with its source.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RaimConfig {
    /// False-alarm probability per test (1e-5: the RTCA DO-229 RAIM budget, per sample).
    pub p_fa: f64,
    /// Missed-detection probability (1e-3: DO-229 RAIM).
    pub p_md: f64,
    /// The operation `available` is judged for (`profile` module): its alert limits.
    pub profile: Profile,
    /// `custom` only: the alert limits, m (no `val_m`: horizontal only), and the
    /// MHSS accuracy limits (unset: not checked). A named profile fixes them:
    /// giving them with one is an error, never a silent override.
    pub hal_m: Option<f64>,
    pub val_m: Option<f64>,
    pub emt_limit_m: Option<f64>,
    pub sigma_acc_up_limit_m: Option<f64>,
    /// Rows RAIM may exclude at one epoch (0: detection only; at most 2).
    pub max_exclusions: usize,
    /// An excluded satellite returns once its residuals have been clean this long, s.
    pub exclusion_hold_s: f64,
    /// How the protection levels are computed.
    pub protection: Protection,
    /// Beside a clock-aided fix, also the snapshot receiver's integrity (its fix
    /// tested, excluded and protected alike, for comparison): twice the protection
    /// work, so only when someone reads it (`integrity_snapshot`).
    pub snapshot_beside: bool,
}

/// Protection-level method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Protection {
    /// ARAIM multiple-hypothesis solution separation (the ADD's; `araim` module).
    Mhss,
    /// Weighted-RAIM slopes (Walter & Enge 1995): cheaper, single-fault only.
    Wraim,
}

impl Protection {
    pub fn as_str(&self) -> &'static str {
        match self {
            Protection::Mhss => "mhss",
            Protection::Wraim => "wraim",
        }
    }
}

impl Default for RaimConfig {
    fn default() -> Self {
        RaimConfig {
            p_fa: 1e-5,
            p_md: 1e-3,
            profile: Profile::default(),
            hal_m: None,
            val_m: None,
            emt_limit_m: None,
            sigma_acc_up_limit_m: None,
            max_exclusions: 2,
            // a few minutes of clean residuals: longer than a multipath or ramp episode's quiet spells
            exclusion_hold_s: 120.0,
            protection: Protection::Mhss,
            snapshot_beside: false,
        }
    }
}

impl RaimConfig {
    /// Range checks, each error naming its full key under `prefix` (`solver.raim`).
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        let k = Keys(prefix);
        // a test that alarms or misses half the time detects nothing
        let half = "must be within 0..0.5 (0 excluded)";
        k.check("p_fa", self.p_fa, self.p_fa > 0.0 && self.p_fa < 0.5, half)?;
        k.check("p_md", self.p_md, self.p_md > 0.0 && self.p_md < 0.5, half)?;
        self.validate_limits(&k)?;
        k.check(
            "max_exclusions",
            self.max_exclusions as f64,
            self.max_exclusions <= 2,
            "must be 0, 1 or 2",
        )?;
        k.within(
            "exclusion_hold_s",
            self.exclusion_hold_s,
            0.0,
            86400.0,
            "must be within 0..86400 s (at most a day)",
        )
    }

    /// The custom-only keys: required (`hal_m`) and in range with `custom`, absent
    /// with a named profile.
    fn validate_limits(&self, k: &Keys) -> Result<(), ConfigError> {
        let custom_only = [
            ("hal_m", self.hal_m),
            ("val_m", self.val_m),
            ("emt_limit_m", self.emt_limit_m),
            ("sigma_acc_up_limit_m", self.sigma_acc_up_limit_m),
        ];
        if self.profile != Profile::Custom {
            if let Some((name, _)) = custom_only.iter().find(|(_, v)| v.is_some()) {
                return Err(ConfigError::Key {
                    key: k.key(name),
                    message: format!(
                        "only with profile = \"custom\": the profile \"{}\" fixes its limits (set profile = \"custom\" \
                         with hal_m and val_m to use your own)",
                        self.profile
                    ),
                });
            }
            return Ok(());
        }
        let Some(hal_m) = self.hal_m else {
            return Err(ConfigError::Key {
                key: k.key("hal_m"),
                message: "profile = \"custom\" needs hal_m (and val_m, unless horizontal only)".into(),
            });
        };
        // LPV-200: 40 / 35 m; the widest (oceanic, 4 NM) HAL is 7.4 km
        let limit = "must be within 0..10000 m (0 excluded)";
        k.above("hal_m", hal_m, 0.0, 1e4, limit)?;
        if let Some(v) = self.val_m {
            k.above("val_m", v, 0.0, 1e4, limit)?;
        }
        // ARAIM ADD LPV-200: EMT 15 m, sigma_acc,up 1.87 m
        if let Some(v) = self.emt_limit_m {
            k.above("emt_limit_m", v, 0.0, 1000.0, "must be within 0..1000 m (0 excluded)")?;
        }
        if let Some(v) = self.sigma_acc_up_limit_m {
            k.above(
                "sigma_acc_up_limit_m",
                v,
                0.0,
                100.0,
                "must be within 0..100 m (0 excluded)",
            )?;
        }
        Ok(())
    }

    /// The limits `available` is judged against (validated: `custom` has its `hal_m`).
    pub fn limits(&self) -> AlertLimits {
        AlertLimits::of(self.profile).unwrap_or(AlertLimits {
            profile: Profile::Custom,
            hal_m: self.hal_m.unwrap_or(f64::NAN),
            val_m: self.val_m,
            emt_limit_m: self.emt_limit_m,
            sigma_acc_up_limit_m: self.sigma_acc_up_limit_m,
        })
    }
}

/// Thresholds per degree of freedom and K_md, each computed once, when first
/// needed (inverting the chi-square distribution costs ~100 us).
#[derive(Debug, Clone, PartialEq)]
pub struct RaimTables {
    cfg: RaimConfig,
    /// chi2_inv(1 - P_FA, dof) for dof = 1 ..= MAX_SV.
    chi2: [Option<f64>; MAX_SV + 1],
    k_md: f64,
}

impl RaimTables {
    pub fn new(cfg: &RaimConfig) -> Self {
        RaimTables {
            cfg: *cfg,
            chi2: [None; MAX_SV + 1],
            k_md: normal_q_inv(cfg.p_md),
        }
    }

    /// A single row's normalised residual beyond this fails the test (1 dof).
    pub fn row_limit(&mut self) -> f64 {
        self.threshold(1).sqrt()
    }

    /// chi2_inv(1 - P_FA, dof), memoised.
    pub fn threshold(&mut self, dof: usize) -> f64 {
        let p_fa = self.cfg.p_fa;
        *self.chi2[dof.min(MAX_SV)].get_or_insert_with(|| chi2_inv_upper(p_fa, dof.min(MAX_SV)))
    }
}

/// Which row a detected fault most likely sits in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Suspect {
    Satellite(SatId),
    Clock,
}

/// One epoch's RAIM result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Integrity {
    Available(Raim),
    /// Why nothing could be said (never a made-up number).
    Unavailable(&'static str),
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Raim {
    pub clock_aided: bool,
    pub rows: usize,
    pub dof: usize,
    /// Sum of squared weighted residuals, and its threshold chi2_inv(1 - P_FA, dof).
    pub statistic: f64,
    pub threshold: f64,
    pub fault_detected: bool,
    /// With a detection: the row with the largest normalised residual.
    pub suspect: Option<Suspect>,
    pub hpl_m: f64,
    pub vpl_m: f64,
    /// The profile and limits `available` is judged against.
    pub limits: AlertLimits,
    pub protection: Protection,
    /// MHSS only: effective monitor threshold and accuracy sigma of up, m.
    pub emt_m: Option<f64>,
    pub sigma_acc_up_m: Option<f64>,
}

impl Raim {
    /// Protection levels within the profile's alert limits and nothing detected
    /// (a profile without VAL judges the horizontal only).
    pub fn available(&self) -> bool {
        !self.fault_detected
            && self
                .limits
                .admit(self.hpl_m, self.vpl_m, self.emt_m, self.sigma_acc_up_m)
    }
}

/// The chi-square test of a fix's residuals alone: what the noise scale learns from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChiSquare {
    pub statistic: f64,
    pub dof: usize,
    pub fault_detected: bool,
}

impl Integrity {
    /// The test this integrity was judged on, when there was one.
    pub fn chi_square(&self) -> Option<ChiSquare> {
        match self {
            Integrity::Available(r) => Some(ChiSquare {
                statistic: r.statistic,
                dof: r.dof,
                fault_detected: r.fault_detected,
            }),
            Integrity::Unavailable(_) => None,
        }
    }
}

/// RAIM over the fix's rows (and the clock prior, snapshot position model only).
/// The test weighs the rows by their accuracy sigmas (the nominal errors it must
/// not alarm on, and the estimate's own weights); the fault-free part of the
/// protection levels is the fix's bounding (integrity) covariance.
pub fn raim(fix: &WlsFix, prior: Option<&Prior>, tables: &mut RaimTables) -> Integrity {
    let clock_row = prior.filter(|p| p.rows == 1);
    let t = match test(fix, clock_row, tables) {
        Ok(t) => t,
        Err(why) => return Integrity::Unavailable(why),
    };
    let k_md = tables.k_md;
    // the fault-free error of the estimate, bounded: the integrity sandwich
    let cov_en: Matrix2<f64> = fix.cov_int_enu.fixed_view::<2, 2>(0, 0).into_owned();
    let sigma_major = cov_en.symmetric_eigenvalues().max().max(0.0).sqrt();
    let sigma_up = fix.cov_int_enu[(2, 2)].max(0.0).sqrt();
    let fault_detected = t.statistic > t.threshold;
    Integrity::Available(Raim {
        clock_aided: clock_row.is_some(),
        rows: t.rows,
        dof: t.dof,
        statistic: t.statistic,
        threshold: t.threshold,
        fault_detected,
        suspect: fault_detected.then(|| t.worst.map(|w| w.1)).flatten(),
        hpl_m: t.hslope * t.threshold.sqrt() + k_md * sigma_major,
        vpl_m: t.vslope * t.threshold.sqrt() + k_md * sigma_up,
        limits: tables.cfg.limits(),
        protection: Protection::Wraim,
        emt_m: None,
        sigma_acc_up_m: None,
    })
}

/// The snapshot receiver's test of a clock-aided epoch: the aided fix's rows and
/// residuals without the clock row. The post-fit residuals of a linear fit do not
/// depend on where it is linearised, so this is the test of the snapshot fix
/// itself, without solving it (nor its covariances, which only its protection
/// levels would need).
pub fn snapshot_chi_square(aided: &WlsFix, tables: &mut RaimTables) -> Option<ChiSquare> {
    test(aided, None, tables).ok().map(|t| ChiSquare {
        statistic: t.statistic,
        dof: t.dof,
        fault_detected: t.statistic > t.threshold,
    })
}

/// The chi-square test of [`raim`] and the slopes of its protection levels.
struct Test {
    rows: usize,
    dof: usize,
    statistic: f64,
    threshold: f64,
    vslope: f64,
    hslope: f64,
    /// The largest normalised residual and whose it is.
    worst: Option<(f64, Suspect)>,
}

fn test(fix: &WlsFix, clock_row: Option<&Prior>, tables: &mut RaimTables) -> Result<Test, &'static str> {
    let rows = fix.rows.len() + usize::from(clock_row.is_some());
    let Some(dof) = rows.checked_sub(unknowns(&fix.rows)).filter(|d| *d >= 1) else {
        return Err("no redundancy: fewer than five rows");
    };
    let test_rows = || {
        let sats = fix.rows.iter().zip(&fix.residuals_m).map(|(r, v)| TestRow {
            g: design_row(r),
            sigma_m: r.sigma_acc_m,
            resid_m: *v,
            who: Suspect::Satellite(r.sat),
        });
        let clock = clock_row.map(|p| TestRow {
            g: clock_design(),
            sigma_m: p.clock_var().acc_m2.sqrt(),
            resid_m: p.mean[3] - fix.clock_bias_m,
            who: Suspect::Clock,
        });
        sats.chain(clock)
    };
    let (mut n, mut b) = (isb_prior(), UnkVector::zeros());
    for t in test_rows() {
        let w = t.weight();
        n += t.g * t.g.transpose() * w;
        b += t.g * (w * t.resid_m);
    }
    let Some(cov) = n.try_inverse() else {
        return Err("singular geometry");
    };
    // the accuracy-weighted solution is this far from the fix
    let dx = cov * b;
    let rot = fix.receiver.enu.rot;
    let mut stat = 0.0;
    let (mut vslope, mut hslope) = (0.0f64, 0.0f64);
    let mut worst: Option<(f64, Suspect)> = None;
    for t in test_rows() {
        let w = t.weight();
        let resid = t.resid_m - t.g.dot(&dx);
        // S_i = cov g w: the row's weight in the estimate; P_ii = 1 - g' S_i
        let s = cov * t.g * w;
        let p_ii = (1.0 - t.g.dot(&s)).max(1e-12);
        let enu = rot * s.xyz();
        vslope = vslope.max(enu.z.abs() * t.sigma_m / p_ii.sqrt());
        hslope = hslope.max(enu.x.hypot(enu.y) * t.sigma_m / p_ii.sqrt());
        stat += w * resid * resid;
        let normalised = resid.abs() / (t.sigma_m * p_ii.sqrt());
        if worst.is_none_or(|(n, _)| normalised > n) {
            worst = Some((normalised, t.who));
        }
    }
    if !stat.is_finite() {
        return Err("non-finite residuals");
    }
    Ok(Test {
        rows,
        dof,
        statistic: stat,
        threshold: tables.threshold(dof),
        vslope,
        hslope,
        worst,
    })
}

/// One row of the test: design row, sigma, residual at the fix, and whose it is.
struct TestRow {
    g: UnkVector,
    sigma_m: f64,
    resid_m: f64,
    who: Suspect,
}

impl TestRow {
    fn weight(&self) -> f64 {
        1.0 / (self.sigma_m * self.sigma_m)
    }
}
