//! The trait every method implements: [`Mitigation`] makes one [`AgentRule`] per agent, or
//! one [`StepRule`] for all agents of a step, or names its [`Kernel`].

use crate::kernel::Kernel;
use crate::rule::{AgentContext, AgentRule};
use crate::step::{StepContext, StepRule};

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
