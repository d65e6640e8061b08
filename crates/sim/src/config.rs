//! Experiment configs: serde structs read from TOML, validated once into an [`Experiment`].
//!
//! Every table rejects unknown keys. Errors are one line naming the config key, e.g.
//! `graph.kind: unknown variant "ring", expected one of complete, cycle, ...`.

use std::path::Path;

use serde::{Deserialize, Serialize};
use sosh_graph::{Formation, Graph};
use sosh_mitigate::{Huber, Mitigation, NoMitigation, SoshOracle, Wmsr, WmsrVariant};

use crate::attack::Attack;
use crate::metrics::MetricSpec;

/// A config error: the dotted key it concerns and what is wrong with it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{key}: {message}")]
pub struct ConfigError {
    /// Dotted config path, e.g. `attack.vector` or `method[2].gamma`.
    pub key: String,
    /// What is wrong and what is allowed.
    pub message: String,
}

impl ConfigError {
    /// An error about `key`.
    pub fn new(key: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            message: message.into(),
        }
    }
}

/// The whole experiment as written in TOML.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentConfig {
    /// Experiment name, used in file names and tables.
    pub name: String,
    /// Master seed; trial `t` draws from the ChaCha stream `t` of this seed.
    pub seed: u64,
    /// Number of Monte Carlo trials.
    pub trials: usize,
    /// Number of updates; `V[k]` is recorded for `k = 0..=steps`.
    pub steps: usize,
    /// Step size Δt.
    pub dt: f64,
    /// A trial whose state leaves `[−bound, bound]` (or becomes non-finite) is diverged.
    #[serde(default = "default_divergence_bound")]
    pub divergence_bound: f64,
    /// Communication graph.
    pub graph: GraphSpec,
    /// Desired formation.
    pub formation: FormationSpec,
    /// Initial states, uniform on a box.
    pub initial: InitialSpec,
    /// The attack; absent means attack-free.
    #[serde(default)]
    pub attack: Option<AttackSpec>,
    /// Metric definitions.
    #[serde(default)]
    pub metrics: MetricsSpec,
    /// Methods compared, in table order.
    pub method: Vec<MethodSpec>,
}

fn default_divergence_bound() -> f64 {
    1e6
}

/// Graph family and its parameters (`kind` selects the family).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum GraphSpec {
    /// Complete graph `K_n`.
    Complete {
        /// Nodes.
        n: usize,
    },
    /// Cycle `C_n`.
    Cycle {
        /// Nodes.
        n: usize,
    },
    /// Path `P_n`.
    Path {
        /// Nodes.
        n: usize,
    },
    /// Star with hub 0.
    Star {
        /// Nodes.
        n: usize,
    },
    /// `rows × cols` 4-neighbour grid.
    Grid {
        /// Rows.
        rows: usize,
        /// Columns.
        cols: usize,
    },
    /// Ring lattice: each node linked to its `k` nearest on each side.
    Circulant {
        /// Nodes.
        n: usize,
        /// Neighbours per side.
        k: usize,
    },
    /// Erdős–Rényi `G(n, p)`.
    ErdosRenyi {
        /// Nodes.
        n: usize,
        /// Edge probability.
        p: f64,
        /// Graph seed.
        seed: u64,
    },
    /// Random geometric graph on the unit square.
    RandomGeometric {
        /// Nodes.
        n: usize,
        /// Connection radius.
        radius: f64,
        /// Graph seed.
        seed: u64,
    },
    /// Explicit undirected edge list.
    Edges {
        /// Nodes.
        n: usize,
        /// Edges `[i, j]`.
        edges: Vec<[usize; 2]>,
    },
}

impl GraphSpec {
    /// Builds the graph.
    pub fn build(&self) -> Result<Graph, ConfigError> {
        let g = match self {
            GraphSpec::Complete { n } => Graph::complete(*n),
            GraphSpec::Cycle { n } => Graph::cycle(*n),
            GraphSpec::Path { n } => Graph::path(*n),
            GraphSpec::Star { n } => Graph::star(*n),
            GraphSpec::Grid { rows, cols } => Graph::grid(*rows, *cols),
            GraphSpec::Circulant { n, k } => Graph::circulant(*n, *k),
            GraphSpec::ErdosRenyi { n, p, seed } => Graph::erdos_renyi(*n, *p, *seed),
            GraphSpec::RandomGeometric { n, radius, seed } => {
                Graph::random_geometric(*n, *radius, *seed)
            }
            GraphSpec::Edges { n, edges } => {
                let list: Vec<(usize, usize)> = edges.iter().map(|e| (e[0], e[1])).collect();
                Graph::from_edges(*n, &list)
            }
        };
        g.map_err(|e| ConfigError::new("graph", e.to_string()))
    }

