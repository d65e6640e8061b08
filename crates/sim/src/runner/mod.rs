//! The trial loop: broadcasts (with noise), attack, each agent's rule (or the method's one
//! rule for the whole step), the update, `V[k]`, divergence, and the detectors' flags; the
//! choice between the rules and a method's monomorphised kernel ([`crate::kernel`]); and
//! [`run_all`], with [`run_all_until`] for runs that may be stopped.

use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;
use sosh_mitigate::{
    AgentContext, AgentRule, AgentView, LinkStatus, Mitigation, StepContext, StepRule, Truth,
};

use crate::attack::{Attack, AttackMemory};
use crate::dynamics::Dynamics;
use crate::experiment::Experiment;
use crate::kernel;
use crate::metrics::formation_error;
use crate::network::Delivery;
use crate::noise::TrialNoise;
use crate::stealth::Stealth;
use crate::step::Parallelism;
use crate::trial::{
    AlarmCounts, Detection, FlagEvent, TrialOutcome, TrialSetup, new_detections, trial_setup,
};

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

mod rules;
pub(crate) use rules::simulate_rules_until;

#[cfg(test)]
mod tests;
