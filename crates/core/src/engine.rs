//! The per-epoch engine: one synchronous entry point shared by replay, the
//! daemon and the simulator. select -> prepare -> solve -> report.

use arrayvec::ArrayVec;

use crate::config::SolverConfig;
use crate::exclusion::{
    detect_and_exclude, normalised_prediction_residual, prediction_residual_m, Checked, Excluded, HoldOut,
};
use crate::gnss::constants::C_MPS;
use crate::gnss::ephemeris::NavStore;
use crate::gnss::sat_id::SatId;
use crate::gnss::signal::Signal;
use crate::gnss::time::GpsTime;
use crate::integrity::raim::{snapshot_chi_square, ChiSquare, Integrity, RaimTables, Suspect};
use crate::nav::clock::ClockModel;
use crate::nav::filter::{ClockFilter, ClockState, DriftMeasurement, FilterConfig, Prediction, MS_M};
use crate::nav::iono_free::{self, Combined, Frequencies};
use crate::nav::measurement::{atmosphere, linearise, prepare, sagnac_range_m, Prepared, Unused};
use crate::nav::noise::NoiseScale;
use crate::nav::oscillator::{Oscillator, OscillatorError};
use crate::nav::signal_bias::{GroupKey, SignalBiases};
use crate::nav::smoothing::Smoother;
use crate::nav::velocity::{self, NoVelocity, VelocityFix};
use crate::nav::wls::{solve, NoFix, Prior, Rejections, UnkVector, WlsFix, CLOCK};
use crate::obs::{EpochObs, MAX_SV};

/// What the engine says about one satellite of the epoch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SatReport {
    pub sat: SatId,
    pub el_rad: Option<f64>,
    pub az_rad: Option<f64>,
    pub cno_dbhz: f64,
    pub residual_m: Option<f64>,
    pub sigma_m: Option<f64>,
    pub iono_m: Option<f64>,
    pub tropo_m: Option<f64>,
    /// `None` when used.
    pub unused: Option<Unused>,
    /// The signal or iono-free pair measured with (`"L1CA"`, `"E1+E5b"`), said
    /// when `solver.frequencies` is dual or a satellite's signal is not its
    /// system's first choice (`"B3I"`).
    pub signal: Option<&'static str>,
}

/// How the epoch's fix was made.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// From this epoch's satellites alone.
    Snapshot,
    /// With the filter's predicted clock as one more measurement.
    ClockAided,
}

impl Mode {
    pub fn as_str(&self) -> &'static str {
        match self {
            Mode::Snapshot => "snapshot",
            Mode::ClockAided => "clock-aided",
        }
    }
}

/// The receiver clock as the filter sees it at the epoch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClockReport {
    pub state: ClockState,
    /// A whole-millisecond receiver clock step found at this epoch.
    pub jump_ms: Option<i64>,
    /// The clock did something its model cannot explain; the filter restarted.
    pub anomaly: bool,
}

/// Integrity as a snapshot receiver would have it, computed beside the clock-aided
/// solution so that the two can be compared epoch by epoch.
#[derive(Debug, Clone, PartialEq)]
pub struct SideIntegrity {
    pub integrity: Integrity,
    pub excluded: Excluded,
}

/// The result of one epoch.
#[derive(Debug, Clone)]
pub struct EpochOutcome {
    pub time: GpsTime,
    pub leap_s: Option<i32>,
    pub mode: Mode,
    /// The fix after fault detection and exclusion.
    pub fix: Result<WlsFix, NoFix>,
    /// The filter's clock (also when there is no fix: the coasting prediction).
    pub clock: Option<ClockReport>,
    /// RAIM on the epoch's fix (clock-aided when the fix was).
    pub integrity: Integrity,
    /// Rows RAIM excluded at this epoch.
    pub excluded: Excluded,
    /// Satellites held out since an earlier exclusion (their residuals not yet clean
    /// for `exclusion_hold_s`).
    pub held_out: ArrayVec<SatId, MAX_SV>,
    /// Snapshot RAIM of the same epoch, when the engine runs the clock filter.
    pub integrity_snapshot: Option<SideIntegrity>,
    pub sats: ArrayVec<SatReport, MAX_SV>,
    /// Velocity and clock drift from the Dopplers at the final fix.
    pub velocity: Result<VelocityFix, NoVelocity>,
}

