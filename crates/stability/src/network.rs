//! The formation network as the analysis sees it: N agents in ℝⁿ on an undirected graph, the
//! nominal closed loop Γ = I − Δt (L ⊗ Iₙ), the attack selector P, and the error coordinates.
//!
//! Sign convention: the simulated update is xᵢ[k+1] = xᵢ − Δt Σ_{j∼i} (xᵢ − x_j − d_ij), so in
//! deviation coordinates z = X − p the closed loop is Γ = I − Δt (L ⊗ Iₙ). The paper writes
//! Γ = I + G + K with G = L ⊗ Iₙ; with a positive semidefinite L that can only be stable if the
//! gain cancels G, i.e. G + K = −Δt (L ⊗ Iₙ), which is what the code uses.

use faer::Mat;

use sosh_graph::{Graph, edge_incidence, kron_identity};

use crate::StabilityError;

/// Which error coordinates e = T z the certificate is computed in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Coordinates {
    /// e = Uᵀ z with U an orthonormal basis of the disagreement subspace (1 ⊗ Iₙ)^⊥ (default).
    Disagreement,
    /// e = (H_T ⊗ Iₙ) z over the N − 1 edges of a BFS spanning tree rooted at agent 0.
    SpanningTree,
    /// e = (H ⊗ Iₙ) z over all edges, as the paper stacks it. Not Schur on graphs with cycles.
    FullEdge,
}

impl Coordinates {
    /// All coordinate choices, in report order.
    pub const ALL: [Coordinates; 3] = [
        Coordinates::Disagreement,
        Coordinates::SpanningTree,
        Coordinates::FullEdge,
    ];

    /// Short snake_case name used in reports and column names.
    pub fn name(self) -> &'static str {
        match self {
            Coordinates::Disagreement => "disagreement",
            Coordinates::SpanningTree => "tree",
            Coordinates::FullEdge => "full_edge",
        }
    }
}

/// Error dynamics `e[k+1] = Γ_e e[k]` in some coordinates e = T z, with T Γ = Γ_e T.
#[derive(Debug, Clone)]
pub struct ErrorDynamics {
    /// The coordinate choice.
    pub coordinates: Coordinates,
    /// The coordinate map T (rows = error dimension, columns = N n).
    pub map: Mat<f64>,
    /// The error-space closed loop Γ_e.
    pub gamma_e: Mat<f64>,
}

/// N agents in ℝⁿ on an undirected simple graph.
///
/// The topology is a [`sosh_graph::Graph`], so edge validation, the Laplacian, connectivity
/// and the spectrum are sosh-graph's; the Laplacian is kept because every matrix of the
/// analysis is built from it.
#[derive(Debug, Clone)]
pub struct Network {
    graph: Graph,
    dim: usize,
    laplacian: Mat<f64>,
}

impl Network {
    /// Builds the network from an edge list (pairs of distinct agents, each pair once, either
    /// orientation); agent positions live in ℝ^`dim`. Edges are validated by
    /// [`Graph::from_edges`], whose error is returned as [`StabilityError::Graph`].
    pub fn from_edges(
        n_agents: usize,
        edges: &[(usize, usize)],
        dim: usize,
    ) -> Result<Network, StabilityError> {
        Network::from_graph(&Graph::from_edges(n_agents, edges)?, dim)
    }

    /// Builds the network from a [`sosh_graph::Graph`].
    pub fn from_graph(graph: &Graph, dim: usize) -> Result<Network, StabilityError> {
        if dim == 0 {
            return Err(StabilityError::InvalidParameter {
                name: "dim",
                reason: "must be >= 1".into(),
            });
        }
        Ok(Network {
            graph: graph.clone(),
            dim,
            laplacian: graph.laplacian(),
        })
    }

    /// The communication graph.
    pub fn graph(&self) -> &Graph {
        &self.graph
    }

    /// Number of agents N.
    pub fn n_agents(&self) -> usize {
        self.graph.n_nodes()
    }

    /// Dimension n of each agent's state.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Stacked state dimension N n.
    pub fn state_dim(&self) -> usize {
        self.n_agents() * self.dim
    }

    /// Edges (i, j), i < j, sorted.
    pub fn edges(&self) -> &[(usize, usize)] {
        self.graph.edges()
    }

    /// Graph Laplacian L = D − A (N × N).
    pub fn laplacian(&self) -> &Mat<f64> {
        &self.laplacian
    }

    /// Number of connected components.
    pub fn components(&self) -> usize {
        self.graph.components()
    }

