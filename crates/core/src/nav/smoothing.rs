//! Carrier smoothing of code pseudoranges (Hatch filter, as RTCA DO-229 assumes
//! for its 100-s smoothed airborne noise model). State per PRN, fixed arrays.

use arrayvec::ArrayVec;

use crate::gnss::sat_id::{SatId, N_SLOTS};
use crate::gnss::signal::Signal;
use crate::obs::{EpochObs, SatObs, MAX_SV};

/// Cycle slips are detected on the carrier itself: its change must agree with
/// the integrated Doppler within this (m; Doppler noise over 1 s is ~0.1 m, and the
/// trapezoid rule errs by ~0.01 m/s^3 * dt^3 for satellite range jerk).
const DOPPLER_GATE_M: f64 = 3.0;
/// Without Doppler the code must do: a code-minus-prediction jump above this is a
/// slip. It is loose on purpose, because some receivers' code drifts against the
/// carrier in steps of 1/12 chip (24 m, seen in a real u-blox log) and
/// restarting the filter on every step is worse than averaging it.
const CODE_GATE_M: f64 = 150.0;
/// u-blox receivers' code drifts against their carrier at one rate on every
/// channel: -0.78 m/s on the cold-start log in tests/data (all 21 GPS and Galileo
/// satellites), +1.48 m/s on the X20P log, -0.40 m/s on the ZED-F9P gpsd log: a
/// code and a carrier clock steered apart. The average follows the carrier, so a
/// long-smoothed satellite lags its code by up to rate x window while a newly risen
/// one does not: tens of metres between them. The common rate is learnt (the median
/// of the satellites' code-minus-carrier steps, averaged over `CMC_RATE_AVERAGING_S`)
/// and carried into every prediction once it is beyond this, m/s. Slow code
/// multipath alone makes that average wander by up to 0.17 m/s on the shipped
/// simulated sessions (0.01 m/s on the NEO-M8T gpsd log): the gate stays above it.
const CMC_RATE_GATE_MPS: f64 = 0.25;
/// The rate's averaging time, s: short against a session, so that the lag stops
/// building within the first minute.
const CMC_RATE_AVERAGING_S: f64 = 60.0;
/// A common code-minus-carrier step above this in one epoch is a step (a
/// receiver's 1/12-chip code step is 24 m), not the rate: left out of it, m.
const CMC_RATE_MAX_STEP_M: f64 = 3.0;

/// Code noise grows as 10^(-C/N0 / 20) (the error model's C/N0 scaling, same
/// reference): the gate widens for weak signals, whose code wanders by metres.
const GATE_CNO_REF_DBHZ: f64 = 45.0;

fn code_step_gate_m(s: &SatObs, gate_m: f64) -> f64 {
    if gate_m <= 0.0 {
        f64::INFINITY
    } else if s.cno_dbhz > 0.0 && s.cno_dbhz < GATE_CNO_REF_DBHZ {
        gate_m * 10f64.powf((GATE_CNO_REF_DBHZ - s.cno_dbhz) / 20.0)
    } else {
        gate_m
    }
}
/// Restart after a gap longer than this many nominal epochs.
const MAX_GAP_S: f64 = 60.0;
/// A code step that this many other satellites also made (same sign, sizes within
/// a factor `SAME_STEP_RATIO`) in the last `STEP_MEMORY_S` is the receiver's, not
/// the satellite's: some u-blox receivers move each channel's code against its
/// carrier by ~21 m (some channels ~42 m), one satellite after another, each
/// every ~28 s (measured on `16dBatt_no_interference_coldstart.ubx`: the carrier
/// agrees with the integrated Doppler to 0.3 m while the code steps; over a
/// cycle every satellite has moved alike, so smoothing across the steps leaves a
/// common ramp that the clock absorbs).
const RECEIVER_STEP_SATS: usize = 2;
const SAME_STEP_RATIO: f64 = 3.0;
/// Longer than such a receiver's cycle, s.
const STEP_MEMORY_S: f64 = 120.0;
/// Steps remembered (the oldest goes first).
const MAX_STEPS: usize = 64;

