//! Threshold calibration by attack-free Monte Carlo runs of the experiment's own scenario,
//! and the readable thresholds file (`cargo xtask calibrate` writes it, `[detection]
//! thresholds = "<path>"` reads it).
//!
//! Calibration trial `t` draws from ChaCha stream `2⁶² + t` of the experiment seed, so it
//! never reuses an evaluation trial's numbers. Every agent runs the pipeline's predictor in
//! monitoring mode (no flags, dynamics as without mitigation); residuals from the warm-up on
//! are accumulated per link and per agent ([`sosh_detect::Calibrator`]). In-sample
//! false-alarm rates come from the kept samples of a small calibration; a larger one keeps,
//! in the same memory, only the residuals above a cut per link and agent
//! ([`sosh_detect::Calibrator::tail`]), which give the exact counts of every threshold at or
//! above the cuts, and counts any other threshold on a second, identical run of its trials.

use std::path::Path;
use std::sync::Arc;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sosh_detect::{
    Calibration, Calibrator, Exceedance, FalseAlarmRates, LinkStats, Predictor, Replay, Stats,
    Tally, Thresholds,
};
use sosh_mitigate::{DetectionSetup, Hallucination, SoshPipeline};

use crate::attack::Attack;
use crate::experiment::Experiment;
use crate::runner::simulate_observed;
use crate::spec::{ConfigError, DetectionInfo, DetectionSpec};
use crate::trial::TrialSetup;

/// The random stream of calibration trial `trial`: stream `2⁶² + trial` of `seed`.
pub fn calibration_rng(seed: u64, trial: usize) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream((1u64 << 62) + trial as u64);
    rng
}

/// Residual samples kept in memory for the in-sample false-alarm rates (2²² values, 32 MB);
/// a larger calibration keeps running statistics and, in the same 32 MB, the residuals
/// above a cut (replaying its trials only for a threshold below a cut), so its memory is
/// `O(links)` whatever the horizon and trial count.
const STORE_BUDGET: usize = 1 << 22;

/// The attack-free calibration trials of an experiment, runnable again (the second pass of
/// a streaming calibration sees the same residuals, bit for bit, as the first).
pub(crate) struct CalibrationRun {
    /// The scenario without methods, detection or attack.
    exp: Experiment,
    monitor: SoshPipeline,
    warm_up: usize,
    trials: usize,
}

impl CalibrationRun {
    pub(crate) fn new(
        exp: &Experiment,
        predictor: &Predictor,
        warm_up: usize,
        trials: usize,
    ) -> Self {
        let setup = Arc::new(DetectionSetup::monitor(predictor.clone(), warm_up));
        let monitor = SoshPipeline::new(setup, Hallucination::Nominal, Some("monitor".into()))
            .expect("monitoring setup is valid");
        let exp = Experiment {
            config: exp.config.clone(),
            graph: exp.graph.clone(),
            directed: exp.directed.clone(),
            formation: exp.formation.clone(),
            initial: exp.initial.clone(),
            attack: Attack::none(exp.graph.n_nodes()),
            metrics: exp.metrics,
            methods: Vec::new(),
            noise: exp.noise,
            network: exp.network,
            switching: exp.switching.clone(),
            dynamics: exp.dynamics,
            detection: None,
            warnings: Vec::new(),
            trajectories: None,
        };
        Self {
            exp,
            monitor,
            warm_up,
            trials,
        }
    }

    /// Calibration trial `t`: `row(i, residuals)` for every agent-step from the warm-up on.
    pub(crate) fn trial(&self, t: usize, row: &mut dyn FnMut(usize, &[Option<f64>])) {
        let exp = &self.exp;
        let setup = TrialSetup::draw(exp, &exp.attack, calibration_rng(exp.config.seed, t));
        let mut buf: Vec<Option<f64>> = Vec::new();
        let offsets = exp.graph.csr().0;
        let directed = exp.directed.as_ref();
        simulate_observed(exp, &self.monitor, 0, t, setup, &mut |k, i, links| {
            if k >= self.warm_up {
                buf.clear();
                // A digraph's slot without its arc never has a residual; it is recorded as
                // 0 (never tested: it adds nothing to the agent's sum and raises no alarm)
                // so that the agent's rows are not left out as a lost message's are.
                buf.extend(links.iter().enumerate().map(|(s, l)| match directed {
                    Some(d) if !d.present(offsets[i] + s) => Some(0.0),
                    _ => l.residual,
                }));
                row(i, &buf);
            }
        });
    }
}

impl Replay for CalibrationRun {
    fn replay(&self, exceedance: &Exceedance) -> Tally {
        (0..self.trials)
            .into_par_iter()
            .map(|t| {
                let mut tally = Tally::default();
                self.trial(t, &mut |i, row| exceedance.count(&mut tally, i, row));
                tally
            })
            .reduce(Tally::default, |mut a, b| {
                a.add(&b);
                a
            })
    }
}

/// Runs `trials` attack-free trials of `exp`'s scenario with `predictor` monitoring every
/// link from step `warm_up` on, and returns the residual statistics.
pub fn calibrate(
    exp: &Experiment,
    predictor: &Predictor,
    warm_up: usize,
    trials: usize,
) -> Calibration {
    calibrate_within(exp, predictor, warm_up, trials, STORE_BUDGET)
}