impl SideIntegrity {
    /// A fault was detected at this epoch (whether or not it could be excluded).
    pub fn fault_detected(&self) -> bool {
        !self.excluded.is_empty() || matches!(self.integrity, Integrity::Available(r) if r.fault_detected)
    }
}

impl EpochOutcome {
    /// A fault was detected at this epoch (whether or not it could be excluded).
    pub fn fault_detected(&self) -> bool {
        !self.excluded.is_empty() || matches!(self.integrity, Integrity::Available(r) if r.fault_detected)
    }
}

/// The engine and what it carries across epochs.
#[derive(Debug, Clone)]
pub struct Engine {
    cfg: SolverConfig,
    raim: RaimTables,
    smoother: Smoother,
    filter: Option<ClockFilter>,
    /// Last solution [x, y, z, c dt, ISB...]: the next Gauss-Newton start.
    last: Option<UnkVector>,
    held_out: HoldOut,
    /// The learnt scale of the reported accuracy sigmas, and whether it was learnt
    /// with the broadcast ionosphere.
    noise: NoiseScale,
    /// Which broadcast ionospheres (GPS's, BeiDou's) the scale was learnt under.
    iono_known: (bool, bool),
    /// The same for the Doppler solve's sigmas: a receiver that moves sees
    /// Dopplers several times noisier than one that stands (tracking under
    /// dynamics), which no C/N0 model tells.
    doppler_noise: NoiseScale,
    /// The receiver's biases between a system's signal groups.
    biases: SignalBiases,
}

impl Default for Engine {
    fn default() -> Self {
        Engine::new(SolverConfig::default())
    }
}

/// What the common-mode innovation says about the receiver clock.
enum ClockEvent {
    Nominal,
    Jump(i64),
    Anomaly,
}

/// One epoch's solution before it is reported.
struct Solved {
    mode: Mode,
    checked: Result<Checked, NoFix>,
    clock: Option<ClockReport>,
    side: Option<SideIntegrity>,
    /// The satellites' own (snapshot) test of the epoch: what the noise scale learns
    /// from, for the clock row's variance is the deflated, conservative one and
    /// would pull the scale down.
    snapshot_test: Option<ChiSquare>,
    /// The velocity, when the solve needed it already (the filter's drift).
    velocity: Option<Result<VelocityFix, NoVelocity>>,
}

impl Engine {
    /// The engine a configuration asks for: clock-aided with the named oscillator,
    /// or snapshot only when it is "none".
    pub fn from_config(solver: SolverConfig, filter: &FilterConfig) -> Result<Engine, OscillatorError> {
        Ok(match Oscillator::resolve(&filter.oscillator)? {
            None => Engine::new(solver),
            Some(osc) => Engine::with_filter(
                solver,
                ClockFilter::new(ClockModel::from_oscillator(&osc), filter.clone()),
            ),
        })
    }

    /// Snapshot positioning only.
    pub fn new(cfg: SolverConfig) -> Self {
        Engine {
            cfg,
            raim: RaimTables::new(&cfg.raim),
            smoother: Smoother::new(cfg.smoothing_window_s, cfg.smoothing_step_gate_m),
            filter: None,
            last: None,
            held_out: HoldOut::default(),
            noise: NoiseScale::new(cfg.model.learning),
            iono_known: (false, false),
            doppler_noise: NoiseScale::new(cfg.model.learning),
            biases: SignalBiases::default(),
        }
    }

    /// Clock-aided positioning with the position + four-state clock filter.
    pub fn with_filter(cfg: SolverConfig, filter: ClockFilter) -> Self {
        Engine {
            filter: Some(filter.with_weights(cfg.model.weights)),
            ..Engine::new(cfg)
        }
    }

    pub fn config(&self) -> &SolverConfig {
        &self.cfg
    }

    /// Compute the snapshot receiver's exclusions and protection levels beside
    /// the clock-aided ones (`solver.raim.snapshot_beside`) from the next epoch
    /// on: the daemon turns it on while a client asks for them.
    pub fn set_snapshot_beside(&mut self, on: bool) {
        self.cfg.raim.snapshot_beside = on;
    }

