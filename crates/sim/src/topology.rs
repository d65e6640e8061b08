//! `[network.switching]`: networks that switch among listed graphs — on a period, at listed
//! steps, or as a Markov chain drawn from the trial's own stream — and the per-trial state
//! that marks, each step, the links outside the current graph [`Arrival::Absent`].
//!
//! The experiment's links keep one slot layout: the CSR links of the top-level `[graph]`, the
//! union of the listed graphs (the universe). Each listed graph is a precomputed mask over
//! those links, so a step costs one pass over the links' arrivals.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sosh_graph::Graph;
use sosh_mitigate::Arrival;

use crate::spec::{ConfigError, SwitchingSpec};

/// Largest number of listed graphs.
pub const MAX_GRAPHS: usize = 1000;

/// Tolerance on a Markov row's sum.
const ROW_SUM_TOLERANCE: f64 = 1e-9;

/// When the graph changes.
#[derive(Debug, Clone, PartialEq)]
pub enum Schedule {
    /// Graph `(k / period) mod len`.
    Period(usize),
    /// Switch steps, strictly ascending.
    At(Vec<usize>),
    /// Cumulative rows of the transition matrix, and the graph at step 0.
    Markov {
        /// `cumulative[i][j] = Σ_{m <= j} P[i][m]`.
        cumulative: Vec<Vec<f64>>,
        /// The graph at step 0.
        initial: usize,
    },
}

/// The checked switching model: per listed graph its mask over the universe's CSR links,
/// and the schedule.
#[derive(Debug, Clone, PartialEq)]
pub struct Switching {
    /// `present[g][l]`: whether CSR link `l` of the universe is in graph `g`.
    present: Vec<Vec<bool>>,
    schedule: Schedule,
}

/// The stream of a trial's Markov switching (`2⁶² + trial` of the seed).
pub fn switching_rng(seed: u64, trial: usize) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream((1u64 << 62) + trial as u64);
    rng
}

const KEY: &str = "network.switching";

/// The schedule of `[network.switching]` over its `len` graphs: exactly one of `period`,
/// `at` or `markov` (with its `initial` graph), checked.
fn schedule(spec: &SwitchingSpec, len: usize) -> Result<Schedule, ConfigError> {
    let given = [
        spec.period.is_some(),
        spec.at.is_some(),
        spec.markov.is_some(),
    ];
    if given.iter().filter(|&&g| g).count() != 1 {
        let key = match given {
            [true, true, _] => "at",
            [_, _, true] => "markov",
            _ => "period",
        };
        return Err(ConfigError::new(
            format!("{KEY}.{key}"),
            "give exactly one of period, at or markov",
        ));
    }
    if spec.initial.is_some() && spec.markov.is_none() {
        return Err(ConfigError::new(
            format!("{KEY}.initial"),
            "only with markov (a period or at schedule starts at graph 0)",
        ));
    }
    Ok(if let Some(p) = spec.period {
        if p == 0 {
            return Err(ConfigError::new(
                format!("{KEY}.period"),
                "must be >= 1 step, got 0",
            ));
        }
        Schedule::Period(p)
    } else if let Some(at) = &spec.at {
        if at.is_empty() {
            return Err(ConfigError::new(
                format!("{KEY}.at"),
                "must list at least one switch step",
            ));
        }
        if at[0] == 0 {
            return Err(ConfigError::new(
                format!("{KEY}.at[0]"),
                "must be >= 1, got 0 (list the graph of step 0 first instead)",
            ));
        }
        if let Some(i) = (1..at.len()).find(|&i| at[i] <= at[i - 1]) {
            return Err(ConfigError::new(
                format!("{KEY}.at[{i}]"),
                format!(
                    "switch steps must be strictly ascending, got {} after {}",
                    at[i],
                    at[i - 1]
                ),
            ));
        }
        Schedule::At(at.clone())
    } else {
        let rows = spec.markov.as_ref().expect("exactly one is given");
        Schedule::Markov {
            cumulative: check_markov(rows, len)?,
            initial: match spec.initial {
                Some(i) if i >= len => {
                    return Err(ConfigError::new(
                        format!("{KEY}.initial"),
                        format!("must be a graph index in 0..={}, got {i}", len - 1),
                    ));
                }
                i => i.unwrap_or(0),
            },
        }
    })
}

