//! Oscillator calibration: the power-law coefficients h0, h_-1, h_-2 of a
//! receiver's oscillator estimated from its recorded clock.
//!
//! The input is the receiver clock bias of a snapshot solver, one sample per
//! fixed epoch (carrier smoothing off: it correlates the clock noise, see
//! [`solver_config`]). The steps, all pure functions of that series:
//!
//! 1. [`ClockSeries::from_samples`]: the nominal interval tau0 is the median
//!    epoch spacing; the series splits into contiguous segments at that
//!    interval (a gap starts a new one); receiver clock resets (steps within
//!    1 us of k x 1 ms, k != 0, after removing the segment's mean step) are
//!    subtracted and counted; each segment's mean frequency (a linear fit of
//!    phase against time) is removed and kept.
//! 2. [`pooled_adev`]: overlapping Allan deviation ([`coastnav_core::nav::allan`]) at
//!    octave taus tau0 2^k up to a tenth of the longest segment, pooled over
//!    the segments (sums of squared second differences and their counts), with
//!    a 1-sigma uncertainty from the equivalent degrees of freedom.
//! 3. [`fit_power_law`]: weighted least squares of
//!    `sigma_y^2(tau) = a / tau^2 + h0 / (2 tau) + 2 ln2 h_-1 + (2 pi^2 / 3) h_-2 tau`
//!    in four non-negative coefficients, `a` taking the solver's white phase
//!    (measurement) noise.
//!
//! [`Calibration::from_samples`] runs all three.

pub mod text;

use std::f64::consts::{LN_2, PI};

use nalgebra::{DMatrix, DVector};

use coastnav_core::config::SolverConfig;
use coastnav_core::gnss::constants::C_MPS;
use coastnav_core::nav::allan::overlapping_adev_point;

/// One millisecond, the unit of receiver clock resets (s).
pub const CLOCK_RESET_S: f64 = 1e-3;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CalibrateError {
    #[error("{0} clock samples: at least {1} are needed")]
    TooFewSamples(usize, usize),
    #[error("no segment of {needed} contiguous epochs at the nominal interval {tau0_s} s (longest {longest})")]
    TooShort { tau0_s: f64, longest: usize, needed: usize },
    #[error("{0} Allan deviation points: at least 2 are needed for a fit")]
    TooFewPoints(usize),
    #[error("the Allan deviation fit found no solution")]
    NoFit,
}

/// The solver settings calibration replays with: the default snapshot
/// weighted least squares with carrier smoothing off (its Hatch filter makes
/// the clock noise of consecutive epochs correlated, which the Allan variance
/// would read as oscillator noise).
pub fn solver_config() -> SolverConfig {
    SolverConfig {
        smoothing_window_s: 0.0,
        ..SolverConfig::default()
    }
}

/// Settings of the calibration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrateOptions {
    /// The longest averaging time, as a fraction of the longest segment.
    pub max_tau_fraction: f64,
    /// A step is a clock reset when within this of k ms (s).
    pub reset_tolerance_s: f64,
    /// Epoch spacings within this fraction of tau0 are contiguous.
    pub spacing_tolerance: f64,
    /// Smallest frequency accuracy a preset gets (fractional): one session's
    /// observed offset is a single sample of the oscillator's population.
    pub frequency_accuracy_floor: f64,
}

impl Default for CalibrateOptions {
    fn default() -> Self {
        CalibrateOptions {
            max_tau_fraction: 0.1,
            reset_tolerance_s: 1e-6,
            spacing_tolerance: 0.05,
            frequency_accuracy_floor: 1e-11,
        }
    }
}

/// One clock sample: epoch time and clock bias, both in seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClockSample {
    /// Epoch time (s, any origin, e.g. GPS seconds since the GPS epoch).
    pub time_s: f64,
    /// Receiver clock bias (s).
    pub bias_s: f64,
}

/// A receiver clock reset found in the series and removed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClockReset {
    /// Time of the first epoch after the step (s).
    pub time_s: f64,
    /// The step removed, k ms (s).
    pub step_s: f64,
    /// k.
    pub ms: i64,
}

/// A run of epochs at the nominal interval.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// Time of the first epoch (s).
    pub start_s: f64,
    /// Clock phase (s), resets and mean frequency removed, one per tau0.
    pub phase_s: Vec<f64>,
    /// The mean fractional frequency removed (the slope of the linear fit).
    pub frequency: f64,
}

impl Segment {
    /// Span of the segment, (N - 1) tau0 (s).
    pub fn duration_s(&self, tau0_s: f64) -> f64 {
        self.phase_s.len().saturating_sub(1) as f64 * tau0_s
    }
}

