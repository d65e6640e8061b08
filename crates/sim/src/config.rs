//! Experiment configs: TOML read into the spec types, validated once into an
//! [`Experiment`], with the resource estimate checked first and calibration as its own step.
//!
//! Every table rejects unknown keys. Errors are one line naming the config key, e.g.
//! `graph.kind: unknown variant "ring", expected one of complete, cycle, ...`.
//!
//! The spec types live in `spec.rs` and [`Experiment`] in `experiment.rs`; both are
//! re-exported here, so `sosh_sim::config::GraphSpec` is the public path.

use std::path::Path;

use std::sync::Arc;

use sosh_detect::{FlagRule, Thresholds};
use sosh_graph::{Digraph, Formation, Graph};
use sosh_mitigate::{DetectionSetup, Mitigation};

use crate::attack::Attack;
pub use crate::experiment::Experiment;
use crate::metrics::MetricSpec;
pub use crate::spec::*;

/// Limits on the estimated size of a run, checked before anything is built or allocated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Estimated peak memory, bytes.
    pub memory_bytes: f64,
    /// Estimated work, in agent- and link-updates (one trial step costs `N + 2|E|` per
    /// coordinate), bootstrap curve points and graph-construction pairs.
    pub work: f64,
}

impl Default for Limits {
    /// Sized for a laptop: 4 GB of memory and 1e11 updates (tens of minutes).
    fn default() -> Self {
        Self {
            memory_bytes: 4e9,
            work: 1e11,
        }
    }
}

static LIMITS: std::sync::RwLock<Option<Limits>> = std::sync::RwLock::new(None);

impl Limits {
    /// The limits [`ExperimentConfig::validate`] applies in this process.
    pub fn current() -> Limits {
        LIMITS
            .read()
            .map(|l| l.unwrap_or_default())
            .unwrap_or_default()
    }

    /// Sets the limits of this process (a command line's `--max-memory-gb`, `--max-work`).
    pub fn set_current(limits: Limits) {
        if let Ok(mut l) = LIMITS.write() {
            *l = Some(limits);
        }
    }
}

/// Bytes of a run, term by term: what [`ExperimentConfig::estimate`] checks against the
/// memory limit. Each term sums the buffers the engine allocates for it, from the config's
/// sizes alone; `crates/sim/tests/memory_estimate.rs` runs workloads in fresh processes and
/// compares the sum with their measured peak (`VmHWM`). The program itself (code, thread
/// stacks, allocator arenas: a few MB) and the writers of a command's output folder are not
/// counted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MemoryTerms {
    /// The validated experiment: the graph's CSR, the formation, detection thresholds and
    /// the config's lists.
    pub experiment: f64,
    /// The experiments of the detection scenarios and κ-sweep runs, each like `experiment`.
    pub derived: f64,
    /// What the run keeps for its summaries and tables: curves, trial records, bootstrap.
    pub outcomes: f64,
    /// One running trial of the method that needs most: its states, index arrays, per-link
    /// buffers and noise draws.
    pub trial: f64,
    /// Trials running at once: (method, trial) jobs, at most the threads assumed.
    pub trials_at_once: f64,
    /// One trial split across a team of threads (fewer jobs than threads on a graph of at
    /// least 20 000 agents; 0 when that cannot happen).
    pub team_trial: f64,
    /// Inline calibration, which runs before the run: its experiment copy, calibrators,
    /// kept residuals and monitoring trials.
    pub calibration: f64,
    /// Recorded trajectories, after the run, and the trial recording them.
    pub trajectories: f64,
}

impl MemoryTerms {
    /// The running phase: the trials at once, or one trial on a team.
    pub fn running(&self) -> f64 {
        (self.trials_at_once * self.trial).max(self.team_trial)
    }

    /// The peak: the experiments and outcomes, held throughout, plus the largest of the
    /// phases that follow each other (calibration, the run, the recording of trajectories).
    pub fn total(&self) -> f64 {
        self.experiment
            + self.derived
            + self.outcomes
            + self.running().max(self.calibration).max(self.trajectories)
    }
}

/// Estimated peak memory and work of a run, with the config key that dominates each.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    /// Bytes.
    pub memory_bytes: f64,
    /// The key whose value drives the memory estimate, and that value.
    pub memory_key: (String, String),
    /// Updates (see [`Limits::work`]).
    pub work: f64,
    /// The key whose value drives the work estimate, and that value.
    pub work_key: (String, String),
}

/// Trials the estimate assumes to be running at once, whatever the machine's thread count:
/// each holds its per-agent and per-link buffers (inline calibration as many per-trial
/// calibrators). Fixed, so that a config is accepted or refused alike on 1 or 64 threads;
/// it is the worst case of machines of up to 16 threads (on more, the per-trial share of the
/// peak, small next to the curves except on large graphs, can exceed its estimate).
pub const ESTIMATE_THREADS: usize = 16;

/// No estimate above this many bytes is accepted, whatever the limits: 2^47 bytes (128 TiB),
/// the user address space of x86-64. Every size that passes thus fits one allocation, and a
/// product of sizes fits a `usize`.
pub const MAX_ADDRESSABLE_BYTES: f64 = (1u64 << 47) as f64;

/// Most entries of a list that does not grow with the graph: `[[method]]`,
/// `[[detection.scenario]]`, `detection.kappa_sweep` and `trajectories.trials` (each entry
/// is a table column, a run or a recording).
pub const MAX_LIST_ENTRIES: usize = 10_000;

/// Bytes of a validated experiment besides its graph and lists (about 3.5 kB for the paper's
/// pentagon), with margin: every scenario and κ-sweep run validates its own.
const EXPERIMENT_BYTES: f64 = 8192.0;
/// Bytes per `[[method]]`: its spec, built rule and name, per experiment that holds it.
const METHOD_BYTES: f64 = 1024.0;
/// Bytes per directed link of detection thresholds ([`sosh_detect::LinkStats`]: agent,
/// neighbour, count, mean, std).
const THRESHOLD_LINK_BYTES: f64 = 40.0;
/// Bytes per agent of detection thresholds ([`sosh_detect::Stats`]).
const THRESHOLD_AGENT_BYTES: f64 = 24.0;
/// Bytes per recorded `V[k]` of a (method, trial): the curve, its copies in the summary
/// and its row of `curves.parquet`.
const CURVE_BYTES: f64 = 48.0;
/// Bytes of a trial's outcome besides its curve (the record, its attacked set, flags and
/// detections of a few entries).
const OUTCOME_BYTES: f64 = 256.0;
/// Bytes per directed link of a per-agent calibrator ([`sosh_detect::Calibrator`]): its copy
/// of the neighbour index (8) and the running statistics (24).
const CALIBRATOR_LINK_BYTES: f64 = 32.0;
/// Bytes per agent of a calibrator: its CSR offset (8) and the agent's running statistics.
const CALIBRATOR_AGENT_BYTES: f64 = 32.0;
/// Residuals inline calibration keeps at most (beyond, it streams), 8 bytes each.
const CALIBRATION_STORE: f64 = (1u64 << 22) as f64;
/// Bytes per agent of a per-agent rule of the trial loop through the rules (the boxed rule
/// and its small buffers).
const RULE_AGENT_BYTES: f64 = 96.0;

/// A factor of an estimate: its size and the config key (with its value as shown) it comes
/// from.
#[derive(Debug, Clone)]
struct Factor {
    size: f64,
    key: &'static str,
    value: String,
}

impl Factor {
    fn new(key: &'static str, value: String, size: f64) -> Factor {
        Factor { size, key, value }
    }

    fn scalar(key: &'static str, v: usize) -> Factor {
        Factor::new(key, v.to_string(), v as f64)
    }

    fn list(key: &'static str, len: usize) -> Factor {
        Factor::new(key, format!("a list of {len} entries"), len as f64)
    }

    /// The same key and value, compared by `size`.
    fn sized(&self, size: f64) -> Factor {
        Factor {
            size,
            ..self.clone()
        }
    }
}

/// The largest factor, the first of equals.
fn largest<const N: usize>(factors: [Factor; N]) -> Factor {
    factors
        .into_iter()
        .reduce(|a, b| if b.size > a.size { b } else { a })
        .expect("at least one factor")
}

/// The sum of `terms` (amount, driving factor) and the factor of the largest, the first of
/// equals.
fn total<const N: usize>(terms: [(f64, Factor); N]) -> (f64, Factor) {
    let sum = terms.iter().map(|t| t.0).sum();
    let top = terms
        .into_iter()
        .reduce(|a, b| if b.0 > a.0 { b } else { a })
        .expect("at least one term");
    (sum, top.1)
}

