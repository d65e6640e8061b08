//! Attacks on broadcasts: which agents are spoofed, when, and what receivers get.
//!
//! Kinds (`attack.kind`): `bias` (`y = x + b`, the paper's `b = [3, 3]`), `ramp` (stealthy:
//! `y = x + (k − start + 1)·b`, growing by `b` per step), `noise` (`y = x + n`, `n ~ N(0,
//! scale²)` per coordinate), `replay` (the agent's own honest broadcasts of an earlier window,
//! looped), `frozen` (the honest broadcast of the step before onset, held) and `two_faced`
//! (`x + b` to even-numbered receivers, `x − b` to odd-numbered ones).
//!
//! The attacked set is a fixed list or drawn per trial from the trial's random stream
//! ([`Attack::for_trial`]): `F`-total (`F` agents uniformly at random) or `F`-local (agents
//! added in random order while every agent keeps at most `F` attacked neighbours, or
//! in-neighbours on a digraph).

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use sosh_graph::{Digraph, Graph};

use sosh_detect::StealthyAttack;

use crate::spec::{AttackKindSpec, AttackSpec, ConfigError, RandomModelSpec};

/// What a spoofed broadcast carries instead of the true state.
#[derive(Debug, Clone, PartialEq)]
pub enum AttackKind {
    /// `y_a = x_a + b` (the paper's `b = [3, 3]`).
    Bias {
        /// The bias `b`.
        vector: Vec<f64>,
    },
    /// `y_a[k] = x_a[k] + (k − start + 1)·b`: grows by `b` per step.
    Ramp {
        /// Increment per step `b`.
        vector: Vec<f64>,
    },
    /// `y_a = x_a + n`, `n` Gaussian with standard deviation `scale` per coordinate, drawn
    /// from the trial stream.
    Noise {
        /// Standard deviation.
        scale: f64,
    },
    /// `y_a[k]` = the honest broadcast of step `from + (k − start) mod (to − from + 1)`.
    Replay {
        /// First replayed step.
        from: usize,
        /// Last replayed step (inclusive, before `start`).
        to: usize,
    },
    /// `y_a[k]` = the honest broadcast of step `max(start, 1) − 1`.
    Frozen,
    /// `x_a + b` to receivers with an even index, `x_a − b` to odd ones.
    TwoFaced {
        /// The bias `b`.
        vector: Vec<f64>,
    },
    /// `x̂_j + ρδ_ij·u` to receiver `i`: the receiver's nominal prediction (as the attacker
    /// reconstructs it from what it hears) pushed along `u` to a fraction `ρ` of the
    /// threshold. The runner computes it (it needs the receivers' last values and
    /// thresholds), through the per-agent rules.
    Stealthy {
        /// `ρ` and the unit drift direction `u`.
        attack: StealthyAttack,
        /// The κ̂ of an attacker who knows only `r̄`, `σ`; `None`: it knows each `δ`.
        assumed_kappa: Option<f64>,
    },
    /// `x_a + c[k]` for every attacked agent, `c` interpolated linearly between waypoints
    /// `(steps after start, offset)` and held after the last.
    Coordinated {
        /// Waypoints, steps strictly increasing from 0.
        path: Vec<(f64, Vec<f64>)>,
    },
    /// Denial of service: nothing arrives from the attacked agents (at `receivers`, or at
    /// every receiver) while active; the runner applies the network's missing-message rule.
    Dos {
        /// Receivers whose links are silenced, ascending; `None`: all.
        receivers: Option<Vec<usize>>,
    },
}

impl AttackKind {
    /// Name as used in configs: `bias`, `ramp`, `noise`, `replay`, `frozen`, `two_faced`.
    pub fn as_str(&self) -> &'static str {
        match self {
            AttackKind::Bias { .. } => "bias",
            AttackKind::Ramp { .. } => "ramp",
            AttackKind::Noise { .. } => "noise",
            AttackKind::Replay { .. } => "replay",
            AttackKind::Frozen => "frozen",
            AttackKind::TwoFaced { .. } => "two_faced",
            AttackKind::Stealthy { .. } => "stealthy",
            AttackKind::Coordinated { .. } => "coordinated",
            AttackKind::Dos { .. } => "dos",
        }
    }
}

