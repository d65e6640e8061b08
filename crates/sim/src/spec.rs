//! The experiment config as written in TOML: serde structs and enums (every table rejects
//! unknown keys), [`ConfigError`], and the checks that each spec makes of itself when it is
//! built into a graph, a formation, a method or detection settings.
//!
//! This module is the bottom of sosh-sim: it depends on the other crates only, never on the
//! simulator's modules, so attacks, metrics and the runner can read their specs without a
//! cycle through validation (`config.rs`).

use std::sync::Arc;

pub use crate::detector_spec::DetectorSpec;
pub use crate::dynamics::{DynamicsKindSpec, DynamicsSpec};
pub use crate::network::{MissingSpec, NetworkSpec};
use serde::{Deserialize, Serialize};
use sosh_detect::{
    DetectError, FalseAlarmRates, FlagRule, Noise, Predictor, TaylorFit, Thresholds,
};
use sosh_graph::{Digraph, Formation, FormationError, Graph, GraphError};
use sosh_mitigate::{
    DetectionSetup, Hallucination, Huber, Mitigation, MitigationError, NoMitigation, SoshOracle,
    SoshPipeline, Wmsr, WmsrVariant,
};

/// A config error: the dotted key it concerns and what is wrong with it.
///
/// Its message is `key: reason`, one line of at most [`MAX_MESSAGE_CHARS`] characters (long
/// keys and values are shortened, control characters escaped), and already states the
/// cause; [`ConfigError::kind`] says which kind of error it is, and
/// [`std::error::Error::source`] gives the underlying error of the file system, TOML, or a
/// library crate when there is one (an error chain printer may stop at a `ConfigError`, as
/// the `sosh` binary does, so the cause is not printed twice).
#[derive(Debug, Clone)]
pub struct ConfigError {
    /// Dotted config path, e.g. `attack.vector` or `method[2].gamma`.
    pub key: String,
    /// What is wrong, typed.
    pub kind: ConfigErrorKind,
}

/// Largest input file sosh reads (config, sweep file, thresholds file, paper table, shard
/// manifest): larger files are refused before parsing, whose memory grows with the text.
pub const MAX_INPUT_BYTES: u64 = 16 << 20;

/// Reads a UTF-8 input file once and at most [`MAX_INPUT_BYTES`] of it: a FIFO or process
/// substitution works (one read), and `/dev/zero` fails at the limit instead of filling memory.
pub fn read_input(path: &std::path::Path) -> Result<String, ConfigError> {
    use std::io::Read as _;
    let file = std::fs::File::open(path).map_err(|e| ConfigError::read(path, e))?;
    let mut bytes = Vec::new();
    file.take(MAX_INPUT_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| ConfigError::read(path, e))?;
    if bytes.len() as u64 > MAX_INPUT_BYTES {
        return Err(ConfigError::too_large(path));
    }
    String::from_utf8(bytes).map_err(|_| {
        ConfigError::read(
            path,
            std::io::Error::new(std::io::ErrorKind::InvalidData, "not valid UTF-8 text"),
        )
    })
}

/// What is wrong with a config value.
#[derive(Debug, Clone)]
#[non_exhaustive]
pub enum ConfigErrorKind {
    /// The file could not be read (the key is its path).
    Read(Arc<std::io::Error>),
    /// TOML that does not parse or does not fit the schema, at a line and column when known.
    Syntax {
        /// 1-based line of the error.
        line: Option<usize>,
        /// 1-based column of the error.
        column: Option<usize>,
        /// What the parser says, tidied.
        message: String,
    },
    /// A value outside what is allowed; the message says what is allowed.
    Invalid(String),
    /// The graph spec does not describe a valid graph.
    Graph(GraphError),
    /// The formation spec does not describe a valid formation.
    Formation(FormationError),
    /// A mitigation parameter outside its range.
    Mitigation(MitigationError),
    /// A detection parameter (noise, predictor, thresholds) outside its range.
    Detect(DetectError),
}

impl std::fmt::Display for ConfigErrorKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ConfigErrorKind::Read(e) => write!(f, "{e}"),
            ConfigErrorKind::Syntax {
                line: Some(line),
                column: Some(column),
                message,
            } => write!(f, "line {line}, column {column}: {message}"),
            ConfigErrorKind::Syntax { message, .. } => f.write_str(message),
            ConfigErrorKind::Invalid(message) => f.write_str(message),
            ConfigErrorKind::Graph(e) => write!(f, "{e}"),
            ConfigErrorKind::Formation(e) => write!(f, "{e}"),
            ConfigErrorKind::Mitigation(e) => f.write_str(&e.reason()),
            ConfigErrorKind::Detect(e) => f.write_str(&e.reason()),
        }
    }
}

impl std::fmt::Display for ConfigError {
    /// `key: reason` on one line of at most [`MAX_MESSAGE_CHARS`] characters.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&key_and_reason(&self.key, &self.kind.to_string()))
    }
}

/// Longest error message (`key: reason`), in characters: a key or value of any length, or a
/// value with line breaks, still gives one short line.
pub const MAX_MESSAGE_CHARS: usize = 360;

