//! Whole-step rules: one call per step computes the inputs of every agent at once.
//!
//! A [`LocalRule`] is called once per agent and step with that agent's [`AgentView`]. A
//! method written for vector hardware or another language (a NumPy function, say) would
//! rather see the whole step at once: a [`StepView`] holds every agent's view side by side,
//! in the graph's CSR layout, and a [`LocalStepRule`] writes the inputs `u` of all agents in
//! one call. The boundary is the same as for per-agent rules: agent `i`'s rows of a
//! [`StepView`] (its own state, and the broadcasts and desired displacements of its links
//! `offsets[i]..offsets[i + 1]`) are exactly its [`AgentView`] ([`StepView::agent`]), and a
//! local step rule must compute `u_i` from them alone. Only an [`OracleStepRule`] also gets
//! the [`Truth`].
//!
//! A method offers a step rule through [`Mitigation::step_rule`](crate::Mitigation::step_rule);
//! the simulator then drives it instead of the per-agent rules.
//!
//! ```
//! use sosh_mitigate::{LocalStepRule, StepView};
//!
//! /// u_i = Σ_j (x_i − y_j − d_ij): no mitigation, written for all agents at once.
//! struct Plain;
//!
//! impl LocalStepRule for Plain {
//!     fn control(&mut self, view: &StepView<'_>, u: &mut [f64]) {
//!         let d = view.dim;
//!         for i in 0..view.n() {
//!             for l in view.offsets[i]..view.offsets[i + 1] {
//!                 for c in 0..d {
//!                     u[i * d + c] += view.own[i * d + c] - view.received[l * d + c]
//!                         - view.desired[l * d + c];
//!                 }
//!             }
//!         }
//!     }
//! }
//!
//! // Two agents on one edge, one dimension: agent 0 at 0 sees 1 at 2 (and vice versa),
//! // desired displacements ±1.
//! let view = StepView {
//!     k: 0,
//!     dim: 1,
//!     offsets: &[0, 1, 2],
//!     neighbors: &[1, 0],
//!     own: &[0.0, 2.0],
//!     received: &[2.0, 0.0],
//!     desired: &[-1.0, 1.0],
//!     arrivals: &[],
//! };
//! let mut u = [0.0; 2];
//! Plain.control(&view, &mut u);
//! assert_eq!(u, [-1.0, 1.0]);
//! ```

use sosh_graph::{Formation, Graph};

use crate::rule::{AgentRule, LocalRule, OracleRule};
use crate::view::{AgentView, Arrival, Truth};

/// What is public when a method's step rule is made for one trial: the topology, the
/// formation, Δt and the trial's index.
#[derive(Debug, Clone, Copy)]
pub struct StepContext<'a> {
    /// Communication graph.
    pub graph: &'a Graph,
    /// Desired formation.
    pub formation: &'a Formation,
    /// Step size Δt.
    pub dt: f64,
    /// Index of the trial the rule runs in.
    pub trial: usize,
}

/// Every agent's [`AgentView`] at step `k`, side by side.
///
/// Slices are agent- or link-major with `dim` entries per row. Agent `i` receives over the
/// links `offsets[i]..offsets[i + 1]`; link `l` carries the broadcast of `neighbors[l]`, so
/// `received[l*dim..(l+1)*dim]` is that broadcast as `i` received it and
/// `desired[l*dim..(l+1)*dim]` is `d_ij = p_i − p_j`.
#[derive(Debug, Clone, Copy)]
pub struct StepView<'a> {
    /// Time step.
    pub k: usize,
    /// State dimension `n`.
    pub dim: usize,
    /// CSR offsets, one more than there are agents.
    pub offsets: &'a [usize],
    /// Sender of each link (the neighbour indices of every agent, ascending per agent).
    pub neighbors: &'a [usize],
    /// Each agent's own state `x_i[k]` (`agents·dim` values).
    pub own: &'a [f64],
    /// Broadcasts as received, one row per link (`links·dim` values).
    pub received: &'a [f64],
    /// Desired displacements, one row per link (`links·dim` values).
    pub desired: &'a [f64],
    /// Per link, what arrived at this step (empty: every message arrived); see
    /// [`AgentView::arrivals`].
    pub arrivals: &'a [Arrival],
}

