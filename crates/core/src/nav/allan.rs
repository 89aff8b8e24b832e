//! Allan deviation estimates from phase (time-error) data.
//!
//! The overlapping estimator of IEEE Std 1139 and Riley, *Handbook of
//! Frequency Stability Analysis*, NIST SP 1065 (2008), eq. (11): from N phase
//! samples x_i spaced tau0 apart, at averaging time tau = m tau0,
//!
//! ```text
//! sigma_y^2(tau) = 1 / (2 (N - 2m) tau^2) * sum_{i=0}^{N-2m-1} (x_{i+2m} - 2 x_{i+m} + x_i)^2
//! ```
//!
//! with N - 2m terms in the sum.

/// One point of an Allan deviation curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdevPoint {
    /// Averaging time m tau0 (s).
    pub tau_s: f64,
    /// Averaging factor m.
    pub m: usize,
    /// Overlapping Allan deviation (dimensionless).
    pub adev: f64,
    /// Number of second differences in the estimate, N - 2m.
    pub n_terms: usize,
}

/// Overlapping Allan deviation of phase samples `phase_s` (s) spaced `tau0_s`
/// apart, at averaging factor `m`. None when m = 0, tau0 is not a positive
/// finite number, or there are fewer than 2m + 1 samples.
pub fn overlapping_adev(phase_s: &[f64], tau0_s: f64, m: usize) -> Option<f64> {
    overlapping_adev_point(phase_s, tau0_s, m).map(|p| p.adev)
}

/// [`overlapping_adev`] with its averaging time and number of terms.
pub fn overlapping_adev_point(phase_s: &[f64], tau0_s: f64, m: usize) -> Option<AdevPoint> {
    if m == 0 || !tau0_s.is_finite() || tau0_s <= 0.0 || phase_s.len() < 2 * m + 1 {
        return None;
    }
    let n_terms = phase_s.len() - 2 * m;
    let sum: f64 = phase_s
        .iter()
        .zip(&phase_s[m..])
        .zip(&phase_s[2 * m..])
        .map(|((x0, x1), x2)| {
            let d = x2 - 2.0 * x1 + x0;
            d * d
        })
        .sum();
    let tau_s = m as f64 * tau0_s;
    Some(AdevPoint {
        tau_s,
        m,
        adev: (sum / (2.0 * n_terms as f64 * tau_s * tau_s)).sqrt(),
        n_terms,
    })
}

/// The curve at octave-spaced averaging factors m = 1, 2, 4, ... while an
/// estimate exists (2m + 1 <= N).
pub fn adev_octaves(phase_s: &[f64], tau0_s: f64) -> Vec<AdevPoint> {
    std::iter::successors(Some(1usize), |m| m.checked_mul(2))
        .map_while(|m| overlapping_adev_point(phase_s, tau0_s, m))
        .collect()
}

