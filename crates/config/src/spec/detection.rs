//! `[noise]` and `[detection]`: noise models, predictors, flag rules, scenarios, and the
//! detection settings a validated experiment holds.

use super::*;

/// `kind` of a noise term.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum NoiseKindSpec {
    /// No noise (`scale` must be 0 or absent).
    #[default]
    None,
    /// Gaussian, standard deviation `scale`.
    Gaussian,
    /// Uniform on `[−√3·scale, √3·scale]` (standard deviation `scale`).
    Uniform,
}

/// `predictor` of `[detection]`: agent `i`'s prediction `x̂_j[k]` of neighbour `j`'s
/// broadcast, whose distance to the broadcast is the residual `r_ij[k]`.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum PredictorSpec {
    /// `j`'s nominal update from the values `i` holds (the paper's model).
    #[default]
    Nominal,
    /// First-order Taylor fit of `j`'s recent broadcasts, extrapolated one step.
    Taylor1,
    /// Second-order Taylor fit of `j`'s recent broadcasts, extrapolated one step.
    Taylor2,
}

/// `flag_rule` of `[detection]`: which neighbour an alarm flags.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum FlagRuleSpec {
    /// Per link: `r_ij > δ_ij` flags `j`.
    #[default]
    Link,
    /// Per agent, as in the paper: `r_i = Σ_j r_ij > δ_i` flags the most outlying `j`.
    Agent,
}

/// One noise term (`noise.process` or `noise.broadcast`), drawn independently per agent,
/// step and coordinate: `kind = "none" | "gaussian" | "uniform"`, `scale` its standard
/// deviation.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseTermSpec {
    /// Distribution.
    pub kind: NoiseKindSpec,
    /// Standard deviation per coordinate (non-zero only with a `kind` other than `none`).
    #[schemars(range(min = 0), extend("x-unit" = "state units"))]
    pub scale: f64,
}

impl Default for NoiseTermSpec {
    fn default() -> Self {
        Self {
            kind: NoiseKindSpec::None,
            scale: 0.0,
        }
    }
}

impl NoiseTermSpec {
    /// The checked noise term, errors naming `key`.
    pub fn build(&self, key: &str) -> Result<Noise, ConfigError> {
        let r = match self.kind {
            NoiseKindSpec::None if self.scale != 0.0 => {
                return Err(ConfigError::new(
                    format!("{key}.scale"),
                    format!(
                        "{} is set but kind is \"none\" (no noise); add kind = \"gaussian\" or \"uniform\", or remove scale",
                        shown_number(self.scale)
                    ),
                ));
            }
            NoiseKindSpec::None => Ok(Noise::None),
            NoiseKindSpec::Gaussian => Noise::gaussian(self.scale),
            NoiseKindSpec::Uniform => Noise::uniform(self.scale),
        };
        r.map_err(|e| ConfigError::detect(key, e))
    }
}

/// `[noise]`: process noise `w_i[k]` added to every update and broadcast noise `v_i[k]` added
/// to every broadcast (one value per sender and step, heard by all its neighbours).
#[derive(Debug, Clone, PartialEq, Default, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseSpec {
    /// Process noise `w_i[k]` in `x_i[k+1] = x_i[k] − Δt u_i[k] + w_i[k]`.
    pub process: NoiseTermSpec,
    /// Broadcast noise `v_i[k]` in `y_i[k] = x_i[k] + v_i[k]` (before any attack).
    pub broadcast: NoiseTermSpec,
}

impl NoiseSpec {
    pub(super) fn is_none(&self) -> bool {
        *self == NoiseSpec::default()
    }
}

/// Validated noise models.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NoiseModels {
    /// Process noise.
    pub process: Noise,
    /// Broadcast noise.
    pub broadcast: Noise,
}