impl GraphSpec {
    /// Nodes, an upper bound on edges and the pairs looked at while building, computed
    /// without building (in `f64`, so no size can overflow), and the key that sizes them.
    fn size(&self) -> (f64, f64, f64, Factor) {
        let pairs = |n: usize| n as f64 * (n as f64 - 1.0) / 2.0;
        let key_n = |n: &usize| Factor::scalar("graph.n", *n);
        match self {
            GraphSpec::Complete { n } => (*n as f64, pairs(*n), pairs(*n), key_n(n)),
            GraphSpec::Cycle { n } | GraphSpec::Path { n } | GraphSpec::Star { n } => {
                (*n as f64, *n as f64, *n as f64, key_n(n))
            }
            GraphSpec::Grid { rows, cols } => {
                let n = *rows as f64 * *cols as f64;
                let key = if rows >= cols {
                    Factor::scalar("graph.rows", *rows)
                } else {
                    Factor::scalar("graph.cols", *cols)
                };
                (n, 2.0 * n, 2.0 * n, key)
            }
            GraphSpec::Circulant { n, k } => {
                let e = *n as f64 * *k as f64;
                // A valid k is below n/2, so a k that large is what is wrong.
                let key = if *k >= n.div_ceil(2) {
                    Factor::scalar("graph.k", *k)
                } else {
                    key_n(n)
                };
                (*n as f64, e, e, key)
            }
            GraphSpec::ErdosRenyi { n, p, .. } => {
                let pp = if p.is_finite() {
                    p.clamp(0.0, 1.0)
                } else {
                    1.0
                };
                (*n as f64, pp * pairs(*n), pairs(*n), key_n(n))
            }
            GraphSpec::RandomGeometric { n, radius, .. } => {
                // A pair is linked with probability at most the disc's area π r² (less near
                // the border); the construction is bucketed, so it costs about that too.
                let share = if radius.is_finite() {
                    (std::f64::consts::PI * radius * radius).min(1.0)
                } else {
                    1.0
                };
                let e = share * pairs(*n);
                (*n as f64, e, *n as f64 + e, key_n(n))
            }
            GraphSpec::Edges { n, edges } => {
                let key = if edges.len() > *n {
                    Factor::list("graph.edges", edges.len())
                } else {
                    key_n(n)
                };
                (*n as f64, edges.len() as f64, edges.len() as f64, key)
            }
            // Directed kinds: the edges of the underlying graph (at most one per arc and
            // pair), and every arc looked at while building.
            GraphSpec::DirectedEdges { n, arcs } => {
                let key = if arcs.len() > *n {
                    Factor::list("graph.arcs", arcs.len())
                } else {
                    key_n(n)
                };
                let e = (arcs.len() as f64).min(pairs(*n));
                (*n as f64, e, arcs.len() as f64, key)
            }
            GraphSpec::DirectedComplete { n } => (*n as f64, pairs(*n), 2.0 * pairs(*n), key_n(n)),
            GraphSpec::DirectedRing { n } | GraphSpec::DirectedPath { n } => {
                (*n as f64, *n as f64, *n as f64, key_n(n))
            }
            GraphSpec::DirectedCirculant { n, k } => {
                let arcs = *n as f64 * *k as f64;
                let key = if k >= n {
                    Factor::scalar("graph.k", *k)
                } else {
                    key_n(n)
                };
                (*n as f64, arcs.min(pairs(*n)), arcs, key)
            }
            GraphSpec::DirectedErdosRenyi { n, p, .. } => {
                let pp = if p.is_finite() {
                    p.clamp(0.0, 1.0)
                } else {
                    1.0
                };
                let e = (2.0 * pp * pairs(*n)).min(pairs(*n));
                (*n as f64, e, 2.0 * pairs(*n), key_n(n))
            }
            GraphSpec::KIn { n, k, .. } => {
                let arcs = *n as f64 * *k as f64;
                let key = if k >= n {
                    Factor::scalar("graph.k", *k)
                } else {
                    key_n(n)
                };
                (
                    *n as f64,
                    arcs.min(pairs(*n)),
                    arcs * (*k as f64).max(1.0),
                    key,
                )
            }
        }
    }
}

impl FormationSpec {
    /// State dimension without building, and its key.
    fn dim(&self) -> (f64, Factor) {
        match self {
            FormationSpec::Polygon { .. } | FormationSpec::Grid { .. } => {
                (2.0, Factor::scalar("formation.dim", 2))
            }
            FormationSpec::Line { dim, .. } => (*dim as f64, Factor::scalar("formation.dim", *dim)),
            FormationSpec::Positions { positions } => {
                let d = positions.first().map_or(1, Vec::len);
                (
                    d as f64,
                    Factor::new(
                        "formation.positions",
                        format!("a dimension of {d}"),
                        d as f64,
                    ),
                )
            }
        }
    }
}

/// Bytes of a list of rows as parsed (a `Vec` header per row and 8 bytes per value).
fn rows_bytes(rows: &[Vec<f64>]) -> f64 {
    rows.iter().map(|r| 24.0 + 8.0 * r.len() as f64).sum()
}

/// Bytes one running trial keeps of an attack's replayed window: 8 per step, attacked agent
/// and coordinate.
fn replay_bytes(a: &AttackSpec, n: f64, steps: f64, dim: f64) -> f64 {
    match (a.kind, a.window) {
        (AttackKindSpec::Replay, Some([from, to])) if to >= from => {
            let len = ((to - from) as f64 + 1.0).min(steps + 1.0);
            let agents = a.random.as_ref().map_or(a.agents.len(), |r| r.count) as f64;
            8.0 * len * agents.min(n) * dim
        }
        _ => 0.0,
    }
}

/// A byte count for messages (`1.2 GB`).
pub fn human_bytes(b: f64) -> String {
    if !b.is_finite() {
        return "more than 1e308 bytes".into();
    }
    match b {
        b if b >= 1e21 => format!("{b:.1e} bytes"),
        b if b >= 1e18 => format!("{:.1} EB", b / 1e18),
        b if b >= 1e15 => format!("{:.1} PB", b / 1e15),
        b if b >= 1e12 => format!("{:.1} TB", b / 1e12),
        b if b >= 1e9 => format!("{:.1} GB", b / 1e9),
        b if b >= 1e6 => format!("{:.1} MB", b / 1e6),
        b => format!("{:.0} kB", (b / 1e3).ceil()),
    }
}

impl ExperimentConfig {
    /// Bytes of the config's lists as a validated experiment holds them (the spec and its
    /// built copies), their number of entries, and the list that takes the most.
    fn lists(&self) -> (f64, f64, Factor) {
        let mut lists: Vec<(f64, f64, Factor)> = vec![(
            METHOD_BYTES * self.method.len() as f64,
            self.method.len() as f64,
            Factor::list("method", self.method.len()),
        )];
        if let GraphSpec::Edges { edges, .. } = &self.graph {
            // The spec and the edge list handed to the graph.
            let len = edges.len();
            lists.push((
                32.0 * len as f64,
                len as f64,
                Factor::list("graph.edges", len),
            ));
        }
        if let GraphSpec::DirectedEdges { arcs, .. } = &self.graph {
            // The spec, the arc list, its check's set and the digraph's arcs and lists.
            let len = arcs.len();
            lists.push((
                96.0 * len as f64,
                len as f64,
                Factor::list("graph.arcs", len),
            ));
        }
        if let FormationSpec::Positions { positions } = &self.formation {
            let len = positions.len();
            let bytes = 2.0 * rows_bytes(positions);
            lists.push((bytes, len as f64, Factor::list("formation.positions", len)));
        }
        if let Some(states) = &self.initial.states {
            let len = states.len();
            // The spec and the flat copy.
            let bytes = 2.0 * rows_bytes(states);
            lists.push((bytes, len as f64, Factor::list("initial.states", len)));
        }
        let attack_bytes = |a: &AttackSpec| {
            24.0 * a.agents.len() as f64 + 8.0 * a.vector.as_ref().map_or(0, Vec::len) as f64
        };
        if let Some(a) = &self.attack {
            let len = a.agents.len() + a.vector.as_ref().map_or(0, Vec::len);
            lists.push((
                attack_bytes(a),
                len as f64,
                Factor::list("attack.agents", len),
            ));
        }
        if let Some(d) = &self.detection {
            let len = d.kappa_sweep.len();
            lists.push((
                8.0 * len as f64,
                len as f64,
                Factor::list("detection.kappa_sweep", len),
            ));
            let len = d.scenario.len();
            let bytes: f64 = d
                .scenario
                .iter()
                .map(|s| {
                    std::mem::size_of::<ScenarioSpec>() as f64
                        + s.label.len() as f64
                        + s.attack.as_ref().map_or(0.0, attack_bytes)
                })
                .sum();
            lists.push((bytes, len as f64, Factor::list("detection.scenario", len)));
        }
        if let Some(t) = &self.trajectories {
            let len = t.trials.len();
            lists.push((
                16.0 * len as f64,
                len as f64,
                Factor::list("trajectories.trials", len),
            ));
        }
        let bytes = lists.iter().map(|l| l.0).sum();
        let entries = lists.iter().map(|l| l.1).sum();
        let top = lists
            .into_iter()
            .reduce(|a, b| if b.0 > a.0 { b } else { a })
            .map(|l| l.2)
            .expect("the method list");
        (bytes, entries, top)
    }

    /// Estimated bytes of the validated [`Experiment`] itself (its graph, formation,
    /// detection thresholds and lists, without any run), e.g. for a sweep that holds every
    /// point's: the `experiment` term of [`ExperimentConfig::memory`].
    pub fn resident_bytes(&self) -> f64 {
        self.memory().experiment
    }

    /// The memory of running this config, term by term (see [`MemoryTerms`]), with
    /// [`ESTIMATE_THREADS`] trials at once: what [`ExperimentConfig::estimate`] checks.
    pub fn memory(&self) -> MemoryTerms {
        self.memory_parts(ESTIMATE_THREADS).0
    }

    /// [`ExperimentConfig::memory`] with at most `threads` trials running at once (a
    /// machine's actual count, e.g. for a sweep's dry run).
    pub fn memory_with(&self, threads: usize) -> MemoryTerms {
        self.memory_parts(threads.max(1)).0
    }