    /// The clock filter, when the engine runs one.
    pub fn filter(&self) -> Option<&ClockFilter> {
        self.filter.as_ref()
    }

    /// The learnt factor on the reported accuracy sigmas.
    pub fn accuracy_scale(&self) -> f64 {
        self.noise.scale()
    }

    pub fn step(&mut self, raw: &EpochObs, nav: &NavStore) -> EpochOutcome {
        let mut obs = raw.clone();
        let combined = match self.cfg.frequencies {
            Frequencies::Dual => iono_free::combine_epoch(&mut obs, nav),
            Frequencies::Single => ArrayVec::new(),
        };
        let seconds: ArrayVec<Option<Signal>, MAX_SV> = combined.iter().map(|c| c.map(|c| c.pair.second)).collect();
        self.smoother.apply_signals(&mut obs, &seconds);
        let obs = &obs;
        let mut prepared: ArrayVec<Prepared, MAX_SV> = ArrayVec::new();
        let mut held: ArrayVec<Prepared, MAX_SV> = ArrayVec::new();
        let mut rejected = Rejections::new();
        for (i, o) in obs.sats.iter().enumerate() {
            if !self.cfg.constellations.contains(o.sat.gnss()) {
                rejected.push((o.sat, Unused::NotEnabled));
                continue;
            }
            let one = match combined.get(i).copied().flatten() {
                Some(c) => iono_free::prepare_combined(o, &c, &obs.time, nav),
                None => prepare(o, &obs.time, nav),
            };
            match one {
                Ok(p) if self.held_out.contains(p.sat) => {
                    held.push(p);
                    rejected.push((p.sat, Unused::Excluded));
                }
                Ok(p) => prepared.push(p),
                Err(why) => rejected.push((o.sat, why)),
            }
        }
        let learning = self.correct_signal_biases(&mut prepared, &mut held, &mut rejected);
        let mut solve_rejected = Rejections::new();
        let solved = match self.filter.as_ref().and_then(|f| f.predict(&obs.time)) {
            Some(pred) => self.aided(pred, &prepared, obs, nav, &mut solve_rejected),
            None => {
                let checked = self.snapshot(&prepared, obs, nav, &mut solve_rejected);
                let velocity = self.velocity(checked.as_ref().ok().map(|c| &c.fix), &prepared, obs, None);
                if let (Some(f), Ok(c)) = (self.filter.as_mut(), &checked) {
                    f.init(&c.fix, obs.time);
                    if let Some(d) = drift_of(&velocity) {
                        f.measure_drift(&d);
                    }
                }
                let side = self.filter.as_ref().and(checked.as_ref().ok()).map(|c| SideIntegrity {
                    integrity: c.integrity,
                    excluded: c.excluded.clone(),
                });
                Solved {
                    mode: Mode::Snapshot,
                    snapshot_test: checked.as_ref().ok().and_then(|c| c.integrity.chi_square()),
                    checked,
                    clock: None,
                    side,
                    velocity: Some(velocity),
                }
            }
        };
        let velocity = match solved.velocity {
            Some(v) => v,
            None => self.velocity(solved.checked.as_ref().ok().map(|c| &c.fix), &prepared, obs, None),
        };
        if let Some(f) = self.filter.as_mut() {
            f.set_velocity(
                velocity
                    .as_ref()
                    .ok()
                    .map(|v| (v.ecef_mps, v.cov.fixed_view::<3, 3>(0, 0).into_owned())),
            );
        }
        rejected.extend(solve_rejected);
        let (mut fix, integrity, excluded) = match solved.checked {
            Ok(c) => (Ok(c.fix), c.integrity, c.excluded),
            Err(e) => (Err(e), Integrity::Unavailable("no fix"), Excluded::new()),
        };
        self.hold_out(&excluded, &mut rejected, &obs.time);
        if let Ok(f) = &fix {
            self.review_held(&held, f, &obs.time, nav);
        }
        // the model changes when a broadcast ionosphere arrives (the uncorrected
        // sigma is metres larger; GPS's page 18 after BeiDou's D1 moves the GPS and
        // Galileo satellites from BeiDou's model to GPS's): what was learnt of the old
        // one does not carry
        let known = nav.broadcast_iono().known();
        if self.iono_known != known {
            self.iono_known = known;
            self.noise = NoiseScale::new(self.cfg.model.learning);
        }
        // a fix that passed its (snapshot) test tells the scale of the nominal errors
        if let Some(t) = solved.snapshot_test.filter(|t| !t.fault_detected) {
            self.noise.learn(&obs.time, t.statistic, t.dof);
            if let Ok(f) = &fix {
                self.learn_signal_biases(f, &prepared, &learning, &obs.time, nav);
            }
        }
        let scale = self.noise.scale();
        if let Ok(f) = &mut fix {
            f.apply_reported_scale(scale);
        }
        let velocity = self.learn_doppler_noise(&obs.time, velocity);
        let clock = solved.clock.map(|c| ClockReport {
            state: c.state.with_reported_scale(scale),
            ..c
        });
        self.last = fix.as_ref().ok().map(WlsFix::unknowns);
        EpochOutcome {
            time: obs.time,
            leap_s: obs.leap_s,
            mode: solved.mode,
            sats: report(obs, &prepared, &held, &fix, &rejected, self.signals(obs, &combined)),
            velocity,
            fix,
            clock,
            integrity,
            excluded,
            held_out: self.held_out.sats().collect(),
            integrity_snapshot: solved.side.filter(|_| self.cfg.raim.snapshot_beside),
        }
    }

