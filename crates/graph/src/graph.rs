//! The [`Graph`] type: validated undirected simple graphs, their standard constructor
//! families (complete, cycle, path, star, grid, circulant, Erdős–Rényi, random geometric)
//! and CSR neighbour storage.

use std::collections::HashSet;
use std::sync::OnceLock;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::GraphError;

/// Undirected, unweighted simple graph on nodes `0..n` — the communication graph
/// 𝒢 = (𝒱, ℰ) of the paper's system model.
///
/// Neighbour lists are kept in CSR form, each sorted ascending, with 4-byte neighbour
/// indices (for graphs of at most 2³² nodes): 4 bytes per directed link and 8 per node. The
/// edge list ([`Graph::edges`]) and the lists as `usize` ([`Graph::neighbors`],
/// [`Graph::csr`]) are made from them on first use and kept; [`Graph::csr_u32`] reads the
/// stored lists. Edges are `(i, j)` with `i < j`, sorted lexicographically. Every graph has
/// `n >= 1` nodes. All constructors validate their input, so a `Graph` is always simple (no
/// loops, no repeated edges).
#[derive(Debug, Clone)]
pub struct Graph {
    n: usize,
    offsets: Vec<usize>,
    /// Neighbour indices as `u32`; empty when `n` exceeds that range (then `wide` is made
    /// at construction).
    narrow: Vec<u32>,
    wide: OnceLock<Vec<usize>>,
    edges: OnceLock<Vec<(usize, usize)>>,
}

impl PartialEq for Graph {
    /// Same nodes and the same neighbour lists (however they are stored).
    fn eq(&self, other: &Graph) -> bool {
        self.n == other.n
            && self.offsets == other.offsets
            && if self.narrow.is_empty() == other.narrow.is_empty() && !self.narrow.is_empty() {
                self.narrow == other.narrow
            } else {
                self.csr().1 == other.csr().1
            }
    }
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

/// Sorts each CSR neighbour list ascending.
fn sort_lists<T: Ord>(targets: &mut [T], offsets: &[usize]) {
    for w in offsets.windows(2) {
        let list = &mut targets[w[0]..w[1]];
        list.sort_unstable();
        debug_assert!(list.windows(2).all(|p| p[0] < p[1]), "repeated edge");
    }
}

/// Whether node indices of a graph of `n` nodes fit the 4-byte lists.
fn narrow_fits(n: usize) -> bool {
    u32::try_from(n).is_ok()
}

impl Graph {
    /// Builds the graph from edges already known to be valid, in range and unique with
    /// `i < j`; only used by constructors that generate such edges by construction.
    fn from_valid_edges(n: usize, edges: Vec<(usize, usize)>) -> Graph {
        Graph::from_edge_fn(n, || edges.iter().copied())
    }

    /// Builds the graph from `edges()`, called twice (once to count degrees, once to fill
    /// the lists), which yields valid edges: in range, unique, `i < j`, in any order. No
    /// edge list is held beside the lists.
    fn from_edge_fn<I: Iterator<Item = (usize, usize)>>(n: usize, edges: impl Fn() -> I) -> Graph {
        let mut offsets = vec![0usize; n + 1];
        for (i, j) in edges() {
            debug_assert!(i < j && j < n);
            offsets[i + 1] += 1;
            offsets[j + 1] += 1;
        }
        for v in 0..n {
            offsets[v + 1] += offsets[v];
        }
        let links = offsets[n];
        let mut fill = offsets[..n].to_vec();
        if narrow_fits(n) {
            let mut narrow = vec![0u32; links];
            for (i, j) in edges() {
                // In range: `i, j < n <= u32::MAX`.
                narrow[fill[i]] = j as u32;
                fill[i] += 1;
                narrow[fill[j]] = i as u32;
                fill[j] += 1;
            }
            drop(fill);
            sort_lists(&mut narrow, &offsets);
            Graph {
                n,
                offsets,
                narrow,
                wide: OnceLock::new(),
                edges: OnceLock::new(),
            }
        } else {
            let mut wide = vec![0usize; links];
            for (i, j) in edges() {
                wide[fill[i]] = j;
                fill[i] += 1;
                wide[fill[j]] = i;
                fill[j] += 1;
            }
            drop(fill);
            sort_lists(&mut wide, &offsets);
            Graph {
                n,
                offsets,
                narrow: Vec::new(),
                wide: OnceLock::from(wide),
                edges: OnceLock::new(),
            }
        }
    }