/// The clock series cut into contiguous segments.
#[derive(Debug, Clone, PartialEq)]
pub struct ClockSeries {
    /// The nominal interval: the median epoch spacing (s).
    pub tau0_s: f64,
    /// Segments of at least 3 epochs (enough for one second difference).
    pub segments: Vec<Segment>,
    pub resets: Vec<ClockReset>,
    /// Samples in runs too short to use (fewer than 3 epochs).
    pub unused_samples: usize,
}

impl ClockSeries {
    /// Cuts `samples` (any order; duplicates of one epoch keep the first) into
    /// segments, removes clock resets and each segment's mean frequency.
    pub fn from_samples(samples: &[ClockSample], opts: &CalibrateOptions) -> Result<ClockSeries, CalibrateError> {
        let mut s: Vec<ClockSample> = samples
            .iter()
            .copied()
            .filter(|s| s.time_s.is_finite() && s.bias_s.is_finite())
            .collect();
        s.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
        s.dedup_by(|b, a| b.time_s == a.time_s);
        if s.len() < 3 {
            return Err(CalibrateError::TooFewSamples(s.len(), 3));
        }
        let mut spacings: Vec<f64> = s.windows(2).map(|w| w[1].time_s - w[0].time_s).collect();
        spacings.sort_by(f64::total_cmp);
        let tau0_s = spacings[spacings.len() / 2];

        let mut runs: Vec<&[ClockSample]> = Vec::new();
        let mut start = 0;
        for i in 1..=s.len() {
            let contiguous =
                i < s.len() && ((s[i].time_s - s[i - 1].time_s) - tau0_s).abs() <= opts.spacing_tolerance * tau0_s;
            if !contiguous {
                runs.push(&s[start..i]);
                start = i;
            }
        }
        let mut series = ClockSeries {
            tau0_s,
            segments: Vec::new(),
            resets: Vec::new(),
            unused_samples: 0,
        };
        for run in runs {
            if run.len() < 3 {
                series.unused_samples += run.len();
                continue;
            }
            let (phase, resets) = remove_resets(run, opts.reset_tolerance_s);
            series.resets.extend(resets);
            let (phase_s, frequency) = detrend(&phase, tau0_s);
            series.segments.push(Segment {
                start_s: run[0].time_s,
                phase_s,
                frequency,
            });
        }
        if series.segments.is_empty() {
            return Err(CalibrateError::TooShort {
                tau0_s,
                longest: 0,
                needed: 3,
            });
        }
        Ok(series)
    }

    /// The longest segment's span (s).
    pub fn longest_s(&self) -> f64 {
        self.segments
            .iter()
            .map(|g| g.duration_s(self.tau0_s))
            .fold(0.0, f64::max)
    }

    /// Total span of the segments (s).
    pub fn total_s(&self) -> f64 {
        self.segments.iter().map(|g| g.duration_s(self.tau0_s)).sum()
    }

    /// Mean fractional frequency over the segments, weighted by their spans.
    pub fn mean_frequency(&self) -> f64 {
        let total = self.total_s();
        if total <= 0.0 {
            return 0.0;
        }
        self.segments
            .iter()
            .map(|g| g.frequency * g.duration_s(self.tau0_s))
            .sum::<f64>()
            / total
    }

    /// RMS fractional frequency over the segments, weighted by their spans
    /// (the mean's magnitude when there is one segment).
    pub fn rms_frequency(&self) -> f64 {
        let total = self.total_s();
        if total <= 0.0 {
            return 0.0;
        }
        (self
            .segments
            .iter()
            .map(|g| g.frequency * g.frequency * g.duration_s(self.tau0_s))
            .sum::<f64>()
            / total)
            .sqrt()
    }
}

/// The phase of one contiguous run with its whole-millisecond steps removed.
/// A step is judged after removing the run's median step (the mean frequency
/// times tau0: 15 us at 30 s for a 0.5 ppm TCXO).
fn remove_resets(run: &[ClockSample], tol_s: f64) -> (Vec<f64>, Vec<ClockReset>) {
    let steps: Vec<f64> = run.windows(2).map(|w| w[1].bias_s - w[0].bias_s).collect();
    let mut sorted: Vec<f64> = steps
        .iter()
        .copied()
        .filter(|d| d.abs() < 0.5 * CLOCK_RESET_S)
        .collect();
    sorted.sort_by(f64::total_cmp);
    let typical = if sorted.is_empty() {
        0.0
    } else {
        sorted[sorted.len() / 2]
    };
    let mut resets = Vec::new();
    let mut offset = 0.0;
    let mut phase = Vec::with_capacity(run.len());
    phase.push(run[0].bias_s);
    for (i, d) in steps.iter().enumerate() {
        let excess = d - typical;
        let k = (excess / CLOCK_RESET_S).round();
        if k != 0.0 && (excess - k * CLOCK_RESET_S).abs() <= tol_s {
            let step_s = k * CLOCK_RESET_S;
            offset += step_s;
            resets.push(ClockReset {
                time_s: run[i + 1].time_s,
                step_s,
                ms: k as i64,
            });
        }
        phase.push(run[i + 1].bias_s - offset);
    }
    (phase, resets)
}

