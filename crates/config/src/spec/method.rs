//! `[[method]]`: the methods compared and their construction.

use super::*;

/// `[[method]]`: one compared method, selected by `kind` (paper, Simulation Setup:
/// Mitigations).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum MethodSpec {
    /// No mitigation: every broadcast is accepted (name `none`; takes no other keys).
    None,
    /// The paper's experimental SOSH (name `sosh_oracle`): while an agent is attacked, its
    /// neighbours use `f(x) = γx + Δ(x)` of its true state (an oracle), no detection.
    SoshOracle {
        /// Linear gain of the hallucination `f(x) = γx + Δ(x)`.
        #[schemars(extend("exclusiveMinimum" = 0, "x-symbol" = "γ"))]
        gamma: f64,
        /// Curvature bound of the second-order term, `‖Δ(x)‖ <= (M/2)‖x‖²`.
        #[schemars(range(min = 0), extend("x-symbol" = "M"))]
        m: f64,
    },
    /// W-MSR (name `wmsr_<variant>`): trim up to `F` neighbour values on each side, then
    /// update with the rest.
    Wmsr {
        /// Values trimmed per side; the graph should be (2F+1)-robust (a warning says when it
        /// is not).
        #[schemars(range(min = 1), extend("x-symbol" = "F"))]
        f: usize,
        /// Which values are trimmed.
        #[serde(default)]
        variant: WmsrVariantSpec,
    },
    /// Huber-weighted consensus (name `huber`): each link error `e_ij` is weighted by
    /// `min(1, c/‖e_ij‖)`.
    Huber {
        /// Huber threshold.
        #[schemars(extend("exclusiveMinimum" = 0, "x-symbol" = "c", "x-unit" = "state units"))]
        c: f64,
    },
    /// The full SOSH pipeline (needs `[detection]`): detect → disconnect → hallucinate →
    /// control. `window` and `horizon` only with a Taylor hallucination, `gamma` and `m`
    /// only (and both required) with `hallucination = "oracle"`.
    Sosh {
        /// What replaces a flagged neighbour's broadcast.
        #[schemars(extend("x-symbol" = "f(·)"))]
        hallucination: HallucinationSpec,
        /// Least-squares window of a Taylor hallucination, in trusted broadcasts: from order
        /// + 1 (2 for `taylor1`, 3 for `taylor2`) to 64.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        #[schemars(
            range(min = 2, max = 64),
            extend("x-default" = "order + 1", "x-unit" = "broadcasts")
        )]
        window: Option<usize>,
        /// Steps a Taylor hallucination is extrapolated past the last trusted broadcast
        /// before it is held; absent, it is extrapolated for as long as the neighbour stays
        /// flagged.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        #[schemars(extend("x-default" = "no limit", "x-unit" = "steps"))]
        horizon: Option<usize>,
        /// Gain of the oracle hallucination `f(x) = γx + Δ(x)`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        #[schemars(extend("exclusiveMinimum" = 0, "x-symbol" = "γ"))]
        gamma: Option<f64>,
        /// Curvature bound of the oracle hallucination.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        #[schemars(range(min = 0), extend("x-symbol" = "M"))]
        m: Option<f64>,
        /// The residual test of its links (default: the paper's κσ at `detection.kappa`).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        detector: Option<DetectorSpec>,
        /// On a lossy or delayed network with `network.missing = "hold"`: control a trusted
        /// link on which nothing arrived on the hallucination of the neighbour (as a flagged
        /// one), instead of on the last value received. Runs through the per-agent rules.
        #[serde(default, skip_serializing_if = "std::ops::Not::not")]
        hallucinate_missing: bool,
        /// Name in tables and file names: letters, digits, `_`, `-` and `.`, not starting
        /// with `.`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        #[schemars(
            length(min = 1, max = 100),
            pattern(r"^[A-Za-z0-9_-][A-Za-z0-9_.-]*$"),
            extend("x-default" = "`sosh_<hallucination>`, `_h<horizon>` appended with a horizon, `_<detector>` with a detector other than the paper's, `_hallucinate_missing` with `hallucinate_missing`")
        )]
        name: Option<String>,
    },
    /// A method written in Rust ([`sosh_mitigate::Mitigation`]) and added to the experiment
    /// with `sosh_sim::ExperimentBuilder::custom_method`; a config file can name one (e.g. the
    /// resolved `config.toml` of such a run) but cannot supply its code.
    Custom {
        /// The method's [`Mitigation::name`].
        #[schemars(length(min = 1, max = 100), pattern(r"^[A-Za-z0-9_-][A-Za-z0-9_.-]*$"))]
        name: String,
    },
}

/// `variant` of a `kind = "wmsr"` method.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum WmsrVariantSpec {
    /// LeBlanc et al.: per coordinate, drop up to F values above and F below the own value
    /// ([`WmsrVariant::Standard`]).
    #[default]
    Standard,
    /// Per coordinate, drop the F largest and F smallest values ([`WmsrVariant::Trimmed`]).
    Trimmed,
    /// Per neighbour, drop the F nearest and F farthest ([`WmsrVariant::Distance`]).
    Distance,
    /// Per neighbour, drop the F smallest and F largest link errors
    /// ([`WmsrVariant::Residual`]).
    Residual,
}

impl From<WmsrVariantSpec> for WmsrVariant {
    fn from(v: WmsrVariantSpec) -> WmsrVariant {
        match v {
            WmsrVariantSpec::Standard => WmsrVariant::Standard,
            WmsrVariantSpec::Trimmed => WmsrVariant::Trimmed,
            WmsrVariantSpec::Distance => WmsrVariant::Distance,
            WmsrVariantSpec::Residual => WmsrVariant::Residual,
        }
    }
}