    /// A velocity that passed its residual test tells the Dopplers' noise scale;
    /// the velocity is reported with the scale learnt so far (its estimate, and
    /// what the filter and the position model took of it, unchanged).
    fn learn_doppler_noise(
        &mut self,
        t: &GpsTime,
        velocity: Result<VelocityFix, NoVelocity>,
    ) -> Result<VelocityFix, NoVelocity> {
        let v = velocity?;
        if let (Some(s), Some(th)) = (v.statistic, v.threshold) {
            if s <= th {
                self.doppler_noise.learn(t, s, v.dof);
            }
        }
        Ok(v.with_reported_scale(self.doppler_noise.scale()))
    }

    /// Each satellite's signal as the JSON line says it, in dual-frequency mode or
    /// when one is not its system's first choice (BeiDou B3I).
    fn signals(&self, obs: &EpochObs, combined: &[Option<Combined>]) -> Option<ArrayVec<&'static str, MAX_SV>> {
        let other = obs.sats.iter().any(|o| o.signal.first_rank() != Some(0));
        (self.cfg.frequencies == Frequencies::Dual || other).then(|| {
            obs.sats
                .iter()
                .enumerate()
                .map(|(i, o)| match combined.get(i).copied().flatten() {
                    Some(c) => c.pair.as_str(),
                    None => o.signal.as_str(),
                })
                .collect()
        })
    }

    /// Velocity and clock drift from the Dopplers at the epoch's final fix.
    /// With a prediction, its drift is a row of the solve.
    fn velocity(
        &mut self,
        fix: Option<&WlsFix>,
        prepared: &[Prepared],
        obs: &EpochObs,
        pred: Option<&Prediction>,
    ) -> Result<VelocityFix, NoVelocity> {
        let model = self.cfg.model.error;
        let prior = pred.zip(self.filter.as_ref()).map(|(p, f)| f.drift_prior(p));
        velocity::solve_epoch(fix, prepared, &obs.sats, &model, prior.as_ref(), &mut |dof| {
            self.raim.threshold(dof)
        })
    }

    /// Each pseudorange less its signal group's learnt receiver bias; those of a
    /// group not yet known leave the fix, returned (corrected by what is learnt so
    /// far) for [`Engine::learn_signal_biases`].
    fn correct_signal_biases(
        &mut self,
        prepared: &mut ArrayVec<Prepared, MAX_SV>,
        held: &mut [Prepared],
        rejected: &mut Rejections,
    ) -> ArrayVec<Prepared, MAX_SV> {
        self.biases.register(prepared);
        for p in held.iter_mut() {
            p.pseudorange_m -= self.biases.correction(p).bias_m;
        }
        let mut learning = ArrayVec::new();
        prepared.retain(|p| {
            let c = self.biases.correction(p);
            p.pseudorange_m -= c.bias_m;
            if !c.known {
                learning.push(*p);
                rejected.push((p.sat, Unused::SignalBiasUnknown));
            }
            c.known
        });
        learning
    }

    /// A fix that passed its test tells the groups' biases: the residuals of its
    /// rows, and of the pseudoranges of groups still being learnt against it.
    fn learn_signal_biases(
        &mut self,
        fix: &WlsFix,
        prepared: &[Prepared],
        learning: &[Prepared],
        t: &GpsTime,
        nav: &NavStore,
    ) {
        if !self.biases.mixed() {
            return;
        }
        let mut residuals: ArrayVec<(GroupKey, f64), MAX_SV> = ArrayVec::new();
        for (row, r) in fix.rows.iter().zip(&fix.residuals_m) {
            if let Some(p) = prepared.iter().find(|p| p.sat == row.sat) {
                residuals.push((GroupKey::of(p), *r));
            }
        }
        for p in learning {
            if let Ok(a) = atmosphere(p, &fix.receiver, nav.broadcast_iono(), &self.cfg.model) {
                let row = linearise(p, &fix.ecef_m, &a);
                // prepared and learning are one epoch's satellites: never more than MAX_SV
                let _ = residuals.try_push((GroupKey::of(p), prediction_residual_m(fix, &row)));
            }
        }
        self.biases.learn(&residuals, t);
    }

    /// Satellites excluded at this epoch stay out of the next ones.
    fn hold_out(&mut self, excluded: &Excluded, rejected: &mut Rejections, t: &GpsTime) {
        for e in excluded {
            match e {
                Suspect::Satellite(sat) => {
                    tracing::warn!(tow_s = t.tow_s, %sat, "RAIM: fault detected, satellite excluded");
                    self.held_out.add(*sat);
                    rejected.retain(|(p, _)| p != sat);
                    rejected.push((*sat, Unused::Excluded));
                }
                Suspect::Clock => {
                    tracing::warn!(
                        tow_s = t.tow_s,
                        "RAIM: the predicted clock excluded, clock states restarted"
                    )
                }
            }
        }
    }

    /// Test each held-out satellite against the fix it took no part in; re-admit
    /// those clean for the hold time.
    fn review_held(&mut self, held: &[Prepared], fix: &WlsFix, t: &GpsTime, nav: &NavStore) {
        let limit = self.raim.row_limit();
        for p in held {
            let clean = atmosphere(p, &fix.receiver, nav.broadcast_iono(), &self.cfg.model).is_ok_and(|a| {
                let row = linearise(p, &fix.ecef_m, &a);
                normalised_prediction_residual(fix, &row).abs() <= limit
            });
            if self.held_out.review(p.sat, clean, t, self.cfg.raim.exclusion_hold_s) {
                tracing::info!(tow_s = t.tow_s, sat = %p.sat, "RAIM: satellite clean again, re-admitted");
            }
        }
    }

    /// Detection and exclusion on a fix.
    fn check(&mut self, fix: WlsFix, prior: Option<&Prior>) -> Checked {
        detect_and_exclude(fix, prior, &mut self.raim, &self.cfg)
    }

    /// The snapshot receiver's view of the clock-aided epoch and its test. When
    /// someone reads it (`snapshot_beside`): its fix without the prior, tested (and
    /// excluded) alike. Otherwise its chi-square test alone, what the noise scale
    /// learns from, without the fix, exclusions and protection levels nobody would see.
    fn snapshot_side(&mut self, aided: &WlsFix) -> (Option<SideIntegrity>, Option<ChiSquare>) {
        if !self.cfg.raim.snapshot_beside {
            return (None, snapshot_chi_square(aided, &mut self.raim));
        }
        let side = match aided.refit(|_| true, None, self.cfg.wls()) {
            Ok(f) => {
                let c = self.check(f, None);
                SideIntegrity {
                    integrity: c.integrity,
                    excluded: c.excluded,
                }
            }
            Err(_) => SideIntegrity {
                integrity: Integrity::Unavailable("no snapshot fix"),
                excluded: Excluded::new(),
            },
        };
        let test = side.integrity.chi_square();
        (Some(side), test)
    }

    /// The epoch with the filter: jumps and anomalies first, then the fix with the
    /// predicted clock as a prior, detection and exclusion, then the update. No
    /// fix: the clock coasts.
    fn aided(
        &mut self,
        mut pred: Prediction,
        prepared: &[Prepared],
        obs: &EpochObs,
        nav: &NavStore,
        rejected: &mut Rejections,
    ) -> Solved {
        let filter = self.filter.as_mut().expect("aided needs the filter");
        let mut jump_ms = None;
        match clock_event(filter, &pred, prepared) {
            ClockEvent::Nominal => {}
            ClockEvent::Jump(k) => {
                tracing::info!(
                    tow_s = obs.time.tow_s,
                    ms = k,
                    clk_reset = obs.clock_reset,
                    "receiver clock jump"
                );
                filter.apply_jump(k, &mut pred);
                jump_ms = Some(k);
            }
            ClockEvent::Anomaly => {
                tracing::warn!(
                    tow_s = obs.time.tow_s,
                    "clock anomaly: innovation far outside the prediction, clock states restarted"
                );
                return self.restart_clock(&pred, prepared, obs, nav, rejected);
            }
        }
        let mut prior = filter.prior(&pred);
        let anomaly_sigmas = filter.config().anomaly_sigmas;
        let start = match self.last {
            Some(last) => {
                let mut x = last;
                x.fixed_rows_mut::<3>(0).copy_from(&pred.x.fixed_rows::<3>(0));
                x[CLOCK] = prior.mean[CLOCK];
                x
            }
            None => UnkVector::zeros(),
        };
        let cfg = &self.cfg;
        let solve_with = |prior: &Prior, rejected: &mut Rejections| {
            solve_epoch(cfg, start, prepared, obs, nav, Some(prior), rejected)
        };
        let mut fix = solve_with(&prior, rejected);
        if fix
            .as_ref()
            .is_ok_and(|f| position_prior_distance2(f, &prior) > anomaly_sigmas * anomaly_sigmas)
        {
            // the position model is wrong here (a turn, a stop): the satellites decide,
            // the clock prior stays
            tracing::info!(
                tow_s = obs.time.tow_s,
                "predicted position inconsistent with the satellites: not used"
            );
            pred.forget_position();
            prior = Prior::clock(prior.mean[3], prior.clock_var());
            fix = solve_with(&prior, rejected);
        }
        if let Ok(f) = &fix {
            if let Some(w) = clock_row_residual(f, &prior).filter(|w| w.abs() > anomaly_sigmas) {
                tracing::warn!(
                    tow_s = obs.time.tow_s,
                    normalised = w,
                    "predicted clock inconsistent with the satellites: clock states restarted"
                );
                return self.restart_clock(&pred, prepared, obs, nav, rejected);
            }
        }
        let (side, snapshot_test) = match &fix {
            Ok(f) => self.snapshot_side(f),
            Err(_) => (None, None),
        };
        let checked = fix.map(|f| self.check(f, Some(&prior)));
        if matches!(&checked, Ok(c) if !c.clock_used) {
            let mut solved = self.restart_from(&pred, checked, obs);
            solved.side = side;
            solved.snapshot_test = snapshot_test;
            return solved;
        }
        let velocity = self.velocity(checked.as_ref().ok().map(|c| &c.fix), prepared, obs, Some(&pred));
        let filter = self.filter.as_mut().expect("filter");
        // a fault detected and not excluded must not be learnt: the clock coasts
        let state = match &checked {
            Ok(c) if !matches!(c.integrity, Integrity::Available(r) if r.fault_detected) => {
                let drift = drift_of(&velocity).filter(|_| filter.config().doppler_drift);
                filter.update(&pred, &c.fix, drift.as_ref());
                filter.clock_state(&pred)
            }
            _ => pred.coasting_state(),
        };
        let report = ClockReport {
            state,
            jump_ms,
            anomaly: false,
        };
        Solved {
            mode: Mode::ClockAided,
            checked,
            clock: Some(report),
            side,
            snapshot_test,
            velocity: Some(velocity),
        }
    }

    /// An anomaly: this epoch is a snapshot fix, and the filter restarts from it.
    fn restart_clock(
        &mut self,
        pred: &Prediction,
        prepared: &[Prepared],
        obs: &EpochObs,
        nav: &NavStore,
        rejected: &mut Rejections,
    ) -> Solved {
        let checked = self.snapshot(prepared, obs, nav, rejected);
        let mut solved = self.restart_from(pred, checked, obs);
        solved.side = solved.checked.as_ref().ok().map(|c| SideIntegrity {
            integrity: c.integrity,
            excluded: c.excluded.clone(),
        });
        solved
    }

    /// Restart the clock states from a snapshot fix, with the drift the anomaly
    /// revealed (innovation over the time since the last update).
    fn restart_from(&mut self, pred: &Prediction, checked: Result<Checked, NoFix>, obs: &EpochObs) -> Solved {
        let filter = self.filter.as_mut().expect("filter");
        let mut state = pred.coasting_state();
        if let Ok(c) = &checked {
            let f = &c.fix;
            let dt = filter.time().map_or(1.0, |t| obs.time.diff_s(&t)).max(1e-3);
            let (c_pred, _) = pred.seen_clock_m();
            let correction = (f.clock_bias_m - c_pred) / dt;
            filter.init_with_drift(f, obs.time, state.drift_mps + correction, correction.abs());
            state = filter.clock_state(pred);
        }
        let report = ClockReport {
            state,
            jump_ms: None,
            anomaly: true,
        };
        Solved {
            mode: Mode::Snapshot,
            snapshot_test: checked.as_ref().ok().and_then(|c| c.integrity.chi_square()),
            checked,
            clock: Some(report),
            side: None,
            velocity: None,
        }
    }

    /// The snapshot fix, tested and excluded.
    fn snapshot(
        &mut self,
        prepared: &[Prepared],
        obs: &EpochObs,
        nav: &NavStore,
        rejected: &mut Rejections,
    ) -> Result<Checked, NoFix> {
        let mut fix = self.solve_from(self.last, prepared, obs, nav, rejected);
        if fix.is_err() && self.last.is_some() {
            // a stale start (after a gap or a jump) must not cost the fix
            fix = self.solve_from(None, prepared, obs, nav, rejected);
        }
        fix.map(|f| self.check(f, None))
    }

    fn solve_from(
        &self,
        start: Option<UnkVector>,
        prepared: &[Prepared],
        obs: &EpochObs,
        nav: &NavStore,
        rejected: &mut Rejections,
    ) -> Result<WlsFix, NoFix> {
        let start = start.unwrap_or_else(UnkVector::zeros);
        solve_epoch(&self.cfg, start, prepared, obs, nav, None, rejected)
    }
}