/// How the attacked set is drawn per trial.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RandomAttackers {
    /// `count` agents uniformly at random.
    Total(usize),
    /// A maximal random set in which no agent has more than `count` attacked neighbours.
    Local(usize),
}

/// A validated attack: attacked set, active window and kind.
#[derive(Debug, Clone, PartialEq)]
pub struct Attack {
    agents: Vec<usize>,
    is_attacked: Vec<bool>,
    kind: Option<AttackKind>,
    start: usize,
    end: Option<usize>,
    random: Option<RandomAttackers>,
}

/// The honest broadcasts of attacked agents that `replay` and `frozen` read back: only the
/// steps they replay, so memory does not grow with the horizon.
#[derive(Debug, Clone, PartialEq)]
pub struct AttackMemory {
    /// First kept step.
    first: usize,
    /// Number of kept steps.
    len: usize,
    dim: usize,
    /// Attacked agents (ascending), the memory's rows.
    agents: Vec<usize>,
    /// `len × agents × dim`, step-major.
    values: Vec<f64>,
    /// Steps `first..first + recorded` hold values.
    recorded: usize,
}

impl AttackMemory {
    /// The memory `attack` needs in dimension `dim` (empty for kinds without one).
    pub fn new(attack: &Attack, dim: usize) -> Self {
        let (first, len) = match attack.kind {
            Some(AttackKind::Replay { from, to }) if to >= from => (from, to - from + 1),
            Some(AttackKind::Frozen) => (attack.start.max(1) - 1, 1),
            _ => (0, 0),
        };
        let agents = if len == 0 {
            Vec::new()
        } else {
            attack.agents.clone()
        };
        Self {
            first,
            len,
            dim,
            values: vec![0.0; len * agents.len() * dim],
            agents,
            recorded: 0,
        }
    }

    /// Whether step `k`'s honest broadcasts must be passed to [`AttackMemory::record`].
    pub fn wants(&self, k: usize) -> bool {
        self.len > 0 && k >= self.first && k < self.first + self.len
    }

    /// Keeps step `k`'s honest broadcasts of the attacked agents; `honest(a)` gives agent
    /// `a`'s. Steps must be recorded in order.
    pub fn record<'h>(&mut self, k: usize, honest: impl Fn(usize) -> &'h [f64]) {
        if !self.wants(k) {
            return;
        }
        let row = k - self.first;
        let width = self.agents.len() * self.dim;
        for (r, &a) in self.agents.iter().enumerate() {
            let at = row * width + r * self.dim;
            self.values[at..at + self.dim].copy_from_slice(honest(a));
        }
        self.recorded = row + 1;
    }

    /// Agent `a`'s honest broadcast of step `step`, if kept.
    fn get(&self, step: usize, a: usize) -> Option<&[f64]> {
        let row = step.checked_sub(self.first)?;
        if row >= self.recorded {
            return None;
        }
        let r = self.agents.binary_search(&a).ok()?;
        let at = row * self.agents.len() * self.dim + r * self.dim;
        Some(&self.values[at..at + self.dim])
    }
}

impl Attack {
    /// No attack on `n` agents.
    pub fn none(n: usize) -> Self {
        Self {
            agents: Vec::new(),
            is_attacked: vec![false; n],
            kind: None,
            start: 0,
            end: None,
            random: None,
        }
    }

    /// Bias attack on `agents` from step `start` on.
    ///
    /// # Panics
    /// If an agent index is `>= n`.
    pub fn bias(n: usize, agents: &[usize], vector: Vec<f64>, start: usize) -> Self {
        Self::new(n, agents, AttackKind::Bias { vector }, start, None)
    }

    /// Any kind on a fixed set of agents.
    ///
    /// # Panics
    /// If an agent index is `>= n`.
    pub fn new(
        n: usize,
        agents: &[usize],
        kind: AttackKind,
        start: usize,
        end: Option<usize>,
    ) -> Self {
        let mut agents = agents.to_vec();
        agents.sort_unstable();
        agents.dedup();
        let mut is_attacked = vec![false; n];
        for &a in &agents {
            is_attacked[a] = true;
        }
        Self {
            agents,
            is_attacked,
            kind: Some(kind),
            start,
            end,
            random: None,
        }
    }