/// `hallucination` of a `kind = "sosh"` method: what replaces a flagged broadcast.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum HallucinationSpec {
    /// Second-order Taylor extrapolation of the sender's last trusted broadcasts.
    Taylor2,
    /// First-order Taylor extrapolation.
    Taylor1,
    /// The nominal model's prediction of the sender.
    Nominal,
    /// The paper's experimental SOSH on the sender's true state (an oracle; needs γ and M).
    Oracle,
}

impl MethodSpec {
    /// Builds the method; `key` is the config path used in errors. `kind = "sosh"` needs
    /// detection settings, see [`MethodSpec::build_with`].
    pub fn build(&self, key: &str) -> Result<Box<dyn Mitigation>, ConfigError> {
        self.build_with(key, None)
    }

    /// Builds the method with the experiment's detection settings (if any).
    pub fn build_with(
        &self,
        key: &str,
        detection: Option<&Arc<DetectionSetup>>,
    ) -> Result<Box<dyn Mitigation>, ConfigError> {
        let err = |e: sosh_mitigate::MitigationError| ConfigError::mitigation(key, e);
        Ok(match self {
            MethodSpec::Sosh {
                hallucination,
                window,
                horizon,
                gamma,
                m,
                detector,
                hallucinate_missing,
                name,
            } => {
                let det = detection.ok_or_else(|| {
                    ConfigError::new(
                        format!("{key}.kind"),
                        "\"sosh\" needs a [detection] section",
                    )
                })?;
                let h = hallucination_of(key, *hallucination, *window, *horizon, *gamma, *m)?;
                let detector = detector.as_ref().filter(|d| !d.is_paper());
                let det = match detector {
                    // Built (and calibrated) by the experiment.
                    Some(_) if det.sequential.is_some() => det.clone(),
                    Some(d) if d.false_alarm_rate().is_some() => {
                        return Err(ConfigError::new(
                            format!("{key}.detector.false_alarm_rate"),
                            "is calibrated when the experiment is built (Experiment::calibrate)",
                        ));
                    }
                    Some(d) => {
                        let proto = d.build(&format!("{key}.detector"), det.floor)?;
                        Arc::new(DetectionSetup {
                            sequential: Some(proto),
                            ..(**det).clone()
                        })
                    }
                    None => det.clone(),
                };
                let name = name.clone().or_else(|| {
                    let base = match detector {
                        Some(d) => format!("sosh_{}_{}", h.name(), d.name()),
                        None => format!("sosh_{}", h.name()),
                    };
                    if *hallucinate_missing {
                        Some(format!("{base}_hallucinate_missing"))
                    } else {
                        detector.is_some().then_some(base)
                    }
                });
                Box::new(
                    SoshPipeline::new(det, h, name)
                        .map_err(err)?
                        .hallucinating_missing(*hallucinate_missing),
                )
            }
            MethodSpec::None => Box::new(NoMitigation),
            MethodSpec::SoshOracle { gamma, m } => {
                Box::new(SoshOracle::new(*gamma, *m).map_err(err)?)
            }
            MethodSpec::Huber { c } => Box::new(Huber::new(*c).map_err(err)?),
            MethodSpec::Wmsr { f, variant } => {
                Box::new(Wmsr::new(*f, (*variant).into()).map_err(err)?)
            }
            MethodSpec::Custom { name } => {
                return Err(ConfigError::new(
                    format!("{key}.kind"),
                    format!(
                        "\"custom\" (method \"{}\") is a method written in Rust: add it with ExperimentBuilder::custom_method",
                        shown(name)
                    ),
                ));
            }
        })
    }
}

/// The hallucination of a `kind = "sosh"` method `key`, each key it does not use refused.
fn hallucination_of(
    key: &str,
    hallucination: HallucinationSpec,
    window: Option<usize>,
    horizon: Option<usize>,
    gamma: Option<f64>,
    m: Option<f64>,
) -> Result<Hallucination, ConfigError> {
    let taylor = |order: usize| {
        TaylorFit::new(order, window.unwrap_or(order + 1))
            .map(|fit| Hallucination::Taylor { fit, horizon })
            .map_err(|e| ConfigError::detect(key, e))
    };
    let only = |field: &str, present: bool, what: &str| {
        if present {
            Err(ConfigError::new(
                format!("{key}.{field}"),
                format!("only used by hallucination = \"{what}\""),
            ))
        } else {
            Ok(())
        }
    };
    Ok(match hallucination {
        HallucinationSpec::Taylor2 | HallucinationSpec::Taylor1 => {
            only("gamma", gamma.is_some(), "oracle")?;
            only("m", m.is_some(), "oracle")?;
            taylor(if hallucination == HallucinationSpec::Taylor2 {
                2
            } else {
                1
            })?
        }
        HallucinationSpec::Nominal | HallucinationSpec::Oracle => {
            only("window", window.is_some(), "taylor1\" or \"taylor2")?;
            only("horizon", horizon.is_some(), "taylor1\" or \"taylor2")?;
            if hallucination == HallucinationSpec::Nominal {
                only("gamma", gamma.is_some(), "oracle")?;
                only("m", m.is_some(), "oracle")?;
                Hallucination::Nominal
            } else {
                Hallucination::Oracle {
                    gamma: gamma.ok_or_else(|| {
                        ConfigError::new(
                            format!("{key}.gamma"),
                            "required for hallucination = \"oracle\"",
                        )
                    })?,
                    m: m.ok_or_else(|| {
                        ConfigError::new(
                            format!("{key}.m"),
                            "required for hallucination = \"oracle\"",
                        )
                    })?,
                }
            }
        }
    })
}