/// The epoch's fix from `start` = [x, y, z, c dt], with or without a prior.
fn solve_epoch(
    cfg: &SolverConfig,
    start: UnkVector,
    prepared: &[Prepared],
    obs: &EpochObs,
    nav: &NavStore,
    prior: Option<&Prior>,
    rejected: &mut Rejections,
) -> Result<WlsFix, NoFix> {
    solve(
        prepared,
        &obs.time,
        start,
        nav.broadcast_iono(),
        cfg.wls(),
        prior,
        rejected,
    )
}

/// The squared Mahalanobis distance of the position prior (a position model's
/// prediction) from the aided fix, over their difference's covariance under the
/// estimate's weights; 0 with a clock-only prior or no usable covariance.
fn position_prior_distance2(fix: &WlsFix, prior: &Prior) -> f64 {
    if prior.rows < 4 {
        return 0.0;
    }
    let Some(prior_cov) = prior.info.try_inverse() else {
        return 0.0;
    };
    let s = prior_cov.fixed_view::<3, 3>(0, 0) - fix.cov_w.fixed_view::<3, 3>(0, 0);
    let d = prior.mean.xyz() - fix.ecef_m;
    s.try_inverse().map_or(0.0, |inv| d.dot(&(inv * d)).max(0.0))
}

