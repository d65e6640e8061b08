//! Per-step random draws of a trial (process noise, broadcast noise, injected attack noise),
//! taken from the trial's stream as the trial runs, in a fixed order that does not depend
//! on the method.
//!
//! Draw order of a trial: the initial states ([`crate::trial::initial_states`]), the attacked
//! set if it is random ([`crate::Attack::for_trial`]), then for every step `k = 0..steps`:
//! process noise of all agents (`n·dim` values, agent-major), broadcast noise of all agents,
//! and for a `noise` attack one `dim`-vector per attacked agent. A term that is off draws
//! nothing. Drawing step by step takes the same numbers in the same order as drawing every
//! step up front, while memory stays `O(n·dim)` whatever the horizon.

use rand_chacha::ChaCha8Rng;
use sosh_detect::Noise;

use crate::attack::{Attack, AttackKind};
use crate::spec::NoiseModels;

/// The random stream of one trial after its initial states and attacked set, with the
/// current step's draws.
#[derive(Debug, Clone)]
pub(crate) struct TrialNoise {
    rng: ChaCha8Rng,
    models: NoiseModels,
    injection: Option<Noise>,
    attackers: Vec<usize>,
    dim: usize,
    process: Vec<f64>,
    broadcast: Vec<f64>,
    injected: Vec<f64>,
}

impl TrialNoise {
    /// The noise of a trial of `n` agents in dimension `dim`, drawn from `rng`.
    pub(crate) fn new(
        models: NoiseModels,
        attack: &Attack,
        n: usize,
        dim: usize,
        rng: ChaCha8Rng,
    ) -> Self {
        let injection = match attack.kind() {
            Some(AttackKind::Noise { scale }) => Some(Noise::Gaussian { scale: *scale }),
            _ => None,
        };
        let attackers = attack.agents().to_vec();
        let size = |on: bool, len: usize| if on { vec![0.0; len] } else { Vec::new() };
        Self {
            rng,
            process: size(models.process.is_active(), n * dim),
            broadcast: size(models.broadcast.is_active(), n * dim),
            injected: size(injection.is_some(), attackers.len() * dim),
            models,
            injection,
            attackers,
            dim,
        }
    }

    /// Draws the next step's values; call once per simulated step, in order.
    #[inline]
    pub(crate) fn draw_step(&mut self) {
        if self.models.process.is_active() {
            self.models.process.fill(&mut self.rng, &mut self.process);
        }
        if self.models.broadcast.is_active() {
            self.models
                .broadcast
                .fill(&mut self.rng, &mut self.broadcast);
        }
        if let Some(n) = self.injection {
            n.fill(&mut self.rng, &mut self.injected);
        }
    }

    /// This step's process noise `w[k]` of all agents (`None` when off).
    pub(crate) fn process(&self) -> Option<&[f64]> {
        (!self.process.is_empty()).then_some(&self.process[..])
    }

    /// This step's broadcast noise `v[k]` of all agents (`None` when off).
    pub(crate) fn broadcast(&self) -> Option<&[f64]> {
        (!self.broadcast.is_empty()).then_some(&self.broadcast[..])
    }

    /// This step's injected attack noise of attacked agent `a` (empty when not a `noise`
    /// attack or `a` is not attacked).
    pub(crate) fn injected(&self, a: usize) -> &[f64] {
        match self.attackers.iter().position(|&x| x == a) {
            Some(r) if !self.injected.is_empty() => {
                &self.injected[r * self.dim..(r + 1) * self.dim]
            }
            _ => &[],
        }
    }
}
