//! [`AnyDetector`]: any of the residual detectors, chosen at run time, without boxing.

use super::adaptive::AdaptiveThreshold;
use super::chi_square::WindowedChiSquare;
use super::cusum::Cusum;
use super::ewma::Ewma;
use super::kappa_sigma::KappaSigma;
use super::traits::{Calibrate, ResidualDetector};
use crate::error::DetectError;
use crate::threshold::Stats;

/// Any of the crate's residual detectors, for holding one kind chosen at run time per link
/// without boxing.
#[derive(Debug, Clone, PartialEq)]
pub enum AnyDetector {
    /// [`KappaSigma`].
    KappaSigma(KappaSigma),
    /// [`Cusum`].
    Cusum(Cusum),
    /// [`WindowedChiSquare`].
    ChiSquare(WindowedChiSquare),
    /// [`Ewma`].
    Ewma(Ewma),
    /// [`AdaptiveThreshold`].
    Adaptive(AdaptiveThreshold),
}

macro_rules! dispatch {
    ($self:expr, $d:ident => $body:expr) => {
        match $self {
            AnyDetector::KappaSigma($d) => $body,
            AnyDetector::Cusum($d) => $body,
            AnyDetector::ChiSquare($d) => $body,
            AnyDetector::Ewma($d) => $body,
            AnyDetector::Adaptive($d) => $body,
        }
    };
}

impl ResidualDetector for AnyDetector {
    fn name(&self) -> &'static str {
        dispatch!(self, d => d.name())
    }

    fn step(&mut self, residual: f64, stats: &Stats) -> bool {
        dispatch!(self, d => d.step(residual, stats))
    }

    fn skip(&mut self) {
        dispatch!(self, d => d.skip())
    }

    fn reset(&mut self) {
        dispatch!(self, d => d.reset())
    }

    fn statistic(&self) -> f64 {
        dispatch!(self, d => d.statistic())
    }
}

impl Calibrate for AnyDetector {
    fn threshold_name(&self) -> &'static str {
        dispatch!(self, d => d.threshold_name())
    }

    fn threshold_value(&self) -> f64 {
        dispatch!(self, d => d.threshold_value())
    }

    fn with_threshold(&self, value: f64) -> Result<Self, DetectError> {
        Ok(match self {
            AnyDetector::KappaSigma(d) => AnyDetector::KappaSigma(d.with_threshold(value)?),
            AnyDetector::Cusum(d) => AnyDetector::Cusum(d.with_threshold(value)?),
            AnyDetector::ChiSquare(d) => AnyDetector::ChiSquare(d.with_threshold(value)?),
            AnyDetector::Ewma(d) => AnyDetector::Ewma(d.with_threshold(value)?),
            AnyDetector::Adaptive(d) => AnyDetector::Adaptive(d.with_threshold(value)?),
        })
    }

    fn threshold_min(&self) -> f64 {
        dispatch!(self, d => d.threshold_min())
    }

    fn threshold_for_level(&self, level: f64) -> Option<f64> {
        dispatch!(self, d => d.threshold_for_level(level))
    }
}

impl From<KappaSigma> for AnyDetector {
    fn from(d: KappaSigma) -> Self {
        AnyDetector::KappaSigma(d)
    }
}

impl From<Cusum> for AnyDetector {
    fn from(d: Cusum) -> Self {
        AnyDetector::Cusum(d)
    }
}

impl From<WindowedChiSquare> for AnyDetector {
    fn from(d: WindowedChiSquare) -> Self {
        AnyDetector::ChiSquare(d)
    }
}

impl From<Ewma> for AnyDetector {
    fn from(d: Ewma) -> Self {
        AnyDetector::Ewma(d)
    }
}

impl From<AdaptiveThreshold> for AnyDetector {
    fn from(d: AdaptiveThreshold) -> Self {
        AnyDetector::Adaptive(d)
    }
}
