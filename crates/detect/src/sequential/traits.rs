//! The detector traits ([`ResidualDetector`], [`Calibrate`]), the normalised residual and
//! the checks of detector parameters.

use crate::error::DetectError;
use crate::threshold::Stats;

/// Gain applied to `r − r̄` when a link's attack-free spread is `σ = 0`: any excess is then
/// `10¹²` standard deviations per unit, as in the agent rule of [`Detector`](crate::Detector).
pub const ZERO_SPREAD_GAIN: f64 = 1e12;

/// Normalised residual of a link.
///
/// ```text
/// z = (r − r̄) / σ        if σ > 0
/// z = (r − r̄) · 10¹²     if σ = 0
/// ```
#[inline]
pub fn normalise(residual: f64, stats: &Stats) -> f64 {
    let e = residual - stats.mean;
    if stats.std > 0.0 {
        e / stats.std
    } else {
        e * ZERO_SPREAD_GAIN
    }
}

/// A detector of one directed link, fed one residual per step.
///
/// Implementations keep the per-link state (accumulated statistic, window, online
/// estimates); build one per link and reuse it with [`ResidualDetector::reset`].
pub trait ResidualDetector {
    /// Name used in configs and tables (`kappa_sigma`, `cusum`, `chi_square`, `ewma`,
    /// `adaptive`).
    fn name(&self) -> &'static str;

    /// Feeds the residual `r_ij[k]` of this step, with the link's calibration statistics,
    /// and returns whether the link is flagged.
    fn step(&mut self, residual: f64, stats: &Stats) -> bool;

    /// A step on which no message arrived: the state is kept unchanged.
    fn skip(&mut self) {}

    /// Back to the state before the first step.
    fn reset(&mut self);

    /// The statistic compared with the threshold at the last step (`0` before any step).
    fn statistic(&self) -> f64;

    /// [`ResidualDetector::step`] when a residual arrived, [`ResidualDetector::skip`]
    /// (not flagged) when it did not.
    fn observe(&mut self, residual: Option<f64>, stats: &Stats) -> bool {
        match residual {
            Some(r) => self.step(r, stats),
            None => {
                self.skip();
                false
            }
        }
    }
}

/// A detector whose alarm level is set by one threshold parameter (`κ`, `h`, the χ²
/// threshold, `L`), for calibration to a false-alarm rate.
pub trait Calibrate: ResidualDetector + Clone {
    /// The parameter's name (`kappa`, `h`, `threshold`, `l`).
    fn threshold_name(&self) -> &'static str;

    /// The parameter's value.
    fn threshold_value(&self) -> f64;

    /// The same detector (reset) with another parameter value, checked.
    fn with_threshold(&self, value: f64) -> Result<Self, DetectError>;

    /// Smallest allowed parameter value.
    fn threshold_min(&self) -> f64;

    /// When the statistic's path does not depend on the parameter and the link is flagged
    /// exactly when the statistic exceeds a level, the parameter value whose level is
    /// `level` (on unit statistics, `r̄ = 0`, `σ = 1`); `None` when the path depends on
    /// past decisions (the adaptive threshold), which is then calibrated by bisection.
    fn threshold_for_level(&self, level: f64) -> Option<f64>;
}

pub(super) fn finite(name: &'static str, value: f64) -> Result<f64, DetectError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(DetectError::out_of_range(name, "finite", value))
    }
}

pub(super) fn non_negative(name: &'static str, value: f64) -> Result<f64, DetectError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(DetectError::out_of_range(name, "finite and ≥ 0", value))
    }
}
