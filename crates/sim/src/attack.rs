//! Attacks on broadcasts: which agents are spoofed, when, and what receivers get.

use crate::config::{AttackSpec, ConfigError};

/// What a spoofed broadcast carries instead of the true state.
#[derive(Debug, Clone, PartialEq)]
pub enum AttackKind {
    /// `y_a = x_a + b` (the paper's `b = [3, 3]`).
    Bias {
        /// The bias `b`.
        vector: Vec<f64>,
    },
}

/// A validated attack: attacked set, active window and kind.
#[derive(Debug, Clone, PartialEq)]
pub struct Attack {
    agents: Vec<usize>,
    is_attacked: Vec<bool>,
    kind: Option<AttackKind>,
    start: usize,
    end: Option<usize>,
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
        }
    }

    /// Bias attack on `agents` from step `start` on.
    ///
    /// # Panics
    /// If an agent index is `>= n`.
    pub fn bias(n: usize, agents: &[usize], vector: Vec<f64>, start: usize) -> Self {
        let mut is_attacked = vec![false; n];
        for &a in agents {
            is_attacked[a] = true;
        }
        Self {
            agents: agents.to_vec(),
            is_attacked,
            kind: Some(AttackKind::Bias { vector }),
            start,
            end: None,
        }
    }

    /// Validates an [`AttackSpec`] for `n` agents in dimension `dim`.
    pub fn from_spec(spec: &AttackSpec, n: usize, dim: usize) -> Result<Self, ConfigError> {
        let mut agents = spec.agents.clone();
        agents.sort_unstable();
        agents.dedup();
        if let Some(&a) = agents.iter().find(|&&a| a >= n) {
            return Err(ConfigError::new(
                "attack.agents",
                format!(
                    "agent {a} out of range for {n} agents (allowed 0..={})",
                    n - 1
                ),
            ));
        }
        if let Some(end) = spec.end {
            if end < spec.start {
                return Err(ConfigError::new(
                    "attack.end",
                    format!("must be >= attack.start = {}, got {end}", spec.start),
                ));
            }
        }
        let kind = match spec.kind.as_str() {
            "bias" => {
                let vector = spec.vector.clone().ok_or_else(|| {
                    ConfigError::new("attack.vector", "required for kind \"bias\"")
                })?;
                if vector.len() != dim || vector.iter().any(|v| !v.is_finite()) {
                    return Err(ConfigError::new(
                        "attack.vector",
                        format!("needs {dim} finite entries, got {vector:?}"),
                    ));
                }
                AttackKind::Bias { vector }
            }
            other => {
                return Err(ConfigError::new(
                    "attack.kind",
                    format!("unknown value \"{other}\", expected one of bias"),
                ));
            }
        };
        let mut is_attacked = vec![false; n];
        for &a in &agents {
            is_attacked[a] = true;
        }
        Ok(Self {
            agents,
            is_attacked,
            kind: Some(kind),
            start: spec.start,
            end: spec.end,
        })
    }

    /// Attacked agents, ascending.
    pub fn agents(&self) -> &[usize] {
        &self.agents
    }

    /// The attack kind (`None` when attack-free).
    pub fn kind(&self) -> Option<&AttackKind> {
        self.kind.as_ref()
    }

    /// Whether agent `a`'s broadcast is spoofed at step `k`.
    pub fn is_active(&self, a: usize, k: usize) -> bool {
        self.is_attacked[a] && k >= self.start && self.end.is_none_or(|e| k <= e)
    }

    /// Writes what `receiver` gets from `sender` at step `k` into `out`, given the honest
    /// broadcast `honest`.
    pub fn received(
        &self,
        sender: usize,
        _receiver: usize,
        k: usize,
        honest: &[f64],
        out: &mut [f64],
    ) {
        out.copy_from_slice(honest);
        if !self.is_active(sender, k) {
            return;
        }
        match &self.kind {
            Some(AttackKind::Bias { vector }) => {
                for (o, b) in out.iter_mut().zip(vector) {
                    *o += b;
                }
            }
            None => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bias_is_added_inside_the_window_only() {
        let spec = AttackSpec {
            agents: vec![1],
            kind: "bias".into(),
            vector: Some(vec![3.0, -1.0]),
            start: 2,
            end: Some(4),
        };
        let a = Attack::from_spec(&spec, 3, 2).unwrap();
        let mut out = [0.0; 2];
        a.received(1, 0, 1, &[1.0, 1.0], &mut out);
        assert_eq!(out, [1.0, 1.0]);
        a.received(1, 0, 2, &[1.0, 1.0], &mut out);
        assert_eq!(out, [4.0, 0.0]);
        a.received(1, 0, 5, &[1.0, 1.0], &mut out);
        assert_eq!(out, [1.0, 1.0]);
        a.received(0, 1, 3, &[1.0, 1.0], &mut out);
        assert_eq!(out, [1.0, 1.0]);
    }
}