/// The code steps the gate caught lately: what tells a satellite's step from a
/// receiver's that moves every channel in turn.
#[derive(Debug, Clone, Default)]
struct StepLog {
    steps: ArrayVec<LoggedStep, MAX_STEPS>,
}

#[derive(Debug, Clone, Copy)]
struct LoggedStep {
    t_s: f64,
    sat: SatId,
    size_m: f64,
    /// Taken for the satellite's own: its smoothing restarted.
    restarted: bool,
}

impl LoggedStep {
    /// Another satellite's step like this one, lately.
    fn is_like(&self, other: &LoggedStep) -> bool {
        let ratio = other.size_m / self.size_m;
        other.sat != self.sat
            && self.t_s - other.t_s <= STEP_MEMORY_S
            && (1.0 / SAME_STEP_RATIO..=SAME_STEP_RATIO).contains(&ratio)
    }
}

impl StepLog {
    fn record(&mut self, step: LoggedStep) {
        self.steps.retain(|s| step.t_s - s.t_s <= STEP_MEMORY_S);
        if self.steps.is_full() {
            self.steps.remove(0);
        }
        self.steps.push(step);
    }

    /// Whether enough other satellites made the same step lately.
    fn is_receivers(&self, step: &LoggedStep) -> bool {
        let mut sats: ArrayVec<SatId, MAX_STEPS> = ArrayVec::new();
        for s in self.steps.iter().filter(|s| step.is_like(s)) {
            if !sats.contains(&s.sat) {
                sats.push(s.sat);
            }
        }
        sats.len() >= RECEIVER_STEP_SATS
    }

    /// The step at `t_s` on `sat` restarted its smoothing.
    fn mark_restarted(&mut self, sat: SatId, t_s: f64) {
        for s in self.steps.iter_mut().filter(|s| s.sat == sat && s.t_s == t_s) {
            s.restarted = true;
        }
    }

    /// The satellites whose steps like this receiver's one were taken for their
    /// own: they were the receiver's too (each is given back once).
    fn given_back(&mut self, step: &LoggedStep, out: &mut ArrayVec<SatId, MAX_SV>) {
        for s in self.steps.iter_mut().filter(|s| s.restarted && step.is_like(s)) {
            s.restarted = false;
            if !out.contains(&s.sat) {
                out.push(s.sat);
            }
        }
    }
}

/// The average a restarted satellite would have had: kept while its step may yet
/// turn out to be the receiver's (`STEP_MEMORY_S`), and given back if so.
#[derive(Debug, Clone, Copy)]
struct Unrestarted {
    smoothed_m: f64,
    span_s: f64,
    since_s: f64,
}

/// One Hatch step: the average of `span_s`, carried by the carrier to
/// `predicted_m`, takes the new code; the average and its new span (the memory is
/// a time, not a count: a lost epoch must not shorten it).
fn hatch(predicted_m: f64, span_s: f64, dt_s: f64, window_s: f64, code_m: f64) -> (f64, f64) {
    let span_s = (span_s + dt_s).min(window_s);
    let n = span_s / dt_s + 1.0;
    (code_m / n + predicted_m * (n - 1.0) / n, span_s)
}

/// One satellite's smoothing, as of its last epoch.
#[derive(Debug, Clone, Copy)]
struct Track {
    tow_total_s: f64,
    carrier_m: f64,
    /// The raw code at that epoch, m.
    code_m: f64,
    doppler_hz: Option<f64>,
    smoothed_m: f64,
    lock_time_s: f64,
    /// Time the average spans before the newest epoch, s (grows to the window).
    span_s: f64,
    unrestarted: Option<Unrestarted>,
    /// The second signal of the iono-free code and carrier it smooths (`None`: L1/E1
    /// alone): another measurement when it changes, so the average restarts.
    second: Option<Signal>,
}