    /// Validates an [`AttackSpec`] for `n` agents in dimension `dim`.
    pub fn from_spec(spec: &AttackSpec, n: usize, dim: usize) -> Result<Self, ConfigError> {
        if let Some(&a) = spec.agents.iter().find(|&&a| a >= n) {
            return Err(ConfigError::new(
                "attack.agents",
                format!(
                    "agent {a} out of range for {n} agents (allowed 0..={})",
                    n - 1
                ),
            ));
        }
        if let Some(end) = spec.end
            && end < spec.start
        {
            return Err(ConfigError::new(
                "attack.end",
                format!("must be >= attack.start = {}, got {end}", spec.start),
            ));
        }
        let random = random_attackers(spec, n)?;
        let kind = attack_kind(spec, n, dim)?;
        let mut attack = Self::new(n, &spec.agents, kind, spec.start, spec.end);
        attack.random = random;
        Ok(attack)
    }

    /// Attacked agents, ascending (empty for a random set before [`Attack::for_trial`]).
    pub fn agents(&self) -> &[usize] {
        &self.agents
    }

    /// The attack kind (`None` when attack-free).
    pub fn kind(&self) -> Option<&AttackKind> {
        self.kind.as_ref()
    }

    /// First attacked step.
    pub fn start(&self) -> usize {
        self.start
    }

    /// Last attacked step, if bounded.
    pub fn end(&self) -> Option<usize> {
        self.end
    }

    /// How the set is drawn per trial, if random.
    pub fn random(&self) -> Option<RandomAttackers> {
        self.random
    }