/// `[detection]`: residual predictor, thresholds and response policy of the SOSH pipeline
/// (paper, Attack Detection via Residual Threshold), shared by every `kind = "sosh"` method.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DetectionSpec {
    /// How agent `i` predicts neighbour `j`'s broadcast; the residual `r_ij[k]` is the
    /// distance between the broadcast and the prediction.
    #[serde(default)]
    #[schemars(extend("x-symbol" = "x̂_j[k]"))]
    pub predictor: PredictorSpec,
    /// Least-squares window of a Taylor predictor, in broadcasts: from order + 1 (2 for
    /// `taylor1`, 3 for `taylor2`) to 64; only for the Taylor predictors.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(
        range(min = 2, max = 64),
        extend("x-default" = "order + 1", "x-unit" = "broadcasts")
    )]
    pub window: Option<usize>,
    /// Threshold multiplier in `δ = r̄ + κσ` (the paper takes κ ∈ [3, 5]).
    #[serde(default = "three")]
    #[schemars(range(min = 0), extend("x-symbol" = "κ"))]
    pub kappa: f64,
    /// Where the thresholds come from: `"inline"` (calibrated from attack-free trials of this
    /// config when it is run) or the path of a thresholds file written by `cargo xtask
    /// calibrate`, relative to the config file's folder (its graph and predictor must match).
    #[serde(default = "inline")]
    pub thresholds: String,
    /// Attack-free Monte Carlo trials of inline calibration (at least 1 when `thresholds =
    /// "inline"`), from which `r̄` and `σ` are estimated.
    #[serde(default = "two_hundred")]
    #[schemars(extend("x-unit" = "trials"))]
    pub calibration_trials: usize,
    /// First step at which residuals are tested, below `steps`; a smaller value is raised to
    /// the predictor's history length (1 for `nominal`, the window for Taylor predictors).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(extend("x-default" = "the predictor's history length", "x-unit" = "step"))]
    pub warm_up: Option<usize>,
    /// Trust a flagged neighbour again after this many consecutive agreeing steps; absent, a
    /// flag latches for the rest of the trial.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(range(min = 1), extend("x-unit" = "steps"))]
    pub reconnect: Option<usize>,
    /// Which neighbour an alarm flags: per link or per agent.
    #[serde(default)]
    pub flag_rule: FlagRuleSpec,
    /// Lower bound of every threshold: `δ = max(r̄ + κσ, floor)`.
    #[serde(default = "tiny")]
    #[schemars(range(min = 0), extend("x-unit" = "state units"))]
    pub floor: f64,
    /// κ values of the ROC sweep written by `cargo xtask run` (the first detecting method, on
    /// the main attack, every scenario and an attack-free run).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    #[schemars(length(max = 10_000), inner(range(min = 0)))]
    pub kappa_sweep: Vec<f64>,
    /// Extra attack scenarios evaluated by `cargo xtask run` besides the main `[attack]`,
    /// each with the same methods and thresholds.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    #[schemars(length(max = 10_000))]
    pub scenario: Vec<ScenarioSpec>,
}

pub(super) fn three() -> f64 {
    3.0
}
pub(super) fn inline() -> String {
    "inline".into()
}
pub(super) fn two_hundred() -> usize {
    200
}
pub(super) fn tiny() -> f64 {
    1e-9
}

/// `[[detection.scenario]]`: a labelled attack scenario; no `attack` means attack-free.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSpec {
    /// Label used in tables and file names, distinct among the scenarios: letters, digits,
    /// `_`, `-` and `.`, not starting with `.`.
    #[schemars(length(min = 1, max = 100), pattern(r"^[A-Za-z0-9_-][A-Za-z0-9_.-]*$"))]
    pub label: String,
    /// The attack, with the keys of `[attack]` (absent: attack-free).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub attack: Option<AttackSpec>,
}

impl DetectionSpec {
    /// The predictor (`detection.predictor`, `detection.window`).
    pub fn predictor(&self) -> Result<Predictor, ConfigError> {
        let taylor = |order: usize| {
            TaylorFit::new(order, self.window.unwrap_or(order + 1))
                .map(Predictor::Taylor)
                .map_err(|e| ConfigError::detect("detection", e))
        };
        match self.predictor {
            PredictorSpec::Nominal => {
                if self.window.is_some() {
                    return Err(ConfigError::new(
                        "detection.window",
                        "only used by the taylor1 and taylor2 predictors",
                    ));
                }
                Ok(Predictor::Nominal)
            }
            PredictorSpec::Taylor1 => taylor(1),
            PredictorSpec::Taylor2 => taylor(2),
        }
    }

    /// Warm-up actually used: the configured one, at least the predictor's history length.
    pub fn warm_up_for(&self, predictor: &Predictor) -> usize {
        self.warm_up
            .unwrap_or(predictor.min_history())
            .max(predictor.min_history())
    }

    pub(super) fn flag_rule(&self) -> Result<FlagRule, ConfigError> {
        Ok(match self.flag_rule {
            FlagRuleSpec::Link => FlagRule::Link,
            FlagRuleSpec::Agent => FlagRule::Agent,
        })
    }
}

/// Where an experiment's thresholds came from and their in-sample false-alarm rates.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectionInfo {
    /// The shared detection settings (with thresholds).
    pub setup: Arc<DetectionSetup>,
    /// `inline` or the thresholds file path.
    pub source: String,
    /// In-sample false-alarm rates of the calibration at the experiment's κ, when known
    /// (always for inline calibration; for a file written at the same κ).
    pub in_sample: Option<FalseAlarmRates>,
}

impl DetectionSpec {
    /// Builds the shared detection settings around given thresholds.
    pub fn setup(
        &self,
        thresholds: Option<Arc<Thresholds>>,
    ) -> Result<DetectionSetup, ConfigError> {
        let predictor = self.predictor()?;
        let setup = DetectionSetup {
            warm_up: self.warm_up_for(&predictor),
            predictor,
            thresholds,
            kappa: self.kappa,
            floor: self.floor,
            rule: self.flag_rule()?,
            reconnect: self.reconnect,
            sequential: None,
        };
        setup
            .validate()
            .map_err(|e| ConfigError::mitigation("detection", e))?;
        Ok(setup)
    }
}
