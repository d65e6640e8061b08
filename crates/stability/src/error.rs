//! Typed errors of the stability analysis.

/// Everything that can go wrong while building or certifying a system.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StabilityError {
    /// A matrix that must be square is not.
    #[error("{what}: expected a square matrix, got {nrows}x{ncols}")]
    NotSquare {
        /// Which argument.
        what: &'static str,
        /// Rows.
        nrows: usize,
        /// Columns.
        ncols: usize,
    },
    /// Two arguments have incompatible sizes.
    #[error("{what}: dimension mismatch ({left} vs {right})")]
    DimensionMismatch {
        /// Which arguments.
        what: &'static str,
        /// Size of the first.
        left: usize,
        /// Size of the second.
        right: usize,
    },
    /// The Lyapunov equation has no positive definite solution because the matrix is not Schur.
    #[error("matrix is not Schur stable (spectral radius {rho})")]
    NotSchur {
        /// The spectral radius found.
        rho: f64,
    },
    /// An iterative method did not reach its tolerance.
    #[error("{what} did not converge after {iterations} iterations")]
    NoConvergence {
        /// Which method.
        what: &'static str,
        /// Iterations spent.
        iterations: usize,
    },
    /// An eigenvalue computation failed inside faer (or got non-finite input); the message
    /// names the matrix.
    #[error("{0}")]
    Eigen(String),
    /// The graph is disconnected, so the disagreement dynamics have extra marginal modes.
    #[error("graph is disconnected ({components} components)")]
    Disconnected {
        /// Number of connected components.
        components: usize,
    },
    /// An agent index is out of range.
    #[error("attacked agent {agent} out of range for {n_agents} agents")]
    AgentOutOfRange {
        /// The offending index.
        agent: usize,
        /// Number of agents.
        n_agents: usize,
    },
    /// The graph was rejected by sosh-graph (self-loop, repeated edge, node out of range,
    /// no nodes).
    #[error("invalid graph")]
    Graph(#[from] sosh_graph::GraphError),
    /// A parameter is outside its domain.
    #[error("invalid parameter {name}: {reason}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// Why it is invalid.
        reason: String,
    },
}