/// Phase minus its least-squares line against time (i tau0), and the slope.
fn detrend(phase: &[f64], tau0_s: f64) -> (Vec<f64>, f64) {
    let n = phase.len() as f64;
    let t_mean = (n - 1.0) / 2.0 * tau0_s;
    let x_mean = phase.iter().sum::<f64>() / n;
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (i, x) in phase.iter().enumerate() {
        let dt = i as f64 * tau0_s - t_mean;
        sxy += dt * (x - x_mean);
        sxx += dt * dt;
    }
    let slope = if sxx > 0.0 { sxy / sxx } else { 0.0 };
    let out = phase
        .iter()
        .enumerate()
        .map(|(i, x)| x - x_mean - slope * (i as f64 * tau0_s - t_mean))
        .collect();
    (out, slope)
}

/// One pooled Allan deviation point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdevEstimate {
    /// Averaging time m tau0 (s).
    pub tau_s: f64,
    pub m: usize,
    /// Overlapping Allan deviation pooled over the segments.
    pub adev: f64,
    /// Its 1-sigma uncertainty, `adev / sqrt(2 edf)` (the chi-squared
    /// variance of a variance estimate with edf degrees of freedom,
    /// 2 sigma^4 / edf, carried to the deviation).
    pub sigma: f64,
    /// Second differences summed, over all segments.
    pub n_terms: usize,
    /// Equivalent degrees of freedom, summed over the segments.
    pub edf: f64,
}

/// Equivalent degrees of freedom of one overlapping Allan variance from `n`
/// phase points at factor `m`: the smallest of the white PM, white FM,
/// flicker FM and random-walk FM values of Howe, Allan & Barnes (NIST SP 1065,
/// section 5.2.4, Table 12), so conservative whichever noise dominates.
pub fn adev_edf(n: usize, m: usize) -> f64 {
    let (n, m) = (n as f64, m as f64);
    if n < 2.0 * m + 1.0 || m < 1.0 {
        return 0.0;
    }
    let white_pm = (n + 1.0) * (n - 2.0 * m) / (2.0 * (n - m));
    let white_fm = (3.0 * (n - 1.0) / (2.0 * m) - 2.0 * (n - 2.0) / n) * 4.0 * m * m / (4.0 * m * m + 5.0);
    let flicker_fm = if m == 1.0 {
        2.0 * (n - 2.0).powi(2) / (2.3 * n - 4.9)
    } else {
        5.0 * n * n / (4.0 * m * (n + 3.0 * m))
    };
    let rw_fm = if n > 3.0 {
        (n - 2.0) / m * ((n - 1.0).powi(2) - 3.0 * m * (n - 1.0) + 4.0 * m * m) / (n - 3.0).powi(2)
    } else {
        1.0
    };
    // Small n can push a formula below 1 or negative: one term is one degree.
    white_pm.min(white_fm).min(flicker_fm).min(rw_fm).max(1.0)
}

/// Overlapping Allan deviation at tau0 2^k, k = 0, 1, ..., up to
/// `max_tau_fraction` of the longest segment, pooled over the segments long
/// enough for each tau: variance = sum of the segments' squared second
/// differences / (2 tau^2 sum of their counts).
pub fn pooled_adev(series: &ClockSeries, opts: &CalibrateOptions) -> Vec<AdevEstimate> {
    let tau0 = series.tau0_s;
    let max_tau = opts.max_tau_fraction * series.longest_s();
    let mut out = Vec::new();
    let mut m = 1usize;
    while m as f64 * tau0 <= max_tau * (1.0 + 1e-9) {
        let (mut sum, mut terms, mut edf) = (0.0, 0usize, 0.0);
        for g in &series.segments {
            if let Some(p) = overlapping_adev_point(&g.phase_s, tau0, m) {
                sum += p.adev * p.adev * p.n_terms as f64;
                terms += p.n_terms;
                edf += adev_edf(g.phase_s.len(), m);
            }
        }
        if terms == 0 {
            break;
        }
        let adev = (sum / terms as f64).sqrt();
        out.push(AdevEstimate {
            tau_s: m as f64 * tau0,
            m,
            adev,
            sigma: adev / (2.0 * edf).sqrt(),
            n_terms: terms,
            edf,
        });
        m = match m.checked_mul(2) {
            Some(m) => m,
            None => break,
        };
    }
    out
}