    /// The terms of [`MemoryTerms`] and the keys that drive the experiment, the derived
    /// experiments, the outcomes and the largest phase.
    ///
    /// Every term is the sum of the buffers the engine allocates for it, from the config's
    /// sizes alone (`n` agents, `L = 2|E|` directed links, dimension `d`, `s` steps), each
    /// buffer named beside its bytes. Where a size is not known before building (the lists
    /// of seen neighbours of the pipeline kernel), the bound the code guarantees is used.
    fn memory_parts(&self, threads: usize) -> (MemoryTerms, [Factor; 4]) {
        let (n, edges, _, graph) = self.graph.size();
        let (d, dim_key) = self.formation.dim();
        let links = 2.0 * edges;
        let trials = self.trials as f64;
        let steps = self.steps as f64;
        let points = steps + 1.0;
        let methods = self.method.len().max(1) as f64;
        let det = self.detection.as_ref();
        let scenarios = det.map_or(0.0, |dd| dd.scenario.len() as f64);
        let kappas = det.map_or(0.0, |dd| dd.kappa_sweep.len() as f64);
        let roc_runs = kappas * (scenarios + 2.0);
        let derived = scenarios + roc_runs;
        let (list_bytes, _, list_key) = self.lists();
        let f_trials = Factor::scalar("trials", self.trials);
        let f_steps = Factor::scalar("steps", self.steps);
        let f_methods = Factor::list("method", self.method.len());
        let f_scenarios = Factor::list("detection.scenario", det.map_or(0, |dd| dd.scenario.len()));
        let f_kappas = Factor::list(
            "detection.kappa_sweep",
            det.map_or(0, |dd| dd.kappa_sweep.len()),
        );
        let f_space = largest([graph.sized(n + links), dim_key.sized(d)]);

        // The experiment: the graph in its CSR layout, the formation's positions (8 n d),
        // the detection thresholds (per link and agent) and the config's lists.
        let thresholds = det.map_or(0.0, |_| {
            THRESHOLD_LINK_BYTES * links + THRESHOLD_AGENT_BYTES * n
        });
        // A digraph's arcs (16 each, at most one per link), in- and out-lists (8 per arc,
        // 16 per agent) and the mask of its missing arcs (1 per link).
        let directed = if self.graph.is_directed() {
            25.0 * links + 16.0 * n
        } else {
            0.0
        };
        let built = Graph::estimated_bytes(n, links) + 8.0 * n * d + thresholds + directed;
        let one = EXPERIMENT_BYTES + built + list_bytes;
        let f_experiment = if list_bytes > built {
            list_key.clone()
        } else {
            f_space.clone()
        };
        // Every scenario and κ-sweep run is an experiment of its own.
        let derived_bytes = derived * one;
        let f_derived = largest([
            f_kappas.sized(roc_runs),
            f_scenarios.sized(scenarios),
            if built >= list_bytes {
                graph.sized(one / EXPERIMENT_BYTES)
            } else {
                list_key.sized(one / EXPERIMENT_BYTES)
            },
        ]);
        // Outcomes kept for the summaries and tables: per (method, trial) of the run and of
        // each scenario its curve (with the summary's and the table's copies) and record;
        // the bootstrap's resample means and the per-trial metric columns.
        let runs = methods * trials * (1.0 + scenarios);
        let curves = runs * (CURVE_BYTES * points + OUTCOME_BYTES);
        let boot = 32.0 * self.metrics.bootstrap as f64 + 8.0 * trials * points;
        let f_outcomes = if boot > curves {
            Factor::scalar("metrics.bootstrap", self.metrics.bootstrap)
        } else {
            largest([
                f_trials.clone(),
                f_steps.clone(),
                f_methods.clone(),
                f_scenarios.sized(1.0 + scenarios),
            ])
        };

        // One running trial. Common to every loop: the initial states (8 n d), the curve
        // (8 per step), this step's noise draws (8 n d per active term) and an attack's
        // replayed window.
        let noise_terms = [&self.noise.process, &self.noise.broadcast]
            .iter()
            .filter(|t| t.kind != NoiseKindSpec::None)
            .count() as f64;
        let noisy_broadcast = self.noise.broadcast.kind != NoiseKindSpec::None;
        let replay = self
            .attack
            .iter()
            .chain(
                det.iter()
                    .flat_map(|dd| dd.scenario.iter().flat_map(|s| &s.attack)),
            )
            .map(|a| replay_bytes(a, n, steps, d))
            .fold(0.0, f64::max);
        // Links that can be silent or late: per link whether a message arrived, what the
        // receiver uses (1 + 1 bytes) and the last value received (8 d); with delays, the
        // messages in flight over `delay_max + 1` steps (8 d + 8 per link and step) and the
        // newest delivered (8). Double integrators keep velocities (8 n d).
        let net = &self.network;
        let dos = self
            .attack
            .iter()
            .chain(
                det.iter()
                    .flat_map(|dd| dd.scenario.iter().flat_map(|s| &s.attack)),
            )
            .any(|a| a.kind == AttackKindSpec::Dos);
        let in_flight = net.delay_max.unwrap_or(net.delay) as f64;
        let silent = net.loss > 0.0 || in_flight > 0.0 || dos;
        // Loss with held values and nothing else silent: the local kernels' extended
        // broadcast array (`HeldLinks`), else every link's delivered value.
        let held = net.loss > 0.0 && in_flight == 0.0 && !dos && net.missing == MissingSpec::Hold;
        let delivered = links * (2.0 + 8.0 * d);
        let network = if held {
            delivered.max(crate::kernel::links::HeldLinks::<1>::bytes(n, links, net.loss, d))
        } else if silent {
            delivered
        } else {
            0.0
        }
            + if in_flight > 0.0 {
                links * ((in_flight + 1.0) * (8.0 * d + 8.0) + 8.0)
            } else {
                0.0
            }
            + if self.dynamics.kind == DynamicsKindSpec::Double {
                8.0 * n * d
            } else {
                0.0
            }
            // A proximity network: the marks per link (1), and the cell grid's agents, cells
            // and sorted positions (4 + 16 + 4 + 8 d per agent) with this and the last
            // step's graphs (at most the graph's links, 8 per link, and 16 per agent).
            + if net.proximity.is_some() {
                links * 9.0 + n * (40.0 + 8.0 * d)
            } else {
                0.0
            };
        let common = 8.0 * n * d + 8.0 * points + 8.0 * n * d * noise_terms + replay + network;
        // A local kernel (none, Huber, W-MSR, the oracle), one thread: the CSR offsets as
        // u32 (the neighbour indices and positions are read from the experiment's), the
        // states (the initial deviations, which replace the initial states above) and the
        // next states (8 n d more), the broadcast array under broadcast noise (8 n d), and
        // the start of each agent's patched links (4 n).
        let local = common
            + crate::kernel::layout_bytes(n, links)
            + 8.0 * n * d
            + if noisy_broadcast { 8.0 * n * d } else { 0.0 }
            + 4.0 * n;
        // The same trial on a team of threads: the initial deviations (8 n d) that both
        // parities of the blocks' states (in place of the states above) start from, and each
        // block's own CSR (4 per link and agent).
        let team = local + 8.0 * n * d + 4.0 * links + 4.0 * n;
        // The pipeline kernel. Per link: thresholds, means and deviations (24), squared
        // thresholds (8), neighbour (4), list start (4), the list of seen neighbours (2 per
        // entry, at most half the degree plus one; one on a complete graph), the held
        // hallucination (8 d), flag (1), agreement count (4), spoofed and detection slots
        // (8). Per agent: its threshold and fingerprint (16), positions, states, previous
        // and next states (32 d), counters (6), and two broadcast arrays under broadcast
        // noise (16 d). The kernel reads the graph's wide CSR view.
        let entries = match self.graph {
            GraphSpec::Complete { .. } => 1.0,
            _ => links / n.max(1.0) / 2.0 + 1.0,
        };
        let pipeline_kernel = common
            + Graph::wide_view_bytes(n, links)
            + links * (53.0 + 8.0 * d + 2.0 * entries)
            + n * (22.0 + 32.0 * d + if noisy_broadcast { 16.0 * d } else { 0.0 });
        // The trial loop through per-agent rules (dimensions above 3, other predictors and
        // hallucinations, recorded trajectories): desired displacements and received values
        // per link (16 d), a flag per link, four state arrays (32 n d), one rule per agent,
        // and a detecting rule's per-link state: its seen neighbours' values (degree ×
        // (40 + 8 d)) and two histories of `window` broadcasts.
        let window = det.map_or(0, |dd| dd.window.unwrap_or(3)) as f64;
        let detecting_rule_link =
            links / n.max(1.0) * (40.0 + 8.0 * d) + 16.0 * d * (window + 1.0) + 64.0;
        let rules = |detecting: bool| {
            common
                + Graph::wide_view_bytes(n, links)
                + links * (16.0 * d + 1.0)
                + 32.0 * n * d
                + RULE_AGENT_BYTES * n
                + if detecting {
                    links * detecting_rule_link
                } else {
                    0.0
                }
        };
        let nominal = det.is_some_and(|dd| dd.predictor == PredictorSpec::Nominal);
        // Trials the kernels decline run through the rules (see `runner::kernel_allowed`).
        let stealthy = self
            .attack
            .iter()
            .any(|a| a.kind == AttackKindSpec::Stealthy);
        // One-way arcs count as one listed graph (a digraph given with both arcs of every
        // link is counted alike, an overestimate).
        let switching = net
            .switching
            .as_ref()
            .map(|sw| sw.graphs.len() as f64)
            .or(self.graph.is_directed().then_some(1.0));
        let marked = (switching.is_some() && silent) || net.proximity.is_some();
        let kernels = d <= 3.0 && !stealthy && !marked;
        // A switching network or one-way arcs through the local kernels: each listed graph's
        // own lists.
        let local = local
            + switching.map_or(0.0, |g| {
                crate::kernel::links::SubgraphLinks::<1>::bytes(g, n, links)
            });
        let method_trial = |m: &MethodSpec| -> (f64, bool) {
            match m {
                MethodSpec::Sosh {
                    hallucination,
                    hallucinate_missing,
                    ..
                } if kernels
                    && !silent
                    && !hallucinate_missing
                    && nominal
                    && matches!(
                        hallucination,
                        HallucinationSpec::Nominal | HallucinationSpec::Oracle
                    ) =>
                {
                    (pipeline_kernel, false)
                }
                MethodSpec::Sosh { .. } => (rules(true), false),
                MethodSpec::SoshOracle { .. } if switching.is_some() => (rules(false), false),
                MethodSpec::Custom { .. } => (rules(false), false),
                _ if kernels => (local, true),
                _ => (rules(false), false),
            }
        };
        let per_method: Vec<(f64, bool)> = self.method.iter().map(method_trial).collect();
        let trial = per_method.iter().map(|t| t.0).fold(common, f64::max);
        let jobs = methods * trials;
        let at_once = jobs.min(threads as f64);
        // Fewer jobs than threads on a large graph: one trial at a time, split across agents.
        let team_trial = if n >= crate::runner::AGENT_PARALLEL_MIN as f64 && jobs < threads as f64 {
            per_method
                .iter()
                .map(|&(t, is_local)| if is_local { t - local + team } else { t })
                .fold(0.0, f64::max)
        } else {
            0.0
        };
        let f_trial = if replay > trial - replay {
            largest([f_steps.clone(), f_space.clone()])
        } else {
            f_space.clone()
        };

        // Inline calibration, before the run: the calibration experiment's copy of the graph
        // and formation, the kept residuals (at most 2²² of them) and the merged calibrator,
        // then the larger of two stages: the trials at once, each with its calibrator and
        // monitoring pipeline; or the finish, into the thresholds, with one trial replayed
        // when the residuals were not kept.
        let inline = det.filter(|dd| dd.thresholds == "inline");
        let (calibration, f_calibration) = inline.map_or_else(
            || (0.0, f_space.clone()),
            |dd| {
                let cal_trials = dd.calibration_trials as f64;
                let cal_at_once = cal_trials.min(threads as f64);
                let calibrator = CALIBRATOR_LINK_BYTES * links + CALIBRATOR_AGENT_BYTES * n;
                let samples = links * steps * cal_trials;
                let stored = samples.min(CALIBRATION_STORE);
                let monitor = if kernels && nominal {
                    pipeline_kernel
                } else {
                    rules(true)
                };
                let replayed = if samples > CALIBRATION_STORE {
                    monitor
                } else {
                    0.0
                };
                let bytes = EXPERIMENT_BYTES
                    + Graph::estimated_bytes(n, links)
                    + 8.0 * n * d
                    + 8.0 * stored
                    + calibrator
                    + (cal_at_once * (calibrator + monitor)).max(thresholds + replayed);
                let f = largest([
                    f_space.clone(),
                    Factor::scalar("detection.calibration_trials", dd.calibration_trials)
                        .sized(cal_at_once),
                ]);
                (bytes, f)
            },
        );
        // Recorded trajectories, after the run: per (method, listed trial) and kept frame
        // the states (8 n d), received and used values (16 L d) and flags (L), its copy of
        // the CSR, and the trial that records it (through the rules).
        let (trajectories, f_traj) = self.trajectories.as_ref().map_or_else(
            || (0.0, f_space.clone()),
            |t| {
                let stride = t.stride.max(1);
                let kept = (steps / stride as f64).ceil();
                let recorded = methods * t.trials.len() as f64;
                let frame = 8.0 * n * d + 16.0 * links * d + links + 96.0;
                let each = kept * frame + 8.0 * (n + 1.0 + links) + 8.0 * n * d;
                let recorder = self
                    .method
                    .iter()
                    .map(|m| rules(matches!(m, MethodSpec::Sosh { .. })))
                    .fold(0.0, f64::max);
                let f = largest([
                    graph.sized(n),
                    Factor::scalar("trajectories.stride", stride).sized(kept),
                    Factor::list("trajectories.trials", t.trials.len()),
                ]);
                (recorded * each + recorder, f)
            },
        );
        let terms = MemoryTerms {
            experiment: one,
            derived: derived_bytes,
            outcomes: curves + boot,
            trial,
            trials_at_once: at_once,
            team_trial,
            calibration,
            trajectories,
        };
        let running = terms.running();
        let f_phase = if calibration >= running && calibration >= trajectories {
            f_calibration
        } else if trajectories >= running {
            f_traj
        } else {
            f_trial
        };
        (terms, [f_experiment, f_derived, f_outcomes, f_phase])
    }