/// Hatch filter over all PRNs.
#[derive(Debug, Clone)]
pub struct Smoother {
    window_s: f64,
    step_gate_m: f64,
    tracks: [Option<Track>; N_SLOTS],
    steps: StepLog,
    /// The learnt common code-minus-carrier rate, m/s, and when it was last learnt.
    cmc_rate_mps: f64,
    cmc_rate_t_s: Option<f64>,
}

impl Smoother {
    /// `window_s` = 0 disables smoothing; `step_gate_m` = 0 disables the code-step gate.
    pub fn new(window_s: f64, step_gate_m: f64) -> Self {
        Smoother {
            window_s,
            step_gate_m,
            tracks: [None; N_SLOTS],
            steps: StepLog::default(),
            cmc_rate_mps: 0.0,
            cmc_rate_t_s: None,
        }
    }

    /// Replace each pseudorange with its carrier-smoothed value where the carrier allows.
    pub fn apply(&mut self, obs: &mut EpochObs) {
        self.apply_signals(obs, &[]);
    }

    /// [`Smoother::apply`] to an epoch some of whose satellites are iono-free
    /// combinations (`seconds`, by position: the pair's second signal; absent or
    /// `None`: L1/E1 alone). A combined code is smoothed with its combined carrier,
    /// free of the ionosphere's code-carrier divergence; one without a combined
    /// carrier (the second carrier not tracked) stays raw.
    pub fn apply_signals(&mut self, obs: &mut EpochObs, seconds: &[Option<Signal>]) {
        if self.window_s <= 0.0 {
            return;
        }
        let second_of = |i: usize| seconds.get(i).copied().flatten();
        let t = obs.time.total_s();
        let steps = self.code_steps(obs, t, seconds);
        let (own, given_back) = self.own_steps(obs, &steps, t);
        let mut seen = [false; N_SLOTS];
        for (i, ((s, step), own)) in obs.sats.iter_mut().zip(&steps).zip(own).enumerate() {
            let idx = s.sat.slot();
            let second = second_of(i);
            seen[idx] = true;
            let Some(carrier_m) = carrier_m(s) else {
                self.tracks[idx] = None;
                continue;
            };
            let code_m = s.pseudorange_m;
            let fresh = Track {
                tow_total_s: t,
                carrier_m,
                code_m,
                doppler_hz: s.doppler_hz,
                smoothed_m: code_m,
                lock_time_s: s.lock_time_s.unwrap_or(f64::INFINITY),
                span_s: 0.0,
                unrestarted: None,
                second,
            };
            let track = match (self.tracks[idx].filter(|tr| tr.second == second), step) {
                (Some(tr), Some(step)) if !step.slipped => {
                    if own {
                        tracing::debug!(sat = %s.sat, step_m = step.own_m, "code step: smoothing restarted");
                    }
                    self.advance(&tr, step, fresh, own, given_back.contains(&s.sat))
                }
                _ => fresh,
            };
            s.pseudorange_m = track.smoothed_m;
            self.tracks[idx] = Some(track);
        }
        for (i, tr) in self.tracks.iter_mut().enumerate() {
            if !seen[i] {
                *tr = None;
            }
        }
    }

    /// A satellite's track one epoch on (`fresh`: this epoch's code and carrier,
    /// the average not yet started): carried on by the Hatch step; restarted from
    /// the raw code when its code stepped alone (`own`), what the average would
    /// have been kept; or that kept average given back when its step turned out to
    /// be the receiver's.
    fn advance(&self, tr: &Track, step: &CodeStep, fresh: Track, own: bool, given_back: bool) -> Track {
        let (t, code_m, carrier_m) = (fresh.tow_total_s, fresh.code_m, fresh.carrier_m);
        let dt = t - tr.tow_total_s;
        let (smoothed_m, span_s) = hatch(step.predicted_m, tr.span_s, dt, self.window_s, code_m);
        if own {
            // a step of one satellite's code alone restarts its average from the raw
            // code, so that RAIM sees a code fault whole (and its end as cleanly)
            return Track {
                unrestarted: Some(Unrestarted {
                    smoothed_m,
                    span_s,
                    since_s: t,
                }),
                ..fresh
            };
        }
        let unrestarted = tr.unrestarted.filter(|u| t - u.since_s <= STEP_MEMORY_S).map(|u| {
            let predicted_m = u.smoothed_m + (carrier_m - tr.carrier_m);
            let (smoothed_m, span_s) = hatch(predicted_m, u.span_s, dt, self.window_s, code_m);
            Unrestarted {
                smoothed_m,
                span_s,
                ..u
            }
        });
        match unrestarted.filter(|_| given_back) {
            Some(u) => {
                tracing::debug!("the code step was the receiver's: smoothing given back");
                Track {
                    smoothed_m: u.smoothed_m,
                    span_s: u.span_s,
                    ..fresh
                }
            }
            None => Track {
                smoothed_m,
                span_s,
                unrestarted,
                ..fresh
            },
        }
    }