/// Longest value (a word of a message: a label, a number, a quoted key) kept whole in a
/// message; a longer one keeps its first [`SHOWN_CHARS`] characters and its length.
pub const MAX_VALUE_CHARS: usize = 80;

/// Characters kept of a value longer than [`MAX_VALUE_CHARS`].
pub const SHOWN_CHARS: usize = 60;

/// Longest key kept whole in a message (dotted paths, file paths).
const MAX_KEY_CHARS: usize = 120;

/// Control characters (and the Unicode line and paragraph separators) escaped as in Rust
/// source: `\n`, `\r`, `\t`, otherwise `\u{1b}`.
fn escape_controls(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if c.is_control() || matches!(c, '\u{2028}' | '\u{2029}') => {
                out.push_str(&format!("\\u{{{:x}}}", c as u32));
            }
            c => out.push(c),
        }
    }
    out
}

/// The first `keep` characters of `s` and `…(N chars)` when `s` has more than `max`.
fn clip(s: &str, max: usize, keep: usize) -> String {
    let n = s.chars().count();
    if n <= max {
        return s.to_string();
    }
    let head: String = s.chars().take(keep).collect();
    format!("{head}…({n} chars)")
}

/// A value fit for a one-line message: control characters escaped (`\n`, `\t`,
/// `\u{1b}`), and shortened to its first [`SHOWN_CHARS`] characters and `…(N chars)` when
/// longer than [`MAX_VALUE_CHARS`] (N counts the characters as written).
pub fn shown(value: &str) -> String {
    let n = value.chars().count();
    if n <= MAX_VALUE_CHARS {
        return escape_controls(value);
    }
    let head: String = value.chars().take(SHOWN_CHARS).collect();
    format!("{}…({n} chars)", escape_controls(&head))
}

/// A number for a message: as Rust prints it when short, else in scientific notation, so
/// `1e308` is not 309 digits.
pub fn shown_number(x: f64) -> String {
    let plain = x.to_string();
    if plain.len() <= 20 {
        plain
    } else {
        format!("{x:e}")
    }
}

/// `text` on one line of at most `max` characters: control characters escaped, every word
/// longer than [`MAX_VALUE_CHARS`] shortened as by [`shown`], and the rest cut with `…`.
pub fn one_line(text: &str, max: usize) -> String {
    let escaped = escape_controls(text);
    let words: Vec<String> = escaped
        .split(' ')
        .map(|w| clip(w, MAX_VALUE_CHARS, SHOWN_CHARS))
        .collect();
    let joined = words.join(" ");
    if joined.chars().count() <= max {
        joined
    } else {
        let head: String = joined.chars().take(max.saturating_sub(1)).collect();
        format!("{head}…")
    }
}

/// `key: reason` bounded as [`ConfigError`]'s message is.
pub fn key_and_reason(key: &str, reason: &str) -> String {
    let key = clip(&escape_controls(key), MAX_KEY_CHARS, MAX_KEY_CHARS - 20);
    let budget = MAX_MESSAGE_CHARS.saturating_sub(key.chars().count() + 2);
    format!("{key}: {}", one_line(reason, budget))
}

impl std::error::Error for ConfigError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &self.kind {
            ConfigErrorKind::Read(e) => Some(e.as_ref()),
            ConfigErrorKind::Graph(e) => Some(e),
            ConfigErrorKind::Formation(e) => Some(e),
            ConfigErrorKind::Mitigation(e) => Some(e),
            ConfigErrorKind::Detect(e) => Some(e),
            ConfigErrorKind::Syntax { .. } | ConfigErrorKind::Invalid(_) => None,
        }
    }
}

/// Errors compare by key and message (the underlying I/O error has no equality).
impl PartialEq for ConfigError {
    fn eq(&self, other: &Self) -> bool {
        self.key == other.key && self.message() == other.message()
    }
}

impl ConfigError {
    /// A value of `key` outside what is allowed ([`ConfigErrorKind::Invalid`]).
    pub fn new(key: impl Into<String>, message: impl Into<String>) -> Self {
        Self::with_kind(key, ConfigErrorKind::Invalid(message.into()))
    }

    /// An error about `key` of the given kind.
    pub fn with_kind(key: impl Into<String>, kind: ConfigErrorKind) -> Self {
        Self {
            key: key.into(),
            kind,
        }
    }

    /// The file at `path` is larger than [`MAX_INPUT_BYTES`].
    pub fn too_large(path: &std::path::Path) -> Self {
        Self::new(
            path.display().to_string(),
            format!(
                "larger than {} MiB, the size limit of an input file (generate large graphs with a family such as `kind = \"ring\"` instead of listing them)",
                MAX_INPUT_BYTES >> 20
            ),
        )
    }

    /// The file at `path` could not be read.
    pub fn read(path: &std::path::Path, e: std::io::Error) -> Self {
        Self::with_kind(
            path.display().to_string(),
            ConfigErrorKind::Read(Arc::new(e)),
        )
    }

