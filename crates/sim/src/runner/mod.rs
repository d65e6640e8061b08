//! The trial loop: broadcasts (with noise), attack, each agent's rule (or the method's one
//! rule for the whole step), the update, `V[k]`, divergence, and the detectors' flags; the
//! choice between the rules and a method's monomorphised kernel ([`crate::kernel`]); and
//! [`run_all`], with [`run_all_until`] for runs that may be stopped.

use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;
use sosh_mitigate::{
    AgentContext, AgentRule, AgentView, LinkStatus, Mitigation, StepContext, Truth,
};

use crate::attack::AttackMemory;
use crate::dynamics::Dynamics;
use crate::experiment::Experiment;
use crate::kernel;
use crate::metrics::formation_error;
use crate::network::Delivery;
use crate::stealth::Stealth;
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
        None,
    )
}

/// Runs one trial from given initial states (attacked set and noise as in [`run_trial`]).
pub fn simulate(exp: &Experiment, method: usize, trial: usize, x: Vec<f64>) -> TrialOutcome {
    assert_calibrated(exp);
    let mut setup = trial_setup(exp, trial);
    setup.x0 = x;
    run_setup(exp, method, trial, setup, Parallelism::Serial, None)
}

/// One trial of `exp.methods[method]`: its kernel when it has one, else its rules. A trial
/// through the rules ends early once `stop` is set (its outcome is then incomplete); a
/// kernel's trial runs to its end.
pub(crate) fn run_setup(
    exp: &Experiment,
    method: usize,
    trial: usize,
    mut setup: TrialSetup,
    par: Parallelism,
    stop: Option<&AtomicBool>,
) -> TrialOutcome {
    let m = exp.methods[method].as_ref();
    // A stealthy attack reads the receivers' last values: the per-agent loop computes it.
    let kernel = m.kernel().filter(|k| kernel_allowed(exp, &setup.attack, k));
    if let Some(out) = kernel.and_then(|k| kernel::simulate(exp, k, method, trial, &mut setup, par))
    {
        return out;
    }
    simulate_rules_until(
        exp,
        m,
        method,
        trial,
        setup,
        &mut |_, _, _| {},
        &mut |_| {},
        stop,
    )
    .0
}