    /// Graph on `n` nodes with the given undirected edges (in any order, either
    /// orientation).
    ///
    /// # Errors
    /// * [`GraphError::InvalidParameter`] if `n == 0`;
    /// * [`GraphError::OutOfRange`] if an endpoint is `>= n`;
    /// * [`GraphError::SelfLoop`] for an edge `(i, i)`;
    /// * [`GraphError::DuplicateEdge`] if an edge repeats, where `(j, i)` repeats `(i, j)`.
    ///
    /// Edges are checked in input order and the first problem found is reported.
    pub fn from_edges(n: usize, edges: &[(usize, usize)]) -> Result<Graph, GraphError> {
        require_at_least("n", n, 1)?;
        let mut seen = HashSet::with_capacity(edges.len());
        let mut normalised = Vec::with_capacity(edges.len());
        for &(a, b) in edges {
            for node in [a, b] {
                if node >= n {
                    return Err(GraphError::OutOfRange { node, n });
                }
            }
            if a == b {
                return Err(GraphError::SelfLoop { node: a });
            }
            let (i, j) = (a.min(b), a.max(b));
            if !seen.insert((i, j)) {
                return Err(GraphError::DuplicateEdge { i, j });
            }
            normalised.push((i, j));
        }
        Ok(Graph::from_valid_edges(n, normalised))
    }

    /// Complete graph K_n: every pair of distinct nodes is adjacent.
    ///
    /// # Errors
    /// [`GraphError::InvalidParameter`] if `n == 0`.
    pub fn complete(n: usize) -> Result<Graph, GraphError> {
        require_at_least("n", n, 1)?;
        Ok(Graph::from_edge_fn(n, || {
            (0..n).flat_map(move |i| (i + 1..n).map(move |j| (i, j)))
        }))
    }

    /// Cycle C_n: `i ~ i+1 (mod n)`.
    ///
    /// # Errors
    /// [`GraphError::InvalidParameter`] if `n < 3` (smaller "cycles" would need a loop
    /// or a doubled edge).
    pub fn cycle(n: usize) -> Result<Graph, GraphError> {
        require_at_least("n", n, 3)?;
        Ok(Graph::from_edge_fn(n, || {
            (0..n).map(move |i| ordered(i, (i + 1) % n))
        }))
    }

    /// Path P_n: `i ~ i+1` for `i < n - 1`.
    ///
    /// # Errors
    /// [`GraphError::InvalidParameter`] if `n == 0`.
    pub fn path(n: usize) -> Result<Graph, GraphError> {
        require_at_least("n", n, 1)?;
        Ok(Graph::from_edge_fn(n, || (1..n).map(|j| (j - 1, j))))
    }

    /// Star S_n with hub node 0 joined to every other node.
    ///
    /// # Errors
    /// [`GraphError::InvalidParameter`] if `n < 2`.
    pub fn star(n: usize) -> Result<Graph, GraphError> {
        require_at_least("n", n, 2)?;
        Ok(Graph::from_edge_fn(n, || (1..n).map(|j| (0, j))))
    }

    /// `rows × cols` 4-neighbour grid; cell `(r, c)` is node `r * cols + c`, matching
    /// [`Formation::grid`](crate::Formation::grid). Has `2·rows·cols − rows − cols` edges.
    ///
    /// # Errors
    /// [`GraphError::InvalidParameter`] if `rows == 0` or `cols == 0`.
    pub fn grid(rows: usize, cols: usize) -> Result<Graph, GraphError> {
        require_at_least("rows", rows, 1)?;
        require_at_least("cols", cols, 1)?;
        let mut edges = Vec::with_capacity(2 * rows * cols);
        for r in 0..rows {
            for c in 0..cols {
                let v = r * cols + c;
                if c + 1 < cols {
                    edges.push((v, v + 1));
                }
                if r + 1 < rows {
                    edges.push((v, v + cols));
                }
            }
        }
        Ok(Graph::from_valid_edges(rows * cols, edges))
    }

