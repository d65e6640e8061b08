//! The per-agent rules a method makes: [`LocalRule`] (what the agent receives) or
//! [`OracleRule`] (also the truth), held as an [`AgentRule`], and the [`AgentContext`] they
//! are made with.

use sosh_graph::{Digraph, Formation, Graph};

use crate::view::{AgentView, Truth};

/// A rule that uses only what its agent receives.
pub trait LocalRule: Send {
    /// Writes the consensus input `u_i` (the simulator applies `x_i ← x_i − Δt u_i`).
    ///
    /// `u.len()` equals `view.dim()`; `u` arrives zeroed.
    fn control(&mut self, view: &AgentView<'_>, u: &mut [f64]);

    /// Neighbours this agent currently ignores (disconnected), for reporting; empty by
    /// default.
    fn flagged(&self) -> &[usize] {
        &[]
    }

    /// The detector's view of every neighbour slot at the last step (residual, alarm,
    /// flagged); empty for rules that do not detect.
    fn links(&self) -> &[LinkStatus] {
        &[]
    }

    /// The value used in place of each neighbour slot at the last step (`degree·dim` values,
    /// e.g. a hallucination), for trajectories; empty when every broadcast was used as
    /// received.
    fn used(&self) -> &[f64] {
        &[]
    }
}

/// What a detecting rule did on one link `(i, j)` at one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkStatus {
    /// The neighbour `j`.
    pub neighbor: usize,
    /// `r_ij[k] = ‖y_j[k] − x̂_j[k]‖` (eq. residual), `None` before the predictor has warmed up.
    pub residual: Option<f64>,
    /// Whether the residual was tested against `δ_ij` (warmed up and `j` still trusted).
    pub tested: bool,
    /// Whether the test raised an alarm (`r_ij > δ_ij`, or the agent-level rule picked `j`).
    pub alarm: bool,
    /// Whether `j` is disconnected (hallucinated) after this step.
    pub flagged: bool,
}

/// A rule that also reads the ground truth: an oracle, not implementable by a real agent.
pub trait OracleRule: Send {
    /// Writes the consensus input `u_i`, as [`LocalRule::control`].
    fn control(&mut self, view: &AgentView<'_>, truth: &Truth<'_>, u: &mut [f64]);

    /// As [`LocalRule::links`].
    fn links(&self) -> &[LinkStatus] {
        &[]
    }

    /// As [`LocalRule::used`].
    fn used(&self) -> &[f64] {
        &[]
    }
}

/// One agent's rule for one trial. The variant says whether it may see the truth.
pub enum AgentRule {
    /// Uses only the agent's own view.
    Local(Box<dyn LocalRule>),
    /// Reads the ground truth.
    Oracle(Box<dyn OracleRule>),
}

impl AgentRule {
    /// True for oracle rules.
    pub fn is_oracle(&self) -> bool {
        matches!(self, AgentRule::Oracle(_))
    }

    /// The rule's per-link detection status at the last step (empty if it does not detect).
    pub fn links(&self) -> &[LinkStatus] {
        match self {
            AgentRule::Local(r) => r.links(),
            AgentRule::Oracle(r) => r.links(),
        }
    }

    /// The values used in place of the neighbours at the last step (see [`LocalRule::used`]).
    pub fn used(&self) -> &[f64] {
        match self {
            AgentRule::Local(r) => r.used(),
            AgentRule::Oracle(r) => r.used(),
        }
    }
}

/// What is public when an agent's rule is made: the topology, the formation and Δt.
#[derive(Debug, Clone, Copy)]
pub struct AgentContext<'a> {
    /// Agent index.
    pub agent: usize,
    /// Communication graph: on a directed network, its underlying undirected graph, whose
    /// neighbour slots the views use (a slot whose arc is missing is always
    /// [`Arrival::Absent`](crate::Arrival::Absent)).
    pub graph: &'a Graph,
    /// The directed network's arcs (`j → i`: `i` receives from `j`), `None` when every link
    /// of `graph` carries messages both ways.
    pub digraph: Option<&'a Digraph>,
    /// Desired formation.
    pub formation: &'a Formation,
    /// Step size Δt.
    pub dt: f64,
}

impl AgentContext<'_> {
    /// Whether `to` receives from `from`: the arc `from → to` on a directed network, the
    /// edge of `graph` otherwise.
    pub fn receives(&self, from: usize, to: usize) -> bool {
        match self.digraph {
            Some(d) => d.has_arc(from, to),
            None => {
                to < self.graph.n_nodes() && self.graph.neighbors(to).binary_search(&from).is_ok()
            }
        }
    }
}