/// A fitted coefficient with its 1-sigma standard error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coefficient {
    pub value: f64,
    pub std_err: f64,
}

impl Coefficient {
    /// Whether the data see it: its standard error is below its value.
    pub fn resolved(&self) -> bool {
        self.value > 0.0 && self.std_err < self.value
    }

    /// A 2-sigma upper bound, value + 2 std_err (for a coefficient the data
    /// cannot see).
    pub fn upper_bound(&self) -> f64 {
        self.value + 2.0 * self.std_err
    }

    /// The value when resolved, else the upper bound: what a preset gets, so
    /// that an unseen coefficient makes the model pessimistic, never
    /// optimistic.
    pub fn conservative(&self) -> f64 {
        if self.resolved() {
            self.value
        } else {
            self.upper_bound()
        }
    }
}

/// The four terms of the fitted Allan variance at `tau_s`, per unit coefficient:
/// white PM (a / tau^2), white FM (h0), flicker FM (h_-1), random-walk FM (h_-2).
pub fn basis(tau_s: f64) -> [f64; 4] {
    [
        1.0 / (tau_s * tau_s),
        1.0 / (2.0 * tau_s),
        2.0 * LN_2,
        2.0 * PI * PI / 3.0 * tau_s,
    ]
}

/// The fitted power-law model.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseFit {
    /// The white-phase term a (s^2): sigma_y^2 = a / tau^2 from the snapshot
    /// solution's measurement noise.
    pub a: Coefficient,
    pub h0: Coefficient,
    pub h_minus_1: Coefficient,
    pub h_minus_2: Coefficient,
    /// Weighted sum of squared residuals of the variances.
    pub chi2: f64,
    /// Points minus fitted (non-zero) coefficients.
    pub dof: usize,
    /// The standard errors were multiplied by sqrt(chi2 / dof) (when > 1) to
    /// absorb a misfit: the points are correlated and the model is not exact.
    pub error_scale: f64,
}

impl NoiseFit {
    fn coefficients(&self) -> [Coefficient; 4] {
        [self.a, self.h0, self.h_minus_1, self.h_minus_2]
    }

    /// The model Allan variance, measurement noise included.
    pub fn allan_variance(&self, tau_s: f64) -> f64 {
        basis(tau_s)
            .iter()
            .zip(self.coefficients())
            .map(|(b, c)| b * c.value)
            .sum()
    }

    /// The model Allan deviation, measurement noise included.
    pub fn allan_deviation(&self, tau_s: f64) -> f64 {
        self.allan_variance(tau_s).sqrt()
    }

    /// The oscillator's Allan deviation (the h terms only).
    pub fn oscillator_deviation(&self, tau_s: f64) -> f64 {
        basis(tau_s)[1..]
            .iter()
            .zip(&self.coefficients()[1..])
            .map(|(b, c)| b * c.value)
            .sum::<f64>()
            .sqrt()
    }

    /// The measurement noise's Allan deviation, sqrt(a) / tau.
    pub fn measurement_deviation(&self, tau_s: f64) -> f64 {
        self.a.value.sqrt() / tau_s
    }

    /// The white phase noise of the clock solution, in metres: for white PM
    /// of variance sigma_x^2 the overlapping Allan variance is
    /// 3 sigma_x^2 / tau^2, so sigma_x = sqrt(a / 3), times c. Its standard
    /// error is propagated to first order (d sqrt(a) = da / (2 sqrt(a))).
    pub fn measurement_noise_m(&self) -> Coefficient {
        let value = C_MPS * (self.a.value / 3.0).sqrt();
        let std_err = if self.a.value > 0.0 {
            C_MPS * self.a.std_err / (2.0 * (3.0 * self.a.value).sqrt())
        } else {
            f64::INFINITY
        };
        Coefficient { value, std_err }
    }

    /// [`NoiseFit::measurement_noise_m`] from a's 2-sigma upper bound, m.
    pub fn measurement_noise_bound_m(&self) -> f64 {
        C_MPS * (self.a.upper_bound() / 3.0).sqrt()
    }

