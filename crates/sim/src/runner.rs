//! The trial loop: broadcasts (with noise), attack, each agent's rule, the update, `V[k]`,
//! divergence, and the detectors' flags; the choice between the per-agent rules and a
//! method's monomorphised kernel ([`crate::kernel`]); and [`run_all`].

use rayon::prelude::*;
use sosh_mitigate::{AgentContext, AgentRule, AgentView, LinkStatus, Mitigation, Truth};

use crate::attack::AttackMemory;
use crate::experiment::Experiment;
use crate::kernel;
use crate::metrics::formation_error;
use crate::step::Parallelism;
use crate::trial::{AlarmCounts, FlagEvent, TrialOutcome, TrialSetup, new_detections, trial_setup};

/// Runs trial `trial` of method `method` (an index into `exp.methods`).
///
/// # Panics
/// If `method` is out of range.
pub fn run_trial(exp: &Experiment, method: usize, trial: usize) -> TrialOutcome {
    assert_calibrated(exp);
    run_setup(
        exp,
        method,
        trial,
        trial_setup(exp, trial),
        Parallelism::Serial,
    )
}

/// Runs one trial from given initial states (attacked set and noise as in [`run_trial`]).
pub fn simulate(exp: &Experiment, method: usize, trial: usize, x: Vec<f64>) -> TrialOutcome {
    assert_calibrated(exp);
    let mut setup = trial_setup(exp, trial);
    setup.x0 = x;
    run_setup(exp, method, trial, setup, Parallelism::Serial)
}

/// One trial of `exp.methods[method]`: its kernel when it has one, else its rules.
pub(crate) fn run_setup(
    exp: &Experiment,
    method: usize,
    trial: usize,
    setup: TrialSetup,
    par: Parallelism,
) -> TrialOutcome {
    let m = exp.methods[method].as_ref();
    if let Some(out) = m
        .kernel()
        .and_then(|k| kernel::simulate(exp, k, method, trial, &setup, par))
    {
        return out;
    }
    simulate_with(exp, m, method, trial, setup, &mut |_, _, _| {})
}

/// As [`simulate_with`] for `exp`'s own kind of method, through the pipeline kernel when the
/// mitigation has one (same statuses, far less memory on dense graphs), else the rules.
pub(crate) fn simulate_observed(
    exp: &Experiment,
    mitigation: &dyn Mitigation,
    method: usize,
    trial: usize,
    setup: TrialSetup,
    observer: &mut dyn FnMut(usize, usize, &[LinkStatus]),
) -> TrialOutcome {
    if let Some(sosh_mitigate::Kernel::Pipeline { detection, oracle }) = mitigation.kernel() {
        let out = match exp.formation.dim() {
            1 => kernel::pipeline_observed::<1>(
                exp, &detection, oracle, method, trial, &setup, observer,
            ),
            2 => kernel::pipeline_observed::<2>(
                exp, &detection, oracle, method, trial, &setup, observer,
            ),
            3 => kernel::pipeline_observed::<3>(
                exp, &detection, oracle, method, trial, &setup, observer,
            ),
            _ => None,
        };
        if let Some(out) = out {
            return out;
        }
    }
    simulate_with(exp, mitigation, method, trial, setup, observer)
}

/// What the per-agent loop shows a recorder after every agent's step-`k` control.
pub(crate) struct StepView<'a> {
    pub k: usize,
    pub v: f64,
    pub states: &'a [f64],
    pub received: &'a [f64],
    pub rules: &'a [AgentRule],
}

