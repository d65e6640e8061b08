//! The trial loop: broadcasts (with noise), attack, each agent's rule, the update, `V[k]`,
//! divergence, and the detectors' flags.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use sosh_mitigate::{AgentContext, AgentRule, AgentView, LinkStatus, Mitigation, Truth};

use crate::attack::{Attack, BroadcastLog};
use crate::config::Experiment;
use crate::metrics::formation_error;
use crate::noise::TrialDraws;

/// The random stream of trial `trial`: ChaCha8 seeded with `seed`, stream `trial`.
///
/// It depends on nothing else (not the method, not the thread), so every method sees the same
/// initial states in a trial and any subset of trials can be run anywhere and merged.
pub fn trial_rng(seed: u64, trial: usize) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(trial as u64);
    rng
}

/// Agent `agent` flagged (disconnected) neighbour `neighbor` at step `step`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FlagEvent {
    /// Step of the flag.
    pub step: usize,
    /// Flagging agent `i`.
    pub agent: usize,
    /// Flagged neighbour `j`.
    pub neighbor: usize,
    /// Whether `j`'s broadcast was spoofed at that step (else a false alarm).
    pub attacked: bool,
}

/// Whether and when a normal neighbour `observer` of an attacked agent flagged it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Detection {
    /// Attacked agent.
    pub attacker: usize,
    /// A neighbour of it that is not attacked.
    pub observer: usize,
    /// Attack onset.
    pub onset: usize,
    /// First step `≥ onset` at which `observer` had `attacker` flagged (`None`: missed).
    pub detected_at: Option<usize>,
}

impl Detection {
    /// Steps from onset to the flag.
    pub fn delay(&self) -> Option<usize> {
        self.detected_at.map(|k| k - self.onset)
    }
}

/// Residual tests on broadcasts that were not spoofed (attack-free links and steps).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct AlarmCounts {
    /// Link-steps tested (`j` trusted, predictor warmed up, `j` not spoofed at that step).
    pub link_tests: u64,
    /// Of those, alarms: false alarms.
    pub false_alarms: u64,
    /// Agent-steps with at least one such test.
    pub agent_steps: u64,
    /// Agent-steps with at least one false alarm.
    pub agent_false_alarm_steps: u64,
    /// Of `agent_steps`, those before the attack onset (none in attack-free runs).
    pub pre_onset_agent_steps: u64,
    /// Of `agent_false_alarm_steps`, those before the attack onset.
    pub pre_onset_false_alarm_steps: u64,
}

impl AlarmCounts {
    /// False alarms per tested link-step.
    pub fn per_link_step(&self) -> f64 {
        ratio(self.false_alarms, self.link_tests)
    }

    /// Agent-steps with a false alarm per tested agent-step.
    pub fn per_agent_step(&self) -> f64 {
        ratio(self.agent_false_alarm_steps, self.agent_steps)
    }

    /// As [`AlarmCounts::per_agent_step`], before the onset only.
    pub fn pre_onset_per_agent_step(&self) -> f64 {
        ratio(self.pre_onset_false_alarm_steps, self.pre_onset_agent_steps)
    }

    /// Adds another trial's counts.
    pub fn add(&mut self, o: &AlarmCounts) {
        self.link_tests += o.link_tests;
        self.false_alarms += o.false_alarms;
        self.agent_steps += o.agent_steps;
        self.agent_false_alarm_steps += o.agent_false_alarm_steps;
        self.pre_onset_agent_steps += o.pre_onset_agent_steps;
        self.pre_onset_false_alarm_steps += o.pre_onset_false_alarm_steps;
    }
}

fn ratio(a: u64, b: u64) -> f64 {
    if b == 0 {
        f64::NAN
    } else {
        a as f64 / b as f64
    }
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
    /// Attacked agents of this trial (drawn per trial for random sets).
    pub attackers: Vec<usize>,
    /// Every transition of a link to flagged, in step order (empty for non-detecting rules).
    pub flags: Vec<FlagEvent>,
    /// Per attacked agent and normal neighbour: detection step (detecting rules only).
    pub detections: Vec<Detection>,
    /// False-alarm counts (detecting rules only).
    pub alarms: AlarmCounts,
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

/// Everything random about one trial.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialSetup {
    /// Initial states.
    pub x0: Vec<f64>,
    /// The trial's attack (random sets resolved).
    pub attack: Attack,
    /// Noise draws.
    pub draws: TrialDraws,
}

/// Draws trial `trial`'s initial states, attacked set and noise, in that order.
pub fn trial_setup(exp: &Experiment, trial: usize) -> TrialSetup {
    let mut rng = trial_rng(exp.config.seed, trial);
    let x0 = initial_states(exp, &mut rng);
    let (attack, draws) = draws_after_initial(exp, &exp.attack, &mut rng);
    TrialSetup { x0, attack, draws }
}

/// The attacked set and noise drawn after the initial states, for a given attack template.
pub fn draws_after_initial(
    exp: &Experiment,
    template: &Attack,
    rng: &mut ChaCha8Rng,
) -> (Attack, TrialDraws) {
    let attack = template.for_trial(&exp.graph, rng);
    let draws = TrialDraws::draw(
        &exp.noise,
        &attack,
        exp.graph.n_nodes(),
        exp.formation.dim(),
        exp.config.steps,
        rng,
    );
    (attack, draws)
}