    /// The measurement noise in metres as text: `0.273 +- 0.004`, or `< 2.15 ...` when
    /// the data do not resolve it.
    pub fn measurement_noise_text(&self) -> String {
        let n = self.measurement_noise_m();
        if n.resolved() {
            format!("{:.3} +- {:.3}", n.value, n.std_err)
        } else {
            format!("< {:.3} (2-sigma upper bound)", self.measurement_noise_bound_m())
        }
    }
}

/// Weighted least squares of the Allan variance model on the points,
/// non-negative in all four coefficients.
///
/// Weights: each variance point's 1-sigma is `v sqrt(2 / edf)`, with v the
/// model variance, iterated from the measured one (weighting by the
/// measurement itself biases a fit low). Non-negativity: the exact NNLS
/// optimum found by solving every subset of the four terms unconstrained and
/// keeping the feasible one with the smallest chi-squared (16 small solves).
/// Standard errors: the covariance of the weighted fit on the chosen subset,
/// scaled by sqrt(chi2 / dof) when above 1; a coefficient fitted as 0 gets
/// the standard error it has when refitted unconstrained with that subset.
pub fn fit_power_law(points: &[AdevEstimate]) -> Result<NoiseFit, CalibrateError> {
    let pts: Vec<&AdevEstimate> = points
        .iter()
        .filter(|p| p.adev.is_finite() && p.adev > 0.0 && p.edf > 0.0 && p.tau_s > 0.0)
        .collect();
    if pts.len() < 2 {
        return Err(CalibrateError::TooFewPoints(pts.len()));
    }
    let measured: Vec<f64> = pts.iter().map(|p| p.adev * p.adev).collect();
    let mut reference = measured.clone();
    let mut best = None;
    for _ in 0..8 {
        let sig: Vec<f64> = reference
            .iter()
            .zip(&pts)
            .map(|(v, p)| v * (2.0 / p.edf).sqrt())
            .collect();
        let sol = nnls_subsets(&pts, &measured, &sig).ok_or(CalibrateError::NoFit)?;
        let model: Vec<f64> = pts
            .iter()
            .map(|p| basis(p.tau_s).iter().zip(&sol.x).map(|(b, x)| b * x).sum())
            .collect();
        let change = model
            .iter()
            .zip(&reference)
            .map(|(a, b)| (a / b - 1.0).abs())
            .fold(0.0, f64::max);
        reference = model
            .iter()
            .zip(&measured)
            .map(|(m, v)| if *m > 0.0 { *m } else { *v })
            .collect();
        best = Some((sol, sig));
        if change < 1e-6 {
            break;
        }
    }
    let (sol, sig) = best.ok_or(CalibrateError::NoFit)?;
    let n_active = sol.active.iter().filter(|a| **a).count();
    let dof = pts.len().saturating_sub(n_active);
    let error_scale = if dof > 0 {
        (sol.chi2 / dof as f64).sqrt().max(1.0)
    } else {
        1.0
    };
    let mut coef = [Coefficient {
        value: 0.0,
        std_err: 0.0,
    }; 4];
    for j in 0..4 {
        let std_err = if sol.active[j] {
            sol.std_err[j]
        } else {
            // what the data would allow of this term beside the others
            let mut with = sol.active;
            with[j] = true;
            solve_subset(&pts, &measured, &sig, with)
                .map(|s| s.std_err[j])
                .unwrap_or(f64::INFINITY)
        };
        coef[j] = Coefficient {
            value: sol.x[j],
            std_err: std_err * error_scale,
        };
    }
    Ok(NoiseFit {
        a: coef[0],
        h0: coef[1],
        h_minus_1: coef[2],
        h_minus_2: coef[3],
        chi2: sol.chi2,
        dof,
        error_scale,
    })
}

struct SubsetFit {
    active: [bool; 4],
    x: [f64; 4],
    std_err: [f64; 4],
    chi2: f64,
}

/// The feasible (all >= 0) unconstrained subset solution of least chi2: the
/// NNLS optimum, which is the unconstrained fit on its own support.
fn nnls_subsets(pts: &[&AdevEstimate], v: &[f64], sig: &[f64]) -> Option<SubsetFit> {
    (1u32..16)
        .filter_map(|mask| {
            let active = [mask & 1 != 0, mask & 2 != 0, mask & 4 != 0, mask & 8 != 0];
            solve_subset(pts, v, sig, active)
        })
        .filter(|s| s.x.iter().all(|x| *x >= 0.0))
        .min_by(|a, b| a.chi2.total_cmp(&b.chi2))
}

