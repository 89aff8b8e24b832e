//! A deterministic receiver-clock generator: the true clock phase (bias, s)
//! and frequency (drift, s/s) of an [`Oscillator`] sampled every tau0.
//!
//! The phase is the sum of
//! - the deterministic part `b0 + d0 t` (initial bias and drift, exact);
//! - white FM, exactly: the mean frequency over each interval is
//!   `N(0, h0 / (2 tau0))` (one-sided `S_y = h0` is a phase Wiener process of
//!   diffusion `h0 / 2`, the design note's `S_b`), integrated to phase;
//! - random-walk FM, exactly (see `RandomWalkFm` below);
//! - flicker FM, by the Kasdin & Walter (1992) fractional-differencing filter
//!   (see `flicker_fm` below), whose Allan deviation is 2 ln2 h_-1 for
//!   tau >= 10 tau0 and above it at the shortest taus (flicker term alone:
//!   20% high at tau0, 7% at 2 tau0, 0.5% at 10 tau0);
//! - steps added after construction with [`ClockSim::add_phase_step_s`]
//!   (receiver clock jumps) and [`ClockSim::add_frequency_step`] (an
//!   unmodelled clock fault). Steps are deterministic and draw nothing, so a
//!   scenario with steps has the same noise as the one without.
//!
//! # Reproducibility
//! Each noise term has its own stream of a ChaCha8 generator seeded from the
//! u64 seed (`ChaCha8Rng::seed_from_u64`, then `set_stream`: 0 white FM,
//! 1 flicker FM, 2 random-walk FM), so the random numbers are the same on
//! every platform, a term with h = 0 does not shift the others, and a
//! simulation of N samples is the first N samples of a longer one with the
//! same arguments, bit for bit (every sum is formed in the same order).
//! Changing the generator, the stream assignment, the order of draws or the
//! normal sampler (`rand_distr::StandardNormal`, a ziggurat) changes every
//! shipped simulated session. The ziggurat calls `exp`/`ln` of the platform's
//! libm in its rare rejection and tail branches, the only place a platform
//! could differ, in the last bit of an occasional sample.
//!
//! # Cost
//! White and random-walk FM are O(N). Flicker FM is filtered directly over the
//! full length, O(N^2 / 2) multiply-adds (vectorised): about 40 ms for
//! N = 2e4 and 1.4 s for N = 1e5 at opt-level 2 (about 50 times slower at
//! opt-level 0, an unoptimised build of this crate; nothing when
//! h_minus_1 = 0). An FFT convolution would be O(N log N), but its rounding
//! depends on the SIMD path chosen at run time, which would break the
//! bit-for-bit reproducibility above.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use coastnav_core::nav::oscillator::Oscillator;

const STREAM_WHITE_FM: u64 = 0;
const STREAM_FLICKER_FM: u64 = 1;
const STREAM_RANDOM_WALK_FM: u64 = 2;

/// The true receiver clock of one simulated session.
#[derive(Debug, Clone, PartialEq)]
pub struct ClockSim {
    tau0_s: f64,
    bias_s: Vec<f64>,
    drift_s_per_s: Vec<f64>,
}

impl ClockSim {
    /// `n_samples` clock states at t_k = k tau0 (k = 0 .. n_samples - 1),
    /// starting exactly at `initial_bias_s` and `initial_drift_s_per_s`.
    ///
    /// # Panics
    /// When `tau0_s` is not positive and finite, an initial value is not
    /// finite, or `osc` fails [`Oscillator::validate`].
    pub fn new(
        osc: &Oscillator,
        seed: u64,
        tau0_s: f64,
        n_samples: usize,
        initial_bias_s: f64,
        initial_drift_s_per_s: f64,
    ) -> ClockSim {
        assert!(
            tau0_s.is_finite() && tau0_s > 0.0,
            "tau0_s = {tau0_s}: must be positive"
        );
        assert!(
            initial_bias_s.is_finite() && initial_drift_s_per_s.is_finite(),
            "initial bias {initial_bias_s} s and drift {initial_drift_s_per_s} must be finite"
        );
        if let Err(e) = osc.validate() {
            panic!("oscillator {}: {e}", osc.name);
        }
        let intervals = n_samples.saturating_sub(1);
        let rng = |stream| {
            let mut r = ChaCha8Rng::seed_from_u64(seed);
            r.set_stream(stream);
            r
        };

        // Mean frequency over each interval [t_k, t_k+1): white + flicker FM.
        let mut mean_freq = vec![0.0; intervals];
        if osc.h0 > 0.0 {
            let sd = (osc.h0 / (2.0 * tau0_s)).sqrt();
            let mut r = rng(STREAM_WHITE_FM);
            for y in mean_freq.iter_mut() {
                *y += sd * r.sample::<f64, _>(StandardNormal);
            }
        }
        let flicker = if osc.h_minus_1 > 0.0 {
            flicker_fm(&mut rng(STREAM_FLICKER_FM), intervals, osc.h_minus_1)
        } else {
            vec![0.0; intervals]
        };
        for (y, f) in mean_freq.iter_mut().zip(&flicker) {
            *y += f;
        }

        let mut rw = RandomWalkFm::new(osc.h_minus_2, tau0_s);
        let mut r = rng(STREAM_RANDOM_WALK_FM);
        let mut bias_s = Vec::with_capacity(n_samples);
        let mut drift_s_per_s = Vec::with_capacity(n_samples);
        let mut noise_phase = 0.0;
        for k in 0..n_samples {
            let t = k as f64 * tau0_s;
            bias_s.push(initial_bias_s + initial_drift_s_per_s * t + noise_phase);
            let last_flicker = if k == 0 { 0.0 } else { flicker[k - 1] };
            drift_s_per_s.push(initial_drift_s_per_s + rw.frequency + last_flicker);
            if k < intervals {
                noise_phase += mean_freq[k] * tau0_s + rw.step(&mut r);
            }
        }
        ClockSim {
            tau0_s,
            bias_s,
            drift_s_per_s,
        }
    }

