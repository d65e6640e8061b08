//! The [`Digraph`] type: validated directed simple graphs (arc `j → i` means agent `i`
//! receives from agent `j`), in- and out-neighbour CSR storage with `u32` indices, the
//! directed Laplacian L = D_in − A, strong connectivity and spanning-tree roots, and the
//! directed families (complete, ring, path, circulant, seeded Erdős–Rényi and k-in random
//! digraphs).

use std::collections::HashSet;

use faer::Mat;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::GraphError;
use crate::graph::Graph;

/// Directed, unweighted simple graph on nodes `0..n`: the communication digraph of agents
/// whose links need not be symmetric.
///
/// An arc `(j, i)` is written `j → i` and means that `i` *receives* from `j`: `j` is an
/// in-neighbour of `i`, and `i` an out-neighbour of `j`. Every method that updates an agent
/// reads its in-neighbours, so the in-neighbour lists are the primary storage.
///
/// * Arcs are stored as `(from, to)` pairs sorted lexicographically.
/// * In-neighbours of `i` are `in_csr().1[offsets[i]..offsets[i + 1]]`, sorted ascending,
///   as `u32` node numbers; out-neighbours likewise in [`out_csr`](Digraph::out_csr).
/// * Every digraph has `1 <= n <= u32::MAX` nodes and is simple: no loops and no repeated
///   arc. The two arcs `j → i` and `i → j` are distinct and may both be present.
///
/// [`Digraph::from_graph`] turns an undirected [`Graph`] into the digraph with both arcs of
/// every edge; its in-neighbour lists are then the graph's neighbour lists, element for
/// element and in the same order.
#[derive(Debug, Clone, PartialEq)]
pub struct Digraph {
    n: usize,
    arcs: Vec<(usize, usize)>,
    in_offsets: Vec<usize>,
    in_sources: Vec<u32>,
    out_offsets: Vec<usize>,
    out_targets: Vec<u32>,
}

/// `InvalidParameter` unless `value >= min`.
fn require_at_least(name: &'static str, value: usize, min: usize) -> Result<(), GraphError> {
    if value < min {
        return Err(GraphError::InvalidParameter {
            name,
            reason: format!("must be at least {min}, got {value}"),
        });
    }
    Ok(())
}

/// `InvalidParameter` unless `1 <= n <= u32::MAX`, so that every node fits a `u32`.
fn require_node_count(n: usize) -> Result<(), GraphError> {
    require_at_least("n", n, 1)?;
    if n > u32::MAX as usize {
        return Err(GraphError::InvalidParameter {
            name: "n",
            reason: format!("must be at most {} (u32 node numbers), got {n}", u32::MAX),
        });
    }
    Ok(())
}

/// `InvalidParameter` unless `p` is in `[0, 1]` (NaN rejected).
fn require_probability(p: f64) -> Result<(), GraphError> {
    if !(0.0..=1.0).contains(&p) {
        return Err(GraphError::InvalidParameter {
            name: "p",
            reason: format!("must be in [0, 1], got {p}"),
        });
    }
    Ok(())
}

/// CSR arrays of `lists`: node `v`'s list is `targets[offsets[v]..offsets[v + 1]]`, each
/// sorted ascending. `key` picks the owning node of an arc, `value` the listed node.
fn csr(
    n: usize,
    arcs: &[(usize, usize)],
    key: impl Fn(&(usize, usize)) -> usize,
    value: impl Fn(&(usize, usize)) -> usize,
) -> (Vec<usize>, Vec<u32>) {
    let mut offsets = vec![0usize; n + 1];
    for a in arcs {
        offsets[key(a) + 1] += 1;
    }
    for v in 0..n {
        offsets[v + 1] += offsets[v];
    }
    let mut fill = offsets[..n].to_vec();
    let mut targets = vec![0u32; arcs.len()];
    for a in arcs {
        let k = key(a);
        // In range by the constructors' checks (`n <= u32::MAX`).
        targets[fill[k]] = value(a) as u32;
        fill[k] += 1;
    }
    for v in 0..n {
        targets[offsets[v]..offsets[v + 1]].sort_unstable();
    }
    (offsets, targets)
}