    /// For each satellite: its code stepped alone against its carrier beyond the
    /// gate, and not as the other satellites' codes lately did (the receiver's);
    /// and the satellites whose earlier steps this epoch shows were the
    /// receiver's too. Every step beyond the gate is remembered.
    fn own_steps(
        &mut self,
        obs: &EpochObs,
        steps: &[Option<CodeStep>],
        t: f64,
    ) -> (ArrayVec<bool, MAX_SV>, ArrayVec<SatId, MAX_SV>) {
        let stepped: ArrayVec<Option<LoggedStep>, MAX_SV> = obs
            .sats
            .iter()
            .zip(steps)
            .map(|(s, step)| {
                step.filter(|c| !c.slipped && c.own_m.abs() > code_step_gate_m(s, self.step_gate_m))
                    .map(|c| LoggedStep {
                        t_s: t,
                        sat: s.sat,
                        size_m: c.own_m,
                        restarted: false,
                    })
            })
            .collect();
        for step in stepped.iter().flatten() {
            self.steps.record(*step);
        }
        let mut given_back = ArrayVec::new();
        let own = stepped
            .iter()
            .map(|step| {
                step.is_some_and(|step| {
                    if self.steps.is_receivers(&step) {
                        tracing::debug!(
                            sat = %step.sat,
                            step_m = step.size_m,
                            "code step the receiver's: smoothing kept"
                        );
                        self.steps.given_back(&step, &mut given_back);
                        false
                    } else {
                        self.steps.mark_restarted(step.sat, t);
                        true
                    }
                })
            })
            .collect();
        (own, given_back)
    }

    /// For each satellite whose carrier continues: the carrier-propagated smoothed
    /// code, whether the carrier slipped, and the code's step against it beyond the
    /// epoch's common step (a receiver's code-carrier step or clock step moves all
    /// satellites alike; a step on one satellite is a fault the smoothing must not
    /// spread over the window: its filter restarts and RAIM sees it whole).
    ///
    /// A flagged receiver clock reset (RAWX clkReset: whole milliseconds) moves
    /// code and carrier alike, so the smoothing carries on across it: the common
    /// jump of the carriers against their Doppler is the clock's, not a slip. If
    /// the code moved and the carriers did not (or the other way), every filter
    /// restarts.
    fn code_steps(&mut self, obs: &EpochObs, t: f64, seconds: &[Option<Signal>]) -> ArrayVec<Option<CodeStep>, MAX_SV> {
        let mut raw: ArrayVec<Option<RawStep>, MAX_SV> = obs
            .sats
            .iter()
            .enumerate()
            .map(|(i, s)| self.raw_step(s, seconds.get(i).copied().flatten(), t))
            .collect();
        if obs.clock_reset && !clock_reset_moved_both(&mut raw) {
            return raw.iter().map(|_| None).collect();
        }
        let mut steps: ArrayVec<Option<CodeStep>, MAX_SV> = raw
            .iter()
            .map(|r| {
                r.map(|r| CodeStep {
                    predicted_m: r.predicted_m,
                    slipped: match r.carrier_vs_doppler_m {
                        Some(d) => d.abs() > DOPPLER_GATE_M,
                        None => r.innovation_m.abs() > CODE_GATE_M,
                    },
                    own_m: r.cmc_step_m,
                })
            })
            .collect();
        let unslipped = || {
            raw.iter()
                .zip(&steps)
                .filter_map(|(r, c)| r.zip(c.filter(|c| !c.slipped)))
        };
        let mut common: ArrayVec<f64, MAX_SV> = unslipped().map(|(_, c)| c.own_m).collect();
        let mut rates: ArrayVec<f64, MAX_SV> = unslipped().map(|(r, c)| c.own_m / r.dt_s).collect();
        if common.len() < 3 {
            // too few to tell a satellite's step from the receiver's
            steps.iter_mut().flatten().for_each(|c| c.own_m = 0.0);
            return steps;
        }
        common.sort_by(f64::total_cmp);
        rates.sort_by(f64::total_cmp);
        let median = common[common.len() / 2];
        let rate_mps = rates[rates.len() / 2];
        // once the receiver shows a common code-carrier rate, its every epoch is followed
        if self.learn_cmc_rate(rate_mps, t).abs() > CMC_RATE_GATE_MPS {
            for (c, r) in steps.iter_mut().zip(&raw) {
                if let (Some(c), Some(r)) = (c, r) {
                    c.predicted_m += rate_mps * r.dt_s;
                }
            }
        }
        steps.iter_mut().flatten().for_each(|c| c.own_m -= median);
        steps
    }