    /// Estimates the peak memory and the work of running this config, from its sizes only:
    /// the run, its detection study (every scenario and κ-sweep run, each validated as an
    /// experiment of its own) and everything validation builds. Every list of the config
    /// counts, and nothing depends on the machine (see [`ESTIMATE_THREADS`]), so a config is
    /// accepted or refused alike everywhere.
    pub fn estimate(&self) -> Estimate {
        let (n, edges, build, graph) = self.graph.size();
        let (dim, dim_key) = self.formation.dim();
        let trials = self.trials as f64;
        let steps = self.steps as f64;
        let points = steps + 1.0;
        let methods = self.method.len().max(1) as f64;
        let det = self.detection.as_ref();
        let scenarios = det.map_or(0.0, |d| d.scenario.len() as f64);
        let kappas = det.map_or(0.0, |d| d.kappa_sweep.len() as f64);
        // The κ sweep runs each κ on the main attack, every scenario and an attack-free run.
        let roc_runs = kappas * (scenarios + 2.0);
        // Experiments validated and held besides this one.
        let derived = scenarios + roc_runs;
        let inline = det.filter(|d| d.thresholds == "inline");
        let cal_trials = inline.map_or(0.0, |d| d.calibration_trials as f64);
        let nodes_links = n + 2.0 * edges;
        let per_step = nodes_links * dim;
        let (_, list_entries, list_key) = self.lists();

        let f_trials = Factor::scalar("trials", self.trials);
        let f_steps = Factor::scalar("steps", self.steps);
        let f_methods = Factor::list("method", self.method.len());
        let f_scenarios = Factor::list("detection.scenario", det.map_or(0, |d| d.scenario.len()));
        let f_kappas = Factor::list(
            "detection.kappa_sweep",
            det.map_or(0, |d| d.kappa_sweep.len()),
        );
        let f_bootstrap = Factor::scalar("metrics.bootstrap", self.metrics.bootstrap);
        let f_calibration = Factor::scalar(
            "detection.calibration_trials",
            inline.map_or(0, |d| d.calibration_trials),
        );
        // What one step costs: the graph, or the state dimension.
        let f_space = largest([graph.sized(nodes_links), dim_key.sized(dim)]);

        // Memory: the sum of the buffers a run allocates, term by term (see `memory_parts`).
        let (terms, [f_experiment, f_derived, f_outcomes, f_phase]) =
            self.memory_parts(ESTIMATE_THREADS);
        let phase = terms.total() - terms.experiment - terms.derived - terms.outcomes;
        let (memory, f_memory) = total([
            (terms.experiment, f_experiment),
            (terms.derived, f_derived),
            (terms.outcomes, f_outcomes),
            (phase, f_phase),
        ]);

        // Work: simulation, the detection study's runs, inline calibration (again for the κ
        // sweep's in-sample rates), bootstrap, graph construction, and validation's passes
        // over the lists (and W-MSR's over the agents).
        let sim = methods * trials * steps * per_step;
        let f_sim = largest([
            f_trials.clone(),
            f_steps.clone(),
            f_space.clone(),
            f_methods.clone(),
        ]);
        let extra = (scenarios * methods + roc_runs) * trials * steps * per_step;
        let f_extra = largest([
            f_kappas.sized(roc_runs),
            f_scenarios.sized(scenarios * methods),
            f_trials,
            f_steps,
            f_space.clone(),
        ]);
        let cal_runs = if kappas > 0.0 { 2.0 } else { 1.0 };
        let cal = cal_runs * cal_trials * steps * per_step;
        let boot = methods * self.metrics.bootstrap as f64 * trials * points * (1.0 + scenarios);
        let builds = build * (1.0 + derived);
        let f_builds = largest([
            graph.sized(build),
            f_kappas.sized(roc_runs),
            f_scenarios.sized(scenarios),
        ]);
        let wmsr = self
            .method
            .iter()
            .filter(|m| matches!(m, MethodSpec::Wmsr { .. }))
            .count() as f64;
        let checks = (1.0 + derived) * (list_entries + wmsr * nodes_links);
        let f_checks = largest([
            list_key.sized(list_entries),
            f_space.sized(wmsr * nodes_links),
            f_kappas.sized(roc_runs),
            f_scenarios.sized(scenarios),
        ]);
        let (work, f_work) = total([
            (builds, f_builds),
            (cal, f_calibration),
            (boot, f_bootstrap),
            (sim, f_sim),
            (extra, f_extra),
            (checks, f_checks),
        ]);
        let key = |f: Factor| (f.key.to_string(), f.value);
        Estimate {
            memory_bytes: memory,
            memory_key: key(f_memory),
            work,
            work_key: key(f_work),
        }
    }

    /// Rejects a config with a list longer than [`MAX_LIST_ENTRIES`], or whose estimated
    /// memory or work exceeds `limits` (memory never beyond [`MAX_ADDRESSABLE_BYTES`]).
    pub fn check_resources(&self, limits: &Limits) -> Result<(), ConfigError> {
        let det = self.detection.as_ref();
        for (key, len) in [
            ("method", self.method.len()),
            ("detection.scenario", det.map_or(0, |d| d.scenario.len())),
            (
                "detection.kappa_sweep",
                det.map_or(0, |d| d.kappa_sweep.len()),
            ),
            (
                "trajectories.trials",
                self.trajectories.as_ref().map_or(0, |t| t.trials.len()),
            ),
        ] {
            if len > MAX_LIST_ENTRIES {
                return Err(ConfigError::new(
                    key,
                    format!("has {len} entries, at most {MAX_LIST_ENTRIES}"),
                ));
            }
        }
        let e = self.estimate();
        // A limit that is not a number is no limit given.
        let or_default = |limit: f64, default: f64| if limit.is_nan() { default } else { limit };
        let memory_limit = or_default(limits.memory_bytes, Limits::default().memory_bytes);
        let work_limit = or_default(limits.work, Limits::default().work);
        let value = shown(&e.memory_key.1);
        if e.memory_bytes.is_nan() || e.memory_bytes > memory_limit.min(MAX_ADDRESSABLE_BYTES) {
            let message = if memory_limit >= MAX_ADDRESSABLE_BYTES {
                format!(
                    "{value} needs an estimated {} of memory, more than a 64-bit process can address ({}): it cannot be allocated",
                    human_bytes(e.memory_bytes),
                    human_bytes(MAX_ADDRESSABLE_BYTES)
                )
            } else {
                format!(
                    "{value} needs an estimated {} of memory, above the limit of {} (raise it with --max-memory-gb)",
                    human_bytes(e.memory_bytes),
                    human_bytes(memory_limit)
                )
            };
            return Err(ConfigError::new(e.memory_key.0.clone(), message));
        }
        if e.work.is_nan() || e.work > work_limit {
            return Err(ConfigError::new(
                e.work_key.0.clone(),
                format!(
                    "{} needs an estimated {:.2e} updates of work, above the limit of {:.0e} (raise it with --max-work)",
                    shown(&e.work_key.1),
                    e.work,
                    work_limit
                ),
            ));
        }
        Ok(())
    }
}