    /// Short label, e.g. `complete5` or `grid3x4`.
    pub fn label(&self) -> String {
        match self {
            GraphSpec::Complete { n } => format!("complete{n}"),
            GraphSpec::Cycle { n } => format!("cycle{n}"),
            GraphSpec::Path { n } => format!("path{n}"),
            GraphSpec::Star { n } => format!("star{n}"),
            GraphSpec::Grid { rows, cols } => format!("grid{rows}x{cols}"),
            GraphSpec::Circulant { n, k } => format!("circulant{n}k{k}"),
            GraphSpec::ErdosRenyi { n, p, seed } => format!("er{n}p{p}s{seed}"),
            GraphSpec::RandomGeometric { n, radius, seed } => format!("rgg{n}r{radius}s{seed}"),
            GraphSpec::Edges { n, .. } => format!("edges{n}"),
        }
    }
}

/// Formation shape (`kind` selects it).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum FormationSpec {
    /// Regular polygon of the given circumradius, agent 0 at angle 0 (the paper's pentagon).
    Polygon {
        /// Circumradius.
        #[serde(default = "one")]
        radius: f64,
    },
    /// Agents evenly spaced on the first axis.
    Line {
        /// Spacing.
        #[serde(default = "one")]
        spacing: f64,
        /// State dimension.
        #[serde(default = "two")]
        dim: usize,
    },
    /// Grid positions matching the grid graph's numbering.
    Grid {
        /// Rows.
        rows: usize,
        /// Columns.
        cols: usize,
        /// Spacing.
        #[serde(default = "one")]
        spacing: f64,
    },
    /// Explicit positions, one per agent.
    Positions {
        /// Positions `p_i`.
        positions: Vec<Vec<f64>>,
    },
}

fn one() -> f64 {
    1.0
}
fn two() -> usize {
    2
}

impl FormationSpec {
    /// Builds the formation for `n_agents` agents.
    pub fn build(&self, n_agents: usize) -> Result<Formation, ConfigError> {
        let f = match self {
            FormationSpec::Polygon { radius } => Formation::regular_polygon(n_agents, *radius),
            FormationSpec::Line { spacing, dim } => Formation::line(n_agents, *spacing, *dim),
            FormationSpec::Grid {
                rows,
                cols,
                spacing,
            } => Formation::grid(*rows, *cols, *spacing),
            FormationSpec::Positions { positions } => Formation::from_positions(positions.clone()),
        }
        .map_err(|e| ConfigError::new("formation", e.to_string()))?;
        if f.n_agents() != n_agents {
            return Err(ConfigError::new(
                "formation",
                format!(
                    "has {} agents but the graph has {n_agents} nodes",
                    f.n_agents()
                ),
            ));
        }
        Ok(f)
    }
}

/// Initial states `x_i[0] ~ U([low, high]^n)`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSpec {
    /// Lower corner of the box (every coordinate).
    pub low: f64,
    /// Upper corner of the box (every coordinate).
    pub high: f64,
}

/// Attack as written in TOML. Which fields are required depends on `kind`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct AttackSpec {
    /// Attacked (spoofed) agents.
    pub agents: Vec<usize>,
    /// Attack kind; one of `bias`.
    pub kind: String,
    /// Bias vector added to the broadcast (`bias`).
    #[serde(default)]
    pub vector: Option<Vec<f64>>,
    /// First attacked step.
    #[serde(default)]
    pub start: usize,
    /// Last attacked step (inclusive); absent means to the end.
    #[serde(default)]
    pub end: Option<usize>,
}

/// Metric definitions (paper, Simulation Setup: Trials & Metrics).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct MetricsSpec {
    /// Step of the transient error `V_100 = V[k]`.
    pub v_at: usize,
    /// Inclusive step window averaged for `V_∞`.
    pub steady_window: [usize; 2],
    /// Last step of the area `AUC = Σ_{k=0}^{auc_end} V[k] Δt`.
    pub auc_end: usize,
    /// `T_1% = min{k : V[k] ≤ settle_fraction · V[0]}`.
    pub settle_fraction: f64,
    /// Bootstrap resamples for the Monte Carlo spread of the trial-mean metrics.
    pub bootstrap: usize,
}

impl Default for MetricsSpec {
    fn default() -> Self {
        Self {
            v_at: 100,
            steady_window: [150, 199],
            auc_end: 100,
            settle_fraction: 0.01,
            bootstrap: 2000,
        }
    }
}

