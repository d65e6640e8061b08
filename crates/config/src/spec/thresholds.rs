//! The thresholds file as written in TOML (`cargo xtask calibrate` writes it, `[detection]
//! thresholds = "<path>"` reads it): provenance, then the residual statistics per directed
//! link and per agent.

use serde::{Deserialize, Serialize};
use sosh_detect::{Calibration, FalseAlarmRates, LinkStats, Stats, Thresholds};

use super::ConfigError;

/// The thresholds file (TOML): provenance, then one `[[link]]` per directed link and one
/// `[[agent]]` per agent, each with `count`, `mean`, `std` and the resulting `delta`.
///
/// `delta` is written for reading only; an experiment recomputes `δ = max(mean + κ·std,
/// floor)` with its own `κ`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(title = "sosh thresholds file")]
pub struct ThresholdsFile {
    /// Experiment name of the calibrated config.
    pub experiment: String,
    /// Predictor the residuals were computed with (`nominal`, `taylor1`, `taylor2`); it must
    /// be the `detection.predictor` of a config that reads the file.
    pub predictor: String,
    /// First step whose residuals were used.
    #[schemars(extend("x-unit" = "step"))]
    pub warm_up: usize,
    /// Attack-free calibration trials.
    #[schemars(extend("x-unit" = "trials"))]
    pub trials: usize,
    /// κ the `delta` columns were computed with.
    #[schemars(range(min = 0), extend("x-symbol" = "κ"))]
    pub kappa: f64,
    /// Threshold floor the `delta` columns were computed with.
    #[schemars(range(min = 0), extend("x-unit" = "state units"))]
    pub floor: f64,
    /// In-sample false-alarm rates at `kappa` (an experiment at the same κ and floor reports
    /// them).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub in_sample: Option<FalseAlarmRatesSpec>,
    /// Per directed link: agent `agent` watching neighbour `neighbor` (every link of the
    /// graph of a config that reads the file).
    pub link: Vec<LinkRow>,
    /// Per agent (`r_i = Σ_j r_ij`), one row for each agent `0..n`.
    pub agent: Vec<AgentRow>,
}

/// `[in_sample]`: in-sample false-alarm rates as written in the file.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FalseAlarmRatesSpec {
    /// Fraction of link-steps over threshold.
    #[schemars(range(min = 0, max = 1))]
    pub per_link_step: f64,
    /// Fraction of agent-steps with some link over threshold.
    #[schemars(range(min = 0, max = 1))]
    pub per_agent_step: f64,
    /// Fraction of agent-steps with `r_i > δ_i`.
    #[schemars(range(min = 0, max = 1))]
    pub agent_sum_per_agent_step: f64,
    /// Link-steps in the sample.
    pub link_steps: u64,
    /// Agent-steps in the sample.
    pub agent_steps: u64,
}

impl FalseAlarmRatesSpec {
    /// The rates as sosh-detect holds them.
    pub fn into_rates(self) -> FalseAlarmRates {
        FalseAlarmRates {
            per_link_step: self.per_link_step,
            per_agent_step: self.per_agent_step,
            agent_sum_per_agent_step: self.agent_sum_per_agent_step,
            link_steps: self.link_steps,
            agent_steps: self.agent_steps,
        }
    }
}

/// `[[link]]`: the residual statistics of one directed link.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct LinkRow {
    /// Watching agent `i`.
    pub agent: usize,
    /// Watched neighbour `j`.
    pub neighbor: usize,
    /// Samples.
    pub count: u64,
    /// Mean residual under nominal conditions.
    #[schemars(range(min = 0), extend("x-symbol" = "r̄_ij", "x-unit" = "state units"))]
    pub mean: f64,
    /// Standard deviation of the residual.
    #[schemars(range(min = 0), extend("x-symbol" = "σ_ij", "x-unit" = "state units"))]
    pub std: f64,
    /// Threshold at the file's κ (for reading only).
    #[schemars(range(min = 0), extend("x-symbol" = "δ_ij", "x-unit" = "state units"))]
    pub delta: f64,
}

/// `[[agent]]`: the statistics of one agent's summed residual `r_i = Σ_j r_ij`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct AgentRow {
    /// Agent `i`, below the number of rows, each once.
    pub agent: usize,
    /// Samples.
    pub count: u64,
    /// Mean summed residual under nominal conditions.
    #[schemars(range(min = 0), extend("x-symbol" = "r̄_i", "x-unit" = "state units"))]
    pub mean: f64,
    /// Standard deviation of the summed residual.
    #[schemars(range(min = 0), extend("x-symbol" = "σ_i", "x-unit" = "state units"))]
    pub std: f64,
    /// Threshold at the file's κ (for reading only).
    #[schemars(range(min = 0), extend("x-symbol" = "δ_i", "x-unit" = "state units"))]
    pub delta: f64,
}