    /// A mitigation parameter error of the method at `prefix` (key `prefix.name`).
    pub fn mitigation(prefix: &str, e: MitigationError) -> Self {
        Self::with_kind(
            format!("{prefix}.{}", e.name()),
            ConfigErrorKind::Mitigation(e),
        )
    }

    /// A detection parameter error of the table at `prefix` (key `prefix.name`).
    pub fn detect(prefix: &str, e: DetectError) -> Self {
        Self::with_kind(format!("{prefix}.{}", e.name()), ConfigErrorKind::Detect(e))
    }

    /// This error inside the table at `prefix` (key `prefix.key`), e.g. a scenario's.
    pub fn within(self, prefix: &str) -> Self {
        Self {
            key: format!("{prefix}.{}", self.key),
            kind: self.kind,
        }
    }

    /// The kind of error.
    pub fn kind(&self) -> &ConfigErrorKind {
        &self.kind
    }

    /// What is wrong and what is allowed: the message without the key, on one line of at
    /// most [`MAX_MESSAGE_CHARS`] characters.
    pub fn message(&self) -> String {
        one_line(&self.kind.to_string(), MAX_MESSAGE_CHARS)
    }
}

/// `as_str` (the value as written in TOML) and `Display` for the kind enums of the config.
macro_rules! toml_names {
    ($($ty:ident { $($variant:ident => $name:literal),+ $(,)? })+) => {$(
        impl $ty {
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

fn one_usize() -> usize {
    1
}

fn trial_zero() -> Vec<usize> {
    vec![0]
}

fn default_divergence_bound() -> f64 {
    1e6
}

/// `[graph]`: the communication graph (agents `0..N`), a family selected by `kind` and its
/// parameters. The `directed_*` kinds and `k_in` are directed: an arc `[from, to]` means that
/// `to` receives from `from`, and every method runs on in-neighbours.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum GraphSpec {
    /// Complete graph `K_n`: every pair of agents linked (the paper's graph, `n = 5`).
    Complete {
        /// Number of agents.
        #[schemars(range(min = 1), extend("x-symbol" = "N"))]
        n: usize,
    },
    /// Cycle `C_n`: agent `i` linked to `i ± 1 (mod n)`.
    Cycle {
        /// Number of agents.
        #[schemars(range(min = 3), extend("x-symbol" = "N"))]
        n: usize,
    },
    /// Path `P_n`: agent `i` linked to `i + 1`.
    Path {
        /// Number of agents.
        #[schemars(range(min = 1), extend("x-symbol" = "N"))]
        n: usize,
    },
    /// Star: agent 0 (the hub) linked to every other agent.
    Star {
        /// Number of agents.
        #[schemars(range(min = 2), extend("x-symbol" = "N"))]
        n: usize,
    },
    /// `rows × cols` 4-neighbour grid; cell `(r, c)` is agent `r·cols + c`.
    Grid {
        /// Rows.
        #[schemars(range(min = 1))]
        rows: usize,
        /// Columns.
        #[schemars(range(min = 1))]
        cols: usize,
    },
    /// Ring lattice: agent `i` linked to `i ± d (mod n)` for `d = 1..=k`, so every agent has
    /// `2k` neighbours (`k = 1` is the cycle).
    Circulant {
        /// Number of agents, more than `2k`.
        #[schemars(range(min = 3), extend("x-symbol" = "N"))]
        n: usize,
        /// Neighbours on each side, with `2k < n`.
        #[schemars(range(min = 1))]
        k: usize,
    },
    /// Erdős–Rényi `G(n, p)`: each pair linked independently with probability `p`, drawn
    /// from `seed` (the same `n, p, seed` always give the same graph).
    ErdosRenyi {
        /// Number of agents.
        #[schemars(range(min = 1), extend("x-symbol" = "N"))]
        n: usize,
        /// Edge probability.
        #[schemars(range(min = 0, max = 1))]
        p: f64,
        /// Seed of the graph's random draws (independent of the experiment's `seed`).
        seed: u64,
    },
    /// Random geometric graph: `n` points uniform on the unit square `[0, 1]²`, drawn from
    /// `seed`, linked when at most `radius` apart.
    RandomGeometric {
        /// Number of agents.
        #[schemars(range(min = 1), extend("x-symbol" = "N"))]
        n: usize,
        /// Connection radius, in units of the square's side.
        #[schemars(range(min = 0))]
        radius: f64,
        /// Seed of the graph's random draws (independent of the experiment's `seed`).
        seed: u64,
    },
    /// Explicit undirected edge list.
    Edges {
        /// Number of agents.
        #[schemars(range(min = 1), extend("x-symbol" = "N"))]
        n: usize,
        /// Edges `[i, j]` between agents below `n`, in any order and orientation; no
        /// self-loop `[i, i]`, no edge twice (`[j, i]` repeats `[i, j]`).
        edges: Vec<[usize; 2]>,
    },
    /// Explicit directed arc list: `[from, to]` means that agent `to` receives from `from`.
    DirectedEdges {
        /// Number of agents.
        #[schemars(range(min = 1), extend("x-symbol" = "N"))]
        n: usize,
        /// Arcs `[from, to]` between agents below `n`, in any order; no self-loop
        /// `[i, i]`, no arc twice (`[j, i]` is another arc than `[i, j]`: list both for a
        /// two-way link).
        arcs: Vec<[usize; 2]>,
    },
    /// Complete digraph: every agent receives from every other agent (the same network as
    /// `complete`, run as a digraph).
    DirectedComplete {
        /// Number of agents.
        #[schemars(range(min = 1), extend("x-symbol" = "N"))]
        n: usize,
    },
    /// Directed ring: agent `i` receives from `i − 1 (mod n)` only.
    DirectedRing {
        /// Number of agents.
        #[schemars(range(min = 2), extend("x-symbol" = "N"))]
        n: usize,
    },
    /// Directed path: agent `i` receives from `i − 1`; agent 0 receives from nobody (the
    /// leader every other agent follows, indirectly).
    DirectedPath {
        /// Number of agents.
        #[schemars(range(min = 1), extend("x-symbol" = "N"))]
        n: usize,
    },
    /// Directed circulant: agent `i` receives from its `k` predecessors `i − 1, …, i − k
    /// (mod n)` (`k = 1` is the directed ring, `k = n − 1` the complete digraph).
    DirectedCirculant {
        /// Number of agents, more than `k`.
        #[schemars(range(min = 2), extend("x-symbol" = "N"))]
        n: usize,
        /// Predecessors each agent receives from, with `1 ≤ k < n`.
        #[schemars(range(min = 1))]
        k: usize,
    },
    /// Directed Erdős–Rényi `D(n, p)`: each ordered pair is an arc independently with
    /// probability `p`, drawn from `seed` (so links are one-way as often as not).
    DirectedErdosRenyi {
        /// Number of agents.
        #[schemars(range(min = 1), extend("x-symbol" = "N"))]
        n: usize,
        /// Arc probability.
        #[schemars(range(min = 0, max = 1))]
        p: f64,
        /// Seed of the digraph's random draws (independent of the experiment's `seed`).
        seed: u64,
    },
    /// Random k-in digraph: every agent receives from `k` distinct other agents drawn
    /// uniformly from `seed` (every in-degree is `k`, out-degrees vary).
    KIn {
        /// Number of agents, more than `k`.
        #[schemars(range(min = 1), extend("x-symbol" = "N"))]
        n: usize,
        /// In-degree of every agent, with `k < n`.
        k: usize,
        /// Seed of the digraph's random draws (independent of the experiment's `seed`).
        seed: u64,
    },
}

impl GraphSpec {
    /// Builds the graph. For a directed kind this is the digraph's underlying undirected
    /// graph (an edge wherever an arc goes either way), whose neighbour slots the simulator
    /// uses; [`GraphSpec::build_directed`] gives the arcs.
    pub fn build(&self) -> Result<Graph, ConfigError> {
        Ok(self.build_network()?.0)
    }

    /// The digraph of a directed kind (`None` for an undirected one).
    pub fn build_directed(&self) -> Result<Option<Digraph>, ConfigError> {
        Ok(self.build_network()?.1)
    }

    /// The `kind` as written in TOML, e.g. `directed_ring`.
    pub fn kind_name(&self) -> &'static str {
        match self {
            GraphSpec::Complete { .. } => "complete",
            GraphSpec::Cycle { .. } => "cycle",
            GraphSpec::Path { .. } => "path",
            GraphSpec::Star { .. } => "star",
            GraphSpec::Grid { .. } => "grid",
            GraphSpec::Circulant { .. } => "circulant",
            GraphSpec::ErdosRenyi { .. } => "erdos_renyi",
            GraphSpec::RandomGeometric { .. } => "random_geometric",
            GraphSpec::Edges { .. } => "edges",
            GraphSpec::DirectedEdges { .. } => "directed_edges",
            GraphSpec::DirectedComplete { .. } => "directed_complete",
            GraphSpec::DirectedRing { .. } => "directed_ring",
            GraphSpec::DirectedPath { .. } => "directed_path",
            GraphSpec::DirectedCirculant { .. } => "directed_circulant",
            GraphSpec::DirectedErdosRenyi { .. } => "directed_erdos_renyi",
            GraphSpec::KIn { .. } => "k_in",
        }
    }

    /// Whether the kind is directed (`directed_*` or `k_in`).
    pub fn is_directed(&self) -> bool {
        matches!(
            self,
            GraphSpec::DirectedEdges { .. }
                | GraphSpec::DirectedComplete { .. }
                | GraphSpec::DirectedRing { .. }
                | GraphSpec::DirectedPath { .. }
                | GraphSpec::DirectedCirculant { .. }
                | GraphSpec::DirectedErdosRenyi { .. }
                | GraphSpec::KIn { .. }
        )
    }

    /// The graph the simulator's slots use and, for a directed kind, the digraph.
    pub fn build_network(&self) -> Result<(Graph, Option<Digraph>), ConfigError> {
        // A parameter out of its domain names its own key (`graph.k` of a circulant).
        let wrap = |e: GraphError| {
            let key = match &e {
                GraphError::InvalidParameter { name, .. } => format!("graph.{name}"),
                _ => "graph".to_string(),
            };
            ConfigError::with_kind(key, ConfigErrorKind::Graph(e))
        };
        let d = match self {
            GraphSpec::DirectedEdges { n, arcs } => {
                check_arcs(*n, arcs)?;
                let list: Vec<(usize, usize)> = arcs.iter().map(|a| (a[0], a[1])).collect();
                Digraph::from_arcs(*n, &list)
            }
            GraphSpec::DirectedComplete { n } => Digraph::complete(*n),
            GraphSpec::DirectedRing { n } => Digraph::ring(*n),
            GraphSpec::DirectedPath { n } => Digraph::path(*n),
            GraphSpec::DirectedCirculant { n, k } => Digraph::circulant(*n, *k),
            GraphSpec::DirectedErdosRenyi { n, p, seed } => Digraph::erdos_renyi(*n, *p, *seed),
            GraphSpec::KIn { n, k, seed } => Digraph::random_k_in(*n, *k, *seed),
            _ => {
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
                        let list: Vec<(usize, usize)> =
                            edges.iter().map(|e| (e[0], e[1])).collect();
                        Graph::from_edges(*n, &list)
                    }
                    _ => unreachable!("directed kinds are built above"),
                };
                return Ok((g.map_err(wrap)?, None));
            }
        };
        let d = d.map_err(wrap)?;
        let g = underlying_graph(&d).map_err(wrap)?;
        Ok((g, Some(d)))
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
            GraphSpec::DirectedEdges { n, .. } => format!("arcs{n}"),
            GraphSpec::DirectedComplete { n } => format!("dcomplete{n}"),
            GraphSpec::DirectedRing { n } => format!("dring{n}"),
            GraphSpec::DirectedPath { n } => format!("dpath{n}"),
            GraphSpec::DirectedCirculant { n, k } => format!("dcirculant{n}k{k}"),
            GraphSpec::DirectedErdosRenyi { n, p, seed } => format!("der{n}p{p}s{seed}"),
            GraphSpec::KIn { n, k, seed } => format!("kin{n}k{k}s{seed}"),
        }
    }
}