    /// Average the epoch's common code-minus-carrier rate (m/s); the average.
    fn learn_cmc_rate(&mut self, rate_mps: f64, t: f64) -> f64 {
        let dt = self.cmc_rate_t_s.map_or(0.0, |t0| t - t0);
        self.cmc_rate_t_s = Some(t);
        if dt > 0.0 && dt <= MAX_GAP_S && (rate_mps * dt).abs() <= CMC_RATE_MAX_STEP_M {
            let alpha = dt / CMC_RATE_AVERAGING_S.max(dt);
            self.cmc_rate_mps += alpha * (rate_mps - self.cmc_rate_mps);
        }
        self.cmc_rate_mps
    }

    /// One satellite's code and carrier against its track, when the carrier continues.
    fn raw_step(&self, s: &SatObs, second: Option<Signal>, t: f64) -> Option<RawStep> {
        let tr = self.tracks[s.sat.slot()].filter(|tr| tr.second == second)?;
        let carrier_m = carrier_m(s)?;
        let lock = s.lock_time_s.unwrap_or(f64::INFINITY);
        if !continues(&tr, t, lock) {
            return None;
        }
        let predicted_m = tr.smoothed_m + (carrier_m - tr.carrier_m);
        let carrier_vs_doppler_m = tr.doppler_hz.zip(s.doppler_hz).map(|(d0, d1)| {
            let integrated_m = -wavelength_m(s) * 0.5 * (d0 + d1) * (t - tr.tow_total_s);
            carrier_m - tr.carrier_m - integrated_m
        });
        Some(RawStep {
            dt_s: t - tr.tow_total_s,
            predicted_m,
            innovation_m: s.pseudorange_m - predicted_m,
            cmc_step_m: (s.pseudorange_m - tr.code_m) - (carrier_m - tr.carrier_m),
            carrier_vs_doppler_m,
        })
    }
}

/// At a flagged clock reset: remove the carriers' common jump against their
/// Doppler (the clock step) and say whether code and carrier moved alike (the
/// median code innovation within the code gate). Needs three satellites.
fn clock_reset_moved_both(raw: &mut [Option<RawStep>]) -> bool {
    let median = |v: &mut ArrayVec<f64, MAX_SV>| {
        v.sort_by(f64::total_cmp);
        (v.len() >= 3).then(|| v[v.len() / 2])
    };
    let mut innovations: ArrayVec<f64, MAX_SV> = raw.iter().flatten().map(|r| r.innovation_m).collect();
    if !median(&mut innovations).is_some_and(|m| m.abs() <= CODE_GATE_M) {
        return false;
    }
    let mut jumps: ArrayVec<f64, MAX_SV> = raw.iter().flatten().filter_map(|r| r.carrier_vs_doppler_m).collect();
    if let Some(jump_m) = median(&mut jumps) {
        for d in raw.iter_mut().flatten().filter_map(|r| r.carrier_vs_doppler_m.as_mut()) {
            *d -= jump_m;
        }
    }
    true
}