/// The curve at the given averaging times: each tau is rounded to the nearest
/// multiple m >= 1 of tau0 (the point reports m tau0); taus without an
/// estimate (too few samples, not positive and finite) are left out.
pub fn adev_at_taus(phase_s: &[f64], tau0_s: f64, taus_s: &[f64]) -> Vec<AdevPoint> {
    taus_s
        .iter()
        .filter(|t| t.is_finite() && **t > 0.0)
        .filter_map(|&t| {
            let m = (t / tau0_s).round().max(1.0);
            if m.is_finite() && m < usize::MAX as f64 {
                overlapping_adev_point(phase_s, tau0_s, m as usize)
            } else {
                None
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    #[test]
    fn a_pure_frequency_offset_has_zero_deviation() {
        let tau0 = 0.5;
        let phase: Vec<f64> = (0..1000).map(|k| 1e-3 + 3e-7 * k as f64 * tau0).collect();
        for p in adev_octaves(&phase, tau0) {
            // Rounding of x ~ 1e-3 s: second differences of ~1e-19 s.
            assert!(p.adev < 1e-16, "{p:?}");
        }
        assert_eq!(overlapping_adev(&[0.0, 1.0, 2.0], 1.0, 1), Some(0.0));
    }

    #[test]
    fn edges() {
        let x = [0.0, 1.0, 0.0, 1.0, 0.0];
        assert_eq!(overlapping_adev(&x, 1.0, 0), None);
        assert_eq!(overlapping_adev(&x, 0.0, 1), None);
        assert_eq!(overlapping_adev(&x, f64::NAN, 1), None);
        assert_eq!(overlapping_adev(&x, 1.0, 3), None);
        // m = 2: one term, x4 - 2 x2 + x0 = 0.
        assert_eq!(overlapping_adev_point(&x, 1.0, 2).unwrap().n_terms, 1);
        // m = 1: three terms of (+-2)^2; sigma^2 = 12 / (2 * 3 * 1) = 2.
        assert_eq!(overlapping_adev(&x, 1.0, 1), Some(2f64.sqrt()));
        let ms: Vec<usize> = adev_octaves(&x, 1.0).iter().map(|p| p.m).collect();
        assert_eq!(ms, [1, 2]);
        let pts = adev_at_taus(&x, 2.0, &[1.0, 4.4, 0.0, -1.0, 6.0, f64::INFINITY]);
        let got: Vec<(f64, usize)> = pts.iter().map(|p| (p.tau_s, p.m)).collect();
        assert_eq!(got, [(2.0, 1), (4.0, 2)]);
        assert!(adev_octaves(&[1.0, 2.0], 1.0).is_empty());
    }

    /// Phase from white FM y_k ~ N(0, h0 / (2 tau0)), x_{k+1} = x_k + y_k tau0:
    /// sigma_y(tau) = sqrt(h0 / (2 tau)).
    #[test]
    fn white_fm_gives_sqrt_h0_over_2_tau() {
        let (h0, tau0, n): (f64, f64, usize) = (2e-20, 1.0, 100_000);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let white = Normal::new(0.0, (h0 / (2.0 * tau0)).sqrt()).unwrap();
        let mut phase = Vec::with_capacity(n);
        let mut x = 0.0;
        for _ in 0..n {
            phase.push(x);
            x += white.sample(&mut rng) * tau0;
        }
        // Relative 1-sigma of the estimate ~ 1/sqrt(2 edf), edf ~ 1.5 N / m:
        // 0.2% at m = 1, 1.8% at m = 100.
        for (m, tol) in [(1, 0.01), (10, 0.02), (100, 0.05)] {
            let p = overlapping_adev_point(&phase, tau0, m).unwrap();
            let want = (h0 / (2.0 * p.tau_s)).sqrt();
            assert!((p.adev / want - 1.0).abs() < tol, "m {m}: {} vs {want}", p.adev);
            assert_eq!(p.n_terms, n - 2 * m);
        }
    }

    /// NIST SP 1065 section 12.4 (Table 31), the "1000-point test data set":
    /// frequency y_i = n_i / (2^31 - 1), n_0 = 1234567890,
    /// n_{i+1} = 16807 n_i mod (2^31 - 1), i = 0..999; phase is its running
    /// sum at tau0 = 1 s starting at 0 (1001 points). Published overlapping
    /// Allan deviation, seven significant figures.
    #[test]
    fn nist_sp1065_1000_point_test_data() {
        let mut n: u64 = 1_234_567_890;
        let mut phase = vec![0.0];
        for i in 0..1000 {
            if i == 1 {
                assert_eq!(n, 395_529_916); // the first values are given in SP 1065
            }
            let x = phase.last().unwrap() + n as f64 / 2_147_483_647.0;
            phase.push(x);
            n = 16807 * n % 2_147_483_647;
        }
        let published = [
            (1, 2.922319e-01, 999),
            (10, 9.159953e-02, 981),
            (100, 3.241343e-02, 801),
        ];
        for (m, adev, terms) in published {
            let p = overlapping_adev_point(&phase, 1.0, m).unwrap();
            assert_eq!(p.n_terms, terms);
            assert!((p.adev / adev - 1.0).abs() < 1e-6, "m {m}: {} vs {adev}", p.adev);
        }
    }
}