/// Checks `graph.arcs` of a `directed_edges` graph: every agent below `n`, no self-loop, no
/// arc listed twice; the error names the arc's index.
fn check_arcs(n: usize, arcs: &[[usize; 2]]) -> Result<(), ConfigError> {
    let mut seen = std::collections::HashSet::with_capacity(arcs.len());
    for (at, &[from, to]) in arcs.iter().enumerate() {
        let key = format!("graph.arcs[{at}]");
        if let Some(bad) = [from, to].into_iter().find(|&v| v >= n) {
            return Err(ConfigError::new(
                key,
                format!(
                    "agent {bad} out of range (allowed 0..={})",
                    n.saturating_sub(1)
                ),
            ));
        }
        if from == to {
            return Err(ConfigError::new(
                key,
                format!("[{from}, {to}] is a self-loop (an arc joins two different agents)"),
            ));
        }
        if !seen.insert((from, to)) {
            return Err(ConfigError::new(
                key,
                format!("arc [{from}, {to}] is listed twice"),
            ));
        }
    }
    Ok(())
}

/// The underlying undirected graph of `d`: an edge `{i, j}` wherever `i → j` or `j → i` is
/// an arc.
pub(crate) fn underlying_graph(d: &Digraph) -> Result<Graph, GraphError> {
    let mut edges: Vec<(usize, usize)> = d
        .arcs()
        .iter()
        .map(|&(a, b)| (a.min(b), a.max(b)))
        .collect();
    edges.sort_unstable();
    edges.dedup();
    Graph::from_edges(d.n_nodes(), &edges)
}