impl ThresholdsFile {
    /// The file contents for a calibration of `experiment` at `kappa`.
    pub fn new(experiment: &str, cal: &Calibration, trials: usize, kappa: f64, floor: f64) -> Self {
        let th = &cal.thresholds;
        let r = cal.false_alarm_rates(kappa, floor);
        Self {
            experiment: experiment.to_string(),
            predictor: th.predictor.clone(),
            warm_up: th.warm_up,
            trials,
            kappa,
            floor,
            in_sample: Some(FalseAlarmRatesSpec {
                per_link_step: r.per_link_step,
                per_agent_step: r.per_agent_step,
                agent_sum_per_agent_step: r.agent_sum_per_agent_step,
                link_steps: r.link_steps,
                agent_steps: r.agent_steps,
            }),
            link: th
                .links
                .iter()
                .map(|l| LinkRow {
                    agent: l.agent,
                    neighbor: l.neighbor,
                    count: l.stats.count,
                    mean: l.stats.mean,
                    std: l.stats.std,
                    delta: l.stats.threshold(kappa, floor),
                })
                .collect(),
            agent: th
                .agents
                .iter()
                .enumerate()
                .map(|(i, s)| AgentRow {
                    agent: i,
                    count: s.count,
                    mean: s.mean,
                    std: s.std,
                    delta: s.threshold(kappa, floor),
                })
                .collect(),
        }
    }

    /// The smallest and largest link threshold `delta` (`(∞, −∞)` without links).
    pub fn link_delta_range(&self) -> (f64, f64) {
        self.link
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), l| {
                (lo.min(l.delta), hi.max(l.delta))
            })
    }

    /// TOML text with a short header comment.
    pub fn to_toml(&self) -> String {
        let body = toml::to_string(self).expect("thresholds serialize");
        format!(
            "# Residual thresholds δ = max(mean + κ·std, floor) (sosh-paper.tex, Threshold Selection),\n\
             # from attack-free Monte Carlo runs. One [[link]] per directed link (agent watches\n\
             # neighbor), one [[agent]] per agent for r_i = Σ_j r_ij. delta is at the κ below; an\n\
             # experiment recomputes it with its own [detection] kappa.\n{body}"
        )
    }

    /// Checks every value of the file: κ, the floor, means, standard deviations and `delta`
    /// finite and `>= 0` (a residual is a norm), in-sample rates in `[0, 1]`, and one row per
    /// agent `0..n`, each once. The links are checked against the graph when an experiment
    /// uses the file ([`Thresholds::check_graph`]). Errors name `file` and the field.
    pub fn check(&self, file: &str) -> Result<(), ConfigError> {
        let bad = |field: String, what: &str, v: f64| {
            Err(ConfigError::new(
                format!("{file}: {field}"),
                format!("must be {what}, got {v}"),
            ))
        };
        let non_negative = |field: String, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                bad(field, "finite and >= 0", v)
            }
        };
        non_negative("kappa".into(), self.kappa)?;
        non_negative("floor".into(), self.floor)?;
        if let Some(r) = &self.in_sample {
            for (name, v) in [
                ("per_link_step", r.per_link_step),
                ("per_agent_step", r.per_agent_step),
                ("agent_sum_per_agent_step", r.agent_sum_per_agent_step),
            ] {
                if !(0.0..=1.0).contains(&v) {
                    return bad(format!("in_sample.{name}"), "a fraction in [0, 1]", v);
                }
            }
        }
        for (i, l) in self.link.iter().enumerate() {
            non_negative(format!("link[{i}].mean"), l.mean)?;
            non_negative(format!("link[{i}].std"), l.std)?;
            non_negative(format!("link[{i}].delta"), l.delta)?;
        }
        let mut seen = vec![false; self.agent.len()];
        for (i, a) in self.agent.iter().enumerate() {
            non_negative(format!("agent[{i}].mean"), a.mean)?;
            non_negative(format!("agent[{i}].std"), a.std)?;
            non_negative(format!("agent[{i}].delta"), a.delta)?;
            match seen.get_mut(a.agent) {
                Some(s) if !*s => *s = true,
                Some(_) => {
                    return Err(ConfigError::new(
                        format!("{file}: agent[{i}].agent"),
                        format!("agent {} has two rows", a.agent),
                    ));
                }
                None => {
                    return Err(ConfigError::new(
                        format!("{file}: agent[{i}].agent"),
                        format!(
                            "must be < {} (one row per agent 0..n), got {}",
                            self.agent.len(),
                            a.agent
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// The statistics.
    pub fn into_thresholds(self) -> Thresholds {
        let mut links: Vec<LinkStats> = self
            .link
            .iter()
            .map(|l| LinkStats {
                agent: l.agent,
                neighbor: l.neighbor,
                stats: Stats {
                    count: l.count,
                    mean: l.mean,
                    std: l.std,
                },
            })
            .collect();
        links.sort_by_key(|l| (l.agent, l.neighbor));
        let mut agents = self.agent.clone();
        agents.sort_by_key(|a| a.agent);
        Thresholds {
            predictor: self.predictor,
            warm_up: self.warm_up,
            links,
            agents: agents
                .iter()
                .map(|a| Stats {
                    count: a.count,
                    mean: a.mean,
                    std: a.std,
                })
                .collect(),
        }
    }
}
