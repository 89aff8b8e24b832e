//! Fault detection and exclusion over the epoch's fix: when the chi-square test
//! fails, the row at fault is found by leave-one-out re-solves (satellites and,
//! clock-aided, the predicted clock), the remainder re-tested, and a second
//! exclusion tried when one is not enough and redundancy remains. Excluded
//! satellites are held out of later epochs until their residuals have been clean
//! for a while (`HoldOut`), so a fault is not re-admitted between its spikes.

use arrayvec::ArrayVec;

use crate::config::SolverConfig;
use crate::gnss::sat_id::SatId;
use crate::gnss::time::GpsTime;
use crate::integrity::araim::{protection, AraimUnavailable, RowKind};
use crate::integrity::raim::{raim, Integrity, Protection, RaimTables, Suspect};
use crate::nav::measurement::Row;
use crate::nav::wls::{clock_terms_m, design_row, isb_prior, Prior, WlsFix};
use crate::obs::MAX_SV;

/// The rows excluded at one epoch (at most two: `RaimConfig::max_exclusions`).
pub type Excluded = ArrayVec<Suspect, 2>;

/// The epoch's fix after detection and exclusion.
#[derive(Debug, Clone)]
pub struct Checked {
    pub fix: WlsFix,
    /// The predicted clock is still one of the fix's rows (not excluded).
    pub clock_used: bool,
    pub integrity: Integrity,
    pub excluded: Excluded,
}

/// Test the fix; on a detection, search for the exclusion that leaves a fix passing
/// the test with the smallest normalised statistic (one row, then two).
pub fn detect_and_exclude(fix: WlsFix, prior: Option<&Prior>, tables: &mut RaimTables, cfg: &SolverConfig) -> Checked {
    let integrity = test(&fix, prior, tables, cfg);
    let detected = matches!(integrity, Integrity::Available(r) if r.fault_detected);
    let max = cfg.raim.max_exclusions.min(2);
    if detected && max > 0 {
        if let Some(best) = search(&fix, prior, tables, cfg, max) {
            return best;
        }
    }
    Checked {
        clock_used: prior.is_some(),
        fix,
        integrity,
        excluded: Excluded::new(),
    }
}

/// The chi-square test, with the protection levels of the configured method; the
/// MHSS solution-separation test detects too (its levels hold only when it passes).
fn test(fix: &WlsFix, prior: Option<&Prior>, tables: &mut RaimTables, cfg: &SolverConfig) -> Integrity {
    let mut r = match raim(fix, prior, tables) {
        Integrity::Available(r) => r,
        unavailable => return unavailable,
    };
    if cfg.raim.protection == Protection::Mhss {
        let m = match protection(fix, prior.filter(|p| p.rows == 1), &cfg.araim) {
            Ok(m) => m,
            Err(e) => return Integrity::Unavailable(mhss_reason(&e)),
        };
        r.protection = Protection::Mhss;
        r.hpl_m = m.hpl_m;
        r.vpl_m = m.vpl_m;
        r.emt_m = Some(m.emt_m);
        r.sigma_acc_up_m = Some(m.sigma_acc_up_m);
        if m.fault_detected && !r.fault_detected {
            r.fault_detected = true;
            r.suspect = m.worst.map(|w| match w {
                RowKind::Satellite(prn) => Suspect::Satellite(prn),
                RowKind::Clock => Suspect::Clock,
            });
        }
    }
    Integrity::Available(r)
}

fn mhss_reason(e: &AraimUnavailable) -> &'static str {
    match e {
        AraimUnavailable::TooFewRows(_) => "MHSS: too few rows for single-fault subsets",
        AraimUnavailable::TooManyRows(_) => "MHSS: too many rows",
        AraimUnavailable::BadInput(why) => why,
        AraimUnavailable::Singular => "MHSS: singular geometry",
        AraimUnavailable::SubsetSingular(_) => "MHSS: a likely fault mode leaves an unsolvable subset",
        AraimUnavailable::NotMonitored(_) => "MHSS: unmonitored fault modes exceed the integrity budget",
    }
}

/// The candidates: every satellite row, and the clock row when there is one.
fn candidates(fix: &WlsFix, prior: Option<&Prior>) -> ArrayVec<Suspect, { MAX_SV + 1 }> {
    let mut c: ArrayVec<Suspect, { MAX_SV + 1 }> = fix.rows.iter().map(|r| Suspect::Satellite(r.sat)).collect();
    if prior.is_some_and(|p| p.rows == 1) {
        c.push(Suspect::Clock);
    }
    c
}

