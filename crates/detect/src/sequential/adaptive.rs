//! An adaptive threshold that re-estimates the residual's mean and spread online.

use super::traits::{Calibrate, ResidualDetector, non_negative, normalise};
use crate::error::DetectError;
use crate::threshold::Stats;

/// An adaptive threshold (the paper's future work, "adaptive thresholding methods for
/// noise-resilient detection"): the residual's mean and spread are re-estimated online,
/// with exponential forgetting, from the residuals the detector has *not* flagged.
///
/// The estimates start at the calibration statistics, `m = r̄`, `v = σ²`. Each step the
/// link is flagged when
///
/// ```text
/// r[k] > max(m + κ·sqrt(v), floor)
/// ```
///
/// and, only when it is not, the estimates absorb the residual (forgetting factor
/// `α ∈ [0, 1]`, West's exponentially weighted mean and variance):
///
/// ```text
/// d = r[k] − m,   m ← m + α d,   v ← (1 − α)(v + α d²)
/// ```
///
/// Warm-up: for the first `warm_up` received steps after a reset the decision uses the
/// calibration threshold `max(r̄ + κσ, floor)` (the κσ test) while the estimates already
/// learn; afterwards it uses the estimates. `α = 0` (or an endless warm-up) is exactly the
/// κσ test; `1/α` is the memory in steps. Flagged residuals never enter the estimates, so
/// an attack cannot raise the threshold with residuals it is caught with, but one that stays
/// under the threshold can drag the estimates upward slowly; the forgetting factor trades
/// that against tracking a real change of the noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdaptiveThreshold {
    kappa: f64,
    forgetting: f64,
    warm_up: u64,
    floor: f64,
    mean: f64,
    var: f64,
    seen: u64,
    last: f64,
}

impl AdaptiveThreshold {
    /// `κ` finite and `≥ 0`, `forgetting` (α) in `[0, 1]`, any `warm_up`, `floor` finite
    /// and `≥ 0`.
    pub fn new(kappa: f64, forgetting: f64, warm_up: u64, floor: f64) -> Result<Self, DetectError> {
        if !(0.0..=1.0).contains(&forgetting) {
            return Err(DetectError::out_of_range(
                "forgetting",
                "in [0, 1]",
                forgetting,
            ));
        }
        Ok(Self {
            kappa: non_negative("kappa", kappa)?,
            forgetting,
            warm_up,
            floor: non_negative("floor", floor)?,
            mean: 0.0,
            var: 0.0,
            seen: 0,
            last: 0.0,
        })
    }

    /// `κ`.
    pub fn kappa(&self) -> f64 {
        self.kappa
    }

    /// The forgetting factor `α`.
    pub fn forgetting(&self) -> f64 {
        self.forgetting
    }

    /// Received steps decided on the calibration statistics.
    pub fn warm_up(&self) -> u64 {
        self.warm_up
    }

    /// The threshold floor.
    pub fn floor(&self) -> f64 {
        self.floor
    }

    /// The online estimates `(m, sqrt(v))`; `None` before the first step (the first step
    /// starts them at the calibration statistics `(r̄, σ)`).
    pub fn estimates(&self) -> Option<(f64, f64)> {
        (self.seen > 0).then(|| (self.mean, self.var.sqrt()))
    }

    /// The threshold the next residual will be compared with.
    pub fn current_threshold(&self, stats: &Stats) -> f64 {
        if self.seen < self.warm_up || self.seen == 0 {
            stats.threshold(self.kappa, self.floor)
        } else {
            (self.mean + self.kappa * self.var.sqrt()).max(self.floor)
        }
    }
}

impl ResidualDetector for AdaptiveThreshold {
    fn name(&self) -> &'static str {
        "adaptive"
    }

    #[inline]
    fn step(&mut self, residual: f64, stats: &Stats) -> bool {
        if self.seen == 0 {
            self.mean = stats.mean;
            self.var = stats.std * stats.std;
        }
        let delta = self.current_threshold(stats);
        let (m, s) = if self.seen < self.warm_up {
            (stats.mean, stats.std)
        } else {
            (self.mean, self.var.sqrt())
        };
        self.last = normalise(
            residual,
            &Stats {
                count: 0,
                mean: m,
                std: s,
            },
        );
        let flagged = residual > delta;
        if !flagged {
            let a = self.forgetting;
            let d = residual - self.mean;
            self.mean += a * d;
            self.var = (1.0 - a) * (self.var + a * d * d);
        }
        self.seen += 1;
        flagged
    }

    fn reset(&mut self) {
        self.mean = 0.0;
        self.var = 0.0;
        self.seen = 0;
        self.last = 0.0;
    }

    /// The last residual normalised by the statistics it was tested against.
    fn statistic(&self) -> f64 {
        self.last
    }
}

impl Calibrate for AdaptiveThreshold {
    fn threshold_name(&self) -> &'static str {
        "kappa"
    }

    fn threshold_value(&self) -> f64 {
        self.kappa
    }

    fn with_threshold(&self, value: f64) -> Result<Self, DetectError> {
        Self::new(value, self.forgetting, self.warm_up, self.floor)
    }

    fn threshold_min(&self) -> f64 {
        0.0
    }

    fn threshold_for_level(&self, _level: f64) -> Option<f64> {
        None
    }
}
