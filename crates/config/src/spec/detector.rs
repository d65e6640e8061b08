//! `detector` of a `kind = "sosh"` method: which residual test flags its links, with its
//! threshold parameter given or calibrated to an attack-free false-alarm rate.

use serde::{Deserialize, Serialize};
use sosh_detect::{AdaptiveThreshold, AnyDetector, Cusum, Ewma, KappaSigma, WindowedChiSquare};

use super::error::ConfigError;

/// The residual test of a SOSH method's links (see `sosh_detect::sequential`).
///
/// Each detector's threshold parameter (`kappa`, `h`, `threshold`, `l`) is either given or
/// set by `false_alarm_rate`: the smallest value whose fraction of flagged link-steps on the
/// attack-free calibration trials' normalised residuals is at most that rate, so detectors
/// compare at equal false alarms. `kappa_sigma` with neither is the paper's test at
/// `detection.kappa`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum DetectorSpec {
    /// The paper's test `r > max(r̄ + κσ, floor)`.
    KappaSigma {
        /// κ of this method (default `detection.kappa`).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        #[schemars(range(min = 0), extend("x-symbol" = "κ"))]
        kappa: Option<f64>,
        /// Target attack-free false-alarm rate per link-step that sets κ.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        #[schemars(range(min = 0, max = 1))]
        false_alarm_rate: Option<f64>,
    },
    /// CUSUM on normalised residuals: `S = max(0, S + z − drift)`, flags `S > h`.
    Cusum {
        /// Drift subtracted per step, in σ.
        #[schemars(range(min = 0))]
        drift: f64,
        /// Alarm level.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        #[schemars(range(min = 0))]
        h: Option<f64>,
        /// Target attack-free false-alarm rate per link-step that sets `h`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        #[schemars(range(min = 0, max = 1))]
        false_alarm_rate: Option<f64>,
    },
    /// Windowed χ²: the sum of `z²` over the last `window` steps, flags above `threshold`.
    ChiSquare {
        /// Window length in steps.
        #[schemars(range(min = 1, max = 65536), extend("x-unit" = "steps"))]
        window: usize,
        /// Alarm level.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        #[schemars(range(min = 0))]
        threshold: Option<f64>,
        /// Target attack-free false-alarm rate per link-step that sets `threshold`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        #[schemars(range(min = 0, max = 1))]
        false_alarm_rate: Option<f64>,
    },
    /// EWMA of `z` with weight `lambda`, flags above `l·sqrt(λ/(2 − λ))`.
    Ewma {
        /// Weight of the newest residual, in (0, 1].
        #[schemars(extend("exclusiveMinimum" = 0), range(max = 1), extend("x-symbol" = "λ"))]
        lambda: f64,
        /// Alarm level in the statistic's asymptotic standard deviations.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        #[schemars(range(min = 0), extend("x-symbol" = "L"))]
        l: Option<f64>,
        /// Target attack-free false-alarm rate per link-step that sets `l`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        #[schemars(range(min = 0, max = 1))]
        false_alarm_rate: Option<f64>,
    },
    /// κσ with `r̄`, `σ` re-estimated online from the link's unflagged residuals.
    Adaptive {
        /// κ of the online threshold.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        #[schemars(range(min = 0), extend("x-symbol" = "κ"))]
        kappa: Option<f64>,
        /// Forgetting factor of the online estimates, in (0, 1].
        #[schemars(extend("exclusiveMinimum" = 0), range(max = 1))]
        forgetting: f64,
        /// Residuals before the online estimates replace the calibration statistics.
        #[schemars(extend("x-unit" = "steps"))]
        warm_up: u64,
        /// Target attack-free false-alarm rate per link-step that sets κ.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        #[schemars(range(min = 0, max = 1))]
        false_alarm_rate: Option<f64>,
    },
}

impl DetectorSpec {
    /// The detector's name (`kappa_sigma`, `cusum`, `chi_square`, `ewma`, `adaptive`).
    pub fn name(&self) -> &'static str {
        match self {
            DetectorSpec::KappaSigma { .. } => "kappa_sigma",
            DetectorSpec::Cusum { .. } => "cusum",
            DetectorSpec::ChiSquare { .. } => "chi_square",
            DetectorSpec::Ewma { .. } => "ewma",
            DetectorSpec::Adaptive { .. } => "adaptive",
        }
    }

    /// Whether this is the paper's test at `detection.kappa` (nothing to build).
    pub fn is_paper(&self) -> bool {
        matches!(
            self,
            DetectorSpec::KappaSigma {
                kappa: None,
                false_alarm_rate: None
            }
        )
    }

    /// The target false-alarm rate, when the threshold parameter is calibrated.
    pub fn false_alarm_rate(&self) -> Option<f64> {
        match self {
            DetectorSpec::KappaSigma {
                false_alarm_rate, ..
            }
            | DetectorSpec::Cusum {
                false_alarm_rate, ..
            }
            | DetectorSpec::ChiSquare {
                false_alarm_rate, ..
            }
            | DetectorSpec::Ewma {
                false_alarm_rate, ..
            }
            | DetectorSpec::Adaptive {
                false_alarm_rate, ..
            } => *false_alarm_rate,
        }
    }

    /// The detector, checked; `key` is the config path (`method[i].detector`), `floor` the
    /// threshold floor of `[detection]`. With `false_alarm_rate` its threshold parameter is
    /// the smallest allowed value, to be calibrated.
    pub fn build(&self, key: &str, floor: f64) -> Result<AnyDetector, ConfigError> {
        let err = |e| ConfigError::detect(key, e);
        let level = |name: &str, given: Option<f64>, min: f64| -> Result<f64, ConfigError> {
            match (given, self.false_alarm_rate()) {
                (Some(_), Some(_)) => Err(ConfigError::new(
                    format!("{key}.{name}"),
                    "give either it or false_alarm_rate, not both",
                )),
                (None, None) => Err(ConfigError::new(
                    format!("{key}.{name}"),
                    "required unless false_alarm_rate is given",
                )),
                (Some(v), None) => Ok(v),
                (None, Some(rate)) if (0.0..=1.0).contains(&rate) => Ok(min),
                (None, Some(rate)) => Err(ConfigError::new(
                    format!("{key}.false_alarm_rate"),
                    format!("must be in [0, 1], got {rate}"),
                )),
            }
        };
        Ok(match self {
            DetectorSpec::KappaSigma { kappa, .. } => {
                let kappa = level("kappa", *kappa, 0.0)?;
                KappaSigma::new(kappa, floor).map_err(err)?.into()
            }
            DetectorSpec::Cusum { drift, h, .. } => {
                let h = level("h", *h, 0.0)?;
                Cusum::new(*drift, h).map_err(err)?.into()
            }
            DetectorSpec::ChiSquare {
                window, threshold, ..
            } => {
                let t = level("threshold", *threshold, 0.0)?;
                WindowedChiSquare::new(*window, t).map_err(err)?.into()
            }
            DetectorSpec::Ewma { lambda, l, .. } => {
                let l = level("l", *l, 0.0)?;
                Ewma::new(*lambda, l).map_err(err)?.into()
            }
            DetectorSpec::Adaptive {
                kappa,
                forgetting,
                warm_up,
                ..
            } => {
                let kappa = level("kappa", *kappa, 0.0)?;
                AdaptiveThreshold::new(kappa, *forgetting, *warm_up, floor)
                    .map_err(err)?
                    .into()
            }
        })
    }
}
