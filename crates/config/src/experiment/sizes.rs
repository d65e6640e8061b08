//! Sizes of the graph and formation a config describes, known before either is built.

use super::*;

impl GraphSpec {
    /// Nodes, an upper bound on edges and the pairs looked at while building, computed
    /// without building (in `f64`, so no size can overflow), and the key that sizes them.
    pub fn size(&self) -> (f64, f64, f64, Factor) {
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
    pub fn dim(&self) -> (f64, Factor) {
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
pub fn rows_bytes(rows: &[Vec<f64>]) -> f64 {
    rows.iter().map(|r| 24.0 + 8.0 * r.len() as f64).sum()
}

/// Bytes one running trial keeps of an attack's replayed window: 8 per step, attacked agent
/// and coordinate.
pub fn replay_bytes(a: &AttackSpec, n: f64, steps: f64, dim: f64) -> f64 {
    match (a.kind, a.window) {
        (AttackKindSpec::Replay, Some([from, to])) if to >= from => {
            let len = ((to - from) as f64 + 1.0).min(steps + 1.0);
            let agents = a.random.as_ref().map_or(a.agents.len(), |r| r.count) as f64;
            8.0 * len * agents.min(n) * dim
        }
        _ => 0.0,
    }
}