/// Unconstrained weighted least squares on the active terms. Rows are divided
/// by their sigma and columns scaled to unit norm (the terms differ by many
/// orders of magnitude), then solved by SVD; None when there are fewer points
/// than terms or the columns are degenerate.
fn solve_subset(pts: &[&AdevEstimate], v: &[f64], sig: &[f64], active: [bool; 4]) -> Option<SubsetFit> {
    let cols: Vec<usize> = (0..4).filter(|j| active[*j]).collect();
    let (n, k) = (pts.len(), cols.len());
    if k == 0 || n < k {
        return None;
    }
    let mut a = DMatrix::<f64>::zeros(n, k);
    let mut b = DVector::<f64>::zeros(n);
    for (i, p) in pts.iter().enumerate() {
        let f = basis(p.tau_s);
        for (c, &j) in cols.iter().enumerate() {
            a[(i, c)] = f[j] / sig[i];
        }
        b[i] = v[i] / sig[i];
    }
    let scale: Vec<f64> = (0..k).map(|c| a.column(c).norm()).collect();
    if scale.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
        return None;
    }
    for (c, s) in scale.iter().enumerate() {
        a.column_mut(c).unscale_mut(*s);
    }
    let svd = a.clone().svd(true, true);
    let smax = svd.singular_values.max();
    let smin = svd.singular_values.min();
    if smin.is_nan() || smin <= 1e-10 * smax {
        return None;
    }
    let y = svd.solve(&b, 0.0).ok()?;
    let r = &a * &y - &b;
    let v_t = svd.v_t.as_ref()?;
    let mut x = [0.0; 4];
    let mut std_err = [0.0; 4];
    for (c, &j) in cols.iter().enumerate() {
        x[j] = y[c] / scale[c];
        // (A^T A)^-1 = V S^-2 V^T: its diagonal
        let var: f64 = (0..k).map(|q| (v_t[(q, c)] / svd.singular_values[q]).powi(2)).sum();
        std_err[j] = var.sqrt() / scale[c];
    }
    Some(SubsetFit {
        active,
        x,
        std_err,
        chi2: r.norm_squared(),
    })
}

/// Everything a calibration found.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    pub series: ClockSeries,
    pub adev: Vec<AdevEstimate>,
    pub fit: NoiseFit,
    /// For a preset: the observed RMS frequency offset, at least the floor.
    pub frequency_accuracy: f64,
}

impl Calibration {
    /// Series, pooled Allan deviation and fit from clock samples.
    pub fn from_samples(samples: &[ClockSample], opts: &CalibrateOptions) -> Result<Calibration, CalibrateError> {
        let series = ClockSeries::from_samples(samples, opts)?;
        let adev = pooled_adev(&series, opts);
        if adev.len() < 2 {
            let longest = series.segments.iter().map(|g| g.phase_s.len()).max().unwrap_or(0);
            // two octaves (m = 1, 2) need 2 tau0 <= fraction * (N - 1) tau0
            let needed = (2.0 / opts.max_tau_fraction).ceil() as usize + 1;
            return Err(CalibrateError::TooShort {
                tau0_s: series.tau0_s,
                longest,
                needed,
            });
        }
        let fit = fit_power_law(&adev)?;
        let frequency_accuracy = series.rms_frequency().max(opts.frequency_accuracy_floor);
        Ok(Calibration {
            series,
            adev,
            fit,
            frequency_accuracy,
        })
    }