impl<'a> StepView<'a> {
    /// Number of agents.
    pub fn n(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// Number of directed links.
    pub fn links(&self) -> usize {
        self.neighbors.len()
    }

    /// Agent `i`'s own view: exactly what a [`LocalRule`] of agent `i` would see.
    ///
    /// # Panics
    /// If `i >= self.n()`.
    pub fn agent(&self, i: usize) -> AgentView<'a> {
        let (d, links) = (self.dim, self.offsets[i]..self.offsets[i + 1]);
        AgentView {
            agent: i,
            k: self.k,
            own: &self.own[i * d..(i + 1) * d],
            neighbors: &self.neighbors[links.clone()],
            received: &self.received[links.start * d..links.end * d],
            desired: &self.desired[links.start * d..links.end * d],
            arrivals: self.arrivals.get(links.clone()).unwrap_or(&[]),
        }
    }
}

/// A rule for all agents of a step that uses only what each agent receives: `u_i` from agent
/// `i`'s rows of the [`StepView`] alone (see the module documentation).
pub trait LocalStepRule: Send {
    /// Writes every agent's consensus input, `u[i*dim..(i+1)*dim]` for agent `i` (the
    /// simulator applies `x_i ← x_i − Δt u_i`). `u` has `agents·dim` values and arrives
    /// zeroed.
    fn control(&mut self, view: &StepView<'_>, u: &mut [f64]);
}

/// A rule for all agents of a step that also reads the ground truth: an oracle.
pub trait OracleStepRule: Send {
    /// Writes every agent's consensus input, as [`LocalStepRule::control`].
    fn control(&mut self, view: &StepView<'_>, truth: &Truth<'_>, u: &mut [f64]);
}

/// A method's rule for one trial, all agents at once. The variant says whether it may see
/// the truth, as for [`AgentRule`].
pub enum StepRule {
    /// Uses only each agent's own rows of the view.
    Local(Box<dyn LocalStepRule>),
    /// Reads the ground truth.
    Oracle(Box<dyn OracleStepRule>),
}

impl StepRule {
    /// True for oracle rules.
    pub fn is_oracle(&self) -> bool {
        matches!(self, StepRule::Oracle(_))
    }

    /// Writes every agent's input at one step (see [`LocalStepRule::control`]); the truth is
    /// passed on to oracles only.
    pub fn control(&mut self, view: &StepView<'_>, truth: &Truth<'_>, u: &mut [f64]) {
        match self {
            StepRule::Local(r) => r.control(view, u),
            StepRule::Oracle(r) => r.control(view, truth, u),
        }
    }

    /// This rule as one agent's rule: every call runs it on a one-agent view (the agent's
    /// own [`AgentView`], laid out as a [`StepView`]). Correct, but one call per agent: for
    /// [`Mitigation::agent_rule`](crate::Mitigation::agent_rule) of a method whose step rule
    /// is its real form.
    pub fn per_agent(self) -> AgentRule {
        match self {
            StepRule::Local(r) => AgentRule::Local(Box::new(OneAgent(r))),
            StepRule::Oracle(r) => AgentRule::Oracle(Box::new(OneAgent(r))),
        }
    }
}

/// A step rule run on one agent at a time ([`StepRule::per_agent`]).
struct OneAgent<R: ?Sized>(Box<R>);

/// The one-agent [`StepView`] of `view`, with its CSR offsets in `offsets`.
fn one_agent<'a>(view: &AgentView<'a>, offsets: &'a [usize; 2]) -> StepView<'a> {
    StepView {
        k: view.k,
        dim: view.dim(),
        offsets,
        neighbors: view.neighbors,
        own: view.own,
        received: view.received,
        desired: view.desired,
        arrivals: view.arrivals,
    }
}

impl LocalRule for OneAgent<dyn LocalStepRule> {
    fn control(&mut self, view: &AgentView<'_>, u: &mut [f64]) {
        let offsets = [0, view.degree()];
        self.0.control(&one_agent(view, &offsets), u);
    }
}

impl OracleRule for OneAgent<dyn OracleStepRule> {
    fn control(&mut self, view: &AgentView<'_>, truth: &Truth<'_>, u: &mut [f64]) {
        let offsets = [0, view.degree()];
        self.0.control(&one_agent(view, &offsets), truth, u);
    }
}