/// [`calibrate`], keeping the samples when there are at most `budget` of them.
fn calibrate_within(
    exp: &Experiment,
    predictor: &Predictor,
    warm_up: usize,
    trials: usize,
    budget: usize,
) -> Calibration {
    let run = Arc::new(CalibrationRun::new(exp, predictor, warm_up, trials));
    let samples = exp
        .graph
        .csr()
        .1
        .len()
        .saturating_mul(exp.config.steps.saturating_sub(warm_up))
        .saturating_mul(trials);
    let store = samples <= budget;
    // Trials in parallel a pool's width at a time, merged in trial order (the merge is not
    // associative in floating point), so at most that many per-trial calibrators live.
    let batch = rayon::current_num_threads().max(1);
    // Beyond the budget: the residuals above a cut below the thresholds the experiment will
    // ask for (its κ and κ sweep, one σ of margin), in the budget's bytes, half for the
    // merged calibrator and half for the trials under way.
    let bytes = budget.saturating_mul(8);
    let mut all = if store {
        Calibrator::new(&exp.graph)
    } else if budget == 0 {
        Calibrator::streaming(&exp.graph)
    } else {
        Calibrator::tail(&exp.graph, bytes / 2, tail_sigmas(exp))
    };
    for first in (0..trials).step_by(batch) {
        let parts: Vec<Calibrator> = (first..(first + batch).min(trials))
            .into_par_iter()
            .map(|t| {
                let mut cal = all.empty_like(bytes / (2 * batch));
                run.trial(t, &mut |i, row| cal.record(i, row));
                cal
            })
            .collect();
        for p in &parts {
            all.merge(p);
        }
    }
    if store {
        all.finish(&predictor.name(), warm_up)
    } else {
        all.finish_replayed(&predictor.name(), warm_up, run)
    }
}

/// Where a tail calibration's cuts start, in σ above the mean: one below the smallest κ
/// the experiment's `[detection]` names (κ and its κ sweep), 2 without one (κ = 3).
fn tail_sigmas(exp: &Experiment) -> f64 {
    let smallest = exp.config.detection.as_ref().map_or(3.0, |d| {
        d.kappa_sweep.iter().fold(d.kappa, |a, &k| a.min(k))
    });
    (smallest - 1.0).max(0.0)
}

/// Builds the experiment's [`DetectionInfo`]: thresholds given, calibrated inline, or read
/// from the file named by `detection.thresholds`. Without `calibrate`, inline thresholds
/// are left out (a check of the config that simulates nothing).
pub(crate) fn detection_info(
    exp: &Experiment,
    spec: &DetectionSpec,
    given: Option<Thresholds>,
    calibrate_inline: bool,
) -> Result<DetectionInfo, ConfigError> {
    let predictor = spec.predictor()?;
    let warm_up = spec.warm_up_for(&predictor);
    if warm_up >= exp.config.steps {
        return Err(ConfigError::new(
            "detection.warm_up",
            format!("must be < steps = {}, got {warm_up}", exp.config.steps),
        ));
    }
    let (thresholds, source, in_sample) = if let Some(t) = given {
        (t, "given".to_string(), None)
    } else if spec.thresholds == "inline" {
        if spec.calibration_trials == 0 {
            return Err(ConfigError::new(
                "detection.calibration_trials",
                "must be >= 1 for inline calibration, got 0",
            ));
        }
        if !calibrate_inline {
            return Ok(DetectionInfo {
                setup: Arc::new(spec.setup(None)?),
                source: "inline (not calibrated)".to_string(),
                in_sample: None,
            });
        }
        let cal = calibrate(exp, &predictor, warm_up, spec.calibration_trials);
        let rates = cal.false_alarm_rates(spec.kappa, spec.floor);
        (cal.thresholds, "inline".to_string(), Some(rates))
    } else if !calibrate_inline {
        // Reading the file is the calibration step's I/O, not validation's.
        return Ok(DetectionInfo {
            setup: Arc::new(spec.setup(None)?),
            source: format!("{} (not read)", spec.thresholds),
            in_sample: None,
        });
    } else {
        let file = ThresholdsFile::load(Path::new(&spec.thresholds))?;
        let rates = (file.kappa == spec.kappa && file.floor == spec.floor)
            .then_some(file.in_sample)
            .flatten()
            .map(FalseAlarmRatesSpec::into_rates);
        (file.into_thresholds(), spec.thresholds.clone(), rates)
    };
    if thresholds.predictor != predictor.name() {
        return Err(ConfigError::new(
            "detection.thresholds",
            format!(
                "calibrated for predictor \"{}\", config uses \"{}\"",
                thresholds.predictor,
                predictor.name()
            ),
        ));
    }
    thresholds
        .check_graph(&exp.graph)
        .map_err(|e| ConfigError::new("detection.thresholds", e.to_string()))?;
    let setup = spec.setup(Some(Arc::new(thresholds)))?;
    Ok(DetectionInfo {
        setup: Arc::new(setup),
        source,
        in_sample,
    })
}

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
    fn into_rates(self) -> FalseAlarmRates {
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

    /// Reads and checks a thresholds file (at most [`crate::MAX_INPUT_BYTES`], see
    /// [`crate::read_input`]). A file that cannot be read is an error of
    /// `detection.thresholds`; a bad value names the file and its field, e.g.
    /// `th.toml: link[3].std`, and so does TOML that does not parse (with its line and
    /// column) or does not fit the schema.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let file = path.display().to_string();
        let text = crate::read_input(path).map_err(|e| {
            ConfigError::new("detection.thresholds", format!("{file}: {}", e.message()))
        })?;
        let table = crate::config::parse_table(&text)
            .map_err(|e| ConfigError::with_kind(file.clone(), e.kind().clone()))?;
        let parsed: Self =
            serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
                let at = e.path().to_string();
                let key = if at == "." {
                    file.clone()
                } else {
                    format!("{file}: {at}")
                };
                ConfigError::new(key, crate::config::tidy_message(&e.inner().to_string()))
            })?;
        parsed.check(&file)?;
        Ok(parsed)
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

#[cfg(test)]
mod tests;