/// A satellite's code and carrier against its track, before the epoch's common
/// steps are taken out.
#[derive(Debug, Clone, Copy)]
struct RawStep {
    /// Since the track's last epoch, s.
    dt_s: f64,
    predicted_m: f64,
    innovation_m: f64,
    /// The raw code's change less the carrier's since the last epoch, m: a code
    /// step, whatever the smoothing carried before.
    cmc_step_m: f64,
    /// The carrier's change less the integrated Doppler, m (with Doppler both ends).
    carrier_vs_doppler_m: Option<f64>,
}

/// The carrier phase in metres, when tracked.
fn carrier_m(s: &SatObs) -> Option<f64> {
    s.carrier_cycles
        .filter(|c| c.is_finite() && *c != 0.0)
        .map(|c| c * wavelength_m(s))
}

/// The wavelength of a satellite's carrier cycles and Doppler: its first
/// signal's (an iono-free combination's carrier is in L1/E1 cycles too).
fn wavelength_m(s: &SatObs) -> f64 {
    s.signal.wavelength_m()
}

/// One satellite's code against its carrier-propagated smoothed value.
#[derive(Debug, Clone, Copy)]
struct CodeStep {
    predicted_m: f64,
    slipped: bool,
    /// The code's step against its carrier less the epoch's median step, m.
    own_m: f64,
}

/// The carrier has been tracked without interruption since the last epoch.
fn continues(tr: &Track, t: f64, lock_time_s: f64) -> bool {
    let dt = t - tr.tow_total_s;
    dt > 0.0 && dt <= MAX_GAP_S && lock_time_s >= tr.lock_time_s
}

#[cfg(test)]
mod tests {
    use crate::gnss::constants::{C_MPS, L1_HZ};
    const L1_WAVELENGTH_M: f64 = C_MPS / L1_HZ;
    use super::*;
    use crate::gnss::time::GpsTime;

    fn epoch(t: f64, pr: f64, cp_m: f64, lock: f64) -> EpochObs {
        let mut e = EpochObs {
            time: GpsTime::new(2000, t),
            ..Default::default()
        };
        e.sats.push(SatObs {
            sat: SatId::gps(3),
            signal: Signal::GpsL1ca,
            pseudorange_m: pr,
            carrier_cycles: Some(cp_m / L1_WAVELENGTH_M),
            doppler_hz: None,
            cno_dbhz: 45.0,
            pr_sigma_m: None,
            lock_time_s: Some(lock),
            second: None,
        });
        e
    }

    #[test]
    fn smoothing_removes_code_noise_and_resets_on_slip() {
        let mut s = Smoother::new(100.0, 0.0);
        let mut last = 0.0;
        // range grows 500 m/s; code noise alternates +-2 m; carrier is clean
        for k in 0..200 {
            let range = 2.2e7 + 500.0 * k as f64;
            let noise = if k % 2 == 0 { 2.0 } else { -2.0 };
            let mut e = epoch(1000.0 + k as f64, range + noise, range - 1234.5, k as f64);
            s.apply(&mut e);
            last = e.sats[0].pseudorange_m - range;
        }
        assert!(last.abs() < 0.1, "smoothed error {last}");
        // a slip of 200 m on the carrier restarts the filter: the raw code passes through
        let range = 2.2e7 + 500.0 * 200.0;
        let mut e = epoch(1200.0, range + 2.0, range - 1234.5 + 200.0, 200.0);
        s.apply(&mut e);
        assert!((e.sats[0].pseudorange_m - (range + 2.0)).abs() < 1e-9);
        // lock time going back also restarts
        let mut e = epoch(1201.0, range + 500.0 - 2.0, range + 500.0 - 1234.5 + 200.0, 0.5);
        s.apply(&mut e);
        assert!((e.sats[0].pseudorange_m - (range + 500.0 - 2.0)).abs() < 1e-9);
    }