    pub fn len(&self) -> usize {
        self.bias_s.len()
    }

    pub fn is_empty(&self) -> bool {
        self.bias_s.is_empty()
    }

    /// Sample spacing (s).
    pub fn tau0_s(&self) -> f64 {
        self.tau0_s
    }

    /// True clock bias (phase, time error) at t_k = k tau0, in seconds.
    pub fn bias_s(&self) -> &[f64] {
        &self.bias_s
    }

    /// True clock drift at t_k, in s/s: the deterministic frequency (initial
    /// drift plus frequency steps), the random-walk FM frequency at t_k and the
    /// flicker FM mean frequency over the interval ending at t_k (0 at k = 0).
    /// White FM has no instantaneous value and is left out: the two-state
    /// model carries it on the phase (`S_b = h0 / 2`). So `drift[0]` is the
    /// initial drift exactly.
    pub fn drift_s_per_s(&self) -> &[f64] {
        &self.drift_s_per_s
    }

    /// A clock jump: `step_s` is added to the bias from sample `at_index` on
    /// (a receiver's 1 ms reset is `+-1e-3`). No effect at or past the end.
    pub fn add_phase_step_s(&mut self, at_index: usize, step_s: f64) -> &mut Self {
        for b in self.bias_s.iter_mut().skip(at_index) {
            *b += step_s;
        }
        self
    }

    /// An unmodelled frequency fault: the drift changes by `step` (s/s) from
    /// sample `at_index` on, so the bias gains `step (t_k - t_at)` after it.
    /// No effect at or past the end.
    pub fn add_frequency_step(&mut self, at_index: usize, step: f64) -> &mut Self {
        let tau0 = self.tau0_s;
        let later = self.bias_s.iter_mut().zip(self.drift_s_per_s.iter_mut()).skip(at_index);
        for (j, (b, d)) in later.enumerate() {
            *b += step * (j as f64 * tau0);
            *d += step;
        }
        self
    }
}

/// Random-walk FM sampled exactly.
///
/// One-sided `S_y(f) = h_-2 / f^2`. A Wiener process y(t) = integral of a white
/// noise w of two-sided PSD q (E[w(t) w(s)] = q delta(t - s), so E[dy^2] = q dt)
/// has two-sided PSD `q / (2 pi f)^2`, one-sided `2 q / (4 pi^2 f^2) =
/// q / (2 pi^2 f^2)`; equating with `h_-2 / f^2` gives `q = 2 pi^2 h_-2`, the
/// design note's `S_d`, and a frequency step variance of `2 pi^2 h_-2 tau0`
/// per interval (check: its Allan variance is `q tau / 3 = (2 pi^2 / 3) h_-2 tau`).
/// The phase x = integral of y gains `y_k tau0 + e_x` over an interval, where
/// (e_x, e_y = y_k+1 - y_k) is Gaussian with covariance
/// `q [[tau0^3 / 3, tau0^2 / 2], [tau0^2 / 2, tau0]]` (integrating the white
/// noise once and twice), drawn here by its Cholesky factor: the samples are
/// those of the continuous process, so the Allan deviation is exact at every
/// tau = m tau0 (a plain discrete random walk would be 1.5 times too high in
/// variance at tau0).
struct RandomWalkFm {
    /// y at the current sample (s/s).
    frequency: f64,
    tau0_s: f64,
    /// Cholesky factor: e_x = l11 z1, e_y = l21 z1 + l22 z2.
    l11: f64,
    l21: f64,
    l22: f64,
}

