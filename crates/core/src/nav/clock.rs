//! The receiver clock model of the clock-aided filter: the two-state stochastic
//! clock (phase b_s, frequency d_s) and the two-state deterministic clock
//! (bias b_d, drift d_d), in metres and m/s (fractional-frequency variances
//! times c^2). See `docs/clock-model.md`.
//!
//! # What the frequency state is
//! The oscillator's fractional frequency has the one-sided PSD
//! `S_y(f) = h0 + h_-1 / f + h_-2 / f^2`. The frequency state d_s is what the
//! simulator's `ClockSim::drift_s_per_s` is: the random-walk FM frequency at the
//! epoch plus the flicker FM *mean* frequency over the last `tau_d` seconds
//! (the drift averaging time, [`ClockModel::with_drift_averaging_s`], 1 s by
//! default: set it to the filter's epoch interval). White FM has no
//! instantaneous frequency and is carried on the phase (`S_b = h0 / 2`).
//! Flicker FM has no finite-state representation: its instantaneous frequency
//! has infinite variance, so the variance of a prediction made with the
//! drift depends on the averaging time behind that drift, logarithmically.
//!
//! # Per-step process noise and coasting
//! [`ClockModel::process_noise`] is the filter's step-to-step Q (one named
//! flicker approximation, van Dierendonck, McGraw & Brown 1984).
//! [`ClockModel::coasting_covariance`] is the exact error covariance of the
//! prediction `b(t0 + dt) = b(t0) + d(t0) dt`, `d(t0 + dt) = d(t0)` from a
//! known state at t0, over a gap of any length: use it instead of summing Q
//! steps across a gap. The flicker terms are the opposite of what summing
//! does: VDMB's constant `q22 = 2 h_-1` per step makes flicker a frequency
//! random walk, so n summed steps grow as n^3 (30 times the exact flicker
//! variance after 300 one-second steps), while the true growth is
//! `dt^2 ln dt`.

use std::f64::consts::PI;

use nalgebra::Matrix2;

use crate::nav::oscillator::Oscillator;

/// Speed of light (m/s): fractional frequency to m/s, seconds to metres.
const C: f64 = 299_792_458.0;
const C2: f64 = C * C;
/// The frequency sigma a filter starts from at least: about a year of ageing of
/// an atomic-grade or oven oscillator (SA.45s CSAC datasheet: <= 9e-10 per
/// month; a typical OCXO 1e-8 per year), whatever its datasheet accuracy at
/// shipment. TCXO classes (1e-6 and more) start from their own accuracy.
pub const FREQUENCY_START_SIGMA: f64 = 1e-8;

/// Default drift averaging time (s): the simulator's and the filter's 1-s epoch.
const DEFAULT_DRIFT_AVERAGING_S: f64 = 1.0;

/// Receiver clock model built from an oscillator class.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClockModel {
    /// White FM coefficient (fractional, one-sided PSD).
    h0: f64,
    /// Flicker FM coefficient.
    h_minus_1: f64,
    /// Random-walk FM coefficient.
    h_minus_2: f64,
    /// Fractional 1-sigma initial frequency offset.
    frequency_accuracy: f64,
    /// Averaging time of the flicker part of the frequency state (s).
    drift_averaging_s: f64,
}

impl ClockModel {
    /// The model of `osc`, with the default 1-s drift averaging time.
    pub fn from_oscillator(osc: &Oscillator) -> Self {
        ClockModel {
            h0: osc.h0,
            h_minus_1: osc.h_minus_1,
            h_minus_2: osc.h_minus_2,
            frequency_accuracy: osc.frequency_accuracy,
            drift_averaging_s: DEFAULT_DRIFT_AVERAGING_S,
        }
    }