/// Runs trial `trial` of method `method` (an index into `exp.methods`).
///
/// # Panics
/// If `method` is out of range.
pub fn run_trial(exp: &Experiment, method: usize, trial: usize) -> TrialOutcome {
    let s = trial_setup(exp, trial);
    simulate_with(
        exp,
        exp.methods[method].as_ref(),
        method,
        trial,
        s.x0,
        &s.attack,
        &s.draws,
        &mut |_, _, _| {},
    )
}

/// Runs one trial from given initial states (attacked set and noise as in [`run_trial`]).
pub fn simulate(exp: &Experiment, method: usize, trial: usize, x: Vec<f64>) -> TrialOutcome {
    let mut rng = trial_rng(exp.config.seed, trial);
    let _ = initial_states(exp, &mut rng);
    let (attack, draws) = draws_after_initial(exp, &exp.attack, &mut rng);
    simulate_with(
        exp,
        exp.methods[method].as_ref(),
        method,
        trial,
        x,
        &attack,
        &draws,
        &mut |_, _, _| {},
    )
}

/// The trial loop for any mitigation, attack and draws. `observer(k, i, links)` sees every
/// agent's detection status after its step-`k` control.
#[allow(clippy::too_many_arguments)]
pub fn simulate_with(
    exp: &Experiment,
    mitigation: &dyn Mitigation,
    method: usize,
    trial: usize,
    mut x: Vec<f64>,
    attack: &Attack,
    draws: &TrialDraws,
    observer: &mut dyn FnMut(usize, usize, &[LinkStatus]),
) -> TrialOutcome {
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

    let attackers = attack.agents().to_vec();
    let mut detections: Vec<Detection> = attackers
        .iter()
        .flat_map(|&a| {
            g.neighbors(a)
                .iter()
                .filter(|i| !attackers.contains(i))
                .map(move |&i| Detection {
                    attacker: a,
                    observer: i,
                    onset: attack.start(),
                    detected_at: None,
                })
        })
        .collect();
    let mut flags = Vec::new();
    let mut alarms = AlarmCounts::default();
    let mut was_flagged = vec![false; targets.len()];

    let mut received = vec![0.0; targets.len() * dim];
    let mut honest_log: Vec<f64> = Vec::with_capacity((steps + 1) * n * dim);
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
            *flag = attack.is_active(a, k);
        }
        // Honest broadcasts y_j = x_j + v_j (no addition at all when noise-free).
        let base = honest_log.len();
        honest_log.extend_from_slice(&x);
        if let Some(v) = draws.broadcast(k) {
            for (h, e) in honest_log[base..].iter_mut().zip(v) {
                *h += e;
            }
        }
        for i in 0..n {
            for l in offsets[i]..offsets[i + 1] {
                let j = targets[l];
                let log = BroadcastLog {
                    honest: &honest_log,
                    n,
                    dim,
                    injected: draws.injected(k, j),
                };
                attack.received_in(
                    j,
                    i,
                    k,
                    &honest_log[base + j * dim..base + (j + 1) * dim],
                    &log,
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
            let status = rule.links();
            if !status.is_empty() {
                observer(k, i, status);
                let (mut tested, mut false_alarm) = (false, false);
                for (s, st) in status.iter().enumerate() {
                    let l = offsets[i] + s;
                    let j = st.neighbor;
                    if st.tested && !attacked[j] {
                        tested = true;
                        alarms.link_tests += 1;
                        if st.alarm {
                            false_alarm = true;
                            alarms.false_alarms += 1;
                        }
                    }
                    if st.flagged && !was_flagged[l] {
                        flags.push(FlagEvent {
                            step: k,
                            agent: i,
                            neighbor: j,
                            attacked: attacked[j],
                        });
                    }
                    was_flagged[l] = st.flagged;
                    if st.flagged && k >= attack.start() {
                        for d in detections.iter_mut() {
                            if d.attacker == j && d.observer == i && d.detected_at.is_none() {
                                d.detected_at = Some(k);
                            }
                        }
                    }
                }
                alarms.agent_steps += u64::from(tested);
                alarms.agent_false_alarm_steps += u64::from(false_alarm);
                if !attackers.is_empty() && k < attack.start() {
                    alarms.pre_onset_agent_steps += u64::from(tested);
                    alarms.pre_onset_false_alarm_steps += u64::from(false_alarm);
                }
            }
        }
        if let Some(w) = draws.process(k) {
            for (v, e) in next.iter_mut().zip(w) {
                *v += e;
            }
        }
        std::mem::swap(&mut x, &mut next);
        if x.iter().any(|v| !v.is_finite() || v.abs() > bound) {
            diverged_at = Some(k + 1);
            break;
        }
    }
    let detecting = rules.iter().any(|r| !r.links().is_empty());
    if !detecting {
        detections.clear();
    }
    TrialOutcome {
        method,
        trial,
        curve,
        diverged_at,
        attackers,
        flags,
        detections,
        alarms,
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