    /// The attack of one trial: a random set is drawn from `rng` (nothing is drawn for a fixed
    /// set, so fixed-set configs consume no random numbers here). On a digraph (`digraph`,
    /// whose underlying undirected graph is `graph`) an `F`-local set bounds every agent's
    /// attacked *in*-neighbours, the senders it receives from.
    pub fn for_trial(
        &self,
        graph: &Graph,
        digraph: Option<&Digraph>,
        rng: &mut ChaCha8Rng,
    ) -> Attack {
        let Some(random) = self.random else {
            return self.clone();
        };
        let n = graph.n_nodes();
        // Fisher–Yates with a fixed number of draws (n − 1).
        let mut order: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            let j = rng.random_range(0..=i);
            order.swap(i, j);
        }
        let agents: Vec<usize> = match random {
            RandomAttackers::Total(f) => order[..f].to_vec(),
            RandomAttackers::Local(f) => {
                let mut count = vec![0usize; n];
                let mut chosen = Vec::new();
                // Who receives from `a`: its neighbours, or its out-neighbours on a digraph.
                let receivers = |a: usize| -> Vec<usize> {
                    match digraph {
                        Some(d) => d.out_neighbors(a).iter().map(|&v| v as usize).collect(),
                        None => graph.neighbors(a).to_vec(),
                    }
                };
                for &a in &order {
                    let hears = receivers(a);
                    if hears.iter().all(|&v| count[v] < f) {
                        chosen.push(a);
                        for v in hears {
                            count[v] += 1;
                        }
                    }
                }
                chosen
            }
        };
        let kind = self.kind.clone().expect("random sets only for attacks");
        Attack::new(n, &agents, kind, self.start, self.end)
    }

    /// Whether what a receiver gets depends on who it is (`two_faced`: on its parity).
    pub fn depends_on_receiver(&self) -> bool {
        matches!(
            self.kind,
            Some(AttackKind::TwoFaced { .. } | AttackKind::Stealthy { .. })
        )
    }

    /// Whether nothing arrives from `sender` at `receiver` at step `k` (denial of service).
    pub fn drops(&self, sender: usize, receiver: usize, k: usize) -> bool {
        match &self.kind {
            Some(AttackKind::Dos { receivers }) => {
                self.is_active(sender, k)
                    && receivers
                        .as_ref()
                        .is_none_or(|r| r.binary_search(&receiver).is_ok())
            }
            _ => false,
        }
    }

    /// Whether the attack silences links (denial of service).
    pub fn is_dos(&self) -> bool {
        matches!(self.kind, Some(AttackKind::Dos { .. }))
    }

    /// The stealthy attack's parameters, when it is one.
    pub fn stealthy(&self) -> Option<(&StealthyAttack, Option<f64>)> {
        match &self.kind {
            Some(AttackKind::Stealthy {
                attack,
                assumed_kappa,
            }) => Some((attack, *assumed_kappa)),
            _ => None,
        }
    }

    /// Whether agent `a`'s broadcast is spoofed at step `k`.
    pub fn is_active(&self, a: usize, k: usize) -> bool {
        self.is_attacked[a] && k >= self.start && self.end.is_none_or(|e| k <= e)
    }

    /// Writes what `receiver` gets from `sender` at step `k` into `out`, given the honest
    /// broadcast `honest`. Kinds that need the broadcast history or random draws (`replay`,
    /// `frozen`, `noise`) pass the honest value through here; use [`Attack::received_in`].
    pub fn received(
        &self,
        sender: usize,
        receiver: usize,
        k: usize,
        honest: &[f64],
        out: &mut [f64],
    ) {
        let memory = AttackMemory::new(&Attack::none(0), honest.len());
        self.received_in(sender, receiver, k, honest, &memory, &[], out);
    }

    /// As [`Attack::received`], with the kept honest broadcasts and this step's injected
    /// noise of `sender` (`noise` kind, `dim` values) available.
    #[allow(clippy::too_many_arguments)]
    pub fn received_in(
        &self,
        sender: usize,
        receiver: usize,
        k: usize,
        honest: &[f64],
        memory: &AttackMemory,
        injected: &[f64],
        out: &mut [f64],
    ) {
        out.copy_from_slice(honest);
        if !self.is_active(sender, k) {
            return;
        }
        let past = |step: usize, out: &mut [f64]| {
            if let Some(v) = memory.get(step, sender) {
                out.copy_from_slice(v);
            }
        };
        match &self.kind {
            Some(AttackKind::Bias { vector }) => {
                for (o, b) in out.iter_mut().zip(vector) {
                    *o += b;
                }
            }
            Some(AttackKind::Ramp { vector }) => {
                let t = (k - self.start + 1) as f64;
                for (o, b) in out.iter_mut().zip(vector) {
                    *o += t * b;
                }
            }
            Some(AttackKind::TwoFaced { vector }) => {
                let sign = if receiver.is_multiple_of(2) {
                    1.0
                } else {
                    -1.0
                };
                for (o, b) in out.iter_mut().zip(vector) {
                    *o += sign * b;
                }
            }
            Some(AttackKind::Noise { .. }) => {
                for (o, n) in out.iter_mut().zip(injected) {
                    *o += n;
                }
            }
            Some(AttackKind::Replay { from, to }) => {
                past(from + (k - self.start) % (to - from + 1), out);
            }
            Some(AttackKind::Frozen) => past(self.start.max(1) - 1, out),
            Some(AttackKind::Coordinated { path }) => {
                let t = (k - self.start) as f64;
                let at = path.partition_point(|(s, _)| *s <= t);
                let (t0, c0) = &path[at - 1];
                match path.get(at) {
                    None => {
                        for (o, c) in out.iter_mut().zip(c0) {
                            *o += c;
                        }
                    }
                    Some((t1, c1)) => {
                        let w = (t - t0) / (t1 - t0);
                        for ((o, a), b) in out.iter_mut().zip(c0).zip(c1) {
                            *o += a + w * (b - a);
                        }
                    }
                }
            }
            // Computed by the runner from the receivers' predictions; or silenced links.
            Some(AttackKind::Stealthy { .. } | AttackKind::Dos { .. }) | None => {}
        }
    }
}

mod checks;
use checks::{attack_kind, random_attackers};

#[cfg(test)]
mod tests;