/// `[formation]`: the desired formation, positions `p_i` (one per agent of the graph) whose
/// differences are the desired displacements `d_ij = p_i − p_j`; `kind` selects the shape.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum FormationSpec {
    /// Regular polygon in the plane (state dimension 2), `p_i = radius · (cos 2πi/N,
    /// sin 2πi/N)`: agent 0 at angle 0, the centroid at the origin (the paper's pentagon).
    Polygon {
        /// Circumradius.
        #[serde(default = "one")]
        #[schemars(extend("x-unit" = "state units"))]
        radius: f64,
    },
    /// Agents evenly spaced on the first axis, `p_i = (i·spacing, 0, …, 0)`.
    Line {
        /// Distance between neighbouring positions.
        #[serde(default = "one")]
        #[schemars(extend("x-unit" = "state units"))]
        spacing: f64,
        /// State dimension.
        #[serde(default = "two")]
        #[schemars(range(min = 1), extend("x-symbol" = "n"))]
        dim: usize,
    },
    /// Rectangular lattice in the plane (state dimension 2): agent `r·cols + c` at
    /// `(c·spacing, r·spacing)`, matching the numbering of `kind = "grid"` graphs;
    /// `rows · cols` must equal the number of agents.
    Grid {
        /// Rows.
        #[schemars(range(min = 1))]
        rows: usize,
        /// Columns.
        #[schemars(range(min = 1))]
        cols: usize,
        /// Distance between neighbouring positions.
        #[serde(default = "one")]
        #[schemars(extend("x-unit" = "state units"))]
        spacing: f64,
    },
    /// Explicit positions, one row per agent; the state dimension is the length of the rows
    /// (at least 1, the same for every row).
    Positions {
        /// Positions `p_i`, one row per agent of the graph.
        #[schemars(
            length(min = 1),
            inner(length(min = 1)),
            extend("x-symbol" = "p_i", "x-unit" = "state units")
        )]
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
        .map_err(|e| ConfigError::with_kind("formation", ConfigErrorKind::Formation(e)))?;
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

