//! The trial loop: broadcasts, attack, each agent's rule, the update, `V[k]` and divergence.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use sosh_mitigate::{AgentContext, AgentRule, AgentView, Truth};

use crate::config::Experiment;
use crate::metrics::formation_error;

/// The random stream of trial `trial`: ChaCha8 seeded with `seed`, stream `trial`.
///
/// It depends on nothing else (not the method, not the thread), so every method sees the same
/// initial states in a trial and any subset of trials can be run anywhere and merged.
pub fn trial_rng(seed: u64, trial: usize) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(trial as u64);
    rng
}

/// One trial of one method.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialOutcome {
    /// Index into [`Experiment::methods`].
    pub method: usize,
    /// Trial index.
    pub trial: usize,
    /// `V[k]` for `k = 0..=steps`, or up to the last finite step if diverged.
    pub curve: Vec<f64>,
    /// First step whose state was non-finite or beyond the divergence bound.
    pub diverged_at: Option<usize>,
}

impl TrialOutcome {
    /// Whether the trial diverged.
    pub fn diverged(&self) -> bool {
        self.diverged_at.is_some()
    }
}

/// Draws `x_i[0] ~ U([low, high]^n)` for all agents, agent-major.
pub fn initial_states(exp: &Experiment, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let (low, high) = (exp.config.initial.low, exp.config.initial.high);
    let len = exp.formation.positions().len();
    (0..len)
        .map(|_| low + (high - low) * rng.random::<f64>())
        .collect()
}

/// Runs trial `trial` of method `method` (an index into `exp.methods`).
///
/// # Panics
/// If `method` is out of range.
pub fn run_trial(exp: &Experiment, method: usize, trial: usize) -> TrialOutcome {
    let mut rng = trial_rng(exp.config.seed, trial);
    let x0 = initial_states(exp, &mut rng);
    simulate(exp, method, trial, x0)
}

/// Runs one trial from given initial states.
pub fn simulate(exp: &Experiment, method: usize, trial: usize, mut x: Vec<f64>) -> TrialOutcome {
    let g = &exp.graph;
    let f = &exp.formation;
    let n = g.n_nodes();
    let dim = f.dim();
    let dt = exp.config.dt;
    let steps = exp.config.steps;
    let bound = exp.config.divergence_bound;
    let (offsets, targets) = g.csr();

    // Desired displacements per directed link, laid out like the CSR neighbour lists.
    let mut desired = vec![0.0; targets.len() * dim];
    for i in 0..n {
        for l in offsets[i]..offsets[i + 1] {
            f.displacement_into(i, targets[l], &mut desired[l * dim..(l + 1) * dim]);
        }
    }
    let mitigation = &exp.methods[method];
    let mut rules: Vec<AgentRule> = (0..n)
        .map(|agent| {
            mitigation.agent_rule(&AgentContext {
                agent,
                graph: g,
                formation: f,
                dt,
            })
        })
        .collect();

    let mut received = vec![0.0; targets.len() * dim];
    let mut next = vec![0.0; n * dim];
    let mut attacked = vec![false; n];
    let mut u = vec![0.0; dim];
    let mut curve = Vec::with_capacity(steps + 1);
    let mut diverged_at = None;

    for k in 0..=steps {
        curve.push(formation_error(&x, f));
        if k == steps {
            break;
        }
        for (a, flag) in attacked.iter_mut().enumerate() {
            *flag = exp.attack.is_active(a, k);
        }
        for i in 0..n {
            for l in offsets[i]..offsets[i + 1] {
                let j = targets[l];
                exp.attack.received(
                    j,
                    i,
                    k,
                    &x[j * dim..(j + 1) * dim],
                    &mut received[l * dim..(l + 1) * dim],
                );
            }
        }
        let truth = Truth {
            states: &x,
            attacked: &attacked,
        };
        for (i, rule) in rules.iter_mut().enumerate() {
            let links = offsets[i] * dim..offsets[i + 1] * dim;
            let view = AgentView {
                agent: i,
                k,
                own: &x[i * dim..(i + 1) * dim],
                neighbors: &targets[offsets[i]..offsets[i + 1]],
                received: &received[links.clone()],
                desired: &desired[links],
            };
            u.iter_mut().for_each(|v| *v = 0.0);
            match rule {
                AgentRule::Local(r) => r.control(&view, &mut u),
                AgentRule::Oracle(r) => r.control(&view, &truth, &mut u),
            }
            for c in 0..dim {
                next[i * dim + c] = x[i * dim + c] - dt * u[c];
            }
        }
        std::mem::swap(&mut x, &mut next);
        if x.iter().any(|v| !v.is_finite() || v.abs() > bound) {
            diverged_at = Some(k + 1);
            break;
        }
    }
    TrialOutcome {
        method,
        trial,
        curve,
        diverged_at,
    }
}

/// Runs every method on every trial, in parallel on the current rayon pool.
///
/// Outcomes are ordered by (method, trial) and bit-identical for any thread count, because
/// each trial owns its random stream. `progress` is called once per finished trial.
pub fn run_all(exp: &Experiment, progress: &(dyn Fn() + Sync)) -> Vec<TrialOutcome> {
    let trials = exp.config.trials;
    let jobs: Vec<(usize, usize)> = (0..exp.methods.len())
        .flat_map(|m| (0..trials).map(move |t| (m, t)))
        .collect();
    jobs.par_iter()
        .map(|&(m, t)| {
            let out = run_trial(exp, m, t);
            progress();
            out
        })
        .collect()
}