/// The trial loop through the per-agent rules of any mitigation (the way a user's own
/// method runs). `observer(k, i, links)` sees every agent's detection status after its
/// step-`k` control.
pub fn simulate_with(
    exp: &Experiment,
    mitigation: &dyn Mitigation,
    method: usize,
    trial: usize,
    setup: TrialSetup,
    observer: &mut dyn FnMut(usize, usize, &[LinkStatus]),
) -> TrialOutcome {
    simulate_rules(exp, mitigation, method, trial, setup, observer, &mut |_| {}).0
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn simulate_rules(
    exp: &Experiment,
    mitigation: &dyn Mitigation,
    method: usize,
    trial: usize,
    setup: TrialSetup,
    observer: &mut dyn FnMut(usize, usize, &[LinkStatus]),
    recorder: &mut dyn FnMut(&StepView<'_>),
) -> (TrialOutcome, Vec<f64>) {
    let g = &exp.graph;
    let f = &exp.formation;
    let n = g.n_nodes();
    let dim = f.dim();
    let dt = exp.config.dt;
    let steps = exp.config.steps;
    let bound = exp.config.divergence_bound;
    let (offsets, targets) = g.csr();
    let mut noise = setup.noise(exp);
    let attack = &setup.attack;
    let mut x = setup.x0;
    let mut memory = AttackMemory::new(attack, dim);

    // Desired displacements per directed link, laid out like the CSR neighbour lists: the
    // public setup an `AgentView` carries.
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
    let mut detections = new_detections(exp, attack);
    let mut flags = Vec::new();
    let mut alarms = AlarmCounts::default();
    let mut was_flagged = vec![false; targets.len()];

    let mut received = vec![0.0; targets.len() * dim];
    let mut honest = vec![0.0; n * dim];
    let mut next = vec![0.0; n * dim];
    let mut attacked = vec![false; n];
    let mut u = vec![0.0; dim];
    let mut curve = Vec::with_capacity(steps + 1);
    let mut diverged_at = None;

    for k in 0..=steps {
        let v = formation_error(&x, f);
        curve.push(v);
        if k == steps {
            break;
        }
        noise.draw_step();
        for (a, flag) in attacked.iter_mut().enumerate() {
            *flag = attack.is_active(a, k);
        }
        // Honest broadcasts y_j = x_j + v_j (no addition at all when noise-free).
        honest.copy_from_slice(&x);
        if let Some(v) = noise.broadcast() {
            for (h, e) in honest.iter_mut().zip(v) {
                *h += e;
            }
        }
        memory.record(k, |j| &honest[j * dim..(j + 1) * dim]);
        for i in 0..n {
            for l in offsets[i]..offsets[i + 1] {
                let j = targets[l];
                attack.received_in(
                    j,
                    i,
                    k,
                    &honest[j * dim..(j + 1) * dim],
                    &memory,
                    noise.injected(j),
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
        recorder(&StepView {
            k,
            v,
            states: &x,
            received: &received,
            rules: &rules,
        });
        if let Some(w) = noise.process() {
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
    let out = TrialOutcome {
        method,
        trial,
        curve,
        diverged_at,
        attackers,
        flags,
        detections,
        alarms,
    };
    (out, x)
}

/// Running an experiment whose detection thresholds are unknown would flag nothing and report
/// it as a result; it is a caller's bug instead.
pub(crate) fn assert_calibrated(exp: &Experiment) {
    assert!(
        !exp.needs_calibration(),
        "experiment {:?} has [detection] without thresholds: call Experiment::calibrate before running it",
        exp.config.name
    );
}

/// Agents from which a single trial runs its steps agent-parallel when there are fewer
/// jobs than threads (below it a step is too short to split).
pub const AGENT_PARALLEL_MIN: usize = 20_000;

/// Runs every method on every trial, in parallel on the current rayon pool.
///
/// Outcomes are ordered by (method, trial) and bit-identical for any thread count, because
/// each trial owns its random stream and a step's arithmetic does not depend on how it is
/// split. With at least as many (method, trial) jobs as threads, or small graphs, jobs run in
/// parallel; otherwise jobs run one after another, each splitting its steps across agents.
/// `progress` is called once per finished trial.
///
/// # Panics
/// If the experiment [needs calibration](Experiment::needs_calibration): run
/// [`Experiment::calibrate`] first.
pub fn run_all(exp: &Experiment, progress: &(dyn Fn() + Sync)) -> Vec<TrialOutcome> {
    assert_calibrated(exp);
    let trials = exp.config.trials;
    let jobs: Vec<(usize, usize)> = (0..exp.methods.len())
        .flat_map(|m| (0..trials).map(move |t| (m, t)))
        .collect();
    let agent_parallel =
        jobs.len() < rayon::current_num_threads() && exp.graph.n_nodes() >= AGENT_PARALLEL_MIN;
    let run = |&(m, t): &(usize, usize), par| {
        let out = run_setup(exp, m, t, trial_setup(exp, t), par);
        progress();
        out
    };
    if agent_parallel {
        jobs.iter().map(|j| run(j, Parallelism::Agents)).collect()
    } else {
        jobs.par_iter()
            .map(|j| run(j, Parallelism::Serial))
            .collect()
    }
}

/// Runs one trial with an explicit parallelism (benchmarks and tests; [`run_all`] picks one).
pub fn run_trial_with(
    exp: &Experiment,
    method: usize,
    trial: usize,
    par: Parallelism,
) -> TrialOutcome {
    assert_calibrated(exp);
    run_setup(exp, method, trial, trial_setup(exp, trial), par)
}

/// Runs one trial through the method's per-agent rules even when it has a kernel (the
/// reference the kernels are tested against).
pub fn run_trial_rules(exp: &Experiment, method: usize, trial: usize) -> TrialOutcome {
    assert_calibrated(exp);
    simulate_with(
        exp,
        exp.methods[method].as_ref(),
        method,
        trial,
        trial_setup(exp, trial),
        &mut |_, _, _| {},
    )
}