/// `[initial]`: initial states, either `x_i[0] ~ U([low, high]^n)` drawn per trial or given
/// explicitly (`states`, one row per agent, the same in every trial): `low` and `high`
/// together, or `states` alone.
#[derive(Debug, Clone, PartialEq, Default, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(extend("oneOf" = [{ "required": ["low", "high"] }, { "required": ["states"] }]))]
pub struct InitialSpec {
    /// Lower corner of the box, the same for every coordinate (at most `high`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(extend("x-unit" = "state units"))]
    pub low: Option<f64>,
    /// Upper corner of the box, the same for every coordinate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(extend("x-unit" = "state units"))]
    pub high: Option<f64>,
    /// Explicit initial states `x_i[0]`, one row per agent, each with as many coordinates
    /// as the formation's dimension.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(extend("x-symbol" = "x_i[0]", "x-unit" = "state units"))]
    pub states: Option<Vec<Vec<f64>>>,
}

impl InitialSpec {
    /// States drawn uniformly from the box `[low, high]^n` in every trial.
    pub fn uniform(low: f64, high: f64) -> InitialSpec {
        InitialSpec {
            low: Some(low),
            high: Some(high),
            states: None,
        }
    }

    /// The same explicit states `x_i[0]` (one row per agent) in every trial.
    pub fn states(states: Vec<Vec<f64>>) -> InitialSpec {
        InitialSpec {
            low: None,
            high: None,
            states: Some(states),
        }
    }

    /// Checks the spec against the formation's shape and builds it.
    pub(crate) fn build(&self, n_agents: usize, dim: usize) -> Result<InitialStates, ConfigError> {
        match (self.low, self.high, &self.states) {
            (Some(low), Some(high), None) => {
                if !(low.is_finite() && high.is_finite() && low <= high) {
                    return Err(ConfigError::new(
                        "initial",
                        format!(
                            "needs finite low <= high, got low = {}, high = {}",
                            shown_number(low),
                            shown_number(high)
                        ),
                    ));
                }
                Ok(InitialStates::Uniform { low, high })
            }
            (None, None, Some(rows)) => {
                if rows.len() != n_agents {
                    return Err(ConfigError::new(
                        "initial.states",
                        format!("needs one row per agent ({n_agents}), got {}", rows.len()),
                    ));
                }
                let mut flat = Vec::with_capacity(n_agents * dim);
                for (i, row) in rows.iter().enumerate() {
                    if row.len() != dim {
                        return Err(ConfigError::new(
                            format!("initial.states[{i}]"),
                            format!(
                                "needs {dim} coordinates (the formation's dimension), got {}",
                                row.len()
                            ),
                        ));
                    }
                    if let Some(v) = row.iter().find(|v| !v.is_finite()) {
                        return Err(ConfigError::new(
                            format!("initial.states[{i}]"),
                            format!("must be finite, got {}", shown_number(*v)),
                        ));
                    }
                    flat.extend_from_slice(row);
                }
                Ok(InitialStates::Explicit(flat))
            }
            _ => Err(ConfigError::new(
                "initial",
                "needs either low and high (uniform per trial) or states (explicit), not both",
            )),
        }
    }
}

/// Validated initial states of an [`Experiment`](crate::Experiment).
#[derive(Debug, Clone, PartialEq)]
pub enum InitialStates {
    /// `x_i[0] ~ U([low, high]^n)`, drawn from each trial's stream.
    Uniform {
        /// Lower corner.
        low: f64,
        /// Upper corner.
        high: f64,
    },
    /// The same states in every trial, agent-major (`x_i[c]` at `i·dim + c`).
    Explicit(Vec<f64>),
}