/// Whether a trial may run through `kernel`: not when a stealthy attack reads the receivers'
/// last values, on a proximity network, nor the pipeline's when links can be silent or late
/// (loss, delays, denial of service), the network switches or a digraph has one-way arcs.
/// A switching network or one-way arcs run through the local kernels other than the
/// oracle's when nothing else silences a link. The local kernels run every other network
/// and both dynamics; the pipeline's runs both dynamics.
fn kernel_allowed(
    exp: &Experiment,
    attack: &crate::Attack,
    kernel: &sosh_mitigate::Kernel,
) -> bool {
    use sosh_mitigate::Kernel;
    let delivers = attack.is_dos() || exp.network.lossy() || exp.network.delayed();
    let one_way = exp.directed.as_ref().is_some_and(|d| !d.is_symmetric());
    let subgraphs = exp.switching.is_some() || one_way;
    attack.stealthy().is_none()
        && exp.network.proximity.is_none()
        && !(subgraphs && (delivers || matches!(kernel, Kernel::SoshOracle { .. })))
        && !((delivers || subgraphs) && matches!(kernel, Kernel::Pipeline { .. }))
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
    let kernel = mitigation
        .kernel()
        .filter(|k| kernel_allowed(exp, &setup.attack, k));
    if let Some(sosh_mitigate::Kernel::Pipeline { detection, oracle }) = kernel {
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

/// The trial loop through the per-agent rules of any mitigation, or through its step rule
/// when it has one (the way a user's own method runs). `observer(k, i, links)` sees every
/// agent's detection status after its step-`k` control (per-agent rules only: a step rule
/// reports none).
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

/// [`simulate_rules_until`] without a stop flag.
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
    simulate_rules_until(
        exp, mitigation, method, trial, setup, observer, recorder, None,
    )
}

/// The trial loop through the rules; returns the outcome and the last state. It checks
/// `stop` before every step and ends there once it is set (the outcome is then incomplete:
/// the caller discards it).
#[allow(clippy::too_many_arguments)]
pub(crate) fn simulate_rules_until(
    exp: &Experiment,
    mitigation: &dyn Mitigation,
    method: usize,
    trial: usize,
    setup: TrialSetup,
    observer: &mut dyn FnMut(usize, usize, &[LinkStatus]),
    recorder: &mut dyn FnMut(&StepView<'_>),
    stop: Option<&AtomicBool>,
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
    let mut stealth = Stealth::new(exp, attack);
    // What the links deliver (loss, delays, denial of service).
    let mut delivery = Delivery::new(exp, attack, trial);
    // A switching network marks the links outside the current graph absent, over what the
    // links delivered (all fresh without a `Delivery`).
    let mut switching = exp
        .switching
        .as_deref()
        .map(|s| s.trial(exp.config.seed, trial));
    // A proximity network marks the links between agents too far apart.
    let mut proximity = exp
        .network
        .proximity
        .map(|rule| crate::proximity::ProximityTopology::new(rule, dim));
    let marked_links = if switching.is_some() || proximity.is_some() {
        targets.len()
    } else {
        0
    };
    let mut marked = vec![sosh_mitigate::Arrival::Fresh; marked_links];
    // Per link, the last value that arrived while it was in the graph.
    let mut in_last = vec![0.0; marked_links * dim];
    let mut arrivals_buf = Vec::new();
    // Double integrators: velocities, zero at k = 0.
    let dynamics = exp.dynamics;
    let mut velocity = match dynamics {
        Dynamics::Single => Vec::new(),
        Dynamics::Double { .. } => vec![0.0; n * dim],
    };

    // Desired displacements per directed link, laid out like the CSR neighbour lists: the
    // public setup an `AgentView` carries.
    let mut desired = vec![0.0; targets.len() * dim];
    for i in 0..n {
        for l in offsets[i]..offsets[i + 1] {
            f.displacement_into(i, targets[l], &mut desired[l * dim..(l + 1) * dim]);
        }
    }
    // A method's step rule, when it has one, replaces its per-agent rules.
    let mut step_rule = mitigation.step_rule(&StepContext {
        graph: g,
        formation: f,
        dt,
        trial,
    });
    let mut rules: Vec<AgentRule> = if step_rule.is_some() {
        Vec::new()
    } else {
        (0..n)
            .map(|agent| {
                mitigation.agent_rule(&AgentContext {
                    agent,
                    graph: g,
                    digraph: exp
                        .directed
                        .as_ref()
                        .map(crate::directed::Directed::digraph),
                    formation: f,
                    dt,
                })
            })
            .collect()
    };
    let mut u_step = vec![0.0; if step_rule.is_some() { n * dim } else { 0 }];

    let attackers = attack.agents().to_vec();
    let mut detections = new_detections(exp, attack);
    let mut flags = Vec::new();
    let mut alarms = AlarmCounts::default();
    let mut was_flagged = vec![false; targets.len()];

    let mut received = vec![0.0; targets.len() * dim];
    let mut honest = vec![0.0; n * dim];
    let per_sender = !attack.depends_on_receiver() && dim > 0;
    let mut sent = vec![0.0; if per_sender { n * dim } else { 0 }];
    let mut next = vec![0.0; n * dim];
    let mut attacked = vec![false; n];
    let mut u = vec![0.0; dim];
    let mut curve = Vec::with_capacity(steps + 1);
    let mut diverged_at = None;

    for k in 0..=steps {
        let v = formation_error(&x, f);
        curve.push(v);
        if k == steps || stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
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
        if per_sender {
            // What an agent sends does not depend on who receives it: the attacked agents'
            // broadcasts once, then every link copies its sender's (the values of the
            // per-link loop below, without a call per link).
            sent.copy_from_slice(&honest);
            for &j in &attackers {
                attack.received_in(
                    j,
                    j,
                    k,
                    &honest[j * dim..(j + 1) * dim],
                    &memory,
                    noise.injected(j),
                    &mut sent[j * dim..(j + 1) * dim],
                );
            }
            match dim {
                1 => gather::<1>(&mut received, &sent, targets),
                2 => gather::<2>(&mut received, &sent, targets),
                3 => gather::<3>(&mut received, &sent, targets),
                _ => {
                    for (r, &j) in received.chunks_exact_mut(dim).zip(targets) {
                        r.copy_from_slice(&sent[j * dim..(j + 1) * dim]);
                    }
                }
            }
        } else {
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
        }
        if let Some(st) = stealth.as_mut() {
            st.apply(k, attack, dt, &honest, &mut received);
        }
        let delivered: &[sosh_mitigate::Arrival] = match delivery.as_mut() {
            Some(d) => d.deliver(k, attack, offsets, targets, &mut received),
            None => &[],
        };
        // A digraph's missing arcs are absent at every step.
        let mut arrivals =
            crate::directed::arrivals(exp.directed.as_ref(), delivered, &mut arrivals_buf);
        if switching.is_some() || proximity.is_some() {
            if arrivals.is_empty() {
                marked.fill(sosh_mitigate::Arrival::Fresh);
            } else {
                marked.copy_from_slice(arrivals);
            }
            if let Some(sw) = switching.as_mut() {
                sw.mark(k, &mut marked);
            }
            if let Some(p) = proximity.as_mut() {
                p.apply(&x, offsets, targets, &mut marked);
            }
            arrivals = &marked;
            // Where nothing arrived (a link out of the graph, or a lost message on one in
            // it), the view holds the last value that arrived while the link was in.
            if k == 0 {
                in_last.copy_from_slice(&received);
            }
            for (l, a) in marked.iter().enumerate() {
                let row = l * dim..(l + 1) * dim;
                if *a == sosh_mitigate::Arrival::Fresh {
                    in_last[row.clone()].copy_from_slice(&received[row]);
                } else {
                    received[row.clone()].copy_from_slice(&in_last[row]);
                }
            }
        }
        let truth = Truth {
            states: &x,
            attacked: &attacked,
        };
        if let Some(rule) = step_rule.as_mut() {
            u_step.iter_mut().for_each(|v| *v = 0.0);
            let view = sosh_mitigate::StepView {
                k,
                dim,
                offsets,
                neighbors: targets,
                own: &x,
                received: &received,
                desired: &desired,
                arrivals,
            };
            rule.control(&view, &truth, &mut u_step);
            // The per-agent loop's update, x_i − Δt·u_i, coordinate by coordinate.
            for (e, ((nx, xv), uv)) in next.iter_mut().zip(&x).zip(&u_step).enumerate() {
                *nx = integrate(dynamics, dt, *xv, *uv, &mut velocity, e);
            }
        }
        for (i, rule) in rules.iter_mut().enumerate() {
            let links = offsets[i] * dim..offsets[i + 1] * dim;
            let view = AgentView {
                agent: i,
                k,
                own: &x[i * dim..(i + 1) * dim],
                neighbors: &targets[offsets[i]..offsets[i + 1]],
                received: &received[links.clone()],
                desired: &desired[links],
                arrivals: arrivals.get(offsets[i]..offsets[i + 1]).unwrap_or(&[]),
            };
            u.iter_mut().for_each(|v| *v = 0.0);
            match rule {
                AgentRule::Local(r) => r.control(&view, &mut u),
                AgentRule::Oracle(r) => r.control(&view, &truth, &mut u),
            }
            for c in 0..dim {
                let e = i * dim + c;
                next[e] = integrate(dynamics, dt, x[e], u[c], &mut velocity, e);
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

/// The next value of state coordinate `e` from its input `u`: `x − Δt u` for single
/// integrators; for double integrators `v ← v − Δt (u + k_v v)`, then `x + Δt v`.
#[inline]
fn integrate(dynamics: Dynamics, dt: f64, x: f64, u: f64, velocity: &mut [f64], e: usize) -> f64 {
    match dynamics {
        Dynamics::Single => x - dt * u,
        Dynamics::Double { k_v } => {
            let v = velocity[e] - dt * (u + k_v * velocity[e]);
            velocity[e] = v;
            x + dt * v
        }
    }
}

/// `received[l] = sent[targets[l]]` for rows of `D` values (a fixed-size copy per link, not
/// a call).
fn gather<const D: usize>(received: &mut [f64], sent: &[f64], targets: &[usize]) {
    let (rows, _) = received.as_chunks_mut::<D>();
    let (from, _) = sent.as_chunks::<D>();
    for (r, &j) in rows.iter_mut().zip(targets) {
        *r = from[j];
    }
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
    run_jobs(exp, progress, None).expect("a run without a stop flag is never stopped")
}

/// As [`run_all`], but stopped once `stop` is set (by another thread: an interrupt, or a
/// rule that failed): no trial starts after that, a trial through the rules ends before its
/// next step, and the result is `None`. The outcomes of a run that is not stopped are those
/// of [`run_all`], bit for bit.
///
/// # Panics
/// As [`run_all`].
pub fn run_all_until(
    exp: &Experiment,
    progress: &(dyn Fn() + Sync),
    stop: &AtomicBool,
) -> Option<Vec<TrialOutcome>> {
    run_jobs(exp, progress, Some(stop))
}

fn run_jobs(
    exp: &Experiment,
    progress: &(dyn Fn() + Sync),
    stop: Option<&AtomicBool>,
) -> Option<Vec<TrialOutcome>> {
    assert_calibrated(exp);
    let stopped = || stop.is_some_and(|s| s.load(Ordering::Relaxed));
    let trials = exp.config.trials;
    let jobs: Vec<(usize, usize)> = (0..exp.methods.len())
        .flat_map(|m| (0..trials).map(move |t| (m, t)))
        .collect();
    let agent_parallel =
        jobs.len() < rayon::current_num_threads() && exp.graph.n_nodes() >= AGENT_PARALLEL_MIN;
    let run = |&(m, t): &(usize, usize), par| {
        if stopped() {
            return None;
        }
        let out = run_setup(exp, m, t, trial_setup(exp, t), par, stop);
        if stopped() {
            return None;
        }
        progress();
        Some(out)
    };
    let outcomes: Option<Vec<TrialOutcome>> = if agent_parallel {
        jobs.iter().map(|j| run(j, Parallelism::Agents)).collect()
    } else {
        jobs.par_iter()
            .map(|j| run(j, Parallelism::Serial))
            .collect()
    };
    outcomes.filter(|_| !stopped())
}

/// Runs one trial with an explicit parallelism (benchmarks and tests; [`run_all`] picks one).
pub fn run_trial_with(
    exp: &Experiment,
    method: usize,
    trial: usize,
    par: Parallelism,
) -> TrialOutcome {
    assert_calibrated(exp);
    run_setup(exp, method, trial, trial_setup(exp, trial), par, None)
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

#[cfg(test)]
mod tests;