impl Switching {
    /// Checks `[network.switching]` against the universe graph (the top-level `[graph]`).
    pub fn from_spec(spec: &SwitchingSpec, universe: &Graph) -> Result<Switching, ConfigError> {
        let len = spec.graphs.len();
        if len == 0 || len > MAX_GRAPHS {
            return Err(ConfigError::new(
                format!("{KEY}.graphs"),
                format!("must list 1..={MAX_GRAPHS} graphs, got {len}"),
            ));
        }
        let schedule = schedule(spec, len)?;
        let n = universe.n_nodes();
        let (offsets, targets) = universe.csr();
        let mut present = Vec::with_capacity(len);
        let mut covered = vec![false; targets.len()];
        for (g, gs) in spec.graphs.iter().enumerate() {
            let key = format!("{KEY}.graphs[{g}]");
            let graph = gs.build().map_err(|e| {
                let rest = e.key.strip_prefix("graph").unwrap_or("");
                ConfigError::with_kind(format!("{key}{rest}"), e.kind)
            })?;
            if graph.n_nodes() != n {
                return Err(ConfigError::new(
                    key,
                    format!(
                        "every listed graph must have the agents of [graph], N = {n}, got {}",
                        graph.n_nodes()
                    ),
                ));
            }
            let mut mask = vec![false; targets.len()];
            let mut links = 0;
            for i in 0..n {
                for l in offsets[i]..offsets[i + 1] {
                    if graph.has_edge(i, targets[l]) {
                        mask[l] = true;
                        covered[l] = true;
                        links += 1;
                    }
                }
            }
            if links != 2 * graph.n_edges() {
                let &(a, b) = graph
                    .edges()
                    .iter()
                    .find(|&&(a, b)| !universe.has_edge(a, b))
                    .expect("an edge outside the universe");
                return Err(ConfigError::new(
                    key,
                    format!(
                        "has the edge ({a}, {b}), which [graph] lacks: [graph] must be the union of the listed graphs"
                    ),
                ));
            }
            present.push(mask);
        }
        if let Some(l) = covered.iter().position(|&c| !c) {
            let i = offsets.partition_point(|&o| o <= l) - 1;
            return Err(ConfigError::new(
                format!("{KEY}.graphs"),
                format!(
                    "no listed graph has the edge ({}, {}) of [graph]: [graph] must be the union of the listed graphs",
                    i.min(targets[l]),
                    i.max(targets[l])
                ),
            ));
        }
        Ok(Switching { present, schedule })
    }

    /// Number of listed graphs.
    pub fn len(&self) -> usize {
        self.present.len()
    }

    /// Whether no graph is listed (never, for a checked model).
    pub fn is_empty(&self) -> bool {
        self.present.is_empty()
    }

    /// The schedule.
    pub fn schedule(&self) -> &Schedule {
        &self.schedule
    }

    /// Whether CSR link `l` of the universe is in graph `g`.
    pub fn present(&self, g: usize, l: usize) -> bool {
        self.present[g][l]
    }

    /// A trial's state, from its own stream of `seed` (drawn from only by a Markov chain).
    pub fn trial(&self, seed: u64, trial: usize) -> SwitchingState<'_> {
        let (current, rng) = match &self.schedule {
            Schedule::Markov { initial, .. } => (*initial, Some(switching_rng(seed, trial))),
            _ => (0, None),
        };
        SwitchingState {
            model: self,
            current,
            next_at: 0,
            rng,
        }
    }

    /// Warnings: the union of the graphs the network can be left with is not connected —
    /// over the graphs a schedule visits in `steps` steps (one cycle of the list, or fewer
    /// when the run ends first), or over each recurrent class of the Markov chain reachable
    /// from its initial graph. A disconnected listed graph alone warns of nothing.
    pub fn warnings(&self, universe: &Graph, steps: usize) -> Vec<String> {
        let len = self.len();
        let mut out = Vec::new();
        match &self.schedule {
            Schedule::Period(p) => {
                let visited = len.min(steps.div_ceil(*p).max(1));
                let set: Vec<usize> = (0..visited).collect();
                if !self.union_connected(universe, &set) {
                    out.push(format!(
                        "{KEY}.period: the union of the graphs {set:?} the schedule visits (one cycle, or until step {steps}) is not connected, so the agents can never all agree"
                    ));
                }
            }
            Schedule::At(at) => {
                let switches = at.iter().filter(|&&s| s < steps).count();
                let visited = len.min(switches + 1);
                let set: Vec<usize> = (0..visited).collect();
                if !self.union_connected(universe, &set) {
                    out.push(format!(
                        "{KEY}.at: the union of the graphs {set:?} the schedule visits (one cycle, or until step {steps}) is not connected, so the agents can never all agree"
                    ));
                }
            }
            Schedule::Markov {
                cumulative,
                initial,
            } => {
                for class in recurrent_classes(cumulative, *initial) {
                    if !self.union_connected(universe, &class) {
                        out.push(format!(
                            "{KEY}.markov: the union of the graphs {class:?} (a recurrent class of the chain, reachable from graph {initial}) is not connected, so the agents can end up never all agreeing"
                        ));
                    }
                }
            }
        }
        out
    }

    /// Whether the union of graphs `set` connects every agent of the universe.
    fn union_connected(&self, universe: &Graph, set: &[usize]) -> bool {
        let n = universe.n_nodes();
        let (offsets, targets) = universe.csr();
        let mut parent: Vec<usize> = (0..n).collect();
        fn root(parent: &mut [usize], mut a: usize) -> usize {
            while parent[a] != a {
                parent[a] = parent[parent[a]];
                a = parent[a];
            }
            a
        }
        let mut parts = n;
        for i in 0..n {
            for l in offsets[i]..offsets[i + 1] {
                if set.iter().any(|&g| self.present[g][l]) {
                    let (a, b) = (root(&mut parent, i), root(&mut parent, targets[l]));
                    if a != b {
                        parent[a] = b;
                        parts -= 1;
                    }
                }
            }
        }
        parts <= 1
    }
}