/// The Dopplers' drift as the filter takes it.
fn drift_of(velocity: &Result<VelocityFix, NoVelocity>) -> Option<DriftMeasurement> {
    velocity.as_ref().ok().and_then(|v| v.measured_drift)
}

/// The clock row's normalised residual in the aided fix: (prior - estimate) over
/// the residual's sigma (prior variance minus the estimate's, both under the
/// estimate's weights). None unless the satellites alone are redundant (five or
/// more): with four, a satellite's fault and the clock's look alike, and RAIM
/// (detection without exclusion) says so.
fn clock_row_residual(fix: &WlsFix, prior: &Prior) -> Option<f64> {
    let prior_var = prior.clock_var().w_m2;
    let resid_var = prior_var - fix.cov_w[(3, 3)];
    (prior.rows == 1 && fix.rows.len() >= 5 && resid_var > 1e-9 * prior_var)
        .then(|| (prior.mean[3] - fix.clock_bias_m) / resid_var.sqrt())
}

/// Below this many metres the common-mode innovation is never an anomaly (the
/// last position may be tens of metres off for a moving receiver).
const ANOMALY_FLOOR_M: f64 = 500.0;

/// The median of the satellites' innovations at the predicted position and clock
/// (a clock step moves them all alike): a whole number of milliseconds is a jump;
/// far outside the prediction, an anomaly.
fn clock_event(filter: &ClockFilter, pred: &Prediction, prepared: &[Prepared]) -> ClockEvent {
    let (clock_m, var) = pred.seen_clock_m();
    let pos = pred.x.fixed_rows::<3>(0).into_owned();
    let Some(common_m) = common_mode_m(prepared, &pos).map(|c| c - clock_m) else {
        return ClockEvent::Nominal;
    };
    let fc = filter.config();
    let k = (common_m / MS_M).round();
    if k != 0.0 && (common_m - k * MS_M).abs() < fc.jump_tolerance_m {
        return ClockEvent::Jump(k as i64);
    }
    if common_m.abs() > (fc.anomaly_sigmas * var.max(0.0).sqrt()).max(ANOMALY_FLOOR_M) {
        return ClockEvent::Anomaly;
    }
    ClockEvent::Nominal
}