    /// An oscillator preset in the `config/oscillators/` format that
    /// [`coastnav_core::nav::oscillator::Oscillator::load`] reads. Each h is the fitted
    /// value when the data resolve it, else its 2-sigma upper bound (a comment
    /// says which); `session` names the recording in the description.
    pub fn preset_toml(&self, name: &str, session: &str) -> String {
        let f = &self.fit;
        let tau_max = self.adev.last().map_or(0.0, |p| p.tau_s);
        let mut t = String::new();
        t.push_str("# Oscillator preset: fractional-frequency power-law coefficients of the\n");
        t.push_str("# one-sided PSD S_y(f) = h0 + h_minus_1 / f + h_minus_2 / f^2,\n");
        t.push_str(&format!(
            "# fitted by `coastnav calibrate` to the overlapping Allan deviation of the\n\
             # snapshot clock solution at tau = {} .. {} s ({} segments, {:.0} s of data,\n\
             # {} clock resets removed). Measurement noise, m: {} (white PM,\n\
             # fitted and not part of the oscillator).\n",
            fmt_g(self.series.tau0_s),
            fmt_g(tau_max),
            self.series.segments.len(),
            self.series.total_s(),
            self.series.resets.len(),
            f.measurement_noise_text(),
        ));
        t.push_str(&format!("name = {}\n", toml_string(name)));
        t.push_str(&format!(
            "description = {}\n",
            toml_string(&format!("Calibrated from {session}"))
        ));
        t.push_str("source = \"coastnav calibrate\"\n");
        for (key, c) in [("h0", f.h0), ("h_minus_1", f.h_minus_1), ("h_minus_2", f.h_minus_2)] {
            if c.resolved() {
                t.push_str(&format!("# fitted {:.3e} +- {:.3e}\n", c.value, c.std_err));
            } else {
                t.push_str(&format!(
                    "# not resolved by the data (fitted {:.3e} +- {:.3e}): its 2-sigma upper bound\n",
                    c.value, c.std_err
                ));
            }
            t.push_str(&format!("{key} = {}\n", toml_float(c.conservative())));
        }
        t.push_str(&format!(
            "# The observed RMS frequency offset {:.3e} (floor {:.0e}).\n",
            self.series.rms_frequency(),
            CalibrateOptions::default().frequency_accuracy_floor
        ));
        t.push_str(&format!(
            "frequency_accuracy = {}\n",
            toml_float(self.frequency_accuracy)
        ));
        t
    }
}

