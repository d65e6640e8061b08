//! One-sided CUSUM on normalised residuals.

use super::traits::{Calibrate, ResidualDetector, non_negative, normalise};
use crate::error::DetectError;
use crate::threshold::Stats;

/// One-sided CUSUM on normalised residuals (Page's test for an upward shift of the
/// residual's mean):
///
/// ```text
/// S[0] = 0,   S[k] = max(0, S[k−1] + z[k] − drift),   flagged when S[k] > h
/// ```
///
/// `drift` is the slack per step (about half the shift to detect, in units of `σ`), `h` the
/// threshold. With `drift = 0` and `h = κ ≥ 0` the first step after a reset is the κσ test
/// on one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cusum {
    drift: f64,
    h: f64,
    s: f64,
}

impl Cusum {
    /// `drift` and `h` finite and `≥ 0`.
    pub fn new(drift: f64, h: f64) -> Result<Self, DetectError> {
        Ok(Self {
            drift: non_negative("drift", drift)?,
            h: non_negative("h", h)?,
            s: 0.0,
        })
    }

    /// The drift (slack) per step.
    pub fn drift(&self) -> f64 {
        self.drift
    }

    /// The threshold `h`.
    pub fn h(&self) -> f64 {
        self.h
    }
}

impl ResidualDetector for Cusum {
    fn name(&self) -> &'static str {
        "cusum"
    }

    #[inline]
    fn step(&mut self, residual: f64, stats: &Stats) -> bool {
        self.s = (self.s + normalise(residual, stats) - self.drift).max(0.0);
        self.s > self.h
    }

    fn reset(&mut self) {
        self.s = 0.0;
    }

    /// `S[k]`.
    fn statistic(&self) -> f64 {
        self.s
    }
}

impl Calibrate for Cusum {
    fn threshold_name(&self) -> &'static str {
        "h"
    }

    fn threshold_value(&self) -> f64 {
        self.h
    }

    fn with_threshold(&self, value: f64) -> Result<Self, DetectError> {
        Self::new(self.drift, value)
    }

    fn threshold_min(&self) -> f64 {
        0.0
    }

    fn threshold_for_level(&self, level: f64) -> Option<f64> {
        Some(level)
    }
}
