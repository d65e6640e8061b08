//! The exponentially weighted moving average of normalised residuals.

use super::traits::{Calibrate, ResidualDetector, non_negative, normalise};
use crate::error::DetectError;
use crate::threshold::Stats;

/// Exponentially weighted moving average of normalised residuals (one-sided, upward):
///
/// ```text
/// e[0] = 0,   e[k] = λ z[k] + (1 − λ) e[k−1],   flagged when e[k] > L · sqrt(λ / (2 − λ))
/// ```
///
/// `sqrt(λ/(2 − λ))` is the steady-state standard deviation of `e` under i.i.d. unit-variance
/// `z`, so `L` is a threshold in standard deviations of the average. On a constant `z = c`,
/// `e[k] = c (1 − (1 − λ)^k) → c`. `λ = 1` is the κσ test on `z` with `κ = L`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ewma {
    lambda: f64,
    l: f64,
    /// `L · sqrt(λ/(2 − λ))`.
    level: f64,
    e: f64,
}

impl Ewma {
    /// `lambda` in `(0, 1]`, `l` finite and `≥ 0`.
    pub fn new(lambda: f64, l: f64) -> Result<Self, DetectError> {
        if !(lambda > 0.0 && lambda <= 1.0) {
            return Err(DetectError::out_of_range("lambda", "in (0, 1]", lambda));
        }
        let l = non_negative("l", l)?;
        Ok(Self {
            lambda,
            l,
            level: l * Self::spread(lambda),
            e: 0.0,
        })
    }

    /// `sqrt(λ/(2 − λ))`.
    fn spread(lambda: f64) -> f64 {
        (lambda / (2.0 - lambda)).sqrt()
    }

    /// The smoothing weight `λ`.
    pub fn lambda(&self) -> f64 {
        self.lambda
    }

    /// The threshold `L` (in steady-state standard deviations of the average).
    pub fn l(&self) -> f64 {
        self.l
    }

    /// The alarm level `L · sqrt(λ/(2 − λ))` the average is compared with.
    pub fn level(&self) -> f64 {
        self.level
    }
}

impl ResidualDetector for Ewma {
    fn name(&self) -> &'static str {
        "ewma"
    }

    #[inline]
    fn step(&mut self, residual: f64, stats: &Stats) -> bool {
        self.e = self.lambda * normalise(residual, stats) + (1.0 - self.lambda) * self.e;
        self.e > self.level
    }

    fn reset(&mut self) {
        self.e = 0.0;
    }

    /// `e[k]`.
    fn statistic(&self) -> f64 {
        self.e
    }
}

impl Calibrate for Ewma {
    fn threshold_name(&self) -> &'static str {
        "l"
    }

    fn threshold_value(&self) -> f64 {
        self.l
    }

    fn with_threshold(&self, value: f64) -> Result<Self, DetectError> {
        Self::new(self.lambda, value)
    }

    fn threshold_min(&self) -> f64 {
        0.0
    }

    fn threshold_for_level(&self, level: f64) -> Option<f64> {
        Some(level / Self::spread(self.lambda))
    }
}