    /// The same model whose frequency state carries flicker FM as the mean
    /// frequency over the last `tau_d_s` seconds (the filter's epoch interval;
    /// 1 s by default). Only the flicker terms of the coasting covariance use it.
    ///
    /// # Panics
    /// Unless `tau_d_s` is positive and finite.
    pub fn with_drift_averaging_s(mut self, tau_d_s: f64) -> Self {
        assert!(
            tau_d_s.is_finite() && tau_d_s > 0.0,
            "drift averaging time {tau_d_s} s: must be positive"
        );
        self.drift_averaging_s = tau_d_s;
        self
    }

    /// How far a frequency measured over `tau_s` (a Doppler: the carrier loop's
    /// averaging time) strays from the frequency states, (m/s)^2: white FM's mean
    /// over tau, h0 / (2 tau), which the states do not carry (it is on the phase),
    /// and flicker FM's share at short averaging times, 2 ln 2 h_-1 (its Allan
    /// variance), times c^2.
    pub fn frequency_jitter_var_m2ps2(&self, tau_s: f64) -> f64 {
        C2 * (self.h0 / (2.0 * tau_s) + 2.0 * std::f64::consts::LN_2 * self.h_minus_1)
    }

    /// The drift averaging time (s), see [`ClockModel::with_drift_averaging_s`].
    pub fn drift_averaging_s(&self) -> f64 {
        self.drift_averaging_s
    }

    /// 2x2 transition of a phase/frequency pair over tau: [[1, tau], [0, 1]].
    pub fn transition(tau_s: f64) -> Matrix2<f64> {
        Matrix2::new(1.0, tau_s, 0.0, 1.0)
    }

    /// Discrete process noise of the stochastic pair [b_s, d_s] over one filter
    /// step tau: m^2, m^2/s, m^2/s^2. With `S_b = h0 / 2`, `S_d = 2 pi^2 h_-2`:
    ///
    /// ```text
    /// Q11 = c^2 [ S_b tau + S_d tau^3 / 3 + 2 h_-1 tau^2 ]
    /// Q12 = c^2 [ S_d tau^2 / 2           + 2 h_-1 tau   ]
    /// Q22 = c^2 [ S_d tau                 + 2 h_-1       ]
    /// ```
    ///
    /// White and random-walk FM are exact (the frequency state excludes white
    /// FM, as in the simulator). The flicker terms are those of A. J. van
    /// Dierendonck, J. B. McGraw and R. G. Brown, "Relationship between Allan
    /// variances and Kalman filter parameters", Proc. 16th PTTI Meeting, 1984
    /// (their q11 and q12 flicker terms, and q22's `2 h_-1`; their `h0 /
    /// (2 tau)` in q22 belongs to an average-frequency state that includes
    /// white FM, which this one does not). Why these and not Brown & Hwang's
    /// corrected form (`q12 = h_-1 tau`, `q22 = 4 h_-1`):
    /// - structure: when the frequency state is the flicker mean frequency
    ///   over the last step, the phase gained over the next step minus
    ///   `d tau` is exactly `tau` times the change of that state, so the
    ///   flicker part of the one-step error covariance is rank one along
    ///   `[tau, 1]` (exactly `4 ln2 h_-1 [tau, 1][tau, 1]^T` for continuous
    ///   flicker FM, see [`ClockModel::coasting_covariance`] at dt = tau_d).
    ///   VDMB's `2 h_-1 [tau, 1][tau, 1]^T` has that structure (72% of its
    ///   magnitude); Brown & Hwang's has a correlation of 0.35;
    /// - Allan variance of the two-state model at tau (flicker alone):
    ///   `(q22 + 2 q11 / tau^2 - 2 q12 / tau) / 2` is `h_-1` with VDMB and
    ///   `3 h_-1` with Brown & Hwang, against the true `2 ln2 h_-1 = 1.39 h_-1`;
    ///   and the constant q22 makes both grow like random-walk FM beyond
    ///   one step, VDMB at half the rate.
    ///
    /// Q is positive semi-definite for every tau > 0 and every h >= 0: a sum
    /// of the white-FM diagonal, the random-walk FM covariance (determinant
    /// `S_d^2 tau^4 / 12`) and the rank-one flicker term. Q22's flicker term
    /// does not vanish as tau -> 0 (the mean frequency over a shorter step is
    /// no less variable): at epochs much shorter than 1 s it over-counts.
    /// Zero for tau <= 0 (no time elapsed) or NaN.
    pub fn process_noise(&self, tau_s: f64) -> Matrix2<f64> {
        if tau_s.is_nan() || tau_s <= 0.0 {
            return Matrix2::zeros();
        }
        let white = self.white_fm(tau_s);
        let random_walk = self.random_walk_fm(tau_s);
        // 2 h_-1 v v^T with v = [tau, 1]: van Dierendonck, McGraw & Brown 1984.
        let a = 2.0 * self.h_minus_1 * C2;
        let flicker = Matrix2::new(a * tau_s * tau_s, a * tau_s, a * tau_s, a);
        white + random_walk + flicker
    }

