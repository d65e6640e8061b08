//! The experiment config as written in TOML: serde structs and enums (every table rejects
//! unknown keys), [`ConfigError`], and the checks that each spec makes of itself when it is
//! built into a graph, a formation, a method or detection settings.
//!
//! It depends on the numeric crates only (sosh-graph, sosh-detect, sosh-mitigate); sosh-sim
//! reads these types and validates them into an experiment.

use std::sync::Arc;

pub use detector::DetectorSpec;
use serde::{Deserialize, Serialize};
use sosh_detect::{
    DetectError, FalseAlarmRates, FlagRule, Noise, Predictor, TaylorFit, Thresholds,
};
use sosh_graph::{Digraph, Formation, FormationError, Graph, GraphError};
use sosh_mitigate::{
    DetectionSetup, Hallucination, Huber, Mitigation, MitigationError, NoMitigation, SoshOracle,
    SoshPipeline, Wmsr, WmsrVariant,
};

mod attack;
mod detection;
mod detector;
mod dynamics;
mod error;
mod formation;
mod graph;
mod method;
mod metrics;
mod network;
mod theory;
mod thresholds;

pub use attack::*;
pub use detection::*;
pub use dynamics::*;
pub use error::*;
pub use formation::*;
pub use graph::*;
pub use method::*;
pub use metrics::*;
pub use network::*;
pub use theory::Theory;
pub use thresholds::*;

/// `ALL`, `as_str` (the value as written in TOML) and `Display` for the kind enums of the
/// config.
macro_rules! toml_names {
    ($($ty:ident { $($variant:ident => $name:literal),+ $(,)? })+) => {$(
        impl $ty {
            /// Every value, in the order of the schema.
            pub const ALL: &'static [$ty] = &[$($ty::$variant,)+];

            /// The value as written in TOML.
            pub fn as_str(self) -> &'static str {
                match self {
                    $($ty::$variant => $name,)+
                }
            }
        }

        impl std::fmt::Display for $ty {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.as_str())
            }
        }
    )+};
}

toml_names! {
    AttackKindSpec {
        Bias => "bias", Ramp => "ramp", Noise => "noise", Replay => "replay",
        Frozen => "frozen", TwoFaced => "two_faced", Stealthy => "stealthy",
        Coordinated => "coordinated", Dos => "dos",
    }
    MissingSpec { Hold => "hold", Absent => "absent" }
    DynamicsKindSpec { Single => "single", Double => "double" }
    RandomModelSpec { Total => "total", Local => "local" }
    NoiseKindSpec { None => "none", Gaussian => "gaussian", Uniform => "uniform" }
    PredictorSpec { Nominal => "nominal", Taylor1 => "taylor1", Taylor2 => "taylor2" }
    FlagRuleSpec { Link => "link", Agent => "agent" }
    WmsrVariantSpec {
        Standard => "standard", Trimmed => "trimmed", Distance => "distance",
        Residual => "residual",
    }
    HallucinationSpec {
        Taylor2 => "taylor2", Taylor1 => "taylor1", Nominal => "nominal", Oracle => "oracle",
    }
}

/// The whole experiment as written in TOML: the network, the formation, initial states, an
/// optional attack, noise and detection, the metrics, and the methods compared on the same
/// trials.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(title = "sosh experiment config")]
pub struct ExperimentConfig {
    /// Experiment name, used in file names and tables: letters, digits, `_`, `-` and `.`, not
    /// starting with `.`.
    #[schemars(length(min = 1, max = 100), pattern(r"^[A-Za-z0-9_-][A-Za-z0-9_.-]*$"))]
    pub name: String,
    /// Master seed; trial `t` draws from the ChaCha stream `t` of this seed, so every method
    /// sees the same initial states and noise in trial `t`.
    pub seed: u64,
    /// Number of Monte Carlo trials.
    #[schemars(range(min = 1), extend("x-unit" = "trials"))]
    pub trials: usize,
    /// Number of updates `k = 0..steps`; the formation error `V[k]` is recorded for
    /// `k = 0..=steps`.
    #[schemars(range(min = 1), extend("x-unit" = "steps"))]
    pub steps: usize,
    /// Step size of the update `x_i[k+1] = x_i[k] − Δt Σ_j (x_i[k] − y_j[k] − d_ij)`. A value
    /// at or above `2/λ_max(L)` (the attack-free update is unstable) is accepted with a warning.
    #[schemars(extend("exclusiveMinimum" = 0, "x-symbol" = "Δt", "x-unit" = "time per step"))]
    pub dt: f64,
    /// A trial whose state leaves `[−divergence_bound, divergence_bound]` in some coordinate
    /// (or becomes non-finite) is counted as diverged and stopped. It bounds the states, not
    /// the formation error `V`, which can grow far beyond a held formation's while every
    /// trial survives (tables say so beside the survivors). Must also be small enough
    /// that the formation error of such a state cannot overflow (the message states the
    /// largest allowed value for the config).
    #[serde(default = "default_divergence_bound")]
    #[schemars(extend("exclusiveMinimum" = 0, "x-unit" = "state units"))]
    pub divergence_bound: f64,
    /// Communication graph: the family (`kind`) and its parameters.
    pub graph: GraphSpec,
    /// Desired formation: the positions `p_i` whose differences are the displacements
    /// `d_ij = p_i − p_j`; it also sets the state dimension.
    pub formation: FormationSpec,
    /// Initial states `x_i[0]`: uniform on a box per trial, or given explicitly.
    pub initial: InitialSpec,
    /// The attack on the broadcasts; absent means attack-free.
    #[serde(default)]
    pub attack: Option<AttackSpec>,
    /// Metric definitions, on the formation error `V[k]`.
    #[serde(default)]
    pub metrics: MetricsSpec,
    /// Process and broadcast noise; absent means noise-free.
    #[serde(default, skip_serializing_if = "NoiseSpec::is_none")]
    pub noise: NoiseSpec,
    /// What the links deliver: packet loss and the missing-message rule (absent: every
    /// message arrives, as in the paper).
    #[serde(default, skip_serializing_if = "NetworkSpec::is_reliable")]
    pub network: NetworkSpec,
    /// The agents' model (absent: single integrators, as in the paper).
    #[serde(default, skip_serializing_if = "DynamicsSpec::is_single")]
    pub dynamics: DynamicsSpec,
    /// Residual detection settings, required by `kind = "sosh"` methods (absent: no
    /// detection).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detection: Option<DetectionSpec>,
    /// Per-agent trajectories to record (absent: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trajectories: Option<TrajectoriesSpec>,
    /// Methods compared, in table order, each run on the same trials; their names (e.g.
    /// `wmsr_standard`, `sosh_taylor2`) must differ.
    #[schemars(length(min = 1, max = 10_000))]
    pub method: Vec<MethodSpec>,
}

/// `[trajectories]`: record the per-agent states, broadcasts and used values of some trials
/// (every method), for `trajectories.parquet`, the paths figure and the animation.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TrajectoriesSpec {
    /// Record the steps `k = 0, stride, 2·stride, …`.
    #[serde(default = "one_usize")]
    #[schemars(range(min = 1), extend("x-unit" = "steps"))]
    pub stride: usize,
    /// Trials to record, by 0-based index (each below `trials`).
    #[serde(default = "trial_zero")]
    #[schemars(length(max = 10_000))]
    pub trials: Vec<usize>,
}

pub(super) fn one_usize() -> usize {
    1
}

pub(super) fn trial_zero() -> Vec<usize> {
    vec![0]
}

pub(super) fn default_divergence_bound() -> f64 {
    1e6
}