/// A TOML basic string, quoted and escaped.
fn toml_string(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

/// A TOML float, exactly (the shortest text that reads back as `x`; `0e0`
/// for zero). Not finite, which a fit does not give, is written as 0.
fn toml_float(x: f64) -> String {
    if x.is_finite() {
        format!("{x:e}")
    } else {
        "0.0".to_string()
    }
}

/// Shortest plain rendering of a tau value.
fn fmt_g(x: f64) -> String {
    format!("{x}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    fn samples(bias: &[f64], tau0: f64, t0: f64) -> Vec<ClockSample> {
        bias.iter()
            .enumerate()
            .map(|(i, b)| ClockSample {
                time_s: t0 + i as f64 * tau0,
                bias_s: *b,
            })
            .collect()
    }

    #[test]
    fn segments_split_at_gaps_and_resets_are_removed() {
        let tau0 = 30.0;
        let mut s = Vec::new();
        // 100 epochs, a 0.5 ppm frequency (15 us per step), a -1 ms reset at 40,
        // a +2 ms one at 70; then a gap; then 50 epochs.
        for i in 0..100 {
            let mut b = 1e-4 + 5e-7 * i as f64 * tau0;
            if i >= 40 {
                b -= 1e-3;
            }
            if i >= 70 {
                b += 2e-3;
            }
            s.push(ClockSample {
                time_s: 1000.0 + i as f64 * tau0,
                bias_s: b,
            });
        }
        s.extend(samples(&vec![0.0; 50], tau0, 1000.0 + 130.0 * tau0));
        // one stray epoch between them, off the grid
        s.push(ClockSample {
            time_s: 1000.0 + 110.5 * tau0,
            bias_s: 0.0,
        });
        let series = ClockSeries::from_samples(&s, &CalibrateOptions::default()).unwrap();
        assert_eq!(series.tau0_s, tau0);
        assert_eq!(series.segments.len(), 2);
        assert_eq!(series.unused_samples, 1);
        let ms: Vec<i64> = series.resets.iter().map(|r| r.ms).collect();
        assert_eq!(ms, [-1, 2]);
        assert_eq!(series.resets[0].time_s, 1000.0 + 40.0 * tau0);
        assert!((series.segments[0].frequency - 5e-7).abs() < 1e-15);
        assert!(series.segments[0].phase_s.iter().all(|x| x.abs() < 1e-15));
        assert_eq!(series.segments[1].phase_s.len(), 50);
        // a 1 ms + 5 us step is not a reset
        let mut b: Vec<f64> = (0..20).map(|i| i as f64 * 1e-9).collect();
        for x in &mut b[10..] {
            *x += 1e-3 + 5e-6;
        }
        let series = ClockSeries::from_samples(&samples(&b, 1.0, 0.0), &CalibrateOptions::default()).unwrap();
        assert!(series.resets.is_empty());
    }

    #[test]
    fn edf_is_the_white_pm_value_at_m_1() {
        let n = 3601;
        let e = adev_edf(n, 1);
        // white PM (N+1)(N-2)/(2(N-1)) ~ N/2 is the smallest at m = 1
        assert!((e / (n as f64 / 2.0) - 1.0).abs() < 0.01, "{e}");
        assert!(adev_edf(n, 360) > 5.0 && adev_edf(n, 360) < 15.0);
        assert_eq!(adev_edf(2, 1), 0.0);
        assert!(adev_edf(3, 1) >= 1.0);
    }

    /// Clock phase: white PM of sigma_x plus white FM of h0 and random-walk FM
    /// of h_-2, in three segments.
    #[test]
    fn the_fit_recovers_white_pm_white_fm_and_random_walk_fm() {
        let (tau0, n) = (1.0, 20_000usize);
        let (sigma_x, h0, hm2) = (1e-9, 2e-19, 2e-22);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let std = Normal::new(0.0, 1.0).unwrap();
        let mut all = Vec::new();
        for seg in 0..3 {
            let (mut x, mut y) = (0.0, 0.0);
            let t0 = seg as f64 * (n as f64 + 100.0);
            for i in 0..n {
                all.push(ClockSample {
                    time_s: t0 + i as f64 * tau0,
                    bias_s: x + sigma_x * std.sample(&mut rng),
                });
                // one-sided S_y = h0: white y of variance h0 / (2 tau0);
                // S_y = h_-2 / f^2: y random walk with diffusion 2 pi^2 h_-2.
                let w = (h0 / (2.0 * tau0)).sqrt() * std.sample(&mut rng);
                y += (2.0 * PI * PI * hm2 * tau0).sqrt() * std.sample(&mut rng);
                x += (w + y) * tau0;
            }
        }
        let cal = Calibration::from_samples(&all, &CalibrateOptions::default()).unwrap();
        let f = &cal.fit;
        assert_eq!(cal.series.segments.len(), 3);
        assert_eq!(cal.adev.last().unwrap().m, 1024);
        for p in &cal.adev {
            eprintln!(
                "{:>6} {:.3e} +- {:.1e} model {:.3e}",
                p.tau_s,
                p.adev,
                p.sigma,
                f.allan_deviation(p.tau_s)
            );
        }
        eprintln!("{f:?}");
        let noise = f.measurement_noise_m();
        assert!((noise.value / (C_MPS * sigma_x) - 1.0).abs() < 0.05, "{noise:?}");
        assert!((f.h0.value / h0 - 1.0).abs() < 0.3, "{:?}", f.h0);
        assert!((f.h_minus_2.value / hm2 - 1.0).abs() < 0.5, "{:?}", f.h_minus_2);
        assert!(f.h0.resolved() && f.h_minus_2.resolved() && f.a.resolved());
        // flicker is absent: small against the others wherever it is seen
        assert!(f.h_minus_1.upper_bound() < 0.2 * f.h0.value, "{:?}", f.h_minus_1);
        let text = cal.preset_toml("mine \"x\"", "a.ubx");
        let osc = coastnav_core::nav::oscillator::Oscillator::parse(&text).unwrap();
        assert_eq!(osc.name, "mine \"x\"");
        assert_eq!(osc.source, "coastnav calibrate");
        assert!(osc.description.contains("a.ubx"));
        // the random-walk frequency wanders: its RMS over the segments
        assert_eq!(osc.frequency_accuracy, cal.frequency_accuracy);
        assert!(cal.frequency_accuracy > 1e-11 && cal.frequency_accuracy == cal.series.rms_frequency());
    }

    #[test]
    fn nnls_drops_negative_terms() {
        // pure white FM points: a, h_-1, h_-2 come out 0
        let h0 = 1e-20;
        let pts: Vec<AdevEstimate> = (0..8)
            .map(|k| {
                let tau_s = 2f64.powi(k);
                let adev = (h0 / (2.0 * tau_s)).sqrt();
                AdevEstimate {
                    tau_s,
                    m: 1 << k,
                    adev,
                    sigma: adev * 0.01,
                    n_terms: 1000,
                    edf: 5000.0,
                }
            })
            .collect();
        let f = fit_power_law(&pts).unwrap();
        assert!((f.h0.value / h0 - 1.0).abs() < 1e-9, "{f:?}");
        assert!(f.a.value < 1e-12 * h0 && f.h_minus_1.value < 1e-9 * h0 && f.h_minus_2.value < 1e-9 * h0);
        assert!(!f.h_minus_2.resolved() && f.h_minus_2.upper_bound().is_finite());
        assert_eq!(fit_power_law(&pts[..1]), Err(CalibrateError::TooFewPoints(1)));
        // a zero coefficient is valid TOML
        let v: toml::Table = toml::from_str(&format!("x = {}", toml_float(0.0))).unwrap();
        assert_eq!(v["x"].as_float(), Some(0.0));
    }
}
