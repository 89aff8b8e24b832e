//! Carrier smoothing of code pseudoranges (Hatch filter, as RTCA DO-229 assumes
//! for its 100-s smoothed airborne noise model). State per PRN, fixed arrays.

use arrayvec::ArrayVec;

use crate::gnss::constants::{C_MPS, L1_HZ, MAX_GPS_PRN};
use crate::obs::{EpochObs, SatObs, MAX_SV};

/// L1 wavelength, m.
const L1_WAVELENGTH_M: f64 = C_MPS / L1_HZ;
/// Cycle slips are detected on the carrier itself: its change must agree with
/// the integrated Doppler within this (m; Doppler noise over 1 s is ~0.1 m, and the
/// trapezoid rule errs by ~0.01 m/s^3 * dt^3 for satellite range jerk).
const DOPPLER_GATE_M: f64 = 3.0;
/// Without Doppler the code must do: a code-minus-prediction jump above this is a
/// slip. It is loose on purpose, because some receivers' code drifts against the
/// carrier in steps of 1/12 chip (24 m, seen in a real u-blox log) and
/// restarting the filter on every step is worse than averaging it.
const CODE_GATE_M: f64 = 150.0;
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

#[derive(Debug, Clone, Copy, Default)]
struct Track {
    tow_total_s: f64,
    carrier_m: f64,
    doppler_hz: Option<f64>,
    smoothed_m: f64,
    lock_time_s: f64,
    /// Time the average spans before the newest epoch, s (grows to the window).
    span_s: f64,
}

/// Hatch filter over all PRNs.
#[derive(Debug, Clone)]
pub struct Smoother {
    window_s: f64,
    step_gate_m: f64,
    tracks: [Option<Track>; MAX_GPS_PRN as usize + 1],
}

impl Smoother {
    /// `window_s` = 0 disables smoothing; `step_gate_m` = 0 disables the code-step gate.
    pub fn new(window_s: f64, step_gate_m: f64) -> Self {
        Smoother {
            window_s,
            step_gate_m,
            tracks: [None; MAX_GPS_PRN as usize + 1],
        }
    }