    /// λ_max(L), the largest Laplacian eigenvalue (an error if the eigensolver fails).
    pub fn lambda_max(&self) -> Result<f64, StabilityError> {
        self.graph
            .lambda_max()
            .map_err(|e| StabilityError::Eigen(e.to_string()))
    }

    /// The step-size limit 2/λ_max(L): for a connected graph the disagreement dynamics are
    /// Schur iff 0 < Δt < 2/λ_max(L), because the eigenvalues of Γ on 1^⊥ are 1 − Δt λ_i(L),
    /// i ≥ 2. Infinite for a graph without edges.
    pub fn step_size_limit(&self) -> Result<f64, StabilityError> {
        let lmax = self.lambda_max()?;
        Ok(if lmax > 0.0 {
            2.0 / lmax
        } else {
            f64::INFINITY
        })
    }

    /// The nominal closed loop Γ = I_{Nn} − Δt (L ⊗ Iₙ) in deviation coordinates z = X − p.
    pub fn nominal_closed_loop(&self, dt: f64) -> Mat<f64> {
        let g = kron_identity(self.laplacian.as_ref(), self.dim);
        Mat::from_fn(g.nrows(), g.ncols(), |r, s| {
            (if r == s { 1.0 } else { 0.0 }) - dt * g[(r, s)]
        })
    }

    /// The block-diagonal selector P: block i is Iₙ if agent i is attacked, else 0.
    pub fn selector(&self, attacked: &[usize]) -> Result<Mat<f64>, StabilityError> {
        let mut p = Mat::<f64>::zeros(self.state_dim(), self.state_dim());
        for &a in attacked {
            if a >= self.n_agents() {
                return Err(StabilityError::AgentOutOfRange {
                    agent: a,
                    n_agents: self.n_agents(),
                });
            }
            for c in 0..self.dim {
                p[(a * self.dim + c, a * self.dim + c)] = 1.0;
            }
        }
        Ok(p)
    }

    /// Orthonormal basis U (Nn × (N−1)n) of the disagreement subspace (1 ⊗ Iₙ)^⊥: the
    /// Helmert basis u_k = (1, …, 1, −k, 0, …)/√(k(k+1)) of 1^⊥ in ℝᴺ, Kronecker Iₙ.
    pub fn disagreement_basis(&self) -> Mat<f64> {
        let (big_n, n) = (self.n_agents(), self.dim);
        Mat::from_fn(big_n * n, (big_n - 1) * n, |r, s| {
            let (agent, c) = (r / n, r % n);
            let (k, cc) = (s / n + 1, s % n);
            if c != cc {
                return 0.0;
            }
            let norm = ((k * (k + 1)) as f64).sqrt();
            if agent < k {
                1.0 / norm
            } else if agent == k {
                -(k as f64) / norm
            } else {
                0.0
            }
        })
    }

    /// Edges of a breadth-first spanning tree rooted at agent 0, as (i, j) with i < j, in BFS
    /// order. Errors if the graph is disconnected.
    pub fn spanning_tree(&self) -> Result<Vec<(usize, usize)>, StabilityError> {
        let components = self.components();
        if components != 1 {
            return Err(StabilityError::Disconnected { components });
        }
        let n_agents = self.n_agents();
        let mut seen = vec![false; n_agents];
        seen[0] = true;
        let mut queue = std::collections::VecDeque::from([0usize]);
        let mut tree = Vec::with_capacity(n_agents - 1);
        while let Some(u) = queue.pop_front() {
            // Ascending neighbour lists fix the tree, hence the row order of its edge map.
            for &v in self.graph.neighbors(u) {
                if !seen[v] {
                    seen[v] = true;
                    tree.push((u.min(v), u.max(v)));
                    queue.push_back(v);
                }
            }
        }
        Ok(tree)
    }

    /// Edge incidence map (H_S ⊗ Iₙ) for an edge list S: row block e for edge (i, j) is
    /// +Iₙ at agent i and −Iₙ at agent j, so it maps z to the stacked zᵢ − z_j.
    pub fn edge_map(&self, edges: &[(usize, usize)]) -> Mat<f64> {
        kron_identity(edge_incidence(self.n_agents(), edges).as_ref(), self.dim)
    }