    /// Circulant ring lattice: `i ~ i ± d (mod n)` for `d = 1..=k`, so every node has
    /// degree `2k`. `k = 1` is the cycle.
    ///
    /// # Errors
    /// [`GraphError::InvalidParameter`] unless `1 <= k` and `2k < n`; beyond that the
    /// offsets `d` and `n − d` would coincide and produce repeated edges.
    pub fn circulant(n: usize, k: usize) -> Result<Graph, GraphError> {
        // `k >= ⌈n/2⌉` is `2k >= n` without overflowing for a huge k.
        if k < 1 || k >= n.div_ceil(2) {
            return Err(GraphError::InvalidParameter {
                name: "k",
                reason: format!("must satisfy 1 <= k and 2k < n, got k = {k} with n = {n}"),
            });
        }
        Ok(Graph::from_edge_fn(n, || {
            (0..n).flat_map(move |i| (1..=k).map(move |d| ordered(i, (i + d) % n)))
        }))
    }

    /// Erdős–Rényi G(n, p): each pair `i < j` (visited in lexicographic order) is an edge
    /// independently with probability `p`, using `ChaCha8Rng::seed_from_u64(seed)`, so the
    /// same `(n, p, seed)` always gives the same graph. `p = 0` gives the empty graph and
    /// `p = 1` the complete graph exactly.
    ///
    /// # Errors
    /// [`GraphError::InvalidParameter`] if `n == 0` or `p` is not in `[0, 1]` (NaN included).
    pub fn erdos_renyi(n: usize, p: f64, seed: u64) -> Result<Graph, GraphError> {
        require_at_least("n", n, 1)?;
        if !(0.0..=1.0).contains(&p) {
            return Err(GraphError::InvalidParameter {
                name: "p",
                reason: format!("must be in [0, 1], got {p}"),
            });
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut edges = Vec::new();
        for i in 0..n {
            for j in i + 1..n {
                // Uniform draws lie in [0, 1), so `<` makes p = 0 and p = 1 exact.
                if rng.random::<f64>() < p {
                    edges.push((i, j));
                }
            }
        }
        Ok(Graph::from_valid_edges(n, edges))
    }

    /// Random geometric graph: `n` points drawn uniformly in `[0, 1]²` (point `i` takes the
    /// `2i`-th and `2i+1`-th draws of `ChaCha8Rng::seed_from_u64(seed)` as `x`, `y`), with an
    /// edge whenever the Euclidean distance is `<= radius`.
    ///
    /// # Errors
    /// [`GraphError::InvalidParameter`] if `n == 0` or `radius` is negative or not finite.
    pub fn random_geometric(n: usize, radius: f64, seed: u64) -> Result<Graph, GraphError> {
        require_at_least("n", n, 1)?;
        if !(radius.is_finite() && radius >= 0.0) {
            return Err(GraphError::InvalidParameter {
                name: "radius",
                reason: format!("must be finite and non-negative, got {radius}"),
            });
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let points: Vec<(f64, f64)> = (0..n)
            .map(|_| {
                let x = rng.random::<f64>();
                let y = rng.random::<f64>();
                (x, y)
            })
            .collect();
        let r2 = radius * radius;
        // Points bucketed in square cells of side ≥ radius: a pair within the radius lies in
        // the same or adjacent cells, so the search is O(n + edges), not O(n²); the edge set
        // (and, after sorting, the graph) is that of the all-pairs test.
        let cells = ((1.0 / radius.max(1e-300)).floor() as usize).clamp(1, 1 << 12);
        let cell_of = |v: f64| ((v * cells as f64) as usize).min(cells - 1);
        let mut bucket: Vec<Vec<usize>> = vec![Vec::new(); cells * cells];
        for (i, &(x, y)) in points.iter().enumerate() {
            bucket[cell_of(y) * cells + cell_of(x)].push(i);
        }
        let mut edges = Vec::new();
        for (i, &(x, y)) in points.iter().enumerate() {
            let (cx, cy) = (cell_of(x), cell_of(y));
            for ny in cy.saturating_sub(1)..=(cy + 1).min(cells - 1) {
                for nx in cx.saturating_sub(1)..=(cx + 1).min(cells - 1) {
                    for &j in &bucket[ny * cells + nx] {
                        if j <= i {
                            continue;
                        }
                        let (dx, dy) = (x - points[j].0, y - points[j].1);
                        // Squared distances avoid a sqrt per pair.
                        if dx * dx + dy * dy <= r2 {
                            edges.push((i, j));
                        }
                    }
                }
            }
        }
        Ok(Graph::from_valid_edges(n, edges))
    }

    /// Number of nodes N (always `>= 1`).
    pub fn n_nodes(&self) -> usize {
        self.n
    }

    /// Number of undirected edges m = |ℰ|.
    pub fn n_edges(&self) -> usize {
        self.offsets[self.n] / 2
    }

    /// The edges as `(i, j)` with `i < j`, sorted lexicographically. This order fixes the
    /// row order of [`incidence`](Graph::incidence) and hence of the stacked error in
    /// eq. `global_error_stack`. Made from the neighbour lists on first use (16 bytes per
    /// edge) and kept.
    pub fn edges(&self) -> &[(usize, usize)] {
        self.edges.get_or_init(|| {
            let mut edges = Vec::with_capacity(self.n_edges());
            for i in 0..self.n {
                let links = self.offsets[i]..self.offsets[i + 1];
                if self.narrow.is_empty() {
                    let later = self.csr().1[links].iter().filter(|&&j| j > i);
                    edges.extend(later.map(|&j| (i, j)));
                } else {
                    let later = self.narrow[links].iter().map(|&j| j as usize);
                    edges.extend(later.filter(|&j| j > i).map(|j| (i, j)));
                }
            }
            edges
        })
    }

    /// The neighbour lists as `usize`, made from the stored ones on first use and kept.
    fn wide(&self) -> &[usize] {
        self.wide
            .get_or_init(|| self.narrow.iter().map(|&j| j as usize).collect())
    }

    /// Neighbours of node `i`, sorted ascending (from the `usize` lists, made on first use:
    /// 8 bytes per directed link).
    ///
    /// # Panics
    /// If `i >= n_nodes()`.
    pub fn neighbors(&self, i: usize) -> &[usize] {
        assert!(i < self.n, "node {i} out of range for {} nodes", self.n);
        &self.wide()[self.offsets[i]..self.offsets[i + 1]]
    }

    /// Degree of node `i` (the diagonal entry D_ii of eq. `laplacian`).
    ///
    /// # Panics
    /// If `i >= n_nodes()`.
    pub fn degree(&self, i: usize) -> usize {
        assert!(i < self.n, "node {i} out of range for {} nodes", self.n);
        self.offsets[i + 1] - self.offsets[i]
    }

    /// Largest node degree (0 for an edgeless graph).
    pub fn max_degree(&self) -> usize {
        (0..self.n).map(|i| self.degree(i)).max().unwrap_or(0)
    }

    /// Whether `i` and `j` are adjacent. Symmetric in its arguments; returns `false`
    /// (rather than panicking) if either node is out of range, and for `i == j`.
    pub fn has_edge(&self, i: usize, j: usize) -> bool {
        if i >= self.n || j >= self.n {
            return false;
        }
        let links = self.offsets[i]..self.offsets[i + 1];
        match u32::try_from(j) {
            Ok(j32) if !self.narrow.is_empty() => self.narrow[links].binary_search(&j32).is_ok(),
            _ => self.neighbors(i).binary_search(&j).is_ok(),
        }
    }

    /// Whether the graph is connected; a single node counts as connected.
    pub fn is_connected(&self) -> bool {
        self.components() == 1
    }

    /// Number of connected components (equal to the multiplicity of eigenvalue 0 of L).
    pub fn components(&self) -> usize {
        let mut seen = vec![false; self.n];
        let mut stack = Vec::new();
        let mut count = 0;
        for start in 0..self.n {
            if seen[start] {
                continue;
            }
            count += 1;
            seen[start] = true;
            stack.push(start);
            while let Some(v) = stack.pop() {
                let links = self.offsets[v]..self.offsets[v + 1];
                let mut visit = |w: usize| {
                    if !seen[w] {
                        seen[w] = true;
                        stack.push(w);
                    }
                };
                if self.narrow.is_empty() {
                    self.neighbors(v).iter().for_each(|&w| visit(w));
                } else {
                    self.narrow[links].iter().for_each(|&w| visit(w as usize));
                }
            }
        }
        count
    }

    /// Bytes a graph of `n` nodes and `links` directed links (twice its edges) holds: the
    /// CSR offsets (8 per node) and the 4-byte neighbour indices (4 per link). In `f64`, so
    /// no size overflows.
    pub fn estimated_bytes(n: f64, links: f64) -> f64 {
        8.0 * (n + 1.0) + 4.0 * links
    }

    /// Bytes that [`Graph::csr`] and [`Graph::neighbors`] add on first use beyond
    /// [`Graph::estimated_bytes`]: the neighbour indices as `usize` (8 per link).
    /// [`Graph::edges`] adds as much again.
    pub fn wide_view_bytes(_n: f64, links: f64) -> f64 {
        8.0 * links
    }

    /// CSR arrays `(offsets, targets)`: the neighbours of `i` are
    /// `targets[offsets[i]..offsets[i + 1]]`, sorted ascending. `offsets` has length
    /// `n + 1` and `targets` length `2m`.
    /// The `usize` lists are made on first use (8 bytes per link) and kept.
    pub fn csr(&self) -> (&[usize], &[usize]) {
        (&self.offsets, self.wide())
    }

    /// The stored CSR arrays `(offsets, targets)` with 4-byte neighbour indices, as
    /// [`Graph::csr`] without making its `usize` copy; `None` for a graph of more than 2³²
    /// nodes.
    pub fn csr_u32(&self) -> Option<(&[usize], &[u32])> {
        (!self.narrow.is_empty() || self.offsets[self.n] == 0 && narrow_fits(self.n))
            .then_some((&self.offsets[..], &self.narrow[..]))
    }
}

/// The pair with the smaller node first.
fn ordered(a: usize, b: usize) -> (usize, usize) {
    (a.min(b), a.max(b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bucketed_random_geometric_equals_the_all_pairs_test() {
        for (n, radius, seed) in [(300, 0.1, 1), (200, 0.37, 2), (50, 0.0, 3), (40, 2.0, 4)] {
            let g = Graph::random_geometric(n, radius, seed).unwrap();
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let pts: Vec<(f64, f64)> = (0..n)
                .map(|_| (rng.random::<f64>(), rng.random::<f64>()))
                .collect();
            let mut brute = Vec::new();
            for i in 0..n {
                for j in i + 1..n {
                    let (dx, dy) = (pts[i].0 - pts[j].0, pts[i].1 - pts[j].1);
                    if dx * dx + dy * dy <= radius * radius {
                        brute.push((i, j));
                    }
                }
            }
            assert_eq!(g.edges(), &brute[..], "n = {n}, r = {radius}");
        }
    }

    #[test]
    fn from_edges_normalises_and_sorts() {
        let g = Graph::from_edges(4, &[(3, 1), (0, 2), (1, 0)]).unwrap();
        assert_eq!(g.edges(), &[(0, 1), (0, 2), (1, 3)]);
        assert_eq!(g.neighbors(0), &[1, 2]);
        assert_eq!(g.neighbors(1), &[0, 3]);
        assert_eq!(g.neighbors(3), &[1]);
        assert!(g.has_edge(3, 1) && g.has_edge(1, 3));
        assert!(!g.has_edge(2, 3));
        assert!(!g.has_edge(0, 9));
    }

    #[test]
    fn rejects_self_loop() {
        assert_eq!(
            Graph::from_edges(5, &[(0, 1), (3, 3)]),
            Err(GraphError::SelfLoop { node: 3 })
        );
    }

    #[test]
    fn rejects_duplicates_including_reversed() {
        assert_eq!(
            Graph::from_edges(3, &[(1, 2), (1, 2)]),
            Err(GraphError::DuplicateEdge { i: 1, j: 2 })
        );
        assert_eq!(
            Graph::from_edges(3, &[(1, 2), (0, 1), (2, 1)]),
            Err(GraphError::DuplicateEdge { i: 1, j: 2 })
        );
    }

    #[test]
    fn rejects_out_of_range() {
        let err = Graph::from_edges(5, &[(0, 7)]).unwrap_err();
        assert_eq!(err, GraphError::OutOfRange { node: 7, n: 5 });
        assert_eq!(err.to_string(), "node 7 out of range for 5 nodes");
        // Range is checked before the loop test.
        assert_eq!(
            Graph::from_edges(5, &[(5, 5)]),
            Err(GraphError::OutOfRange { node: 5, n: 5 })
        );
    }

    #[test]
    fn rejects_bad_parameters() {
        assert!(matches!(
            Graph::from_edges(0, &[]),
            Err(GraphError::InvalidParameter { name: "n", .. })
        ));
        assert!(Graph::complete(0).is_err());
        assert!(Graph::cycle(2).is_err());
        assert!(Graph::path(0).is_err());
        assert!(Graph::star(1).is_err());
        assert!(Graph::grid(0, 3).is_err());
        assert!(Graph::grid(3, 0).is_err());
        assert!(Graph::circulant(6, 0).is_err());
        assert!(Graph::circulant(6, 3).is_err());
        assert!(Graph::circulant(7, 3).is_ok());
        assert!(Graph::random_geometric(5, -0.1, 0).is_err());
        assert!(Graph::random_geometric(5, f64::NAN, 0).is_err());
        for p in [-0.1, 1.5, f64::NAN] {
            assert!(Graph::erdos_renyi(5, p, 0).is_err(), "p = {p}");
        }
        assert_eq!(
            Graph::erdos_renyi(5, 1.5, 0).unwrap_err().to_string(),
            "invalid parameter p: must be in [0, 1], got 1.5"
        );
    }

    #[test]
    fn family_edge_counts_and_degrees() {
        assert_eq!(Graph::complete(6).unwrap().n_edges(), 15);
        assert_eq!(Graph::complete(1).unwrap().n_edges(), 0);
        let c = Graph::cycle(7).unwrap();
        assert_eq!(c.n_edges(), 7);
        assert!((0..7).all(|i| c.degree(i) == 2));
        assert!(c.has_edge(0, 6));
        let p = Graph::path(5).unwrap();
        assert_eq!(p.edges(), &[(0, 1), (1, 2), (2, 3), (3, 4)]);
        let s = Graph::star(6).unwrap();
        assert_eq!(s.degree(0), 5);
        assert!((1..6).all(|i| s.degree(i) == 1));
        assert_eq!(s.max_degree(), 5);
    }

    #[test]
    fn circulant_degrees_are_2k() {
        for (n, k) in [(5, 1), (5, 2), (9, 3), (10, 4), (12, 5)] {
            let g = Graph::circulant(n, k).unwrap();
            assert!((0..n).all(|i| g.degree(i) == 2 * k), "n = {n}, k = {k}");
            assert_eq!(g.n_edges(), n * k);
            assert!(g.has_edge(0, n - k) && g.has_edge(0, k));
        }
        assert_eq!(Graph::circulant(6, 1).unwrap(), Graph::cycle(6).unwrap());
        // A k beyond n/2 is refused, however large (2k would overflow).
        for k in [3, usize::MAX / 2 + 1, usize::MAX] {
            assert!(Graph::circulant(5, k).is_err(), "k = {k}");
        }
    }

    #[test]
    fn grid_edge_count_and_numbering() {
        for (r, c) in [(1, 1), (1, 5), (2, 3), (4, 4), (3, 7)] {
            let g = Graph::grid(r, c).unwrap();
            assert_eq!(g.n_nodes(), r * c);
            assert_eq!(g.n_edges(), 2 * r * c - r - c, "{r}x{c}");
            assert!(g.is_connected());
        }
        let g = Graph::grid(2, 3).unwrap();
        // Node 4 is (r=1, c=1): neighbours (0,1), (1,0), (1,2).
        assert_eq!(g.neighbors(4), &[1, 3, 5]);
        assert!(!g.has_edge(2, 3)); // no wrap-around between rows
    }

    #[test]
    fn erdos_renyi_extremes() {
        let empty = Graph::erdos_renyi(8, 0.0, 42).unwrap();
        assert_eq!(empty.n_edges(), 0);
        assert_eq!(empty.components(), 8);
        let full = Graph::erdos_renyi(8, 1.0, 42).unwrap();
        assert_eq!(full, Graph::complete(8).unwrap());
    }

    #[test]
    fn seeded_random_graphs_are_reproducible() {
        let a = Graph::erdos_renyi(30, 0.3, 7).unwrap();
        assert_eq!(a, Graph::erdos_renyi(30, 0.3, 7).unwrap());
        assert_ne!(a, Graph::erdos_renyi(30, 0.3, 8).unwrap());
        let g = Graph::random_geometric(30, 0.3, 7).unwrap();
        assert_eq!(g, Graph::random_geometric(30, 0.3, 7).unwrap());
        assert_ne!(g, Graph::random_geometric(30, 0.3, 8).unwrap());
    }

    #[test]
    fn random_geometric_radius_extremes() {
        assert_eq!(Graph::random_geometric(10, 0.0, 1).unwrap().n_edges(), 0);
        // The unit square's diagonal is sqrt(2) < 1.5.
        assert_eq!(
            Graph::random_geometric(10, 1.5, 1).unwrap(),
            Graph::complete(10).unwrap()
        );
    }

    #[test]
    fn components_and_connectivity() {
        let g = Graph::from_edges(7, &[(0, 1), (1, 2), (3, 4)]).unwrap();
        assert_eq!(g.components(), 4); // {0,1,2}, {3,4}, {5}, {6}
        assert!(!g.is_connected());
        assert!(Graph::path(1).unwrap().is_connected());
        assert!(Graph::cycle(5).unwrap().is_connected());
        assert_eq!(Graph::from_edges(3, &[]).unwrap().components(), 3);
    }

    #[test]
    fn csr_matches_neighbors() {
        let g = Graph::from_edges(5, &[(0, 4), (2, 1), (4, 2), (3, 0)]).unwrap();
        let (offsets, targets) = g.csr();
        assert_eq!(offsets.len(), 6);
        assert_eq!(targets.len(), 2 * g.n_edges());
        assert_eq!(offsets, &[0, 2, 3, 5, 6, 8]);
        assert_eq!(targets, &[3, 4, 2, 1, 4, 0, 0, 2]);
    }

    #[test]
    fn narrow_lists_edges_and_wide_views_agree() {
        let graphs = [
            Graph::erdos_renyi(60, 0.2, 3).unwrap(),
            Graph::random_geometric(80, 0.2, 4).unwrap(),
            Graph::circulant(30, 4).unwrap(),
            Graph::grid(4, 6).unwrap(),
            Graph::from_edges(6, &[]).unwrap(),
        ];
        for g in graphs {
            // Equal before and after either view is made.
            let fresh = g.clone();
            let (offsets, narrow) = g.csr_u32().unwrap();
            let (wide_offsets, wide) = g.csr();
            assert_eq!(offsets, wide_offsets);
            assert!(narrow.iter().zip(wide).all(|(&a, &b)| a as usize == b));
            assert_eq!(narrow.len(), 2 * g.n_edges());
            let mut expected: Vec<(usize, usize)> = (0..g.n_nodes())
                .flat_map(|i| g.neighbors(i).iter().map(move |&j| (i.min(j), i.max(j))))
                .collect();
            expected.sort_unstable();
            expected.dedup();
            assert_eq!(g.edges(), &expected[..]);
            assert_eq!(g, fresh);
            assert_eq!(fresh, g);
            assert_eq!(Graph::from_edges(g.n_nodes(), g.edges()).unwrap(), fresh);
        }
    }

    #[test]
    #[should_panic(expected = "out of range")]
    fn neighbors_panics_out_of_range() {
        let _ = Graph::path(3).unwrap().neighbors(3);
    }
}