impl Digraph {
    /// Builds the digraph from arcs already known to be valid: in range, no loops, no
    /// repeats. Only used by constructors that generate such arcs by construction.
    fn from_valid_arcs(n: usize, mut arcs: Vec<(usize, usize)>) -> Digraph {
        debug_assert!(n >= 1 && n <= u32::MAX as usize);
        debug_assert!(arcs.iter().all(|&(j, i)| j != i && j < n && i < n));
        arcs.sort_unstable();
        debug_assert!(arcs.windows(2).all(|w| w[0] != w[1]));
        let (in_offsets, in_sources) = csr(n, &arcs, |&(_, to)| to, |&(from, _)| from);
        let (out_offsets, out_targets) = csr(n, &arcs, |&(from, _)| from, |&(_, to)| to);
        Digraph {
            n,
            arcs,
            in_offsets,
            in_sources,
            out_offsets,
            out_targets,
        }
    }

    /// Digraph on `n` nodes with the given arcs `(from, to)`, i.e. `from → to`: `to`
    /// receives from `from`. Arcs may come in any order.
    ///
    /// # Errors
    /// * [`GraphError::InvalidParameter`] if `n == 0` or `n > u32::MAX`;
    /// * [`GraphError::OutOfRange`] if an endpoint is `>= n`;
    /// * [`GraphError::SelfLoop`] for an arc `(i, i)`;
    /// * [`GraphError::DuplicateArc`] if the same arc `(from, to)` repeats (the reverse
    ///   arc `(to, from)` is a different arc and is accepted).
    ///
    /// Arcs are checked in input order and the first problem found is reported.
    pub fn from_arcs(n: usize, arcs: &[(usize, usize)]) -> Result<Digraph, GraphError> {
        require_node_count(n)?;
        let mut seen = HashSet::with_capacity(arcs.len());
        for &(from, to) in arcs {
            for node in [from, to] {
                if node >= n {
                    return Err(GraphError::OutOfRange { node, n });
                }
            }
            if from == to {
                return Err(GraphError::SelfLoop { node: from });
            }
            if !seen.insert((from, to)) {
                return Err(GraphError::DuplicateArc { from, to });
            }
        }
        Ok(Digraph::from_valid_arcs(n, arcs.to_vec()))
    }

    /// The digraph with both arcs `i → j` and `j → i` of every edge of `g`. Its
    /// in-neighbours and out-neighbours of `i` both equal `g.neighbors(i)`, in the same
    /// (ascending) order, so a method run over in-neighbours visits the links in the order
    /// of the undirected run.
    ///
    /// # Panics
    /// If `g` has more than `u32::MAX` nodes.
    pub fn from_graph(g: &Graph) -> Digraph {
        let n = g.n_nodes();
        assert!(
            n <= u32::MAX as usize,
            "a digraph holds at most {} nodes, got {n}",
            u32::MAX
        );
        let arcs = g
            .edges()
            .iter()
            .flat_map(|&(i, j)| [(i, j), (j, i)])
            .collect();
        Digraph::from_valid_arcs(n, arcs)
    }

    /// Complete digraph on `n` nodes: every ordered pair of distinct nodes is an arc, so
    /// every node receives from every other node (`n(n − 1)` arcs).
    ///
    /// # Errors
    /// [`GraphError::InvalidParameter`] if `n == 0` or `n > u32::MAX`.
    pub fn complete(n: usize) -> Result<Digraph, GraphError> {
        require_node_count(n)?;
        let arcs = (0..n)
            .flat_map(|j| (0..n).filter(move |&i| i != j).map(move |i| (j, i)))
            .collect();
        Ok(Digraph::from_valid_arcs(n, arcs))
    }

    /// Directed ring: arcs `i → i+1 (mod n)`, so node `i` receives only from `i − 1
    /// (mod n)`. For `n = 2` this is the two arcs `0 → 1` and `1 → 0`.
    ///
    /// # Errors
    /// [`GraphError::InvalidParameter`] if `n < 2` or `n > u32::MAX`.
    pub fn ring(n: usize) -> Result<Digraph, GraphError> {
        require_at_least("n", n, 2)?;
        require_node_count(n)?;
        let arcs = (0..n).map(|i| (i, (i + 1) % n)).collect();
        Ok(Digraph::from_valid_arcs(n, arcs))
    }

    /// Directed path: arcs `i → i+1` for `i < n − 1`. Node 0 receives from nobody (it is
    /// the root every other node hears from, indirectly).
    ///
    /// # Errors
    /// [`GraphError::InvalidParameter`] if `n == 0` or `n > u32::MAX`.
    pub fn path(n: usize) -> Result<Digraph, GraphError> {
        require_node_count(n)?;
        let arcs = (1..n).map(|i| (i - 1, i)).collect();
        Ok(Digraph::from_valid_arcs(n, arcs))
    }

