//! [`DetectionSetup`]: the detection settings of the SOSH pipeline, shared by every agent of a
//! method and by its kernel.

use std::sync::Arc;

use sosh_detect::{AnyDetector, FlagRule, Predictor, Thresholds};

use crate::error::MitigationError;

/// Detection settings shared by every agent of a method.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectionSetup {
    /// Predictor of the residuals.
    pub predictor: Predictor,
    /// Calibrated statistics; `None` monitors without ever flagging (used to calibrate).
    pub thresholds: Option<Arc<Thresholds>>,
    /// `κ` in `δ = r̄ + κσ`.
    pub kappa: f64,
    /// Lower bound of every threshold (guards noise-free runs against round-off alarms).
    pub floor: f64,
    /// How an alarm names a neighbour.
    pub rule: FlagRule,
    /// No test before this step (and never before the predictor has its history).
    pub warm_up: usize,
    /// Reconnect after this many consecutive agreeing steps; `None` latches.
    pub reconnect: Option<usize>,
    /// A per-link residual test in place of the paper's `r > δ` (a copy per link, fed the
    /// link's residual with its calibration statistics); `None` is the paper's κσ test.
    /// Needs the per-link flag rule.
    pub sequential: Option<AnyDetector>,
}

impl DetectionSetup {
    /// Monitoring only: residuals are computed, nothing is ever flagged.
    pub fn monitor(predictor: Predictor, warm_up: usize) -> Self {
        Self {
            predictor,
            thresholds: None,
            kappa: 0.0,
            floor: 0.0,
            rule: FlagRule::Link,
            warm_up,
            reconnect: None,
            sequential: None,
        }
    }

    /// Checks `κ ≥ 0`, `floor ≥ 0` and `reconnect ≥ 1`.
    pub fn validate(&self) -> Result<(), MitigationError> {
        if !(self.kappa.is_finite() && self.kappa >= 0.0) {
            return Err(MitigationError::out_of_range(
                "kappa",
                "finite and >= 0",
                self.kappa,
            ));
        }
        if !(self.floor.is_finite() && self.floor >= 0.0) {
            return Err(MitigationError::out_of_range(
                "floor",
                "finite and >= 0",
                self.floor,
            ));
        }
        if self.reconnect == Some(0) {
            return Err(MitigationError::out_of_range(
                "reconnect",
                ">= 1 (omit it to latch)",
                0.0,
            ));
        }
        Ok(())
    }
}
