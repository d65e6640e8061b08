//! Flagging (eq. residual_detect): which neighbours agent `i` declares attacked.
//!
//! The paper's eq. residual_detect tests the *agent* residual `r_i = Σ_j r_ij` against `δ_i`
//! and then flags "node `j`", which the sum alone cannot name. Two resolutions:
//!
//! - [`FlagRule::Link`] (the project's default): test every link, `r_ij > δ_ij` flags `j`.
//!   It localises the attacker and has its own calibrated threshold per link.
//! - [`FlagRule::Agent`]: the paper's test `r_i > δ_i`; when it fires, flag the single
//!   neighbour whose residual stands out most, `argmax_j (r_ij − r̄_ij)/σ_ij`. The sum runs
//!   over the neighbours still trusted while `δ_i` was calibrated on all of them, so the test
//!   becomes more conservative after each disconnection.

use crate::error::DetectError;
use crate::threshold::Thresholds;

/// How a residual alarm names a neighbour.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FlagRule {
    /// Per link: `r_ij > δ_ij` flags `j`.
    #[default]
    Link,
    /// Per agent: `r_i > δ_i` flags the most standardized-outlying link.
    Agent,
}

impl FlagRule {
    /// Name used in configs: `link` or `agent`.
    pub fn as_str(self) -> &'static str {
        match self {
            FlagRule::Link => "link",
            FlagRule::Agent => "agent",
        }
    }
}

/// Agent `i`'s thresholds, one per neighbour slot, and its flagging rule.
#[derive(Debug, Clone, PartialEq)]
pub struct Detector {
    rule: FlagRule,
    delta: Vec<f64>,
    mean: Vec<f64>,
    std: Vec<f64>,
    agent_delta: f64,
}

impl Detector {
    /// Detector of agent `agent` with neighbours `neighbors`, `δ = max(r̄ + κσ, floor)`.
    pub fn new(
        thresholds: &Thresholds,
        agent: usize,
        neighbors: &[usize],
        kappa: f64,
        floor: f64,
        rule: FlagRule,
    ) -> Result<Self, DetectError> {
        let mut d = Self {
            rule,
            delta: Vec::with_capacity(neighbors.len()),
            mean: Vec::with_capacity(neighbors.len()),
            std: Vec::with_capacity(neighbors.len()),
            agent_delta: 0.0,
        };
        for &j in neighbors {
            let s = thresholds
                .link(agent, j)
                .ok_or(DetectError::MissingLink { agent, neighbor: j })?;
            d.delta.push(s.threshold(kappa, floor));
            d.mean.push(s.mean);
            d.std.push(s.std);
        }
        d.agent_delta = thresholds
            .agents
            .get(agent)
            .ok_or(DetectError::MissingAgent { agent })?
            .threshold(kappa, floor);
        Ok(d)
    }

    /// A detector that never fires (pure monitoring, e.g. during calibration).
    pub fn never(degree: usize) -> Self {
        Self {
            rule: FlagRule::Link,
            delta: vec![f64::INFINITY; degree],
            mean: vec![0.0; degree],
            std: vec![0.0; degree],
            agent_delta: f64::INFINITY,
        }
    }

    /// Threshold `δ_ij` of neighbour slot `s`.
    pub fn link_threshold(&self, s: usize) -> f64 {
        self.delta[s]
    }

    /// Threshold `δ_i` of the agent residual.
    pub fn agent_threshold(&self) -> f64 {
        self.agent_delta
    }

    /// Sets `alarm[s]` for the slots that raise an alarm, given the residuals of the links
    /// under test (`None` = not tested: warm-up or already disconnected).
    pub fn alarms(&self, residuals: &[Option<f64>], alarm: &mut [bool]) {
        alarm.iter_mut().for_each(|a| *a = false);
        match self.rule {
            FlagRule::Link => {
                for (s, r) in residuals.iter().enumerate() {
                    alarm[s] = r.is_some_and(|r| r > self.delta[s]);
                }
            }
            FlagRule::Agent => {
                let sum: f64 = residuals.iter().flatten().sum();
                if sum > self.agent_delta {
                    let z = |s: usize, r: f64| {
                        let e = r - self.mean[s];
                        if self.std[s] > 0.0 {
                            e / self.std[s]
                        } else {
                            e * 1e12
                        }
                    };
                    let best = residuals
                        .iter()
                        .enumerate()
                        .filter_map(|(s, r)| r.map(|r| (s, z(s, r))))
                        .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)));
                    if let Some((s, _)) = best {
                        alarm[s] = true;
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::threshold::{LinkStats, Stats};

    fn thresholds() -> Thresholds {
        let st = |mean, std| Stats {
            count: 10,
            mean,
            std,
        };
        Thresholds {
            predictor: "nominal".into(),
            warm_up: 1,
            links: vec![
                LinkStats {
                    agent: 0,
                    neighbor: 1,
                    stats: st(1.0, 0.1),
                },
                LinkStats {
                    agent: 0,
                    neighbor: 2,
                    stats: st(2.0, 1.0),
                },
            ],
            agents: vec![st(3.0, 0.5), st(0.0, 0.0), st(0.0, 0.0)],
        }
    }

    #[test]
    fn link_rule_tests_each_link_against_its_own_threshold() {
        let d = Detector::new(&thresholds(), 0, &[1, 2], 3.0, 0.0, FlagRule::Link).unwrap();
        assert!((d.link_threshold(0) - 1.3).abs() < 1e-15 && d.link_threshold(1) == 5.0);
        let mut a = [false; 2];
        d.alarms(&[Some(1.31), Some(4.9)], &mut a);
        assert_eq!(a, [true, false]);
        d.alarms(&[None, Some(5.1)], &mut a);
        assert_eq!(a, [false, true]);
    }

    #[test]
    fn agent_rule_flags_the_most_outlying_link_when_the_sum_exceeds() {
        let d = Detector::new(&thresholds(), 0, &[1, 2], 3.0, 0.0, FlagRule::Agent).unwrap();
        assert_eq!(d.agent_threshold(), 4.5);
        let mut a = [false; 2];
        d.alarms(&[Some(1.2), Some(3.0)], &mut a); // sum 4.2 ≤ 4.5
        assert_eq!(a, [false, false]);
        d.alarms(&[Some(1.5), Some(3.5)], &mut a); // z = 5 vs 1.5
        assert_eq!(a, [true, false]);
        assert!(Detector::new(&thresholds(), 0, &[3], 3.0, 0.0, FlagRule::Link).is_err());
    }
}