impl RandomWalkFm {
    fn new(h_minus_2: f64, tau0_s: f64) -> RandomWalkFm {
        let q = 2.0 * std::f64::consts::PI.powi(2) * h_minus_2;
        let sq = (q * tau0_s).sqrt();
        RandomWalkFm {
            frequency: 0.0,
            tau0_s,
            l11: sq * tau0_s / 3f64.sqrt(),
            l21: sq * 3f64.sqrt() / 2.0,
            l22: sq / 2.0,
        }
    }

    /// Advances one interval; returns the phase gained (s).
    fn step(&mut self, rng: &mut ChaCha8Rng) -> f64 {
        if self.l11 == 0.0 {
            return 0.0;
        }
        let z1: f64 = rng.sample(StandardNormal);
        let z2: f64 = rng.sample(StandardNormal);
        let dx = self.frequency * self.tau0_s + self.l11 * z1;
        self.frequency += self.l21 * z1 + self.l22 * z2;
        dx
    }
}

/// `n` mean frequencies of flicker FM (one-sided `S_y = h_-1 / f`), one per
/// interval, by Kasdin & Walter, "Discrete simulation of power law noise",
/// Proc. 1992 IEEE Frequency Control Symposium, pp. 274-283.
///
/// Their generator for `S(f) ~ 1/f^alpha` filters white noise w_k of variance
/// Q_d through `(1 - z^-1)^(-alpha/2)`, whose impulse response is
/// `h_0 = 1, h_k = h_{k-1} (k - 1 + alpha/2) / k`. Flicker FM is alpha = 1 in
/// that convention (the slope of S_y is f^-1; with alpha meaning the slope
/// itself, -1, the factor is `(k - 1 - alpha/2) / k`, not `+ alpha/2`, which
/// would be the whitening filter). h_k = 1, 1/2, 3/8, 5/16, ... ~ 1/sqrt(pi k).
/// The filter runs over the full length from zero history, so the record
/// holds flicker down to its lowest frequency 1 / (n tau0).
///
/// Normalisation: the output's two-sided PSD is
/// `Q_d tau0 |1 - e^{-i 2 pi f tau0}|^-1 = Q_d tau0 / (2 sin(pi f tau0))`,
/// `Q_d / (2 pi f)` at low f, one-sided `Q_d / (pi f)`: so `Q_d = pi h_-1`,
/// independent of tau0. The Allan variance of this discrete process is
/// `(2 Q_d / m^2) int_0^1/2 sin^4(pi m u) / sin^3(pi u) du` at tau = m tau0,
/// i.e. `2 ln2 h_-1` times 1.443 (m = 1, exactly 1/ln2), 1.154 (m = 2),
/// 1.080 (3), 1.0105 (10), 1.0002 (100): the generator's spectrum departs
/// from 1/f near the Nyquist frequency, which only the shortest tau sees.
/// Matching at large tau is the choice here (the coasting predictions that
/// the flicker term matters for are long).
fn flicker_fm(rng: &mut ChaCha8Rng, n: usize, h_minus_1: f64) -> Vec<f64> {
    let sd = (std::f64::consts::PI * h_minus_1).sqrt();
    let white: Vec<f64> = (0..n).map(|_| sd * rng.sample::<f64, _>(StandardNormal)).collect();
    let mut coeff = 1.0;
    let mut out = vec![0.0; n];
    // out_k = sum_{j=0}^{k} h_j w_{k-j}, accumulated over j in ascending order
    // for every k (one axpy per coefficient, which vectorises).
    for j in 0..n {
        if j > 0 {
            coeff *= (j as f64 - 0.5) / j as f64;
        }
        for (o, w) in out[j..].iter_mut().zip(&white) {
            *o += coeff * w;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kasdin_walter_coefficients() {
        // Impulse response: a unit first sample, seen through the filter.
        let mut c = vec![1.0];
        for k in 1..5 {
            let last = c[k - 1];
            c.push(last * (k as f64 - 0.5) / k as f64);
        }
        assert_eq!(c, [1.0, 0.5, 0.375, 0.3125, 0.2734375]);
    }

    #[test]
    fn tiny_lengths() {
        let osc = Oscillator::preset("ocxo").unwrap();
        assert!(ClockSim::new(&osc, 1, 1.0, 0, 0.0, 0.0).is_empty());
        let one = ClockSim::new(&osc, 1, 1.0, 1, 2e-3, 1e-8);
        assert_eq!((one.bias_s(), one.drift_s_per_s()), (&[2e-3][..], &[1e-8][..]));
        let mut two = ClockSim::new(&osc, 1, 1.0, 2, 0.0, 0.0);
        two.add_phase_step_s(5, 1.0).add_frequency_step(2, 1.0);
        assert_eq!(two, ClockSim::new(&osc, 1, 1.0, 2, 0.0, 0.0));
    }

    #[test]
    #[should_panic(expected = "tau0_s")]
    fn bad_tau0_panics() {
        ClockSim::new(&Oscillator::preset("csac").unwrap(), 1, 0.0, 10, 0.0, 0.0);
    }
}
