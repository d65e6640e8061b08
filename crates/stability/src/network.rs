//! The formation network as the analysis sees it: N agents in ℝⁿ on an undirected graph, the
//! nominal closed loop Γ = I − Δt (L ⊗ Iₙ), the attack selector P, and the error coordinates.
//!
//! Sign convention: the simulated update is xᵢ[k+1] = xᵢ − Δt Σ_{j∼i} (xᵢ − x_j − d_ij), so in
//! deviation coordinates z = X − p the closed loop is Γ = I − Δt (L ⊗ Iₙ). The paper writes
//! Γ = I + G + K with G = L ⊗ Iₙ; with a positive semidefinite L that can only be stable if the
//! gain cancels G, i.e. G + K = −Δt (L ⊗ Iₙ), which is what the code uses.

use faer::Mat;

use crate::StabilityError;
use crate::spectral::symmetric_eigenvalues;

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

/// Error dynamics e[k+1] = Γ_e e[k] in some coordinates e = T z, with T Γ = Γ_e T.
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
#[derive(Debug, Clone)]
pub struct Network {
    n_agents: usize,
    dim: usize,
    edges: Vec<(usize, usize)>,
    laplacian: Mat<f64>,
}

impl Network {
    /// Builds the network from an edge list (pairs of distinct agents, each pair once, either
    /// orientation); agent positions live in ℝ^`dim`.
    pub fn from_edges(
        n_agents: usize,
        edges: &[(usize, usize)],
        dim: usize,
    ) -> Result<Network, StabilityError> {
        if n_agents == 0 {
            return Err(StabilityError::InvalidParameter {
                name: "n_agents",
                reason: "must be >= 1".into(),
            });
        }
        if dim == 0 {
            return Err(StabilityError::InvalidParameter {
                name: "dim",
                reason: "must be >= 1".into(),
            });
        }
        let mut norm: Vec<(usize, usize)> = Vec::with_capacity(edges.len());
        for &(i, j) in edges {
            for v in [i, j] {
                if v >= n_agents {
                    return Err(StabilityError::AgentOutOfRange { agent: v, n_agents });
                }
            }
            if i == j {
                return Err(StabilityError::InvalidParameter {
                    name: "edges",
                    reason: format!("self-loop at {i}"),
                });
            }
            norm.push((i.min(j), i.max(j)));
        }
        norm.sort_unstable();
        if let Some(w) = norm.windows(2).find(|w| w[0] == w[1]) {
            return Err(StabilityError::InvalidParameter {
                name: "edges",
                reason: format!("duplicate edge ({}, {})", w[0].0, w[0].1),
            });
        }
        let mut laplacian = Mat::<f64>::zeros(n_agents, n_agents);
        for &(i, j) in &norm {
            laplacian[(i, i)] += 1.0;
            laplacian[(j, j)] += 1.0;
            laplacian[(i, j)] -= 1.0;
            laplacian[(j, i)] -= 1.0;
        }
        Ok(Network {
            n_agents,
            dim,
            edges: norm,
            laplacian,
        })
    }

    /// Builds the network from a [`sosh_graph::Graph`].
    pub fn from_graph(graph: &sosh_graph::Graph, dim: usize) -> Result<Network, StabilityError> {
        Network::from_edges(graph.n_nodes(), graph.edges(), dim)
    }

    /// Number of agents N.
    pub fn n_agents(&self) -> usize {
        self.n_agents
    }

    /// Dimension n of each agent's state.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Stacked state dimension N n.
    pub fn state_dim(&self) -> usize {
        self.n_agents * self.dim
    }

    /// Edges (i, j), i < j, sorted.
    pub fn edges(&self) -> &[(usize, usize)] {
        &self.edges
    }

    /// Graph Laplacian L = D − A (N × N).
    pub fn laplacian(&self) -> &Mat<f64> {
        &self.laplacian
    }

    /// Number of connected components (union–find over the edges).
    pub fn components(&self) -> usize {
        let mut parent: Vec<usize> = (0..self.n_agents).collect();
        fn find(p: &mut [usize], mut x: usize) -> usize {
            while p[x] != x {
                p[x] = p[p[x]];
                x = p[x];
            }
            x
        }
        let mut count = self.n_agents;
        for &(i, j) in &self.edges {
            let (a, b) = (find(&mut parent, i), find(&mut parent, j));
            if a != b {
                parent[a] = b;
                count -= 1;
            }
        }
        count
    }

    /// λ_max(L), the largest Laplacian eigenvalue.
    pub fn lambda_max(&self) -> Result<f64, StabilityError> {
        Ok(symmetric_eigenvalues(self.laplacian.as_ref())?
            .last()
            .copied()
            .unwrap_or(0.0))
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
        let (n, l) = (self.dim, &self.laplacian);
        Mat::from_fn(self.state_dim(), self.state_dim(), |r, s| {
            let id = if r == s { 1.0 } else { 0.0 };
            let kron = if r % n == s % n {
                l[(r / n, s / n)]
            } else {
                0.0
            };
            id - dt * kron
        })
    }

    /// The block-diagonal selector P: block i is Iₙ if agent i is attacked, else 0.
    pub fn selector(&self, attacked: &[usize]) -> Result<Mat<f64>, StabilityError> {
        let mut p = Mat::<f64>::zeros(self.state_dim(), self.state_dim());
        for &a in attacked {
            if a >= self.n_agents {
                return Err(StabilityError::AgentOutOfRange {
                    agent: a,
                    n_agents: self.n_agents,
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
        let (big_n, n) = (self.n_agents, self.dim);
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
        let mut adj = vec![Vec::new(); self.n_agents];
        for &(i, j) in &self.edges {
            adj[i].push(j);
            adj[j].push(i);
        }
        let mut seen = vec![false; self.n_agents];
        seen[0] = true;
        let mut queue = std::collections::VecDeque::from([0usize]);
        let mut tree = Vec::with_capacity(self.n_agents - 1);
        while let Some(u) = queue.pop_front() {
            for &v in &adj[u] {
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
        let n = self.dim;
        Mat::from_fn(edges.len() * n, self.state_dim(), |r, s| {
            let (e, c) = (r / n, r % n);
            let (agent, cc) = (s / n, s % n);
            if c != cc {
                return 0.0;
            }
            let (i, j) = edges[e];
            if agent == i {
                1.0
            } else if agent == j {
                -1.0
            } else {
                0.0
            }
        })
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
                let t = self.edge_map(&self.edges);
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