impl ExperimentConfig {
    /// Parses TOML text.
    pub fn from_toml_str(s: &str) -> Result<ExperimentConfig, ConfigError> {
        let value = parse_table(s).map(toml::Value::Table)?;
        // No copy of the parsed text is kept: an error parses it again to find its key.
        Self::deserialize(value, || {
            parse_table(s).map_or(toml::Value::Boolean(false), toml::Value::Table)
        })
    }

    /// Deserializes an already parsed TOML value (used by sweeps that edit the value).
    pub fn from_value(value: toml::Value) -> Result<ExperimentConfig, ConfigError> {
        let copy = value.clone();
        Self::deserialize(value, || copy)
    }

    /// Deserializes `value`; `again` gives the same value to name the key of an error.
    fn deserialize(
        value: toml::Value,
        again: impl FnOnce() -> toml::Value,
    ) -> Result<ExperimentConfig, ConfigError> {
        reject_keys_of_bare_kinds(&value)?;
        serde_path_to_error::deserialize(value).map_err(|e| {
            let value = again();
            let path = e.path().to_string();
            let message = tidy_serde_message(&e.inner().to_string());
            let key =
                if message.starts_with("unknown variant") && path != "." && !path.ends_with("kind")
                {
                    // Inside a tagged table the path stops at the table: the unknown value is
                    // the one field holding it (e.g. `variant`), else the tag.
                    if node_at(&value, &path).is_some_and(|v| v.is_str()) {
                        path
                    } else {
                        let field = unknown_variant_field(&value, &path, &message);
                        format!("{path}.{}", field.as_deref().unwrap_or("kind"))
                    }
                } else if path == "." {
                    "config".to_string()
                } else if let Some(field) = mistyped_field(&value, &path, &message) {
                    format!("{path}.{field}")
                } else {
                    path
                };
            ConfigError::with_kind(
                key,
                ConfigErrorKind::Syntax {
                    line: None,
                    column: None,
                    message,
                },
            )
        })
    }

    /// Reads and parses a TOML file.
    ///
    /// Paths inside the config (`detection.thresholds`) are relative to the config file's
    /// folder, so a config runs the same from any working directory.
    pub fn load(path: &Path) -> Result<ExperimentConfig, ConfigError> {
        let text = read_input(path)?;
        let mut config = Self::from_toml_str(&text)?;
        config.resolve_paths(path.parent().unwrap_or(Path::new("")));
        Ok(config)
    }

    /// Makes the relative paths inside the config relative to `dir` instead.
    pub fn resolve_paths(&mut self, dir: &Path) {
        if let Some(det) = self.detection.as_mut()
            && det.thresholds != "inline"
            && Path::new(&det.thresholds).is_relative()
            && !dir.as_os_str().is_empty()
        {
            det.thresholds = dir.join(&det.thresholds).display().to_string();
        }
    }

    /// This config with the defaults that depend on other keys written out, so that the
    /// resolved `config.toml` of a run says what ran: the metric steps (which follow
    /// `steps`), the detector's warm-up (raised to the predictor's history length) and a
    /// Taylor predictor's window. Validating it again gives the same experiment.
    fn with_defaults_written(mut self) -> Self {
        self.metrics = self.metrics.resolved(self.steps);
        if let Some(d) = self.detection.as_mut()
            && let Ok(predictor) = d.predictor()
        {
            d.warm_up = Some(d.warm_up_for(&predictor));
            if let sosh_detect::Predictor::Taylor(fit) = &predictor {
                d.window = Some(fit.window());
            }
        }
        self
    }

    /// Checks every value and builds the [`Experiment`]: cheap, and free of I/O. With
    /// `[detection]` its thresholds are not known yet: [`Experiment::calibrate`] is the
    /// explicit step that reads the thresholds file or runs the inline calibration.
    pub fn validate(self) -> Result<Experiment, ConfigError> {
        self.build(None, false, Vec::new())
    }

    /// As [`ExperimentConfig::validate`] followed by [`Experiment::calibrate`], but with given
    /// thresholds instead of those named by `detection.thresholds` (e.g. to run variants of a
    /// config on one calibration); nothing is read or simulated.
    pub fn validate_with_thresholds(
        self,
        thresholds: Option<Thresholds>,
    ) -> Result<Experiment, ConfigError> {
        self.build(thresholds, true, Vec::new())
    }

    /// Checks every value as [`ExperimentConfig::validate`] does, without the inline
    /// threshold calibration (nothing is simulated); returns the warnings.
    pub fn check(&self) -> Result<Vec<String>, ConfigError> {
        // Before the copy: nothing proportional to a list is allocated unless it fits.
        self.check_resources(&Limits::current())?;
        self.clone()
            .build(None, false, Vec::new())
            .map(|e| e.warnings)
    }

    /// Builds the experiment; `custom` holds the objects of the `kind = "custom"` methods,
    /// matched by name.
    pub(crate) fn build(
        self,
        thresholds: Option<Thresholds>,
        calibrate: bool,
        mut custom: Vec<Box<dyn Mitigation>>,
    ) -> Result<Experiment, ConfigError> {
        if self.trials == 0 {
            return Err(ConfigError::new("trials", "must be >= 1, got 0"));
        }
        if self.steps == 0 {
            return Err(ConfigError::new("steps", "must be >= 1, got 0"));
        }
        if self.steps.checked_add(1).is_none() {
            return Err(ConfigError::new(
                "steps",
                format!("{} is too large", self.steps),
            ));
        }
        // Before anything is built: no size below can exhaust memory or time.
        self.check_resources(&Limits::current())?;
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(ConfigError::new(
                "dt",
                format!("must be finite and > 0, got {}", shown_number(self.dt)),
            ));
        }
        if !(self.divergence_bound.is_finite() && self.divergence_bound > 0.0) {
            return Err(ConfigError::new(
                "divergence_bound",
                format!(
                    "must be finite and > 0, got {}",
                    shown_number(self.divergence_bound)
                ),
            ));
        }
        check_file_stem("name", &self.name)?;
        let (graph, digraph) = self.graph.build_network()?;
        let formation = self.formation.build(graph.n_nodes())?;
        self.check_divergence_bound(&formation)?;
        if let Some(det) = &self.detection {
            let mut labels = std::collections::BTreeSet::new();
            for (i, sc) in det.scenario.iter().enumerate() {
                let key = format!("detection.scenario[{i}]");
                check_file_stem(&format!("{key}.label"), &sc.label)?;
                if !labels.insert(sc.label.as_str()) {
                    return Err(ConfigError::new(
                        format!("{key}.label"),
                        format!("\"{}\" is used twice", sc.label),
                    ));
                }
                if let Some(a) = &sc.attack {
                    check_attack(a, self.steps).map_err(|e| e.within(&key))?;
                    Attack::from_spec(a, graph.n_nodes(), formation.dim())
                        .map_err(|e| e.within(&key))?;
                }
            }
            for (i, &kappa) in det.kappa_sweep.iter().enumerate() {
                if !(kappa.is_finite() && kappa >= 0.0) {
                    return Err(ConfigError::new(
                        format!("detection.kappa_sweep[{i}]"),
                        format!("must be finite and >= 0, got {}", shown_number(kappa)),
                    ));
                }
            }
        }
        let initial = self.initial.build(graph.n_nodes(), formation.dim())?;
        let attack = match &self.attack {
            None => Attack::none(graph.n_nodes()),
            Some(spec) => {
                check_attack(spec, self.steps)?;
                Attack::from_spec(spec, graph.n_nodes(), formation.dim())?
            }
        };
        let metrics = MetricSpec::from_spec(&self.metrics, self.steps, self.dt)?;
        if let Some(m) = self.metrics.min_survivors
            && !(1..=self.trials).contains(&m)
        {
            return Err(ConfigError::new(
                "metrics.min_survivors",
                format!("must be in 1..=trials = {}, got {m}", self.trials),
            ));
        }
        let noise = NoiseModels {
            process: self.noise.process.build("noise.process")?,
            broadcast: self.noise.broadcast.build("noise.broadcast")?,
        };
        let trajectories = match &self.trajectories {
            None => None,
            Some(t) => {
                if t.stride == 0 {
                    return Err(ConfigError::new(
                        "trajectories.stride",
                        "must be >= 1, got 0",
                    ));
                }
                if let Some(&bad) = t.trials.iter().find(|&&x| x >= self.trials) {
                    return Err(ConfigError::new(
                        "trajectories.trials",
                        format!("trial {bad} out of range (allowed 0..={})", self.trials - 1),
                    ));
                }
                Some(crate::trajectory::TrajectorySpec {
                    stride: t.stride,
                    trials: t.trials.clone(),
                })
            }
        };
        if self.method.is_empty() {
            return Err(ConfigError::new(
                "method",
                "at least one [[method]] is required (kinds: none, sosh_oracle, wmsr, huber, sosh)",
            ));
        }
        for (i, m) in self.method.iter().enumerate() {
            if let MethodSpec::Sosh {
                name: Some(name), ..
            }
            | MethodSpec::Custom { name } = m
            {
                check_file_stem(&format!("method[{i}].name"), name)?;
            }
        }
        if digraph.is_some() && self.network.switching.is_some() {
            return Err(ConfigError::new(
                "network.switching",
                "is not available on a directed graph (the listed graphs are undirected; use an undirected graph kind)",
            ));
        }
        let switching = match &self.network.switching {
            None => None,
            Some(spec) => {
                check_switching_size(spec, &graph, &Limits::current())?;
                let model = crate::topology::Switching::from_spec(spec, &graph)?;
                Some(std::sync::Arc::new(model))
            }
        };
        let mut warnings = self.warnings(&graph, digraph.as_ref());
        if let Some(sw) = &switching {
            warnings.extend(sw.warnings(&graph, self.steps));
        }
        if digraph.is_some()
            && let Some(key) = self.stealthy_attack_key()
        {
            return Err(ConfigError::new(
                key,
                "\"stealthy\" is not available on a directed graph (the attacker reconstructs its receivers' predictions over undirected links; use an undirected graph kind)",
            ));
        }
        let directed = digraph.map(|d| crate::directed::Directed::new(d, &graph));
        let network = crate::network::Network::from_spec(&self.network, formation.dim())?;
        if let Some(rule) = &network.proximity {
            warnings.extend(crate::proximity::formation_warning(rule, &formation));
        }
        warnings.extend(hallucinate_missing_warnings(
            &self.method,
            &network,
            attack.is_dos(),
        ));
        let dynamics = crate::dynamics::Dynamics::from_spec(&self.dynamics)?;
        let mut exp = Experiment {
            config: self.with_defaults_written(),
            graph,
            directed,
            formation,
            initial,
            attack,
            metrics,
            methods: Vec::new(),
            noise,
            network,
            switching,
            dynamics,
            detection: None,
            warnings,
            trajectories,
        };
        if let Some(spec) = exp.config.detection.clone() {
            exp.detection = Some(crate::calibrate::detection_info(
                &exp, &spec, thresholds, calibrate,
            )?);
        }
        if exp.attack.stealthy().is_some() && exp.detection.is_none() {
            return Err(ConfigError::new(
                "attack.kind",
                "\"stealthy\" needs a [detection] section (the thresholds it stays under)",
            ));
        }
        let setup = exp.detection.as_ref().map(|d| &d.setup);
        let mut methods = Vec::with_capacity(exp.config.method.len());
        for (i, m) in exp.config.method.iter().enumerate() {
            let key = format!("method[{i}]");
            methods.push(match m {
                MethodSpec::Custom { name } => {
                    match custom.iter().position(|c| c.name() == *name) {
                        Some(at) => custom.swap_remove(at),
                        None => m.build_with(&key, setup)?,
                    }
                }
                MethodSpec::Sosh {
                    detector: Some(d), ..
                } if !d.is_paper() && setup.is_some() => {
                    let own = with_detector(&exp, setup.expect("checked"), d, &key)?;
                    m.build_with(&key, Some(&own))?
                }
                _ => m.build_with(&key, setup)?,
            });
        }
        let mut names: Vec<String> = methods.iter().map(|m| m.name()).collect();
        names.sort();
        if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
            return Err(ConfigError::new(
                "method",
                format!("method \"{}\" is listed twice", w[0]),
            ));
        }
        exp.methods = methods;
        Ok(exp)
    }
}