/// `[attack]`: which agents' broadcasts are spoofed, how, and when (their true states
/// evolve nominally). Which other keys `kind` needs: `vector` for `bias`, `ramp` and
/// `two_faced`, `scale` for `noise`, `window` for `replay`, none for `frozen`; a key the
/// kind does not use is an error.
#[derive(Debug, Clone, PartialEq, Default, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(extend("allOf" = [
    {
        "if": { "properties": { "kind": { "enum": ["bias", "ramp", "two_faced"] } } },
        "then": { "required": ["vector"] }
    },
    { "if": { "properties": { "kind": { "const": "noise" } } }, "then": { "required": ["scale"] } },
    { "if": { "properties": { "kind": { "const": "replay" } } }, "then": { "required": ["window"] } },
    { "if": { "properties": { "kind": { "const": "stealthy" } } }, "then": { "required": ["rho", "vector"] } },
    { "if": { "properties": { "kind": { "const": "coordinated" } } }, "then": { "required": ["path"] } },
    { "if": { "properties": { "kind": { "const": "dos" } } }, "then": { "properties": { "start": { "minimum": 1 } } } }
]))]
pub struct AttackSpec {
    /// Attacked (spoofed) agents, 0-based, each below the number of agents and listed once;
    /// required (non-empty) unless `[attack.random]` draws them per trial, and empty then.
    #[serde(default)]
    #[schemars(extend("uniqueItems" = true))]
    pub agents: Vec<usize>,
    /// Attacked set drawn per trial from the trial's stream instead of `agents`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub random: Option<RandomAttackSpec>,
    /// What the attacked agents broadcast.
    pub kind: AttackKindSpec,
    /// The bias `b` added to the broadcast (`bias`; `two_faced`: `+b` to receivers of even
    /// index, `−b` to odd ones) or its increment per step (`ramp`): one entry per coordinate
    /// of the formation's dimension.
    #[serde(default)]
    #[schemars(extend("x-unit" = "state units (ramp: per step)"))]
    pub vector: Option<Vec<f64>>,
    /// Standard deviation per coordinate of the Gaussian noise added to the broadcast
    /// (`noise`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(extend("exclusiveMinimum" = 0, "x-unit" = "state units"))]
    pub scale: Option<f64>,
    /// Steps `[from, to]` of the agent's own honest broadcasts replayed in a loop (`replay`),
    /// with `from <= to < start`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(extend("x-unit" = "steps"))]
    pub window: Option<[usize; 2]>,
    /// Fraction `ρ > 0` of the receiver's threshold the residual is kept at (`stealthy`;
    /// `ρ < 1` is never flagged by the κσ test it was built against).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(extend("exclusiveMinimum" = 0, "x-symbol" = "ρ"))]
    pub rho: Option<f64>,
    /// The κ a `stealthy` attacker who knows only the calibration statistics assumes;
    /// absent, it knows each exact `δ`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(range(min = 0), extend("x-symbol" = "κ̂"))]
    pub assumed_kappa: Option<f64>,
    /// Waypoints `[steps after start, offset...]` of a `coordinated` attack's shared offset,
    /// steps strictly increasing from 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub path: Option<Vec<Vec<f64>>>,
    /// The receivers whose links a `dos` attack silences (absent: all of them).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub receivers: Option<Vec<usize>>,
    /// First attacked step, below `steps` (`frozen` holds the honest broadcast of the step
    /// before).
    #[serde(default)]
    #[schemars(extend("x-unit" = "step"))]
    pub start: usize,
    /// Last attacked step (inclusive, at least `start`); absent means to the end.
    #[serde(default)]
    #[schemars(extend("x-unit" = "step"))]
    pub end: Option<usize>,
}

/// `[attack.random]`: an attacked set drawn per trial, `model = "total"` (`count` agents) or
/// `"local"` (no agent with more than `count` attacked neighbours).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RandomAttackSpec {
    /// How the attackers are drawn.
    pub model: RandomModelSpec,
    /// The attacker bound: attacked agents (`total`) or attacked neighbours per agent
    /// (`local`), below the number of agents.
    #[schemars(range(min = 1), extend("x-symbol" = "F"))]
    pub count: usize,
}

/// `kind` of an `[attack]`.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum AttackKindSpec {
    /// A constant offset: `y_a = x_a + b` (the paper's attack, `b = [3, 3]`).
    #[default]
    Bias,
    /// An offset growing by `b` every step: `y_a[k] = x_a[k] + (k − start + 1)·b`.
    Ramp,
    /// Gaussian noise of standard deviation `scale` per coordinate added to the broadcast.
    Noise,
    /// The agent's own honest broadcasts of steps `window = [from, to]` replayed in a loop.
    Replay,
    /// The last honest broadcast before `start`, held.
    Frozen,
    /// `+b` to receivers of even index, `−b` to odd ones.
    TwoFaced,
    /// Knows each receiver's nominal predictor and threshold: sends `x̂_j + ρδ_ij·u` to
    /// receiver `i` (`u = vector/‖vector‖`), the farthest point along `u` whose residual is
    /// `ρδ_ij`; with `assumed_kappa`, `δ̂ = max(r̄ + κ̂σ, floor)` from the calibration
    /// statistics instead of the exact `δ`. Needs `[detection]`.
    Stealthy,
    /// A consistent lie shared by every attacked agent: the offset `c[k]` interpolated
    /// linearly between the waypoints of `path` (`[step after start, offset...]`, held after
    /// the last) added to each broadcast, so the attackers stay in formation with each other.
    Coordinated,
    /// Denial of service: the attacked agents' messages are dropped (to every receiver, or to
    /// `receivers` only) from `start` to `end`; receivers follow `network.missing`.
    Dos,
}

