//! Per-agent trajectories of one trial: true states, received broadcasts and the values each
//! agent used in their place (hallucinations), decimated by a stride.
//!
//! Recording runs the method's per-agent rules (the reference path), so it sees what every
//! rule used; its `V[k]` equals the kernel's up to floating-point rounding. Memory is sized
//! up front: `⌈steps/stride⌉` frames of `n·dim` states and `links·dim` values each.

use crate::experiment::Experiment;
use crate::runner::{StepView, simulate_rules};
use crate::trial::{TrialSetup, trial_setup};

pub use crate::experiment::TrajectorySpec;

/// One recorded step.
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryFrame {
    /// Step `k`.
    pub k: usize,
    /// Formation error `V[k]`.
    pub v: f64,
    /// True states `x_i[k]`, agent-major (`n·dim`).
    pub states: Vec<f64>,
    /// Per CSR link `l` (agent `i` receives from `targets[l]`): the broadcast as received by
    /// `i`, spoofed when the sender is attacked (`dim` values per link).
    pub received: Vec<f64>,
    /// Per link: what `i` used in place of `targets[l]` (equal to `received` unless the
    /// method substitutes, e.g. a hallucination).
    pub used: Vec<f64>,
    /// Per link: whether `i` has disconnected `targets[l]`.
    pub flagged: Vec<bool>,
}

/// The recorded trajectory of one method in one trial.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Index into `Experiment::methods`.
    pub method: usize,
    /// Trial index.
    pub trial: usize,
    /// Agents.
    pub n: usize,
    /// State dimension.
    pub dim: usize,
    /// Attacked agents of the trial.
    pub attackers: Vec<usize>,
    /// CSR offsets of the graph: the links of agent `i` are `offsets[i]..offsets[i + 1]`.
    pub offsets: Vec<usize>,
    /// CSR targets: link `l` carries `targets[l]`'s broadcast to its agent.
    pub targets: Vec<usize>,
    /// Frames at `k = 0, stride, 2·stride, …` (before the last step, or up to divergence).
    pub frames: Vec<TrajectoryFrame>,
    /// The last state reached (`x[steps]`, or the first diverged state).
    pub final_states: Vec<f64>,
    /// Step of `final_states`.
    pub final_step: usize,
}

/// Records `exp.methods[method]` in trial `trial` every `stride` steps (`stride = 0` is
/// treated as 1).
///
/// # Panics
/// If `method` is out of range.
pub fn record_trajectory(
    exp: &Experiment,
    method: usize,
    trial: usize,
    stride: usize,
) -> Trajectory {
    let setup: TrialSetup = trial_setup(exp, trial);
    let stride = stride.max(1);
    let (offsets, targets) = exp.graph.csr();
    let (n, dim) = (exp.graph.n_nodes(), exp.formation.dim());
    let mut frames = Vec::with_capacity(exp.config.steps.div_ceil(stride));
    let (out, final_states) = simulate_rules(
        exp,
        exp.methods[method].as_ref(),
        method,
        trial,
        setup,
        &mut |_, _, _| {},
        &mut |s: &StepView<'_>| {
            if s.k.is_multiple_of(stride) {
                let mut used = s.received.to_vec();
                let mut flagged = vec![false; targets.len()];
                for (i, rule) in s.rules.iter().enumerate() {
                    let links = offsets[i]..offsets[i + 1];
                    let u = rule.used();
                    if u.len() == links.len() * dim {
                        used[links.start * dim..links.end * dim].copy_from_slice(u);
                    }
                    for (l, st) in links.zip(rule.links()) {
                        flagged[l] = st.flagged;
                    }
                }
                frames.push(TrajectoryFrame {
                    k: s.k,
                    v: s.v,
                    states: s.states.to_vec(),
                    received: s.received.to_vec(),
                    used,
                    flagged,
                });
            }
        },
    );
    let final_step = out.diverged_at.unwrap_or(exp.config.steps);
    Trajectory {
        method,
        trial,
        n,
        dim,
        attackers: out.attackers,
        offsets: offsets.to_vec(),
        targets: targets.to_vec(),
        frames,
        final_states,
        final_step,
    }
}
