//! [`Experiment`]: a validated experiment, every value checked and graph, formation, attack,
//! metrics and methods built (see `config.rs` for how a config becomes one).

use sosh_graph::{Formation, Graph};
use sosh_mitigate::Mitigation;

use crate::attack::Attack;
use crate::metrics::MetricSpec;
use crate::spec::{DetectionInfo, ExperimentConfig, InitialStates, NoiseModels};

/// A validated experiment: every value checked, graph and formation built.
pub struct Experiment {
    /// The config it came from (kept for provenance in outputs).
    pub config: ExperimentConfig,
    /// Communication graph: for a directed kind, the digraph's underlying undirected graph,
    /// whose CSR slots every rule and kernel uses.
    pub graph: Graph,
    /// The digraph and the mask of the slots whose arc is missing, for a directed kind.
    pub directed: Option<crate::directed::Directed>,
    /// Desired formation.
    pub formation: Formation,
    /// Initial states.
    pub initial: InitialStates,
    /// The attack (no attacked agents when attack-free).
    pub attack: Attack,
    /// Metric definitions, with Δt.
    pub metrics: MetricSpec,
    /// Methods in table order.
    pub methods: Vec<Box<dyn Mitigation>>,
    /// Process and broadcast noise.
    pub noise: NoiseModels,
    /// Packet loss and the missing-message rule.
    pub network: crate::network::Network,
    /// The switching network of `[network.switching]`, whose links are those of `graph`.
    pub switching: Option<std::sync::Arc<crate::topology::Switching>>,
    /// Single or double integrators.
    pub dynamics: crate::dynamics::Dynamics,
    /// Detection settings and calibration, when the config has `[detection]`.
    pub detection: Option<DetectionInfo>,
    /// Things that are valid but probably not meant (printed on stderr by the command line).
    pub warnings: Vec<String>,
    /// Trajectories to record, when the config has `[trajectories]`.
    pub trajectories: Option<TrajectorySpec>,
}

impl std::fmt::Debug for Experiment {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Experiment")
            .field("config", &self.config)
            .finish_non_exhaustive()
    }
}

/// Which trials to record and how densely (`[trajectories]` in a config).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TrajectorySpec {
    /// Record every `stride`-th step (`≥ 1`).
    pub stride: usize,
    /// Trials to record.
    pub trials: Vec<usize>,
}