    /// Variance of the clock-bias prediction error after coasting `dt_s`
    /// without measurements from a known stochastic state (m^2): the [0, 0]
    /// element of [`ClockModel::coasting_covariance`],
    ///
    /// ```text
    /// c^2 [ h0/2 dt + (2 pi^2/3) h_-2 dt^3 + h_-1 tau_d^2 g(dt / tau_d) ],
    /// g(m) = m (m + 1) [ (m + 1) ln(m + 1) - m ln m ]  ~  m^2 (ln m + 1).
    /// ```
    ///
    /// The design note's (the paper's averaged) form
    /// `c^2 [h0/2 dt + 2 h_-1 dt^2 + (2 pi^2/3) h_-2 dt^3]` has the same white
    /// and random-walk terms; its flicker term `2 h_-1 dt^2` is the error of
    /// the *optimal* predictor that knows the whole flicker history (the
    /// variance of the part of the phase driven by noise after t0: VDMB's
    /// `integral (2 sqrt(h_-1 t))^2 dt`), which no finite-state filter
    /// attains. A filter predicts with its drift state, whose flicker part is
    /// the mean frequency over the last tau_d; that error is
    /// `h_-1 tau_d^2 g(dt / tau_d)`: `4 ln2 h_-1 dt^2 = 2 dt^2 sigma_y^2(dt)`
    /// at dt = tau_d (the Allan variance's own second difference), 1.84 times
    /// the design note's term at dt = 10 tau_d, 3.4 times at 300 tau_d.
    /// `tests/clock_model.rs` shows the design note's form covering only 85-87%
    /// at 95% for the CSAC and Rb 1 after 300 s, and this one 94-95%.
    pub fn coasting_bias_variance_m2(&self, dt_s: f64) -> f64 {
        self.coasting_covariance(dt_s)[(0, 0)]
    }

