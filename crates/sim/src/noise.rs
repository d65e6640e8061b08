//! Per-trial random draws (process noise, broadcast noise, injected attack noise), taken from
//! the trial's stream in a fixed order that does not depend on the method.
//!
//! Draw order of a trial: the initial states ([`crate::runner::initial_states`]), the attacked
//! set if it is random ([`crate::Attack::for_trial`]), then for every step `k = 0..steps`:
//! process noise of all agents (`n·dim` values, agent-major), broadcast noise of all agents,
//! and for a `noise` attack one `dim`-vector per attacked agent. A term that is off draws
//! nothing, so a noise-free config with a fixed attacked set draws exactly what it did before
//! noise existed.

use rand_chacha::ChaCha8Rng;
use sosh_detect::Noise;

use crate::attack::{Attack, AttackKind};
use crate::config::NoiseModels;

/// All random numbers one trial needs after its initial states.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TrialDraws {
    block: usize,
    process: Vec<f64>,
    broadcast: Vec<f64>,
    injected: Vec<f64>,
    attackers: Vec<usize>,
    dim: usize,
}

impl TrialDraws {
    /// Draws everything for `steps` steps of `n` agents in dimension `dim`.
    pub fn draw(
        noise: &NoiseModels,
        attack: &Attack,
        n: usize,
        dim: usize,
        steps: usize,
        rng: &mut ChaCha8Rng,
    ) -> Self {
        let block = n * dim;
        let injection = match attack.kind() {
            Some(AttackKind::Noise { scale }) => Some(Noise::Gaussian { scale: *scale }),
            _ => None,
        };
        let mut d = Self {
            block,
            attackers: attack.agents().to_vec(),
            dim,
            ..Self::default()
        };
        let per_step_inj = d.attackers.len() * dim;
        let mut buf = vec![0.0; block];
        let mut inj = vec![0.0; per_step_inj];
        for _ in 0..steps {
            if noise.process.is_active() {
                noise.process.fill(rng, &mut buf);
                d.process.extend_from_slice(&buf);
            }
            if noise.broadcast.is_active() {
                noise.broadcast.fill(rng, &mut buf);
                d.broadcast.extend_from_slice(&buf);
            }
            if let Some(n) = injection {
                n.fill(rng, &mut inj);
                d.injected.extend_from_slice(&inj);
            }
        }
        d
    }

    /// Process noise `w[k]` of all agents (`None` when off).
    pub fn process(&self, k: usize) -> Option<&[f64]> {
        self.process.get(k * self.block..(k + 1) * self.block)
    }

    /// Broadcast noise `v[k]` of all agents (`None` when off).
    pub fn broadcast(&self, k: usize) -> Option<&[f64]> {
        self.broadcast.get(k * self.block..(k + 1) * self.block)
    }

    /// Injected attack noise of attacked agent `a` at step `k` (empty when not a `noise`
    /// attack or `a` is not attacked).
    pub fn injected(&self, k: usize, a: usize) -> &[f64] {
        let Some(r) = self.attackers.iter().position(|&x| x == a) else {
            return &[];
        };
        let per = self.attackers.len() * self.dim;
        let at = k * per + r * self.dim;
        self.injected.get(at..at + self.dim).unwrap_or(&[])
    }
}
