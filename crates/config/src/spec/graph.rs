//! `[graph]`: the communication graph's family and parameters, and its construction.

use super::*;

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
pub(super) fn check_arcs(n: usize, arcs: &[[usize; 2]]) -> Result<(), ConfigError> {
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
pub fn underlying_graph(d: &Digraph) -> Result<Graph, GraphError> {
    let mut edges: Vec<(usize, usize)> = d
        .arcs()
        .iter()
        .map(|&(a, b)| (a.min(b), a.max(b)))
        .collect();
    edges.sort_unstable();
    edges.dedup();
    Graph::from_edges(d.n_nodes(), &edges)
}