/// `hallucinate_missing` where no link is ever held: on a network where every message
/// arrives (no loss, delay or denial of service), or under `network.missing = "absent"`.
fn hallucinate_missing_warnings(
    methods: &[MethodSpec],
    network: &crate::network::Network,
    dos: bool,
) -> Vec<String> {
    let silent = network.lossy() || network.delayed() || dos;
    let why = if !network.hold {
        "network.missing = \"absent\" leaves links out instead of holding them"
    } else if !silent {
        "every message arrives (no loss, delay or denial of service)"
    } else {
        return Vec::new();
    };
    methods
        .iter()
        .enumerate()
        .filter(|(_, m)| {
            matches!(
                m,
                MethodSpec::Sosh {
                    hallucinate_missing: true,
                    ..
                }
            )
        })
        .map(|(i, _)| format!("method[{i}].hallucinate_missing has no effect: {why}"))
        .collect()
}

/// The experiment's detection settings with method `key`'s own detector: built, and with
/// `false_alarm_rate` calibrated once the thresholds are known (before that, validation
/// builds it with its smallest parameter).
fn with_detector(
    exp: &Experiment,
    base: &Arc<DetectionSetup>,
    spec: &DetectorSpec,
    key: &str,
) -> Result<Arc<DetectionSetup>, ConfigError> {
    let key = format!("{key}.detector");
    if base.rule != FlagRule::Link {
        return Err(ConfigError::new(
            "detection.flag_rule",
            format!(
                "must be \"link\" with {key}.kind = \"{}\" (the agent rule pools κσ residuals)",
                spec.name()
            ),
        ));
    }
    let trials = exp
        .config
        .detection
        .as_ref()
        .map_or(0, |d| d.calibration_trials);
    let detector = match (spec.false_alarm_rate(), &base.thresholds) {
        (Some(rate), Some(_)) => {
            spec.build(&key, base.floor)?;
            crate::false_alarm::calibrate_detector(exp, base, trials, spec, rate, &key)?
        }
        _ => spec.build(&key, base.floor)?,
    };
    Ok(Arc::new(DetectionSetup {
        sequential: Some(detector),
        ..(**base).clone()
    }))
}

impl Experiment {
    /// Loads, validates and calibrates a config file.
    pub fn load(path: &Path) -> Result<Experiment, ConfigError> {
        ExperimentConfig::load(path)?.validate()?.calibrate()
    }

    /// Whether the experiment has `[detection]` but no thresholds yet (see
    /// [`Experiment::calibrate`]); such an experiment cannot be run.
    pub fn needs_calibration(&self) -> bool {
        self.detection
            .as_ref()
            .is_some_and(|d| d.setup.thresholds.is_none())
    }

    /// The explicit calibration step of an experiment with `[detection]`: reads the
    /// thresholds file named by `detection.thresholds` (relative paths were resolved against
    /// the config's folder by [`ExperimentConfig::load`]) or, for `"inline"`, runs
    /// `detection.calibration_trials` attack-free Monte Carlo trials (paper, "Threshold
    /// Selection"). Does nothing when there is nothing to calibrate.
    ///
    /// # Errors
    /// A thresholds file that cannot be read or does not fit the graph or the predictor,
    /// naming `detection.thresholds`.
    pub fn calibrate(self) -> Result<Experiment, ConfigError> {
        if !self.needs_calibration() {
            return Ok(self);
        }
        let custom = self
            .config
            .method
            .iter()
            .zip(self.methods)
            .filter(|(spec, _)| matches!(spec, MethodSpec::Custom { .. }))
            .map(|(_, m)| m)
            .collect();
        self.config.build(None, true, custom)
    }

    /// Agents attacked at some step.
    pub fn attacked_agents(&self) -> &[usize] {
        self.attack.agents()
    }
}

/// Checks of an attack that need the horizon or concern repeated agents (the rest is
/// checked by [`Attack::from_spec`]).
fn check_attack(spec: &AttackSpec, steps: usize) -> Result<(), ConfigError> {
    if spec.start >= steps {
        return Err(ConfigError::new(
            "attack.start",
            format!(
                "must be < steps = {steps} (the last broadcast used is at step {}), got {}: the attack would never act",
                steps - 1,
                spec.start
            ),
        ));
    }
    let mut seen = std::collections::BTreeSet::new();
    if let Some(a) = spec.agents.iter().find(|a| !seen.insert(**a)) {
        return Err(ConfigError::new(
            "attack.agents",
            format!("agent {a} is listed twice"),
        ));
    }
    Ok(())
}

impl ExperimentConfig {
    /// Rejects a divergence bound under which the formation error, its time sum (AUC) or its
    /// trial mean could overflow to ±inf: a state within `[−bound, bound]` bounds every
    /// deviation by `bound + max|p|`, so `V <= ½ N² n (2(bound + max|p|))²`.
    fn check_divergence_bound(&self, formation: &Formation) -> Result<(), ConfigError> {
        let n = formation.n_agents() as f64;
        let dim = formation.dim() as f64;
        let p = formation
            .positions()
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        let horizon = ((self.steps as f64 + 1.0) * self.dt).max(1.0);
        let factor = 2.0 * n * n * dim * horizon * self.trials as f64;
        let max_bound = (1e300 / factor).sqrt() - p;
        if max_bound.is_nan() || self.divergence_bound > max_bound {
            return Err(ConfigError::new(
                "divergence_bound",
                format!(
                    "{:e} lets the formation error overflow to infinity; must be <= {max_bound:.3e} for this config",
                    self.divergence_bound
                ),
            ));
        }
        Ok(())
    }

    /// Warnings about a valid config: W-MSR on a graph that does not support its `F`, and a
    /// step size at which the attack-free update is unstable.
    /// The key of a stealthy attack (the main one or a scenario's), if any.
    fn stealthy_attack_key(&self) -> Option<String> {
        let stealthy = |a: &AttackSpec| a.kind == AttackKindSpec::Stealthy;
        if self.attack.as_ref().is_some_and(stealthy) {
            return Some("attack.kind".into());
        }
        let scenarios = self.detection.iter().flat_map(|d| d.scenario.iter());
        scenarios
            .enumerate()
            .find(|(_, sc)| sc.attack.as_ref().is_some_and(stealthy))
            .map(|(i, _)| format!("detection.scenario[{i}].attack.kind"))
    }