    /// Error dynamics Γ_e with T Γ = Γ_e T in the chosen coordinates, for step size `dt`.
    ///
    /// * Disagreement: Γ_e = Uᵀ Γ U (exact because Γ maps 1^⊥ to itself).
    /// * Spanning tree: Γ_e = T Γ T⁺, T⁺ = Tᵀ (T Tᵀ)⁻¹; exact because ker T = span(1 ⊗ Iₙ)
    ///   is Γ-invariant. Requires a connected graph.
    /// * Full edge: Γ_e = I − Δt (H Hᵀ ⊗ Iₙ), from H Γ = (I − Δt H Hᵀ) H with L = HᵀH. On the
    ///   cycle space ker Hᵀ (dimension m − N + 1) it is the identity, hence not Schur on a
    ///   graph with cycles.
    pub fn error_dynamics(
        &self,
        dt: f64,
        coordinates: Coordinates,
    ) -> Result<ErrorDynamics, StabilityError> {
        use faer::prelude::Solve;
        let gamma = self.nominal_closed_loop(dt);
        let (map, gamma_e) = match coordinates {
            Coordinates::Disagreement => {
                let u = self.disagreement_basis();
                let ge = u.transpose() * &gamma * &u;
                (u.transpose().to_owned(), ge)
            }
            Coordinates::SpanningTree => {
                let t = self.edge_map(&self.spanning_tree()?);
                // Γ_e = T Γ Tᵀ (T Tᵀ)⁻¹; solve on the right via the transpose.
                let ttt = &t * t.transpose();
                let lhs = &t * &gamma * t.transpose();
                let ge_t = ttt.partial_piv_lu().solve(lhs.transpose());
                (t, ge_t.transpose().to_owned())
            }
            Coordinates::FullEdge => {
                let t = self.edge_map(self.edges());
                let hht = &t * t.transpose();
                let m = hht.nrows();
                let ge = Mat::from_fn(m, m, |r, s| {
                    (if r == s { 1.0 } else { 0.0 }) - dt * hht[(r, s)]
                });
                (t, ge)
            }
        };
        Ok(ErrorDynamics {
            coordinates,
            map,
            gamma_e,
        })
    }
}

#[cfg(test)]
mod tests {
    use sosh_graph::GraphError;

    use super::*;

    #[test]
    fn edge_errors_are_sosh_graphs() {
        assert_eq!(
            Network::from_edges(3, &[(0, 1), (2, 2)], 2).unwrap_err(),
            StabilityError::Graph(GraphError::SelfLoop { node: 2 })
        );
        assert_eq!(
            Network::from_edges(3, &[(0, 1), (1, 0)], 2).unwrap_err(),
            StabilityError::Graph(GraphError::DuplicateEdge { i: 0, j: 1 })
        );
        assert_eq!(
            Network::from_edges(3, &[(0, 3)], 2).unwrap_err(),
            StabilityError::Graph(GraphError::OutOfRange { node: 3, n: 3 })
        );
        assert!(matches!(
            Network::from_edges(3, &[(0, 1)], 0),
            Err(StabilityError::InvalidParameter { name: "dim", .. })
        ));
    }

    #[test]
    fn closed_loop_is_identity_minus_dt_kron_laplacian() {
        // Path 0 − 1 − 2 in the plane, edges given out of order and reversed.
        let net = Network::from_edges(3, &[(2, 1), (1, 0)], 2).unwrap();
        assert_eq!(net.edges(), &[(0, 1), (1, 2)]);
        assert_eq!(net.components(), 1);
        let gamma = net.nominal_closed_loop(0.25);
        // Row of agent 1, coordinate 0: 1 − 2Δt on itself, Δt towards each neighbour, and
        // nothing across coordinates.
        assert_eq!(gamma[(2, 2)], 0.5);
        assert_eq!((gamma[(2, 0)], gamma[(2, 4)]), (0.25, 0.25));
        assert_eq!((gamma[(2, 1)], gamma[(2, 3)]), (0.0, 0.0));
        assert_eq!(gamma[(0, 0)], 0.75);
        assert!((net.lambda_max().unwrap() - 3.0).abs() < 1e-12);
    }

    #[test]
    fn spanning_tree_is_breadth_first_and_keeps_its_order() {
        // Star with hub 2 plus the edge 0 − 1: BFS from 0 reaches 1 and 2, then 3 and 4 via 2.
        let net = Network::from_edges(5, &[(0, 1), (0, 2), (1, 2), (2, 3), (2, 4)], 1).unwrap();
        let tree = net.spanning_tree().unwrap();
        assert_eq!(tree, vec![(0, 1), (0, 2), (2, 3), (2, 4)]);
        let t = net.edge_map(&[(2, 3), (0, 1)]);
        assert_eq!(
            (t[(0, 2)], t[(0, 3)], t[(1, 0)], t[(1, 1)]),
            (1.0, -1.0, 1.0, -1.0)
        );
        let split = Network::from_edges(4, &[(0, 1), (2, 3)], 1).unwrap();
        assert_eq!(
            split.spanning_tree().unwrap_err(),
            StabilityError::Disconnected { components: 2 }
        );
    }
}