    /// Directed circulant: arcs `i → i+d (mod n)` for `d = 1..=k`, so node `i` receives
    /// from its `k` predecessors `i − 1, …, i − k (mod n)` and every in- and out-degree is
    /// `k`. `k = 1` is the [`ring`](Digraph::ring) and `k = n − 1` the
    /// [`complete`](Digraph::complete) digraph.
    ///
    /// # Errors
    /// [`GraphError::InvalidParameter`] unless `n <= u32::MAX` and `1 <= k < n` (a larger
    /// `k` would repeat arcs or make loops).
    pub fn circulant(n: usize, k: usize) -> Result<Digraph, GraphError> {
        require_node_count(n)?;
        if k < 1 || k >= n {
            return Err(GraphError::InvalidParameter {
                name: "k",
                reason: format!("must satisfy 1 <= k < n, got k = {k} with n = {n}"),
            });
        }
        let arcs = (0..n)
            .flat_map(|i| (1..=k).map(move |d| (i, (i + d) % n)))
            .collect();
        Ok(Digraph::from_valid_arcs(n, arcs))
    }

    /// Directed Erdős–Rényi D(n, p): each ordered pair `(from, to)` with `from ≠ to`,
    /// visited in lexicographic order, is an arc independently with probability `p`, using
    /// `ChaCha8Rng::seed_from_u64(seed)`. The same `(n, p, seed)` always gives the same
    /// digraph; `p = 0` gives the empty digraph and `p = 1` the complete one exactly.
    /// The arcs `i → j` and `j → i` are drawn independently, so links are one-way as often
    /// as not.
    ///
    /// # Errors
    /// [`GraphError::InvalidParameter`] if `n == 0`, `n > u32::MAX` or `p` is not in
    /// `[0, 1]` (NaN included).
    pub fn erdos_renyi(n: usize, p: f64, seed: u64) -> Result<Digraph, GraphError> {
        require_node_count(n)?;
        require_probability(p)?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut arcs = Vec::new();
        for from in 0..n {
            for to in 0..n {
                if from == to {
                    continue;
                }
                // Uniform draws lie in [0, 1), so `<` makes p = 0 and p = 1 exact.
                if rng.random::<f64>() < p {
                    arcs.push((from, to));
                }
            }
        }
        Ok(Digraph::from_valid_arcs(n, arcs))
    }