    /// On a digraph: W-MSR's in-degree and (2F+1)-robustness conditions (exact with a
    /// witness pair of sets up to [`sosh_graph::robust::MAX_EXACT_DIGRAPH_NODES`] agents,
    /// the necessary conditions beyond) and the stability of the attack-free update
    /// `x ← (I − Δt L) x` with the directed Laplacian.
    fn digraph_warnings(&self, d: &Digraph) -> Vec<String> {
        let mut out = Vec::new();
        let n = d.n_nodes();
        for (i, m) in self.method.iter().enumerate() {
            let MethodSpec::Wmsr { f, .. } = m else {
                continue;
            };
            let need = 2 * f + 1;
            let starved: Vec<usize> = (0..n).filter(|&a| d.in_degree(a) <= 2 * f).collect();
            if !starved.is_empty() && starved.len() == n {
                out.push(format!(
                    "method[{i}].f: with F = {f} every agent receives from at most 2F = {} in-neighbours, so W-MSR may trim every link and the agents never move",
                    2 * f
                ));
            } else if !starved.is_empty() {
                out.push(format!(
                    "method[{i}].f: with F = {f} agents {starved:?} receive from at most 2F = {} in-neighbours, so W-MSR may trim all their links",
                    2 * f
                ));
            }
            match sosh_graph::wmsr_check(d, *f) {
                Ok(check) => out.extend(check.warning().map(|w| format!("method[{i}].f: {w}"))),
                Err(_) => {
                    // Too large for the exact check: the necessary conditions.
                    if let Some((a, b)) = sosh_graph::necessary_robustness_violation(d, need) {
                        out.push(format!(
                            "method[{i}].f: the digraph is not (2F+1) = {need}-robust (no node of {a:?} nor of {b:?} has {need} in-neighbours outside its set), so W-MSR is not guaranteed to tolerate F = {f} attackers"
                        ));
                    }
                }
            }
        }
        // (Double integrators on a digraph: no closed-form check is made.)
        if self.dynamics.kind == DynamicsKindSpec::Double {
            return out;
        }
        // Stable iff |1 − Δt λ| < 1 for every eigenvalue λ ≠ 0 of L = D_in − A (λ = 0 is
        // the agreement). Eigenvalues for small digraphs; Gershgorin's discs (centre and
        // radius d_i) make Δt·d_max ≤ 1 enough, and nothing is said beyond.
        let dmax = d.max_in_degree() as f64;
        if n <= 300 && self.dt * dmax > 1.0 {
            let worst = d
                .laplacian()
                .eigenvalues()
                .ok()
                .into_iter()
                .flatten()
                .filter(|z| z.re.hypot(z.im) > 1e-9)
                .map(|z| ((1.0 - self.dt * z.re).hypot(self.dt * z.im), z))
                .max_by(|a, b| a.0.total_cmp(&b.0));
            if let Some((rate, z)) = worst.filter(|w| w.0 >= 1.0) {
                out.push(format!(
                    "dt: Δt = {}: |1 − Δt λ| = {rate:.6} >= 1 for the eigenvalue λ = {:.6}{:+.6}i of the directed Laplacian: the attack-free update is unstable",
                    self.dt, z.re, z.im
                ));
            }
        }
        out
    }

    fn warnings(&self, graph: &Graph, digraph: Option<&Digraph>) -> Vec<String> {
        match digraph {
            Some(d) => self.digraph_warnings(d),
            None => self.undirected_warnings(graph),
        }
    }

    fn undirected_warnings(&self, graph: &Graph) -> Vec<String> {
        let mut out = Vec::new();
        let n = graph.n_nodes();
        let robustness = std::cell::OnceCell::new();
        for (i, m) in self.method.iter().enumerate() {
            let MethodSpec::Wmsr { f, .. } = m else {
                continue;
            };
            let need = 2 * f + 1;
            let starved: Vec<usize> = (0..n).filter(|&a| graph.degree(a) <= 2 * f).collect();
            if !starved.is_empty() && starved.len() == n {
                out.push(format!(
                    "method[{i}].f: with F = {f} every agent has at most 2F = {} neighbours, so W-MSR may trim every link and the agents never move",
                    2 * f
                ));
            } else if !starved.is_empty() {
                out.push(format!(
                    "method[{i}].f: with F = {f} agents {starved:?} have at most 2F = {} neighbours, so W-MSR may trim all their links",
                    2 * f
                ));
            }
            match robustness.get_or_init(|| sosh_graph::robustness(graph)) {
                Some(rob) if rob.r < need => {
                    let (a, b) = rob.witness.clone().unwrap_or_default();
                    out.push(format!(
                        "method[{i}].f: the graph is {}-robust, not (2F+1) = {need}-robust, so W-MSR is not guaranteed to tolerate F = {f} attackers (no node of {a:?} nor of {b:?} has {need} neighbours outside its set); the largest F it supports is {}",
                        rob.r,
                        rob.max_wmsr_f()
                    ));
                }
                Some(_) => {}
                None => {
                    // Too large for the exact check; (2F+1)-robust needs degree >= 2F+1.
                    if let Some(a) = (0..n).find(|&a| graph.degree(a) < need) {
                        out.push(format!(
                            "method[{i}].f: agent {a} has {} < 2F+1 = {need} neighbours, so the graph is not {need}-robust and W-MSR is not guaranteed to tolerate F = {f} attackers",
                            graph.degree(a)
                        ));
                    }
                }
            }
        }
        // Double integrators: the closed-form condition on λ_max (the eigenvalue for small
        // graphs, the Gershgorin bound 2 d_max beyond).
        let d = graph.max_degree() as f64;
        if let Some(k_v) = self
            .dynamics
            .k_v
            .filter(|_| self.dynamics.kind == DynamicsKindSpec::Double)
        {
            if d > 0.0 {
                let lambda = (n <= 300)
                    .then(|| graph.lambda_max().ok())
                    .flatten()
                    .unwrap_or(2.0 * d);
                out.extend(crate::dynamics::double_integrator_warning(
                    self.dt, k_v, lambda,
                ));
            }
            return out;
        }
        // Attack-free update x ← (I − Δt L) x is stable iff Δt < 2/λ_max(L); Gershgorin
        // bounds d_max + 1 <= λ_max <= 2 d_max spare the eigenvalues on large graphs.
        if d > 0.0 && self.dt >= 1.0 / d {
            // Should the eigensolver fail, the bound d_max + 1 decides.
            let exact = (n <= 300).then(|| graph.lambda_max().ok()).flatten();
            let lambda = if exact.is_some() {
                exact
            } else if self.dt >= 2.0 / (d + 1.0) {
                Some(d + 1.0)
            } else {
                None
            };
            if let Some(l) = lambda.filter(|l| self.dt >= 2.0 / l) {
                out.push(format!(
                    "dt: Δt = {} >= 2/λ_max(L) = {:.6}: the attack-free update is unstable",
                    self.dt,
                    2.0 / l
                ));
            }
        }
        out
    }
}

/// Before the listed graphs of `[network.switching]` are built: each has the agents of
/// `[graph]`, building them all fits the work limit and their link masks the memory limit.
fn check_switching_size(
    spec: &crate::topology::SwitchingSpec,
    graph: &Graph,
    limits: &Limits,
) -> Result<(), ConfigError> {
    let key = "network.switching.graphs";
    let n = graph.n_nodes();
    let mut pairs = 0.0;
    for (i, g) in spec.graphs.iter().enumerate() {
        let (nodes, _, build, _) = g.size();
        if nodes != n as f64 {
            return Err(ConfigError::new(
                format!("{key}[{i}]"),
                format!("every listed graph must have the agents of [graph], N = {n}, got {nodes}"),
            ));
        }
        pairs += build;
    }
    let work = if limits.work.is_nan() {
        Limits::default().work
    } else {
        limits.work
    };
    if pairs > work {
        return Err(ConfigError::new(
            key,
            format!(
                "building the listed graphs needs an estimated {pairs:.2e} pairs of work, above the limit of {work:.0e} (raise it with --max-work)"
            ),
        ));
    }
    let masks = spec.graphs.len() as f64 * graph.csr().1.len() as f64;
    let memory = if limits.memory_bytes.is_nan() {
        Limits::default().memory_bytes
    } else {
        limits.memory_bytes
    };
    if masks > memory {
        return Err(ConfigError::new(
            key,
            format!(
                "the link masks of {} graphs over {} links need {}, above the limit of {} (raise it with --max-memory-gb)",
                spec.graphs.len(),
                graph.csr().1.len(),
                human_bytes(masks),
                human_bytes(memory)
            ),
        ));
    }
    Ok(())
}

/// Names that become file or folder names: letters, digits, `_`, `-` and `.`, not starting
/// with a dot, so no name can reach outside its output folder.
/// Longest label (config name, method name, scenario label, sweep label): labels become parts
/// of file names, which most filesystems cap at 255 bytes.
pub const MAX_LABEL_CHARS: usize = 100;

/// Checks a label that becomes part of file names: letters, digits, `_ - .`, not starting
/// with `.`, at most [`MAX_LABEL_CHARS`] characters.
pub fn check_file_stem(key: &str, value: &str) -> Result<(), ConfigError> {
    if value.chars().count() > MAX_LABEL_CHARS {
        return Err(ConfigError::new(
            key,
            format!(
                "is {} characters long, at most {MAX_LABEL_CHARS} (it becomes part of file names)",
                value.chars().count()
            ),
        ));
    }
    let ok = !value.is_empty()
        && !value.starts_with('.')
        && value
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'));
    if ok {
        Ok(())
    } else {
        Err(ConfigError::new(
            key,
            format!(
                "\"{}\" is not usable in file names (allowed: letters, digits, _ - ., not starting with .)",
                shown(value)
            ),
        ))
    }
}

/// Tables with a `kind` tag are buffered by serde, so a type error inside one is reported at
/// the table. Finds the one field of that table whose value the message describes
/// (`invalid type: string "a", expected f64`), if it is unambiguous.
fn mistyped_field(root: &toml::Value, path: &str, message: &str) -> Option<String> {
    let found = message
        .strip_prefix("invalid type: ")?
        .split(", expected")
        .next()?;
    let describes = |v: &toml::Value| match v {
        toml::Value::String(x) => found == format!("string \"{x}\""),
        toml::Value::Integer(x) => found == format!("integer \"{x}\""),
        toml::Value::Float(x) => found == format!("floating point \"{x}\""),
        toml::Value::Boolean(x) => found == format!("boolean \"{x}\""),
        toml::Value::Array(_) => found == "sequence",
        toml::Value::Table(_) => found == "map",
        toml::Value::Datetime(_) => false,
    };
    unique_field(root, path, describes)
}

/// The field of the table at `path` holding the unknown value of an `unknown variant "x"`
/// message, when exactly one string field (other than the tag `kind`) holds it.
fn unknown_variant_field(root: &toml::Value, path: &str, message: &str) -> Option<String> {
    let value = message
        .strip_prefix("unknown variant \"")?
        .split('"')
        .next()?;
    let field = unique_field(root, path, |v| v.as_str() == Some(value))?;
    (field != "kind").then_some(field)
}