    /// Replace each pseudorange with its carrier-smoothed value where the carrier allows.
    pub fn apply(&mut self, obs: &mut EpochObs) {
        if self.window_s <= 0.0 {
            return;
        }
        let t = obs.time.total_s();
        let steps = self.code_steps(obs, t);
        let mut seen = [false; MAX_GPS_PRN as usize + 1];
        for (s, step) in obs.sats.iter_mut().zip(&steps) {
            let idx = s.prn as usize;
            seen[idx] = true;
            let Some(carrier_m) = carrier_m(s) else {
                self.tracks[idx] = None;
                continue;
            };
            let lock = s.lock_time_s.unwrap_or(f64::INFINITY);
            // a step of one satellite's code alone restarts its average from the raw
            // code, so that RAIM sees a code fault whole (and its end as cleanly)
            let gate_m = code_step_gate_m(s, self.step_gate_m);
            let next = match (self.tracks[idx], step) {
                (Some(tr), Some(step)) if !step.slipped && step.own_m.abs() <= gate_m => {
                    let dt = t - tr.tow_total_s;
                    // the memory is a time, not a count: a lost epoch must not shorten it
                    let span_s = (tr.span_s + dt).min(self.window_s);
                    let n = span_s / dt + 1.0;
                    Some(Track {
                        tow_total_s: t,
                        carrier_m,
                        doppler_hz: s.doppler_hz,
                        smoothed_m: s.pseudorange_m / n + step.predicted_m * (n - 1.0) / n,
                        lock_time_s: lock,
                        span_s,
                    })
                }
                (Some(_), Some(step)) if !step.slipped => {
                    tracing::debug!(prn = s.prn, step_m = step.own_m, "code step: smoothing restarted");
                    None
                }
                _ => None,
            };
            let track = next.unwrap_or(Track {
                tow_total_s: t,
                carrier_m,
                doppler_hz: s.doppler_hz,
                smoothed_m: s.pseudorange_m,
                lock_time_s: lock,
                span_s: 0.0,
            });
            s.pseudorange_m = track.smoothed_m;
            self.tracks[idx] = Some(track);
        }
        for (i, tr) in self.tracks.iter_mut().enumerate() {
            if !seen[i] {
                *tr = None;
            }
        }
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
    fn code_steps(&self, obs: &EpochObs, t: f64) -> ArrayVec<Option<CodeStep>, MAX_SV> {
        let mut raw: ArrayVec<Option<RawStep>, MAX_SV> = obs.sats.iter().map(|s| self.raw_step(s, t)).collect();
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
                    own_m: r.innovation_m,
                })
            })
            .collect();
        let mut common: ArrayVec<f64, MAX_SV> =
            steps.iter().flatten().filter(|c| !c.slipped).map(|c| c.own_m).collect();
        if common.len() < 3 {
            // too few to tell a satellite's step from the receiver's
            steps.iter_mut().flatten().for_each(|c| c.own_m = 0.0);
            return steps;
        }
        common.sort_by(f64::total_cmp);
        let median = common[common.len() / 2];
        steps.iter_mut().flatten().for_each(|c| c.own_m -= median);
        steps
    }

    /// One satellite's code and carrier against its track, when the carrier continues.
    fn raw_step(&self, s: &SatObs, t: f64) -> Option<RawStep> {
        let tr = self.tracks[s.prn as usize]?;
        let carrier_m = carrier_m(s)?;
        let lock = s.lock_time_s.unwrap_or(f64::INFINITY);
        if !continues(&tr, t, lock) {
            return None;
        }
        let predicted_m = tr.smoothed_m + (carrier_m - tr.carrier_m);
        let carrier_vs_doppler_m = tr.doppler_hz.zip(s.doppler_hz).map(|(d0, d1)| {
            let integrated_m = -L1_WAVELENGTH_M * 0.5 * (d0 + d1) * (t - tr.tow_total_s);
            carrier_m - tr.carrier_m - integrated_m
        });
        Some(RawStep {
            predicted_m,
            innovation_m: s.pseudorange_m - predicted_m,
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
    predicted_m: f64,
    innovation_m: f64,
    /// The carrier's change less the integrated Doppler, m (with Doppler both ends).
    carrier_vs_doppler_m: Option<f64>,
}

/// The carrier phase in metres, when tracked.
fn carrier_m(s: &SatObs) -> Option<f64> {
    s.carrier_cycles
        .filter(|c| c.is_finite() && *c != 0.0)
        .map(|c| c * L1_WAVELENGTH_M)
}

/// One satellite's code against its carrier-propagated smoothed value.
#[derive(Debug, Clone, Copy)]
struct CodeStep {
    predicted_m: f64,
    slipped: bool,
    /// The code's innovation less the epoch's median innovation, m.
    own_m: f64,
}

/// The carrier has been tracked without interruption since the last epoch.
fn continues(tr: &Track, t: f64, lock_time_s: f64) -> bool {
    let dt = t - tr.tow_total_s;
    dt > 0.0 && dt <= MAX_GAP_S && lock_time_s >= tr.lock_time_s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gnss::time::GpsTime;

    fn epoch(t: f64, pr: f64, cp_m: f64, lock: f64) -> EpochObs {
        let mut e = EpochObs {
            time: GpsTime::new(2000, t),
            ..Default::default()
        };
        e.sats.push(SatObs {
            prn: 3,
            pseudorange_m: pr,
            carrier_cycles: Some(cp_m / L1_WAVELENGTH_M),
            doppler_hz: None,
            cno_dbhz: 45.0,
            pr_sigma_m: None,
            lock_time_s: Some(lock),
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
                    prn,
                    pseudorange_m: range + jump + noise,
                    carrier_cycles: Some(carrier / L1_WAVELENGTH_M),
                    doppler_hz: Some(-rate / L1_WAVELENGTH_M),
                    cno_dbhz: 45.0,
                    pr_sigma_m: None,
                    lock_time_s: Some(k as f64),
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

    #[test]
    fn disabled_is_identity() {
        let mut s = Smoother::new(0.0, 0.0);
        let mut e = epoch(1.0, 2.2e7, 2.2e7, 1.0);
        let before = e.clone();
        s.apply(&mut e);
        assert_eq!(e, before);
    }
}
