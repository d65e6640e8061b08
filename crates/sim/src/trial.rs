//! One trial's inputs and outputs: its random stream ([`trial_rng`]), what is drawn from it
//! before the first step ([`TrialSetup`]), and what it produces ([`TrialOutcome`], with flags,
//! detections and false-alarm counts). The trial loops (the per-agent rules in
//! [`crate::runner`], the kernels in [`crate::kernel`]) both build on this module and on
//! nothing of each other's.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::attack::Attack;
use crate::experiment::Experiment;
use crate::noise::TrialNoise;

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

/// The initial states `x_i[0]` of one trial, agent-major: drawn from `U([low, high]^n)` or
/// the experiment's explicit states (which draw nothing from the stream).
pub fn initial_states(exp: &Experiment, rng: &mut ChaCha8Rng) -> Vec<f64> {
    match &exp.initial {
        crate::spec::InitialStates::Uniform { low, high } => {
            let len = exp.formation.positions().len();
            (0..len)
                .map(|_| low + (high - low) * rng.random::<f64>())
                .collect()
        }
        crate::spec::InitialStates::Explicit(states) => states.clone(),
    }
}

/// Everything random about one trial: initial states, the attacked set, and the stream the
/// per-step noise is drawn from as the trial runs.
#[derive(Debug, Clone)]
pub struct TrialSetup {
    /// Initial states, agent-major.
    pub x0: Vec<f64>,
    /// The trial's attack (random sets resolved).
    pub attack: Attack,
    rng: ChaCha8Rng,
}

impl TrialSetup {
    /// Draws the initial states, then the attacked set of `template`, from `rng`; the noise
    /// comes from the rest of the stream.
    pub fn draw(exp: &Experiment, template: &Attack, mut rng: ChaCha8Rng) -> Self {
        let x0 = initial_states(exp, &mut rng);
        let digraph = exp.directed.as_ref().map(|d| d.digraph());
        let attack = template.for_trial(&exp.graph, digraph, &mut rng);
        Self { x0, attack, rng }
    }

    pub(crate) fn noise(&self, exp: &Experiment) -> TrialNoise {
        TrialNoise::new(
            exp.noise,
            &self.attack,
            exp.graph.n_nodes(),
            exp.formation.dim(),
            self.rng.clone(),
        )
    }
}

/// Trial `trial`'s setup: its stream's initial states and attacked set.
pub fn trial_setup(exp: &Experiment, trial: usize) -> TrialSetup {
    TrialSetup::draw(exp, &exp.attack, trial_rng(exp.config.seed, trial))
}

/// One pending [`Detection`] per attacked agent and normal neighbour of it that receives
/// from it.
pub(crate) fn new_detections(exp: &Experiment, attack: &Attack) -> Vec<Detection> {
    let attackers = attack.agents();
    let hears = |a: usize, i: usize| {
        exp.directed
            .as_ref()
            .is_none_or(|d| d.digraph().has_arc(a, i))
    };
    attackers
        .iter()
        .flat_map(|&a| {
            exp.graph
                .neighbors(a)
                .iter()
                .filter(|i| !attackers.contains(i))
                .filter(move |&&i| hears(a, i))
                .map(move |&i| Detection {
                    attacker: a,
                    observer: i,
                    onset: attack.start(),
                    detected_at: None,
                })
        })
        .collect()
}