    /// Error covariance of the stochastic pair [b_s, d_s] after coasting
    /// `dt_s` from a known state (m^2, m^2/s, m^2/s^2): the prediction error of
    /// `b(t0 + dt) = b(t0) + d(t0) dt`, `d(t0 + dt) = d(t0)`. Over a gap use it
    /// in place of Q: `P = F P F^T + coasting_covariance(dt)`. Exact for the
    /// power-law model:
    /// - white FM: `[[h0/2 dt, 0], [0, 0]]`;
    /// - random-walk FM: `S_d [[dt^3/3, dt^2/2], [dt^2/2, dt]]`, `S_d = 2 pi^2 h_-2`;
    /// - flicker FM, with the drift state's flicker part the mean frequency
    ///   over the last tau_d and m = dt / tau_d, from the phase structure
    ///   function `D(t) = h_-1 t^2 (L - ln |t|)` of flicker FM (the
    ///   low-frequency cutoff L cancels in every prediction error):
    ///   `h_-1 [[tau_d^2 g(m), tau_d (m + 1) k(m) / 2], [.., k(m)]]`, with
    ///   `psi(t) = t^2 ln |t|`, `g(m) = m psi(m + 1) - (m + 1) psi(m)` and
    ///   `k(m) = psi(m + 1) - 2 psi(m) + psi(m - 1)` (`~ 2 ln m + 3`).
    ///
    /// Each part is a true covariance, so the sum is positive semi-definite
    /// (the flicker part is singular at dt = tau_d, where the bias error is
    /// exactly tau_d times the drift error). Zero for dt <= 0 or NaN.
    pub fn coasting_covariance(&self, dt_s: f64) -> Matrix2<f64> {
        if dt_s.is_nan() || dt_s <= 0.0 {
            return Matrix2::zeros();
        }
        let tau_d = self.drift_averaging_s;
        let m = dt_s / tau_d;
        let (g, k) = (flicker_bias_g(m), flicker_drift_k(m));
        let h = self.h_minus_1 * C2;
        let b = h * tau_d * tau_d * g;
        let d = h * k;
        // Cross term (m + 1) k / 2 tau_d, clamped to the Cauchy-Schwarz bound
        // against rounding at dt = tau_d, where it is attained.
        let bd = (h * tau_d * 0.5 * (m + 1.0) * k).min((b * d).sqrt());
        let flicker = Matrix2::new(b, bd, bd, d);
        self.white_fm(dt_s) + self.random_walk_fm(dt_s) + flicker
    }

    /// Initial covariance of the deterministic pair [b_d, d_d] (m^2, m^2/s^2):
    /// `diag(bias_sigma_m^2, drift_sigma^2)`, uncorrelated. The bias sigma is the
    /// snapshot fix's clock sigma (m). The drift sigma is the class's frequency
    /// accuracy but never below a year's ageing ([`FREQUENCY_START_SIGMA`]): a
    /// datasheet says how far off the oscillator was when it shipped, not where it
    /// is now, so the first fixes (or the Doppler) measure the drift.
    pub fn deterministic_prior(&self, bias_sigma_m: f64) -> Matrix2<f64> {
        let drift_sigma = C * self.frequency_accuracy.max(FREQUENCY_START_SIGMA);
        Matrix2::new(bias_sigma_m * bias_sigma_m, 0.0, 0.0, drift_sigma * drift_sigma)
    }

    /// White FM over tau: phase diffusion `S_b = h0 / 2`, nothing on frequency.
    fn white_fm(&self, tau_s: f64) -> Matrix2<f64> {
        Matrix2::new(0.5 * self.h0 * C2 * tau_s, 0.0, 0.0, 0.0)
    }

    /// Random-walk FM over tau, exact: `S_d [[tau^3/3, tau^2/2], [tau^2/2, tau]]`.
    fn random_walk_fm(&self, tau_s: f64) -> Matrix2<f64> {
        let s = 2.0 * PI * PI * self.h_minus_2 * C2;
        let t2 = tau_s * tau_s;
        Matrix2::new(s * t2 * tau_s / 3.0, s * t2 / 2.0, s * t2 / 2.0, s * tau_s)
    }
}

/// `t^2 ln |t|`, 0 at t = 0.
fn psi(t: f64) -> f64 {
    if t == 0.0 {
        0.0
    } else {
        t * t * t.abs().ln()
    }
}

/// Flicker bias-prediction variance in units of `h_-1 tau_d^2`:
/// `g(m) = m (m + 1) [(m + 1) ln(m + 1) - m ln m]`, m = dt / tau_d >= 0. For
/// m >= 1 the bracket is `ln m + (m + 1) ln(1 + 1/m)`, free of cancellation.
fn flicker_bias_g(m: f64) -> f64 {
    let bracket = if m >= 1.0 {
        m.ln() + (m + 1.0) * (1.0 / m).ln_1p()
    } else if m > 0.0 {
        (m + 1.0) * m.ln_1p() - m * m.ln()
    } else {
        0.0
    };
    m * (m + 1.0) * bracket
}