    /// Four satellites, ranges growing at their own rates, code noise +-2 m, clean
    /// carrier and Doppler; from `reset_at` on, the receiver clock is 1 ms later
    /// on the code, and on the carrier too when `carrier_moves`.
    fn reset_run(reset_at: usize, carrier_moves: bool) -> Vec<f64> {
        let mut s = Smoother::new(100.0, 0.0);
        let ms_m = C_MPS * 1e-3;
        let mut errors = Vec::new();
        for k in 0..reset_at + 5 {
            let mut e = EpochObs {
                time: GpsTime::new(2000, 1000.0 + k as f64),
                clock_reset: k == reset_at,
                ..Default::default()
            };
            let jump = if k >= reset_at { ms_m } else { 0.0 };
            for prn in 1..=4u8 {
                let rate = 300.0 * prn as f64;
                let range = 2.2e7 + rate * k as f64;
                let noise = if (k + prn as usize).is_multiple_of(2) {
                    2.0
                } else {
                    -2.0
                };
                let carrier = range - 1234.5 + if carrier_moves { jump } else { 0.0 };
                e.sats.push(SatObs {
                    sat: SatId::gps(prn),
                    signal: Signal::GpsL1ca,
                    pseudorange_m: range + jump + noise,
                    carrier_cycles: Some(carrier / L1_WAVELENGTH_M),
                    doppler_hz: Some(-rate / L1_WAVELENGTH_M),
                    cno_dbhz: 45.0,
                    pr_sigma_m: None,
                    lock_time_s: Some(k as f64),
                    second: None,
                });
            }
            s.apply(&mut e);
            errors.push(e.sats[0].pseudorange_m - (2.2e7 + 300.0 * k as f64 + jump));
        }
        errors
    }

    #[test]
    fn smoothing_continues_across_a_flagged_clock_reset() {
        let errors = reset_run(150, true);
        // the average (noise +-2 m) continues through the reset and after it
        for (k, e) in errors.iter().enumerate().skip(100) {
            assert!(e.abs() < 0.1, "epoch {k}: smoothed error {e}");
        }
    }

    #[test]
    fn a_reset_on_the_code_alone_restarts_the_smoothing() {
        let errors = reset_run(150, false);
        assert!(errors[149].abs() < 0.1);
        // the raw code (noise 2 m) passes through at the reset
        assert!((errors[150].abs() - 2.0).abs() < 1e-6, "{}", errors[150]);
    }

    /// Six satellites, clean code and carrier, ranges growing at their own rates;
    /// `code_offset_m(prn, k)` is added to the code alone. The smoothed code's
    /// error per epoch and satellite.
    fn offset_run(epochs: usize, code_offset_m: impl Fn(u8, usize) -> f64) -> Vec<[f64; 6]> {
        let mut s = Smoother::new(100.0, 10.0);
        let mut out = Vec::new();
        for k in 0..epochs {
            let mut e = EpochObs {
                time: GpsTime::new(2000, 1000.0 + k as f64),
                ..Default::default()
            };
            let range = |prn: u8| 2.2e7 + 250.0 * prn as f64 * k as f64;
            for prn in 1..=6u8 {
                e.sats.push(SatObs {
                    sat: SatId::gps(prn),
                    signal: Signal::GpsL1ca,
                    pseudorange_m: range(prn) + code_offset_m(prn, k),
                    carrier_cycles: Some((range(prn) - 1234.5) / L1_WAVELENGTH_M),
                    doppler_hz: Some(-250.0 * prn as f64 / L1_WAVELENGTH_M),
                    cno_dbhz: 45.0,
                    pr_sigma_m: None,
                    lock_time_s: Some(k as f64),
                    second: None,
                });
            }
            s.apply(&mut e);
            let mut errors = [0.0; 6];
            for (err, sat) in errors.iter_mut().zip(&e.sats) {
                *err = sat.pseudorange_m - range(sat.sat.prn());
            }
            out.push(errors);
        }
        out
    }

