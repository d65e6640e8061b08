//! Error types for graph and digraph construction and checks ([`GraphError`]) and
//! formation construction ([`FormationError`]).

use thiserror::Error;

/// Why a [`Graph`](crate::Graph) or [`Digraph`](crate::Digraph) could not be built, or a
/// check on one could not be done.
///
/// Every message is a single lower-case line naming the offending value, so it can be
/// surfaced directly in CLI output or logs.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum GraphError {
    /// An edge `(node, node)`; the paper's graphs are simple, so loops are rejected.
    #[error("self-loop at node {node}")]
    SelfLoop {
        /// The node the loop sits on.
        node: usize,
    },
    /// The same undirected edge given twice (`(j, i)` counts as a repeat of `(i, j)`).
    /// Reported normalised so that `i < j`.
    #[error("duplicate edge ({i}, {j})")]
    DuplicateEdge {
        /// Smaller endpoint.
        i: usize,
        /// Larger endpoint.
        j: usize,
    },
    /// The same directed edge (arc) `from -> to` of a [`Digraph`](crate::Digraph) given
    /// twice. Its reverse `to -> from` is a different arc and is not a repeat.
    #[error("duplicate directed edge {from} -> {to}")]
    DuplicateArc {
        /// The sending node.
        from: usize,
        /// The receiving node.
        to: usize,
    },
    /// An exact check that enumerates node sets, asked about a graph with more nodes than
    /// it accepts.
    #[error("exact {what} check is limited to {max} nodes, got {n}")]
    TooLargeForExactCheck {
        /// The property checked, e.g. `r-robustness`.
        what: &'static str,
        /// Number of nodes of the graph.
        n: usize,
        /// Largest accepted number of nodes.
        max: usize,
    },
    /// An edge endpoint `node >= n`.
    #[error("node {node} out of range for {n} nodes")]
    OutOfRange {
        /// The offending endpoint.
        node: usize,
        /// Number of nodes in the graph.
        n: usize,
    },
    /// The dense eigensolver failed (faer's `NoConvergence`) or its input was not finite.
    #[error("eigenvalues of {what}: {reason}")]
    Eigen {
        /// The matrix whose eigenvalues were computed.
        what: &'static str,
        /// faer's error, or the non-finite entry.
        reason: String,
    },
    /// A constructor argument outside its domain (e.g. `n = 0`, `p` not in `[0, 1]`).
    #[error("invalid parameter {name}: {reason}")]
    InvalidParameter {
        /// Name of the argument, as spelled in the constructor signature.
        name: &'static str,
        /// What was expected and what was given.
        reason: String,
    },
}

/// Why a [`Formation`](crate::Formation) could not be built.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum FormationError {
    /// No agents at all.
    #[error("formation must have at least one agent, got 0")]
    Empty,
    /// Positions live in `R^0`.
    #[error("formation dimension must be at least 1, got 0")]
    ZeroDim,
    /// One position has a different length from the first one.
    #[error("position {agent} has dimension {got}, expected {expected}")]
    Ragged {
        /// Index of the offending agent.
        agent: usize,
        /// Dimension of agent 0.
        expected: usize,
        /// Dimension of the offending agent.
        got: usize,
    },
    /// A coordinate is NaN or infinite.
    #[error("position {agent} has non-finite coordinate {value}")]
    NonFinite {
        /// Index of the offending agent.
        agent: usize,
        /// The offending coordinate.
        value: f64,
    },
    /// A constructor argument outside its domain (e.g. non-finite spacing).
    #[error("invalid parameter {name}: {reason}")]
    InvalidParameter {
        /// Name of the argument, as spelled in the constructor signature.
        name: &'static str,
        /// What was expected and what was given.
        reason: String,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_the_offending_value() {
        assert_eq!(
            GraphError::DuplicateEdge { i: 1, j: 2 }.to_string(),
            "duplicate edge (1, 2)"
        );
        assert_eq!(
            GraphError::SelfLoop { node: 3 }.to_string(),
            "self-loop at node 3"
        );
        assert_eq!(
            GraphError::OutOfRange { node: 7, n: 5 }.to_string(),
            "node 7 out of range for 5 nodes"
        );
        assert_eq!(
            GraphError::DuplicateArc { from: 4, to: 1 }.to_string(),
            "duplicate directed edge 4 -> 1"
        );
        assert_eq!(
            GraphError::TooLargeForExactCheck {
                what: "r-robustness",
                n: 30,
                max: 20
            }
            .to_string(),
            "exact r-robustness check is limited to 20 nodes, got 30"
        );
        assert_eq!(
            GraphError::InvalidParameter {
                name: "p",
                reason: "must be in [0, 1], got 1.5".into()
            }
            .to_string(),
            "invalid parameter p: must be in [0, 1], got 1.5"
        );
        assert_eq!(
            FormationError::Ragged {
                agent: 2,
                expected: 2,
                got: 3
            }
            .to_string(),
            "position 2 has dimension 3, expected 2"
        );
    }
}