    /// Random k-in digraph: every node, in order `0..n`, receives from `k` distinct other
    /// nodes chosen uniformly at random, using `ChaCha8Rng::seed_from_u64(seed)`; every
    /// in-degree is exactly `k`, out-degrees vary. The senders of node `i` are drawn with
    /// Floyd's algorithm over the `n − 1` other nodes (`k` draws, `O(k²)` work per node),
    /// so the digraph is built in `O(n k²)` for any `n`. `k = n − 1` gives the complete
    /// digraph.
    ///
    /// # Errors
    /// [`GraphError::InvalidParameter`] if `n == 0`, `n > u32::MAX` or `k >= n`.
    pub fn random_k_in(n: usize, k: usize, seed: u64) -> Result<Digraph, GraphError> {
        require_node_count(n)?;
        if k >= n {
            return Err(GraphError::InvalidParameter {
                name: "k",
                reason: format!("must satisfy k < n, got k = {k} with n = {n}"),
            });
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut arcs = Vec::with_capacity(n * k);
        let mut picked: Vec<usize> = Vec::with_capacity(k);
        let others = n - 1;
        for to in 0..n {
            picked.clear();
            // Floyd: a uniform k-subset of 0..others.
            for top in others - k..others {
                let t = rng.random_range(0..=top);
                let v = if picked.contains(&t) { top } else { t };
                picked.push(v);
            }
            // Skip the receiver itself: 0..others maps onto the nodes other than `to`.
            arcs.extend(
                picked
                    .iter()
                    .map(|&v| (if v >= to { v + 1 } else { v }, to)),
            );
        }
        Ok(Digraph::from_valid_arcs(n, arcs))
    }

    /// Number of nodes N (always `>= 1`).
    pub fn n_nodes(&self) -> usize {
        self.n
    }

    /// Number of arcs.
    pub fn n_arcs(&self) -> usize {
        self.arcs.len()
    }

    /// The arcs as `(from, to)` pairs, sorted lexicographically.
    pub fn arcs(&self) -> &[(usize, usize)] {
        &self.arcs
    }

    /// In-neighbours of node `i` (the nodes `i` receives from), sorted ascending.
    ///
    /// # Panics
    /// If `i >= n_nodes()`.
    pub fn in_neighbors(&self, i: usize) -> &[u32] {
        assert!(i < self.n, "node {i} out of range for {} nodes", self.n);
        &self.in_sources[self.in_offsets[i]..self.in_offsets[i + 1]]
    }

    /// Out-neighbours of node `j` (the nodes that receive from `j`), sorted ascending.
    ///
    /// # Panics
    /// If `j >= n_nodes()`.
    pub fn out_neighbors(&self, j: usize) -> &[u32] {
        assert!(j < self.n, "node {j} out of range for {} nodes", self.n);
        &self.out_targets[self.out_offsets[j]..self.out_offsets[j + 1]]
    }

    /// In-degree of node `i` (the diagonal entry of D_in).
    ///
    /// # Panics
    /// If `i >= n_nodes()`.
    pub fn in_degree(&self, i: usize) -> usize {
        self.in_neighbors(i).len()
    }

    /// Out-degree of node `j`.
    ///
    /// # Panics
    /// If `j >= n_nodes()`.
    pub fn out_degree(&self, j: usize) -> usize {
        self.out_neighbors(j).len()
    }

    /// Largest in-degree (0 for a digraph without arcs). With a step `Δt <= 1 /
    /// max_in_degree()`, `I − Δt L` has non-negative entries and rows summing to one, so
    /// the attack-free update is a convex combination at every node.
    pub fn max_in_degree(&self) -> usize {
        (0..self.n).map(|i| self.in_degree(i)).max().unwrap_or(0)
    }

    /// Smallest in-degree. W-MSR trimming `F` values per side needs more than `2F`
    /// in-neighbours at a node for that node to be sure to keep one.
    pub fn min_in_degree(&self) -> usize {
        (0..self.n).map(|i| self.in_degree(i)).min().unwrap_or(0)
    }

    /// Whether the arc `from → to` is present. Returns `false` (rather than panicking) if
    /// either node is out of range, and for `from == to`.
    pub fn has_arc(&self, from: usize, to: usize) -> bool {
        // `from < n <= u32::MAX`, so the cast is exact.
        to < self.n && from < self.n && self.in_neighbors(to).binary_search(&(from as u32)).is_ok()
    }

    /// Whether every arc's reverse is present too, i.e. the digraph is an undirected graph
    /// in disguise.
    pub fn is_symmetric(&self) -> bool {
        self.arcs.iter().all(|&(from, to)| self.has_arc(to, from))
    }

    /// The undirected graph with an edge for every pair of opposite arcs, when the digraph
    /// [`is_symmetric`](Digraph::is_symmetric); `None` otherwise. Inverse of
    /// [`from_graph`](Digraph::from_graph).
    pub fn to_graph(&self) -> Option<Graph> {
        if !self.is_symmetric() {
            return None;
        }
        let edges: Vec<(usize, usize)> =
            self.arcs.iter().copied().filter(|&(a, b)| a < b).collect();
        // Valid by construction: in range, no loops, each pair once.
        Graph::from_edges(self.n, &edges).ok()
    }

    /// The digraph with every arc reversed (`i` now receives from its former
    /// out-neighbours).
    pub fn reversed(&self) -> Digraph {
        Digraph::from_valid_arcs(self.n, self.arcs.iter().map(|&(a, b)| (b, a)).collect())
    }

    /// CSR arrays `(offsets, sources)` of the in-neighbours: node `i` receives from
    /// `sources[offsets[i]..offsets[i + 1]]`, sorted ascending. `offsets` has length
    /// `n + 1` and `sources` length [`n_arcs`](Digraph::n_arcs); position `e` of `sources`
    /// numbers the link `sources[e] → i` for per-link state.
    pub fn in_csr(&self) -> (&[usize], &[u32]) {
        (&self.in_offsets, &self.in_sources)
    }

    /// CSR arrays `(offsets, targets)` of the out-neighbours: node `j` sends to
    /// `targets[offsets[j]..offsets[j + 1]]`, sorted ascending.
    pub fn out_csr(&self) -> (&[usize], &[u32]) {
        (&self.out_offsets, &self.out_targets)
    }

    /// Strongly connected components, numbered in a topological order of the condensation:
    /// component 0 receives from no other component, and an arc between two components
    /// always goes from the lower number to the higher. Returns `(count, component of each
    /// node)`. Iterative (Kosaraju), `O(n + arcs)`.
    pub fn strong_components(&self) -> (usize, Vec<usize>) {
        let n = self.n;
        // Pass 1: finishing order of a depth-first search along out-arcs.
        let mut order = Vec::with_capacity(n);
        let mut seen = vec![false; n];
        let mut stack: Vec<(usize, usize)> = Vec::new();
        for start in 0..n {
            if seen[start] {
                continue;
            }
            seen[start] = true;
            stack.push((start, 0));
            while let Some(&mut (v, ref mut next)) = stack.last_mut() {
                let out = self.out_neighbors(v);
                if let Some(&w) = out.get(*next) {
                    *next += 1;
                    let w = w as usize;
                    if !seen[w] {
                        seen[w] = true;
                        stack.push((w, 0));
                    }
                } else {
                    order.push(v);
                    stack.pop();
                }
            }
        }
        // Pass 2: along in-arcs, in decreasing finishing time; each search is one
        // component, found in topological order.
        const NONE: usize = usize::MAX;
        let mut comp = vec![NONE; n];
        let mut count = 0;
        let mut todo = Vec::new();
        for &start in order.iter().rev() {
            if comp[start] != NONE {
                continue;
            }
            comp[start] = count;
            todo.push(start);
            while let Some(v) = todo.pop() {
                for &w in self.in_neighbors(v) {
                    let w = w as usize;
                    if comp[w] == NONE {
                        comp[w] = count;
                        todo.push(w);
                    }
                }
            }
            count += 1;
        }
        (count, comp)
    }

    /// Whether every node reaches every other node along arcs (a single node counts).
    pub fn is_strongly_connected(&self) -> bool {
        self.strong_components().0 == 1
    }

    /// The nodes from which every node can be reached along arcs, ascending: the possible
    /// roots of a spanning out-tree. Nonempty iff the digraph has a rooted spanning tree,
    /// which is when consensus over in-neighbours can be reached without attackers (0 is
    /// then a simple eigenvalue of L) and exactly when the digraph is 1-robust. All nodes
    /// iff strongly connected.
    pub fn spanning_tree_roots(&self) -> Vec<usize> {
        let (count, comp) = self.strong_components();
        // The roots form the unique component that receives from no other one.
        let mut has_input = vec![false; count];
        for &(from, to) in &self.arcs {
            if comp[from] != comp[to] {
                has_input[comp[to]] = true;
            }
        }
        let sources: Vec<usize> = (0..count).filter(|&c| !has_input[c]).collect();
        match sources[..] {
            [c] => (0..self.n).filter(|&v| comp[v] == c).collect(),
            _ => Vec::new(),
        }
    }

    /// Whether some node reaches every node along arcs (see
    /// [`spanning_tree_roots`](Digraph::spanning_tree_roots)).
    pub fn has_spanning_tree(&self) -> bool {
        !self.spanning_tree_roots().is_empty()
    }

    /// Adjacency matrix A (`n × n`): `A_ij = 1` iff `j → i`, i.e. row `i` marks the nodes
    /// `i` receives from. Zero diagonal; symmetric iff the digraph is.
    pub fn adjacency(&self) -> Mat<f64> {
        let n = self.n;
        let mut a = Mat::zeros(n, n);
        for &(j, i) in &self.arcs {
            a[(i, j)] = 1.0;
        }
        a
    }

    /// In-degree matrix D_in = diag(Σ_j A_ij).
    pub fn in_degree_matrix(&self) -> Mat<f64> {
        let n = self.n;
        let mut d = Mat::zeros(n, n);
        for i in 0..n {
            d[(i, i)] = self.in_degree(i) as f64;
        }
        d
    }

    /// Directed (in-degree) Laplacian L = D_in − A:
    ///
    /// ```text
    /// L_ii = |N_i^in|,   L_ij = −1 if j → i,   0 otherwise
    /// (L x)_i = Σ_{j → i} (x_i − x_j)
    /// ```
    ///
    /// Every row sums to zero (`L·1 = 0`); L is not symmetric unless the digraph is, and
    /// for [`from_graph`](Digraph::from_graph) it equals [`Graph::laplacian`].
    pub fn laplacian(&self) -> Mat<f64> {
        let n = self.n;
        let mut l = Mat::zeros(n, n);
        for i in 0..n {
            l[(i, i)] = self.in_degree(i) as f64;
        }
        for &(j, i) in &self.arcs {
            l[(i, j)] = -1.0;
        }
        l
    }
}

#[cfg(test)]
mod tests;