/// Checks a Markov matrix (`len × len`, entries finite and `>= 0`, rows summing to 1) and
/// returns its cumulative rows.
fn check_markov(rows: &[Vec<f64>], len: usize) -> Result<Vec<Vec<f64>>, ConfigError> {
    if rows.len() != len {
        return Err(ConfigError::new(
            format!("{KEY}.markov"),
            format!(
                "must have one row per listed graph ({len}), got {}",
                rows.len()
            ),
        ));
    }
    let mut cumulative = Vec::with_capacity(len);
    for (i, row) in rows.iter().enumerate() {
        let key = format!("{KEY}.markov[{i}]");
        if row.len() != len {
            return Err(ConfigError::new(
                key,
                format!("must have {len} entries, got {}", row.len()),
            ));
        }
        if let Some(j) = row.iter().position(|p| !(p.is_finite() && *p >= 0.0)) {
            return Err(ConfigError::new(
                format!("{key}[{j}]"),
                format!("must be a probability >= 0, got {}", row[j]),
            ));
        }
        let sum: f64 = row.iter().sum();
        if (sum - 1.0).abs() > ROW_SUM_TOLERANCE {
            return Err(ConfigError::new(
                key,
                format!("must sum to 1 (a row-stochastic matrix), got {sum}"),
            ));
        }
        let mut acc = 0.0;
        cumulative.push(
            row.iter()
                .map(|p| {
                    acc += p;
                    acc
                })
                .collect(),
        );
    }
    Ok(cumulative)
}

/// The recurrent classes of the chain (cumulative rows) reachable from `initial`, each
/// sorted, in order of their smallest graph.
fn recurrent_classes(cumulative: &[Vec<f64>], initial: usize) -> Vec<Vec<usize>> {
    let len = cumulative.len();
    let edge = |i: usize, j: usize| {
        let before = if j == 0 { 0.0 } else { cumulative[i][j - 1] };
        cumulative[i][j] > before
    };
    // reach[i][j]: j reachable from i in zero or more steps.
    let mut reach = vec![vec![false; len]; len];
    for (i, row) in reach.iter_mut().enumerate() {
        let mut stack = vec![i];
        row[i] = true;
        while let Some(a) = stack.pop() {
            for b in 0..len {
                if !row[b] && edge(a, b) {
                    row[b] = true;
                    stack.push(b);
                }
            }
        }
    }
    let mut classes: Vec<Vec<usize>> = Vec::new();
    for i in (0..len).filter(|&i| reach[initial][i]) {
        // Recurrent: every state reachable from i reaches i back.
        let recurrent = (0..len).all(|j| !reach[i][j] || reach[j][i]);
        if recurrent && !classes.iter().any(|c| c.contains(&i)) {
            classes.push((0..len).filter(|&j| reach[i][j]).collect());
        }
    }
    classes
}

/// The switching network of one trial: the current graph, and what marks its absent links.
pub struct SwitchingState<'a> {
    model: &'a Switching,
    current: usize,
    /// Index of the next switch step of an `at` schedule.
    next_at: usize,
    rng: Option<ChaCha8Rng>,
}

impl SwitchingState<'_> {
    /// Moves to step `k` (called for `k = 0, 1, 2, ...` in turn) and returns its graph.
    pub fn advance(&mut self, k: usize) -> usize {
        let len = self.model.len();
        match &self.model.schedule {
            Schedule::Period(p) => self.current = (k / p) % len,
            Schedule::At(at) => {
                while self.next_at < at.len() && at[self.next_at] <= k {
                    self.next_at += 1;
                    self.current = (self.current + 1) % len;
                }
            }
            Schedule::Markov { cumulative, .. } => {
                if k > 0 {
                    let u: f64 = self.rng.as_mut().expect("a Markov stream").random();
                    let row = &cumulative[self.current];
                    // The first j with u < F(j); rounding in the last entry goes to the
                    // last graph with positive probability.
                    self.current = row.iter().position(|&c| u < c).unwrap_or_else(|| {
                        (0..len)
                            .rev()
                            .find(|&j| row[j] > if j == 0 { 0.0 } else { row[j - 1] })
                            .expect("a row summing to 1")
                    });
                }
            }
        }
        self.current
    }

    /// The current graph.
    pub fn current(&self) -> usize {
        self.current
    }

    /// Step `k`: moves to its graph and marks the links outside it `Absent` in `arrivals`
    /// (one entry per CSR link of the universe).
    pub fn mark(&mut self, k: usize, arrivals: &mut [Arrival]) {
        let g = self.advance(k);
        for (a, &p) in arrivals.iter_mut().zip(&self.model.present[g]) {
            if !p {
                *a = Arrival::Absent;
            }
        }
    }
}