fn search(
    fix: &WlsFix,
    prior: Option<&Prior>,
    tables: &mut RaimTables,
    cfg: &SolverConfig,
    max: usize,
) -> Option<Checked> {
    let cands = candidates(fix, prior);
    let mut best: Option<(f64, Checked)> = None;
    for i in 0..cands.len() {
        consider(&mut best, fix, prior, tables, cfg, &[cands[i]]);
    }
    if best.is_none() && max >= 2 {
        for i in 0..cands.len() {
            for j in i + 1..cands.len() {
                consider(&mut best, fix, prior, tables, cfg, &[cands[i], cands[j]]);
            }
        }
    }
    best.map(|(_, c)| c)
}

/// Re-solve without `out`; keep it when the remainder passes and beats `best`.
fn consider(
    best: &mut Option<(f64, Checked)>,
    fix: &WlsFix,
    prior: Option<&Prior>,
    tables: &mut RaimTables,
    cfg: &SolverConfig,
    out: &[Suspect],
) {
    let clock_used = prior.is_some() && !out.contains(&Suspect::Clock);
    let prior = prior.filter(|_| clock_used);
    let keep = |r: &Row| !out.contains(&Suspect::Satellite(r.sat));
    let Ok(sub) = fix.refit(keep, prior, cfg.wls()) else {
        return;
    };
    let Integrity::Available(r) = test(&sub, prior, tables, cfg) else {
        return; // no redundancy left: the exclusion cannot be verified
    };
    let score = r.statistic / r.threshold;
    if r.fault_detected || best.as_ref().is_some_and(|(s, _)| *s <= score) {
        return;
    }
    let checked = Checked {
        fix: sub,
        clock_used,
        integrity: Integrity::Available(r),
        excluded: out.iter().copied().collect(),
    };
    *best = Some((score, checked));
}

/// Satellites excluded at earlier epochs, each with the time its residuals
/// became clean again (none while they are not).
#[derive(Debug, Clone, Default)]
pub struct HoldOut {
    entries: ArrayVec<(SatId, Option<GpsTime>), MAX_SV>,
}

impl HoldOut {
    pub fn contains(&self, sat: SatId) -> bool {
        self.entries.iter().any(|(p, _)| *p == sat)
    }

    pub fn sats(&self) -> impl Iterator<Item = SatId> + '_ {
        self.entries.iter().map(|(p, _)| *p)
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Hold a newly excluded satellite out (its clean time restarts).
    pub fn add(&mut self, sat: SatId) {
        self.entries.retain(|(p, _)| *p != sat);
        if !self.entries.is_full() {
            self.entries.push((sat, None));
        }
    }

    /// Record whether a held-out satellite's residual against the epoch's fix is
    /// clean; true when it has been clean for `hold_s` and is re-admitted.
    pub fn review(&mut self, sat: SatId, clean: bool, t: &GpsTime, hold_s: f64) -> bool {
        let Some(i) = self.entries.iter().position(|(p, _)| *p == sat) else {
            return false;
        };
        let since = &mut self.entries[i].1;
        if !clean {
            *since = None;
            return false;
        }
        let start = *since.get_or_insert(*t);
        if t.diff_s(&start) >= hold_s {
            self.entries.remove(i);
            return true;
        }
        false
    }
}

/// A held-out satellite's residual against a fix it took no part in, normalised
/// by its predicted accuracy sigma (its own and the fix's, both from the accuracy
/// model, as the detection test has them): a 1-dof test statistic.
pub fn normalised_prediction_residual(fix: &WlsFix, row: &Row) -> f64 {
    let info = fix
        .rows
        .iter()
        .map(|r| design_row(r) * design_row(r).transpose() / (r.sigma_acc_m * r.sigma_acc_m))
        .fold(isb_prior(), |sum, n| sum + n);
    let g = design_row(row);
    let fix_var = info.try_inverse().map_or(f64::INFINITY, |cov| g.dot(&(cov * g)));
    let var = row.sigma_acc_m * row.sigma_acc_m + fix_var;
    prediction_residual_m(fix, row) / var.sqrt()
}

/// A row's residual against a fix it may have taken no part in, m: the row
/// linearised at the fix's position, less the fix's clock terms.
pub fn prediction_residual_m(fix: &WlsFix, row: &Row) -> f64 {
    row.prefit_m - clock_terms_m(&design_row(row), &fix.unknowns())
}