    /// Every code drifts against its carrier at -0.9 m/s (a u-blox's code and
    /// carrier clocks apart): once the common rate is learnt the averages follow
    /// the codes, so that a satellite risen later is not tens of metres off the rest.
    #[test]
    fn a_common_code_carrier_rate_is_followed() {
        let rate = -0.9;
        let errors = offset_run(400, |_, k| rate * k as f64);
        for (k, e) in errors.iter().enumerate().skip(300) {
            for (i, v) in e.iter().enumerate() {
                let lag = v - rate * k as f64;
                assert!(lag.abs() < 0.5, "epoch {k}, PRN {}: {lag} m behind its code", i + 1);
            }
        }
        // a code-only drift below the gate is left to the average (no noise let in)
        let slow = offset_run(400, |_, k| -0.1 * k as f64);
        assert!(slow[399].iter().all(|v| (v - -0.1 * 399.0).abs() > 5.0));
    }

    /// One satellite's code steps by 30 m against its carrier: its smoothing
    /// restarts, so the whole step is in its pseudorange at once (not a ramp).
    #[test]
    fn a_satellites_own_code_step_restarts_its_smoothing() {
        let errors = offset_run(200, |prn, k| if prn == 3 && k >= 150 { 30.0 } else { 0.0 });
        assert!(errors[149][2].abs() < 1e-6);
        assert!((errors[150][2] - 30.0).abs() < 1e-6, "{}", errors[150][2]);
        for e in &errors {
            for (i, v) in e.iter().enumerate().filter(|(i, _)| *i != 2) {
                assert!(v.abs() < 1e-6, "PRN {}: {v}", i + 1);
            }
        }
    }

    /// A receiver that steps each channel's code by -21 m in turn, one satellite
    /// every 4 s, each every 28 s (the u-blox cold-start log's pattern): the first
    /// two steps look like faults and restart; at the third, two other satellites
    /// have made the same step lately: it is the receiver's, the smoothing carries
    /// on, and the first two get back the averages they would have had.
    #[test]
    fn a_receivers_code_staircase_is_smoothed_over() {
        let offset = |prn: u8, k: usize| {
            let first = 100 + 4 * (prn as usize - 1);
            if k < first {
                0.0
            } else {
                -21.0 * ((k - first) / 28 + 1) as f64
            }
        };
        let errors = offset_run(260, offset);
        // a restart passes the whole offset through at its step
        let restarted = |prn: u8, k: usize| (errors[k][prn as usize - 1] - offset(prn, k)).abs() < 1e-6;
        assert!(restarted(1, 100) && restarted(2, 104));
        assert!(restarted(1, 107) && restarted(2, 107));
        // given back at PRN 3's step: 8 and 4 epochs of -21 m in a 100-s average
        for (prn, epochs) in [(1u8, 9.0), (2, 5.0)] {
            let e = errors[108][prn as usize - 1];
            let expected = -21.0 * (1.0 - (100.0f64 / 101.0).powf(epochs));
            assert!((e - expected).abs() < 0.05, "PRN {prn}: {e} vs {expected}");
        }
        for prn in 3..=6u8 {
            let k = 100 + 4 * (prn as usize - 1);
            assert!(!restarted(prn, k), "PRN {prn} restarted at its first step");
            // the step enters the average by 1/n of itself
            assert!(
                errors[k][prn as usize - 1].abs() < 1.0,
                "{}",
                errors[k][prn as usize - 1]
            );
        }
        // nor later, on the first two satellites' next steps
        assert!(!restarted(1, 128) && !restarted(2, 132));
    }

    #[test]
    fn disabled_is_identity() {
        let mut s = Smoother::new(0.0, 0.0);
        let mut e = epoch(1.0, 2.2e7, 2.2e7, 1.0);
        let before = e.clone();
        s.apply(&mut e);
        assert_eq!(e, before);
    }
}
