//! The traits every method implements: [`Mitigation`] makes one [`AgentRule`] per agent, or
//! one [`StepRule`] for all agents of a step.

use sosh_graph::{Digraph, Formation, Graph};

use crate::kernel::Kernel;
use crate::step::{StepContext, StepRule};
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

/// A mitigation method: a factory of per-agent rules (or of one rule for a whole step).
pub trait Mitigation: Send + Sync {
    /// Short identifier used in tables and files, e.g. `huber`.
    fn name(&self) -> String;

    /// True when the method's rules read the ground truth.
    fn is_oracle(&self) -> bool;

    /// Makes the rule agent `ctx.agent` runs for one trial.
    ///
    /// Not called by the simulator when [`Mitigation::step_rule`] makes a rule; a method
    /// whose real form is a step rule may return [`StepRule::per_agent`] of one here.
    fn agent_rule(&self, ctx: &AgentContext<'_>) -> AgentRule;

    /// Makes the rule that computes every agent's input at once, one call per step, for one
    /// trial; `None` (the default) runs [`Mitigation::agent_rule`]'s per-agent rules. A step
    /// rule sees what the per-agent rules would, side by side (see [`crate::step`]); it is an
    /// oracle only as [`StepRule::Oracle`], and then [`Mitigation::is_oracle`] must say so.
    fn step_rule(&self, ctx: &StepContext<'_>) -> Option<StepRule> {
        let _ = ctx;
        None
    }

    /// The monomorphised kernel the simulator may run instead of the per-agent rules, for
    /// built-in methods; `None` (the default) runs [`Mitigation::agent_rule`]'s rules. A
    /// kernel must compute what the rules compute (up to floating-point rounding).
    fn kernel(&self) -> Option<Kernel> {
        None
    }
}