/// One compared method (`kind` selects it).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum MethodSpec {
    /// Every broadcast accepted.
    None,
    /// The paper's experimental SOSH on the attacked agent's true state (an oracle).
    SoshOracle {
        /// Gain γ.
        gamma: f64,
        /// Curvature bound M.
        m: f64,
    },
    /// W-MSR.
    Wmsr {
        /// Values trimmed per side.
        f: usize,
        /// `standard`, `trimmed` or `distance`.
        #[serde(default = "standard")]
        variant: String,
    },
    /// Huber-weighted consensus.
    Huber {
        /// Threshold c.
        c: f64,
    },
}

fn standard() -> String {
    "standard".into()
}

impl MethodSpec {
    /// Builds the method; `key` is the config path used in errors.
    pub fn build(&self, key: &str) -> Result<Box<dyn Mitigation>, ConfigError> {
        let err = |e: sosh_mitigate::MitigationError| {
            ConfigError::new(format!("{key}.{}", e.name), e.reason)
        };
        Ok(match self {
            MethodSpec::None => Box::new(NoMitigation),
            MethodSpec::SoshOracle { gamma, m } => {
                Box::new(SoshOracle::new(*gamma, *m).map_err(err)?)
            }
            MethodSpec::Huber { c } => Box::new(Huber::new(*c).map_err(err)?),
            MethodSpec::Wmsr { f, variant } => {
                let v = match variant.as_str() {
                    "standard" => WmsrVariant::Standard,
                    "trimmed" => WmsrVariant::Trimmed,
                    "distance" => WmsrVariant::Distance,
                    other => {
                        return Err(ConfigError::new(
                            format!("{key}.variant"),
                            format!(
                                "unknown value \"{other}\", expected one of standard, trimmed, distance"
                            ),
                        ));
                    }
                };
                Box::new(Wmsr::new(*f, v).map_err(err)?)
            }
        })
    }
}

/// A validated experiment: every value checked, graph and formation built.
pub struct Experiment {
    /// The config it came from (kept for provenance in outputs).
    pub config: ExperimentConfig,
    /// Communication graph.
    pub graph: Graph,
    /// Desired formation.
    pub formation: Formation,
    /// The attack (no attacked agents when attack-free).
    pub attack: Attack,
    /// Metric definitions, with Δt.
    pub metrics: MetricSpec,
    /// Methods in table order.
    pub methods: Vec<Box<dyn Mitigation>>,
}

impl std::fmt::Debug for Experiment {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Experiment")
            .field("config", &self.config)
            .finish_non_exhaustive()
    }
}

impl ExperimentConfig {
    /// Parses TOML text.
    pub fn from_toml_str(s: &str) -> Result<ExperimentConfig, ConfigError> {
        let value: toml::Value = s
            .parse::<toml::Table>()
            .map(toml::Value::Table)
            .map_err(|e| ConfigError::new("toml", e.message().replace('\n', " ")))?;
        Self::from_value(value)
    }

    /// Deserializes an already parsed TOML value (used by sweeps that edit the value).
    pub fn from_value(value: toml::Value) -> Result<ExperimentConfig, ConfigError> {
        serde_path_to_error::deserialize(value).map_err(|e| {
            let path = e.path().to_string();
            let message = tidy_serde_message(&e.inner().to_string());
            let key =
                if message.starts_with("unknown variant") && path != "." && !path.ends_with("kind")
                {
                    format!("{path}.kind")
                } else if path == "." {
                    "config".to_string()
                } else {
                    path
                };
            ConfigError::new(key, message)
        })
    }