/// The one field of the table at `path` (dotted, with `[i]` indices) whose value matches.
fn unique_field(
    root: &toml::Value,
    path: &str,
    matches: impl Fn(&toml::Value) -> bool,
) -> Option<String> {
    let node = node_at(root, path)?;
    let mut hits = node.as_table()?.iter().filter(|(_, v)| matches(v));
    match (hits.next(), hits.next()) {
        (Some((k, _)), None) => Some(k.clone()),
        _ => None,
    }
}

/// The value at a serde path (dotted, with `[i]` indices).
fn node_at<'a>(root: &'a toml::Value, path: &str) -> Option<&'a toml::Value> {
    let mut node = root;
    for segment in path.split('.') {
        let (name, index) = match segment.split_once('[') {
            Some((n, i)) => (n, i.trim_end_matches(']').parse::<usize>().ok()),
            None => (segment, None),
        };
        node = node.get(name)?;
        if let Some(i) = index {
            node = node.get(i)?;
        }
    }
    Some(node)
}

/// Parses TOML text into a table; a syntax error names its line and column (key `toml`).
pub fn parse_table(s: &str) -> Result<toml::Table, ConfigError> {
    s.parse::<toml::Table>().map_err(|e| {
        let message = tidy_serde_message(e.message());
        match e.span() {
            Some(span) => {
                let (line, column) = line_column(s, span.start);
                // The text at the error, e.g. the key of "duplicate key".
                let near = s
                    .get(span)
                    .map(str::trim)
                    .filter(|t| !t.is_empty() && !t.contains('\n') && t.len() <= 60)
                    .map_or(String::new(), |t| format!(" at \"{t}\""));
                ConfigError::with_kind(
                    "toml",
                    ConfigErrorKind::Syntax {
                        line: Some(line),
                        column: Some(column),
                        message: format!("{message}{near}"),
                    },
                )
            }
            None => ConfigError::with_kind(
                "toml",
                ConfigErrorKind::Syntax {
                    line: None,
                    column: None,
                    message,
                },
            ),
        }
    })
}

/// serde's message without backticks, newlines or the trailing key toml repeats.
pub fn tidy_message(m: &str) -> String {
    tidy_serde_message(m)
}

/// 1-based line and column (in characters) of byte offset `at` of `text`.
fn line_column(text: &str, at: usize) -> (usize, usize) {
    let at = at.min(text.len());
    let before = text.get(..at).unwrap_or(text);
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// serde ignores the other keys of a table whose `kind` selects a variant without fields
/// (`kind = "none"`), so they are rejected here, as in every other table.
fn reject_keys_of_bare_kinds(value: &toml::Value) -> Result<(), ConfigError> {
    let Some(methods) = value.get("method").and_then(toml::Value::as_array) else {
        return Ok(());
    };
    for (i, m) in methods.iter().enumerate() {
        let Some(t) = m.as_table() else { continue };
        if t.get("kind").and_then(toml::Value::as_str) == Some("none")
            && let Some(extra) = t.keys().find(|k| *k != "kind")
        {
            return Err(ConfigError::new(
                format!("method[{i}].{extra}"),
                format!("unknown field \"{extra}\": kind = \"none\" takes no other keys"),
            ));
        }
    }
    Ok(())
}

/// serde's messages quote with backticks; configs are TOML, so use plain quotes.
fn tidy_serde_message(m: &str) -> String {
    let m = m.replace('`', "\"").replace('\n', " ");
    let m = m.trim_end();
    // toml repeats the key at the end (`... in "seed"`); the key already leads the message.
    match m.rfind(" in \"") {
        Some(i) if m.ends_with('"') => m[..i].to_string(),
        _ => m.to_string(),
    }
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
    fn recorded_trajectories_name_the_larger_of_their_factors() {
        // Agents × kept steps: a huge grid names its side, a long horizon the stride.
        let with_trajectories = |graph: &str, steps: usize| {
            let text = PAPER
                .replace("kind = \"complete\"\nn = 5", graph)
                .replace("steps = 10", &format!("steps = {steps}"))
                .replace(
                    "[graph]",
                    "[trajectories]\nstride = 1\ntrials = [0, 1]\n[graph]",
                );
            let e = ExperimentConfig::from_toml_str(&text)
                .unwrap()
                .check_resources(&Limits::default())
                .unwrap_err();
            (e.key.clone(), e.message())
        };
        let (key, message) = with_trajectories("kind = \"grid\"\nrows = 4294967296\ncols = 2", 10);
        assert_eq!(key, "graph.rows", "{message}");
        let (key, message) = with_trajectories("kind = \"cycle\"\nn = 3", 100_000_000);
        assert_eq!(key, "trajectories.stride", "{message}");
    }

    #[test]
    fn unknown_graph_kind_names_key_and_choices() {
        let e = err_of(&PAPER.replace("\"complete\"", "\"ring\""));
        assert_eq!(e.key, "graph.kind");
        assert!(
            e.message().contains("cycle") && e.message().contains("ring"),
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
        assert!(e.message().contains("trimmed"));
        let e = err_of(&PAPER.replace("kind = \"bias\"", "kind = \"zigzag\""));
        assert!(
            e.key == "attack.kind" && e.message().contains("two_faced"),
            "{e}"
        );
        let e = err_of(&PAPER.replace("agents = [2]", "random = { model = \"odd\", count = 1 }"));
        assert!(
            e.key == "attack.random.model" && e.message().contains("local"),
            "{e}"
        );
    }

    #[test]
    fn detection_keys_are_validated_with_their_allowed_values() {
        let sosh = "[[method]]\nkind = \"sosh\"\nhallucination = \"taylor2\"\n";
        let with = |extra: &str, method: &str| {
            PAPER.replace(
                "[[method]]\nkind = \"none\"",
                &format!("{extra}\n{method}\n[[method]]\nkind = \"none\""),
            )
        };
        let e = err_of(&with("", sosh));
        assert_eq!(e.key, "method[0].kind");
        assert!(e.message().contains("[detection]"), "{e}");
        let det = "[detection]\ncalibration_trials = 2\nwarm_up = 2";
        let e = err_of(&with(det, &sosh.replace("taylor2", "taylor3")));
        assert_eq!(e.key, "method[0].hallucination");
        assert!(
            e.message().contains("nominal") && e.message().contains("oracle"),
            "{e}"
        );
        let e = err_of(&with(
            &det.replace("[detection]", "[detection]\npredictor = \"magic\""),
            sosh,
        ));
        assert_eq!(e.key, "detection.predictor");
        let e = err_of(&with(
            &det.replace("[detection]", "[detection]\nflag_rule = \"any\""),
            sosh,
        ));
        assert_eq!(e.key, "detection.flag_rule");
        let e = err_of(&with(
            det,
            "[[method]]\nkind = \"sosh\"\nhallucination = \"oracle\"\ngamma = 0.3",
        ));
        assert_eq!(e.key, "method[0].m");
        let e = err_of(&with(
            "[noise]\nbroadcast = { kind = \"cauchy\", scale = 1.0 }",
            "",
        ));
        assert_eq!(e.key, "noise.broadcast.kind");
        assert!(e.message().contains("uniform"), "{e}");
        let e = err_of(&with(
            "[noise]\nprocess = { kind = \"gaussian\", scale = -1.0 }",
            "",
        ));
        assert_eq!(e.key, "noise.process.scale");
        let e = err_of(&PAPER.replace("kind = \"bias\"", "kind = \"ramp\"\nscale = 1.0"));
        assert_eq!(e.key, "attack.scale");
        // Valid: two SOSH methods with distinct names, inline calibration.
        let ok = with(
            det,
            &format!("{sosh}[[method]]\nkind = \"sosh\"\nhallucination = \"taylor1\""),
        );
        let exp = ExperimentConfig::from_toml_str(&ok)
            .unwrap()
            .validate()
            .unwrap();
        let names: Vec<String> = exp.methods.iter().map(|m| m.name()).collect();
        assert_eq!(
            names,
            ["sosh_taylor2", "sosh_taylor1", "none", "wmsr_standard"]
        );
        let e = err_of(&with(det, &format!("{sosh}{sosh}")));
        assert!(
            e.message().contains("sosh_taylor2") && e.message().contains("twice"),
            "{e}"
        );
    }

    #[test]
    fn type_errors_inside_tagged_tables_name_the_field() {
        let e = err_of(&PAPER.replace("kind = \"polygon\"", "kind = \"polygon\"\nradius = \"a\""));
        assert_eq!(e.key, "formation.radius", "{e}");
        let e = err_of(&PAPER.replace("f = 1", "f = true"));
        assert_eq!(e.key, "method[1].f", "{e}");
        let e = err_of(&PAPER.replace("seed = 1", "seed = \"x\""));
        assert_eq!(e.key, "seed", "{e}");
    }

    #[test]
    fn names_that_become_paths_are_checked() {
        let e = err_of(&PAPER.replace("name = \"t\"", "name = \"../x\""));
        assert_eq!(e.key, "name", "{e}");
        assert!(check_file_stem("k", "bias_k20.v2-a").is_ok());
        assert!(check_file_stem("k", &"a".repeat(MAX_LABEL_CHARS)).is_ok());
        let e = check_file_stem("k", &"a".repeat(MAX_LABEL_CHARS + 1)).unwrap_err();
        assert!(e.message().starts_with("is 101 characters long"), "{e}");
        for bad in ["", ".hidden", "a/b", "..", "a b"] {
            assert!(check_file_stem("k", bad).is_err(), "{bad:?}");
        }
        let e = err_of(&PAPER.replace("[metrics]", "[metrics]\nbootstrap = 1"));
        assert_eq!(e.key, "metrics.bootstrap", "{e}");
    }

    #[test]
    fn messages_are_one_line() {
        let e = err_of("name = \n");
        assert!(!e.to_string().contains('\n'), "{e}");
    }
}