/// Median over the satellites of pseudorange + satellite clock - range at `pos`:
/// the receiver clock as the satellites see it, m. Geometry only: the atmosphere
/// (metres) does not matter against a millisecond (300 km) or the anomaly floor.
fn common_mode_m(prepared: &[Prepared], pos: &nalgebra::Vector3<f64>) -> Option<f64> {
    let mut v: ArrayVec<f64, MAX_SV> = prepared
        .iter()
        .map(|p| p.pseudorange_m + C_MPS * p.state.clock_s - sagnac_range_m(&p.state.pos_ecef_m, pos).0)
        .collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(v[v.len() / 2])
}

fn report(
    obs: &EpochObs,
    prepared: &[Prepared],
    held: &[Prepared],
    fix: &Result<WlsFix, NoFix>,
    rejected: &Rejections,
    signals: Option<ArrayVec<&'static str, MAX_SV>>,
) -> ArrayVec<SatReport, MAX_SV> {
    obs.sats
        .iter()
        .enumerate()
        .map(|(i, o)| {
            let mut rep = SatReport {
                sat: o.sat,
                el_rad: None,
                az_rad: None,
                cno_dbhz: o.cno_dbhz,
                residual_m: None,
                sigma_m: None,
                iono_m: None,
                tropo_m: None,
                unused: rejected.iter().find(|(p, _)| *p == o.sat).map(|(_, w)| *w),
                signal: signals.as_ref().and_then(|s| s.get(i).copied()),
            };
            match fix {
                Ok(f) => {
                    if let Some(i) = f.rows.iter().position(|r| r.sat == o.sat) {
                        let r = &f.rows[i];
                        rep.el_rad = Some(r.el_rad);
                        rep.az_rad = Some(r.az_rad);
                        rep.residual_m = Some(f.residuals_m[i]);
                        rep.sigma_m = Some(r.sigma_m);
                        rep.iono_m = Some(r.iono_m);
                        rep.tropo_m = Some(r.tropo_m);
                    } else if let Some(p) = prepared.iter().chain(held).find(|p| p.sat == o.sat) {
                        // not used (e.g. below the mask): still say where it is
                        let (az, el) = f.receiver.enu.az_el(&p.state.pos_ecef_m);
                        rep.az_rad = Some(az);
                        rep.el_rad = Some(el);
                    }
                }
                Err(_) if rep.unused.is_none() => rep.unused = Some(Unused::NoSolution),
                Err(_) => {}
            }
            rep
        })
        .collect()
}