    /// Reads and parses a TOML file.
    pub fn load(path: &Path) -> Result<ExperimentConfig, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError::new(path.display().to_string(), e.to_string()))?;
        Self::from_toml_str(&text)
    }

    /// Checks every value and builds the [`Experiment`].
    pub fn validate(self) -> Result<Experiment, ConfigError> {
        if self.trials == 0 {
            return Err(ConfigError::new("trials", "must be >= 1, got 0"));
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(ConfigError::new(
                "dt",
                format!("must be finite and > 0, got {}", self.dt),
            ));
        }
        if !(self.divergence_bound.is_finite() && self.divergence_bound > 0.0) {
            return Err(ConfigError::new(
                "divergence_bound",
                format!("must be finite and > 0, got {}", self.divergence_bound),
            ));
        }
        let graph = self.graph.build()?;
        let formation = self.formation.build(graph.n_nodes())?;
        let InitialSpec { low, high } = self.initial;
        if !(low.is_finite() && high.is_finite() && low <= high) {
            return Err(ConfigError::new(
                "initial",
                format!("needs finite low <= high, got low = {low}, high = {high}"),
            ));
        }
        let attack = match &self.attack {
            None => Attack::none(graph.n_nodes()),
            Some(spec) => Attack::from_spec(spec, graph.n_nodes(), formation.dim())?,
        };
        let metrics = MetricSpec::from_spec(&self.metrics, self.steps, self.dt)?;
        if self.method.is_empty() {
            return Err(ConfigError::new(
                "method",
                "at least one [[method]] is required (kinds: none, sosh_oracle, wmsr, huber)",
            ));
        }
        let methods = self
            .method
            .iter()
            .enumerate()
            .map(|(i, m)| m.build(&format!("method[{i}]")))
            .collect::<Result<Vec<_>, _>>()?;
        let mut names: Vec<String> = methods.iter().map(|m| m.name()).collect();
        names.sort();
        if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
            return Err(ConfigError::new(
                "method",
                format!("method \"{}\" is listed twice", w[0]),
            ));
        }
        Ok(Experiment {
            config: self,
            graph,
            formation,
            attack,
            metrics,
            methods,
        })
    }
}

impl Experiment {
    /// Loads and validates a config file.
    pub fn load(path: &Path) -> Result<Experiment, ConfigError> {
        ExperimentConfig::load(path)?.validate()
    }

    /// Agents attacked at some step.
    pub fn attacked_agents(&self) -> &[usize] {
        self.attack.agents()
    }
}

/// serde's messages quote with backticks; configs are TOML, so use plain quotes.
fn tidy_serde_message(m: &str) -> String {
    m.replace('`', "\"").replace('\n', " ")
}

#[cfg(test)]
mod tests {
    use super::*;

    const PAPER: &str = r#"
name = "t"
seed = 1
trials = 2
steps = 10
dt = 0.05
[graph]
kind = "complete"
n = 5
[formation]
kind = "polygon"
[initial]
low = -0.5
high = 1.5
[attack]
agents = [2]
kind = "bias"
vector = [3.0, 3.0]
[metrics]
v_at = 5
steady_window = [6, 9]
auc_end = 5
[[method]]
kind = "none"
[[method]]
kind = "wmsr"
f = 1
"#;

    #[test]
    fn parses_and_validates() {
        let e = ExperimentConfig::from_toml_str(PAPER)
            .unwrap()
            .validate()
            .unwrap();
        assert_eq!(e.graph.n_nodes(), 5);
        assert_eq!(e.methods.len(), 2);
        assert_eq!(e.attacked_agents(), &[2]);
    }

    fn err_of(text: &str) -> ConfigError {
        match ExperimentConfig::from_toml_str(text).and_then(|c| c.validate()) {
            Ok(_) => panic!("expected an error"),
            Err(e) => e,
        }
    }

    #[test]
    fn unknown_graph_kind_names_key_and_choices() {
        let e = err_of(&PAPER.replace("\"complete\"", "\"ring\""));
        assert_eq!(e.key, "graph.kind");
        assert!(
            e.message.contains("cycle") && e.message.contains("ring"),
            "{e}"
        );
    }

    #[test]
    fn unknown_field_is_rejected_with_its_table() {
        let e = err_of(&PAPER.replace("trials = 2", "trials = 2\ntrails = 3"));
        assert!(e.to_string().contains("trails"), "{e}");
        let e = err_of(&PAPER.replace("f = 1", "f = 1\nfoo = 2"));
        assert!(e.key.starts_with("method"), "{e}");
    }

    #[test]
    fn bad_values_name_their_key() {
        assert_eq!(err_of(&PAPER.replace("dt = 0.05", "dt = -1.0")).key, "dt");
        assert_eq!(err_of(&PAPER.replace("f = 1", "f = 0")).key, "method[1].f");
        assert_eq!(
            err_of(&PAPER.replace("agents = [2]", "agents = [7]")).key,
            "attack.agents"
        );
        assert_eq!(
            err_of(&PAPER.replace("steady_window = [6, 9]", "steady_window = [6, 11]")).key,
            "metrics.steady_window"
        );
        let e = err_of(&PAPER.replace("f = 1", "f = 1\nvariant = \"odd\""));
        assert_eq!(e.key, "method[1].variant");
        assert!(e.message.contains("trimmed"));
    }

    #[test]
    fn messages_are_one_line() {
        let e = err_of("name = \n");
        assert!(!e.to_string().contains('\n'), "{e}");
    }
}