impl AttackSpec {
    /// A constant offset `vector` added to the broadcasts of `agents` from step 0 on.
    pub fn bias(agents: Vec<usize>, vector: Vec<f64>) -> AttackSpec {
        AttackSpec {
            agents,
            kind: AttackKindSpec::Bias,
            vector: Some(vector),
            ..AttackSpec::default()
        }
    }
}

/// `model` of `[attack.random]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum RandomModelSpec {
    /// F-total: `count` attackers drawn uniformly among all agents.
    Total,
    /// F-local: a maximal random set of attackers in which no agent has more than `count`
    /// attacked neighbours.
    Local,
}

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
    pub(crate) fn build(&self, key: &str) -> Result<Noise, ConfigError> {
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
    fn is_none(&self) -> bool {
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

fn three() -> f64 {
    3.0
}
fn inline() -> String {
    "inline".into()
}
fn two_hundred() -> usize {
    200
}
fn tiny() -> f64 {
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

    fn flag_rule(&self) -> Result<FlagRule, ConfigError> {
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

/// `[metrics]`: metric definitions (paper, Simulation Setup: Trials & Metrics), all on the
/// formation error `V[k]`; every step named is at most `steps`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct MetricsSpec {
    /// Step of the transient error `V_100 = V[v_at]`; absent, `steps / 2` (the paper's 100
    /// of 200).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schemars(extend("x-symbol" = "V_100", "x-unit" = "step", "x-default" = "steps / 2"))]
    pub v_at: Option<usize>,
    /// Inclusive step window `[start, end]` (`start <= end`) averaged for the steady-state
    /// error `V_∞`; absent, the last quarter of the run, `[steps − max(steps / 4, 1),
    /// steps − 1]` (the paper's `[150, 199]` of 200).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schemars(extend(
        "x-symbol" = "V_∞",
        "x-unit" = "steps",
        "x-default" = "the last quarter of the run"
    ))]
    pub steady_window: Option<[usize; 2]>,
    /// Last step of the transient area `AUC = Σ_{k=0}^{auc_end} V[k] Δt`; absent, `steps / 2`
    /// (the paper's 100 of 200).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schemars(extend("x-symbol" = "AUC_{0–100}", "x-unit" = "step", "x-default" = "steps / 2"))]
    pub auc_end: Option<usize>,
    /// Settling fraction of `T_1% = min{k : V[k] <= settle_fraction · V[0]}`.
    #[schemars(extend("exclusiveMinimum" = 0, "exclusiveMaximum" = 1, "x-symbol" = "T_1%"))]
    pub settle_fraction: f64,
    /// Bootstrap resamples for the Monte Carlo spread of the trial-mean metrics.
    #[schemars(range(min = 2), extend("x-unit" = "resamples"))]
    pub bootstrap: usize,
    /// Fewest surviving (not diverged) trials a method's metrics are reported from without
    /// a mark, at most `trials`; absent means all trials.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schemars(range(min = 1), extend("x-default" = "trials", "x-unit" = "trials"))]
    pub min_survivors: Option<usize>,
}

impl Default for MetricsSpec {
    fn default() -> Self {
        Self {
            v_at: None,
            steady_window: None,
            auc_end: None,
            settle_fraction: 0.01,
            bootstrap: 2000,
            min_survivors: None,
        }
    }
}

impl MetricsSpec {
    /// The metric steps of a run of `steps` updates: the configured ones, and where absent
    /// the defaults that follow `steps` (the paper's 100, `[150, 199]` and 100 at 200 steps).
    pub fn resolved(&self, steps: usize) -> MetricsSpec {
        MetricsSpec {
            v_at: Some(self.v_at.unwrap_or(steps / 2)),
            steady_window: Some(self.steady_window.unwrap_or([
                steps.saturating_sub((steps / 4).max(1)),
                steps.saturating_sub(1),
            ])),
            auc_end: Some(self.auc_end.unwrap_or(steps / 2)),
            ..self.clone()
        }
    }

    /// The paper's metric steps for its 200-step runs, written out.
    pub fn paper() -> MetricsSpec {
        MetricsSpec::default().resolved(200)
    }
}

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
    /// with [`crate::ExperimentBuilder::custom_method`]; a config file can name one (e.g. the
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
                let taylor = |order: usize| {
                    TaylorFit::new(order, window.unwrap_or(order + 1))
                        .map(|fit| Hallucination::Taylor {
                            fit,
                            horizon: *horizon,
                        })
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
                let h = match hallucination {
                    HallucinationSpec::Taylor2 | HallucinationSpec::Taylor1 => {
                        only("gamma", gamma.is_some(), "oracle")?;
                        only("m", m.is_some(), "oracle")?;
                        taylor(if *hallucination == HallucinationSpec::Taylor2 {
                            2
                        } else {
                            1
                        })?
                    }
                    HallucinationSpec::Nominal | HallucinationSpec::Oracle => {
                        only("window", window.is_some(), "taylor1\" or \"taylor2")?;
                        only("horizon", horizon.is_some(), "taylor1\" or \"taylor2")?;
                        if *hallucination == HallucinationSpec::Nominal {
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
                };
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
