//! The accuracy model's scale learnt from the data (docs/accuracy-and-bounds.md):
//! the fixes' a-posteriori variance factor, E[r' W r] = dof when W is the inverse
//! of the true covariance, averaged over a sliding window (exponential
//! forgetting) and bounded. It scales what is reported (sigmas, accuracy fields),
//! never the weights, the tests or the integrity bounds: the estimate and its
//! integrity stay those of the configured models, whatever the learning does, and
//! a run of bad residuals cannot feed back into exclusions.

use serde::{Deserialize, Serialize};

use crate::check::{ConfigError, Keys};
use crate::gnss::time::GpsTime;

/// How the accuracy sigmas learn their scale.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LearningConfig {
    /// Time constant of the average, s (0: the accuracy model as configured).
    pub window_s: f64,
    /// The scale of the sigmas stays within these.
    pub min_scale: f64,
    pub max_scale: f64,
    /// Degrees of freedom the configured model counts for at the start: the
    /// first fixes move it this much less.
    pub prior_dof: f64,
}

impl Default for LearningConfig {
    fn default() -> Self {
        LearningConfig {
            // ten minutes: longer than multipath and tracking episodes, shorter than
            // the ionosphere's daily swing
            window_s: 600.0,
            // the model is the nominal error of a typical antenna: a factor 5 either
            // way covers a choke ring on a roof and a patch under trees
            min_scale: 0.2,
            max_scale: 5.0,
            prior_dof: 10.0,
        }
    }
}

impl LearningConfig {
    /// Range checks, each error naming its full key under `prefix`.
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        let k = Keys(prefix);
        k.within(
            "window_s",
            self.window_s,
            0.0,
            86400.0,
            "must be within 0..86400 s (0: no learning)",
        )?;
        k.above(
            "min_scale",
            self.min_scale,
            0.0,
            1.0,
            "must be within 0..1 (0 excluded)",
        )?;
        k.check(
            "max_scale",
            self.max_scale,
            (1.0..=100.0).contains(&self.max_scale),
            "must be within 1..100",
        )?;
        k.above(
            "prior_dof",
            self.prior_dof,
            0.0,
            1e6,
            "must be within 0..1e6 (0 excluded)",
        )
    }
}

/// The learnt scale of the accuracy sigmas.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseScale {
    cfg: LearningConfig,
    /// Forgetting sums of the weighted squares and of their degrees of freedom.
    squares: f64,
    dof: f64,
    last: Option<GpsTime>,
    scale: f64,
}

impl NoiseScale {
    pub fn new(cfg: LearningConfig) -> Self {
        NoiseScale {
            cfg,
            squares: 0.0,
            dof: 0.0,
            last: None,
            scale: 1.0,
        }
    }

    /// The factor on every reported accuracy sigma now.
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// Learn from a fix that passed its test: the sum of its squared residuals over
    /// their accuracy sigmas, and its redundancy.
    pub fn learn(&mut self, t: &GpsTime, weighted_squares: f64, dof: usize) {
        if self.cfg.window_s <= 0.0 || dof == 0 || !weighted_squares.is_finite() {
            return;
        }
        let dt = self.last.map_or(0.0, |l| t.diff_s(&l).max(0.0));
        let keep = (-dt / self.cfg.window_s).exp();
        self.squares = self.squares * keep + weighted_squares;
        self.dof = self.dof * keep + dof as f64;
        self.last = Some(*t);
        let prior = self.cfg.prior_dof;
        let var = (prior + self.squares) / (prior + self.dof);
        self.scale = var.sqrt().clamp(self.cfg.min_scale, self.cfg.max_scale);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(s: f64) -> GpsTime {
        GpsTime::new(2306, 302400.0 + s)
    }

    #[test]
    fn learns_the_residuals_scale_and_stays_bounded() {
        let mut n = NoiseScale::new(LearningConfig::default());
        // residuals at 0.4 of the model: each epoch's squares are 0.16 dof
        for k in 0..3600 {
            n.learn(&t(k as f64), 0.16 * 5.0, 5);
        }
        assert!((n.scale() - 0.4).abs() < 0.01, "{}", n.scale());
        for k in 3600..7200 {
            n.learn(&t(k as f64), 100.0 * 5.0, 5);
        }
        assert_eq!(n.scale(), 5.0);
    }

    #[test]
    fn off_and_degenerate_inputs_leave_it_at_one() {
        let mut n = NoiseScale::new(LearningConfig {
            window_s: 0.0,
            ..Default::default()
        });
        n.learn(&t(0.0), 0.1, 5);
        assert_eq!(n.scale(), 1.0);
        let mut n = NoiseScale::new(LearningConfig::default());
        n.learn(&t(0.0), f64::NAN, 5);
        n.learn(&t(1.0), 3.0, 0);
        assert_eq!(n.scale(), 1.0);
    }
}