/// Flicker drift-prediction variance in units of `h_-1`:
/// `k(m) = psi(m + 1) - 2 psi(m) + psi(m - 1)`. For m > 1 the ln m terms are
/// collected (`2 ln m + (m + 1)^2 ln(1 + 1/m) + (m - 1)^2 ln(1 - 1/m)`), which
/// loses log10(m) digits instead of 2 log10(m).
fn flicker_drift_k(m: f64) -> f64 {
    if m > 1.0 {
        let r = 1.0 / m;
        2.0 * m.ln() + (m + 1.0).powi(2) * r.ln_1p() + (m - 1.0).powi(2) * (-r).ln_1p()
    } else {
        psi(m + 1.0) - 2.0 * psi(m) + psi(m - 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::LN_2;

    const TAUS: [f64; 5] = [0.05, 1.0, 30.0, 300.0, 3600.0];

    fn presets() -> Vec<(String, ClockModel)> {
        Oscillator::presets()
            .map(|n| {
                (
                    n.to_string(),
                    ClockModel::from_oscillator(&Oscillator::preset(n).unwrap()),
                )
            })
            .collect()
    }

    fn pure(h0: f64, h_minus_1: f64, h_minus_2: f64) -> ClockModel {
        let text = format!(
            "name = \"pure\"\nh0 = {h0:e}\nh_minus_1 = {h_minus_1:e}\nh_minus_2 = {h_minus_2:e}\n\
             frequency_accuracy = 1e-9\n"
        );
        ClockModel::from_oscillator(&Oscillator::parse(&text).unwrap())
    }

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * a.abs().max(b.abs())
    }

    fn assert_matrix_close(got: Matrix2<f64>, want: Matrix2<f64>, rel: f64, what: &str) {
        let scale = want.abs().max();
        for (g, w) in got.iter().zip(want.iter()) {
            assert!((g - w).abs() <= rel * scale, "{what}: got {got}, want {want}");
        }
    }

    /// Symmetric, eigenvalues >= -1e-12 of the largest, and Q + 1e-12 max I
    /// has a Cholesky factor.
    fn assert_psd(q: Matrix2<f64>, what: &str) {
        assert!(q.iter().all(|v| v.is_finite()), "{what}: {q}");
        assert_eq!(q[(0, 1)], q[(1, 0)], "{what}: not symmetric: {q}");
        let eig = q.symmetric_eigen().eigenvalues;
        let scale = eig.abs().max();
        assert!(scale > 0.0, "{what}: zero matrix");
        assert!(eig.min() >= -1e-12 * scale, "{what}: eigenvalues {eig}");
        let tiny = Matrix2::identity() * (1e-12 * scale);
        assert!((q + tiny).cholesky().is_some(), "{what}: no Cholesky factor: {q}");
    }

    #[test]
    fn transition_is_phase_frequency() {
        assert_eq!(ClockModel::transition(2.5), Matrix2::new(1.0, 2.5, 0.0, 1.0));
    }

    #[test]
    fn q_and_coasting_are_symmetric_psd_for_every_preset() {
        for (name, model) in presets() {
            for tau in TAUS {
                assert_psd(model.process_noise(tau), &format!("{name} Q({tau})"));
                assert_psd(model.coasting_covariance(tau), &format!("{name} coasting({tau})"));
                // Strictly positive definite: every preset has h0 and h_-2 > 0.
                assert!(model.process_noise(tau).cholesky().is_some(), "{name} {tau}");
            }
        }
        // Pure flicker: Q is rank one, coasting singular at dt = tau_d.
        let flicker = pure(0.0, 1e-22, 0.0);
        for tau in TAUS.into_iter().chain([1e-3, 0.999, 1.0 + 1e-9, 1e5]) {
            assert_psd(flicker.process_noise(tau), &format!("flicker Q({tau})"));
            assert_psd(flicker.coasting_covariance(tau), &format!("flicker coasting({tau})"));
        }
    }

    #[test]
    fn white_fm_terms_match_the_design_note() {
        let h0 = 2e-21;
        let model = pure(h0, 0.0, 0.0);
        for tau in TAUS {
            let want = Matrix2::new(C2 * h0 / 2.0 * tau, 0.0, 0.0, 0.0);
            assert_matrix_close(model.process_noise(tau), want, 1e-14, "white Q");
            assert_matrix_close(model.coasting_covariance(tau), want, 1e-14, "white coasting");
            assert!(close(model.coasting_bias_variance_m2(tau), C2 * h0 / 2.0 * tau, 1e-14));
        }
    }

    #[test]
    fn random_walk_fm_terms_match_the_design_note() {
        let h2 = 2e-20;
        let model = pure(0.0, 0.0, h2);
        let s_d = 2.0 * PI * PI * h2;
        for tau in TAUS {
            let want = C2
                * Matrix2::new(
                    s_d * tau.powi(3) / 3.0,
                    s_d * tau * tau / 2.0,
                    s_d * tau * tau / 2.0,
                    s_d * tau,
                );
            assert_matrix_close(model.process_noise(tau), want, 1e-14, "random-walk Q");
            // Over a gap, random-walk FM is Markov: coasting is the same matrix.
            assert_matrix_close(model.coasting_covariance(tau), want, 1e-14, "random-walk coasting");
            let note = C2 * (2.0 * PI * PI / 3.0) * h2 * tau.powi(3);
            assert!(close(model.coasting_bias_variance_m2(tau), note, 1e-14));
        }
    }

    #[test]
    fn flicker_fm_terms() {
        let h1 = 7e-23;
        let model = pure(0.0, h1, 0.0);
        for tau in TAUS {
            // Q: van Dierendonck, McGraw & Brown 1984.
            let want = C2 * h1 * Matrix2::new(2.0 * tau * tau, 2.0 * tau, 2.0 * tau, 2.0);
            assert_matrix_close(model.process_noise(tau), want, 1e-14, "flicker Q");
        }
        // Coasting at dt = tau_d: the prediction error is the second difference
        // of the phase, so its variance is 2 tau^2 sigma_y^2(tau), for any tau_d.
        let osc = Oscillator::parse("name = \"f\"\nh0 = 0\nh_minus_1 = 7e-23\nh_minus_2 = 0\nfrequency_accuracy = 0\n")
            .unwrap();
        for tau_d in [0.1, 1.0, 30.0] {
            let m = model.with_drift_averaging_s(tau_d);
            assert_eq!(m.drift_averaging_s(), tau_d);
            let allan = 2.0 * tau_d * tau_d * osc.allan_variance(tau_d) * C2;
            let p = m.coasting_covariance(tau_d);
            // Rank one along [tau_d, 1]: the bias error is tau_d times the drift error.
            let want = Matrix2::new(allan, allan / tau_d, allan / tau_d, allan / (tau_d * tau_d));
            assert_matrix_close(p, want, 1e-12, "flicker coasting at tau_d");
        }
        // g and k against direct evaluation of the structure-function sums, and
        // their large-m forms m^2 (ln m + 1) and 2 ln m + 3.
        for m in [0.01, 0.5, 1.0, 1.5, 2.0, 10.0, 300.0] {
            let g = m * psi(m + 1.0) - (m + 1.0) * psi(m);
            let k = psi(m + 1.0) - 2.0 * psi(m) + psi(m - 1.0);
            assert!(close(flicker_bias_g(m), g, 1e-9), "g({m})");
            assert!(close(flicker_drift_k(m), k, 1e-9), "k({m})");
            let p = model.coasting_covariance(m);
            assert!(close(p[(0, 0)], C2 * h1 * g, 1e-9) && close(p[(1, 1)], C2 * h1 * k, 1e-9));
            assert!(close(p[(0, 1)], C2 * h1 * (m + 1.0) * k / 2.0, 1e-9), "cross({m})");
        }
        assert!(close(flicker_bias_g(1.0), 4.0 * LN_2, 1e-15));
        for m in [1e4, 1e6] {
            let lnm: f64 = f64::ln(m);
            assert!(close(flicker_bias_g(m), m * m * (lnm + 1.0), 2.0 / m), "g({m})");
            assert!(close(flicker_drift_k(m), 2.0 * lnm + 3.0, 1e-6), "k({m})");
        }
        // Against the design note's 2 h_-1 dt^2 (the full-history predictor):
        // equal-ish at dt = tau_d, larger beyond it.
        let ratio = |dt: f64| model.coasting_bias_variance_m2(dt) / (C2 * 2.0 * h1 * dt * dt);
        assert!(close(ratio(1.0), 2.0 * LN_2, 1e-12));
        assert!(close(ratio(10.0), 1.843, 1e-3), "{}", ratio(10.0));
        assert!(close(ratio(300.0), 3.35, 1e-2), "{}", ratio(300.0));
    }

    #[test]
    fn coasting_bias_variance_is_monotone_in_dt() {
        let mut models = presets();
        models.push(("flicker".into(), pure(0.0, 1e-22, 0.0)));
        models.push((
            "flicker tau_d 30".into(),
            pure(0.0, 1e-22, 0.0).with_drift_averaging_s(30.0),
        ));
        for (name, model) in models {
            let mut last = 0.0;
            let mut dt = 1e-3;
            while dt < 1e6 {
                let v = model.coasting_bias_variance_m2(dt);
                assert!(v.is_finite() && v > last, "{name}: {v} at {dt} s after {last}");
                assert_eq!(v, model.coasting_covariance(dt)[(0, 0)]);
                last = v;
                dt *= 1.07;
            }
        }
    }

    #[test]
    fn no_time_no_noise() {
        let (_, model) = presets().remove(0);
        for dt in [0.0, -1.0, f64::NAN] {
            assert_eq!(model.process_noise(dt), Matrix2::zeros());
            assert_eq!(model.coasting_covariance(dt), Matrix2::zeros());
        }
    }

    #[test]
    fn deterministic_prior_is_the_fix_and_the_class_accuracy() {
        let osc = Oscillator::preset("tcxo-low").unwrap();
        let p = ClockModel::from_oscillator(&osc).deterministic_prior(3.0);
        let drift = C * osc.frequency_accuracy; // 2e-6 -> about 600 m/s
        assert_eq!(p, Matrix2::new(9.0, 0.0, 0.0, drift * drift));
        assert!((drift - 599.584916).abs() < 1e-6);
        // a CSAC's datasheet (5e-11) is no start: a year of ageing is
        let csac = Oscillator::preset("csac").unwrap();
        let p = ClockModel::from_oscillator(&csac).deterministic_prior(3.0);
        assert!((p[(1, 1)].sqrt() - C * FREQUENCY_START_SIGMA).abs() < 1e-9);
    }

    /// The flicker coasting variance grows like dt^2 ln dt, summed Q steps like
    /// dt^3: the reason to coast with the closed form.
    #[test]
    fn summed_q_steps_over_count_flicker_over_a_gap() {
        let model = pure(0.0, 1e-22, 0.0);
        let f = ClockModel::transition(1.0);
        let mut p = Matrix2::zeros();
        for _ in 0..300 {
            p = f * p * f.transpose() + model.process_noise(1.0);
        }
        let ratio = p[(0, 0)] / model.coasting_bias_variance_m2(300.0);
        assert!(ratio > 20.0 && ratio < 40.0, "{ratio}");
    }
}
