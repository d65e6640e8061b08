//! The paper's κσ test on the instantaneous residual.

use super::traits::{Calibrate, ResidualDetector, finite, non_negative, normalise};
use crate::error::DetectError;
use crate::threshold::Stats;

/// The paper's test on the instantaneous residual (eq. residual_detect, per link): flags
/// when
///
/// ```text
/// r_ij[k] > δ_ij = max(r̄_ij + κ σ_ij, floor)
/// ```
///
/// exactly the decision of [`Detector`](crate::Detector) with
/// [`FlagRule::Link`](crate::FlagRule::Link) at the same `κ` and floor. It is memoryless:
/// [`ResidualDetector::skip`] and [`ResidualDetector::reset`] change nothing but the
/// reported statistic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KappaSigma {
    kappa: f64,
    floor: f64,
    last: f64,
}

impl KappaSigma {
    /// `κ` finite, `floor` finite and `≥ 0`.
    pub fn new(kappa: f64, floor: f64) -> Result<Self, DetectError> {
        Ok(Self {
            kappa: finite("kappa", kappa)?,
            floor: non_negative("floor", floor)?,
            last: 0.0,
        })
    }

    /// `κ`.
    pub fn kappa(&self) -> f64 {
        self.kappa
    }

    /// The threshold floor.
    pub fn floor(&self) -> f64 {
        self.floor
    }
}

impl ResidualDetector for KappaSigma {
    fn name(&self) -> &'static str {
        "kappa_sigma"
    }

    #[inline]
    fn step(&mut self, residual: f64, stats: &Stats) -> bool {
        self.last = normalise(residual, stats);
        residual > stats.threshold(self.kappa, self.floor)
    }

    fn reset(&mut self) {
        self.last = 0.0;
    }

    /// The last normalised residual `z` (the flag itself compares the raw residual with
    /// `δ`, so that the decision is bit-for-bit the [`Detector`](crate::Detector)'s).
    fn statistic(&self) -> f64 {
        self.last
    }
}

impl Calibrate for KappaSigma {
    fn threshold_name(&self) -> &'static str {
        "kappa"
    }

    fn threshold_value(&self) -> f64 {
        self.kappa
    }

    fn with_threshold(&self, value: f64) -> Result<Self, DetectError> {
        Self::new(value, self.floor)
    }

    fn threshold_min(&self) -> f64 {
        f64::MIN
    }

    fn threshold_for_level(&self, level: f64) -> Option<f64> {
        Some(level)
    }
}
