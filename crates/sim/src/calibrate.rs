//! Threshold calibration by attack-free Monte Carlo runs of the experiment's own scenario,
//! and the readable thresholds file (`cargo xtask calibrate` writes it, `[detection]
//! thresholds = "<path>"` reads it).
//!
//! Calibration trial `t` draws from ChaCha stream `2⁶² + t` of the experiment seed, so it
//! never reuses an evaluation trial's numbers. Every agent runs the pipeline's predictor in
//! monitoring mode (no flags, dynamics as without mitigation); residuals from the warm-up on
//! are accumulated per link and per agent ([`sosh_detect::Calibrator`]). In-sample
//! false-alarm rates come from the kept samples of a small calibration, or from a second,
//! identical run of its trials.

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
/// a larger calibration keeps only running statistics and replays its trials to count
/// exceedances, so its memory is `O(links)` whatever the horizon and trial count.
const STORE_BUDGET: usize = 1 << 22;

/// The attack-free calibration trials of an experiment, runnable again (the second pass of
/// a streaming calibration sees the same residuals, bit for bit, as the first).
struct CalibrationRun {
    /// The scenario without methods, detection or attack.
    exp: Experiment,
    monitor: SoshPipeline,
    warm_up: usize,
    trials: usize,
}

impl CalibrationRun {
    fn new(exp: &Experiment, predictor: &Predictor, warm_up: usize, trials: usize) -> Self {
        let setup = Arc::new(DetectionSetup::monitor(predictor.clone(), warm_up));
        let monitor = SoshPipeline::new(setup, Hallucination::Nominal, Some("monitor".into()))
            .expect("monitoring setup is valid");
        let exp = Experiment {
            config: exp.config.clone(),
            graph: exp.graph.clone(),
            formation: exp.formation.clone(),
            initial: exp.initial.clone(),
            attack: Attack::none(exp.graph.n_nodes()),
            metrics: exp.metrics,
            methods: Vec::new(),
            noise: exp.noise,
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
    fn trial(&self, t: usize, row: &mut dyn FnMut(usize, &[Option<f64>])) {
        let exp = &self.exp;
        let setup = TrialSetup::draw(exp, &exp.attack, calibration_rng(exp.config.seed, t));
        let mut buf: Vec<Option<f64>> = Vec::new();
        simulate_observed(exp, &self.monitor, 0, t, setup, &mut |k, i, links| {
            if k >= self.warm_up {
                buf.clear();
                buf.extend(links.iter().map(|l| l.residual));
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
    let empty = || {
        if store {
            Calibrator::new(&exp.graph)
        } else {
            Calibrator::streaming(&exp.graph)
        }
    };
    // Trials in parallel a pool's width at a time, merged in trial order (the merge is not
    // associative in floating point), so at most that many per-trial calibrators live.
    let batch = rayon::current_num_threads().max(1);
    let mut all = empty();
    for first in (0..trials).step_by(batch) {
        let parts: Vec<Calibrator> = (first..(first + batch).min(trials))
            .into_par_iter()
            .map(|t| {
                let mut cal = empty();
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
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ThresholdsFile {
    /// Experiment name of the calibrated config.
    pub experiment: String,
    /// Predictor (`nominal`, `taylor1`, `taylor2`).
    pub predictor: String,
    /// First step used.
    pub warm_up: usize,
    /// Attack-free calibration trials.
    pub trials: usize,
    /// κ the `delta` columns were computed with.
    pub kappa: f64,
    /// Threshold floor.
    pub floor: f64,
    /// In-sample false-alarm rates at `kappa`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub in_sample: Option<FalseAlarmRatesSpec>,
    /// Per directed link.
    pub link: Vec<LinkRow>,
    /// Per agent (`r_i = Σ_j r_ij`).
    pub agent: Vec<AgentRow>,
}

/// In-sample rates as written in the file.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FalseAlarmRatesSpec {
    /// Fraction of link-steps over threshold.
    pub per_link_step: f64,
    /// Fraction of agent-steps with some link over threshold.
    pub per_agent_step: f64,
    /// Fraction of agent-steps with `r_i > δ_i`.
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

/// One link row.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LinkRow {
    /// Watching agent `i`.
    pub agent: usize,
    /// Watched neighbour `j`.
    pub neighbor: usize,
    /// Samples.
    pub count: u64,
    /// `r̄_ij`.
    pub mean: f64,
    /// `σ_ij`.
    pub std: f64,
    /// `δ_ij` at the file's κ.
    pub delta: f64,
}

/// One agent row.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct AgentRow {
    /// Agent `i`.
    pub agent: usize,
    /// Samples.
    pub count: u64,
    /// `r̄_i`.
    pub mean: f64,
    /// `σ_i`.
    pub std: f64,
    /// `δ_i` at the file's κ.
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

    /// Reads a thresholds file; errors name `detection.thresholds`.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let key = "detection.thresholds";
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError::new(key, format!("{}: {e}", path.display())))?;
        let value: toml::Value = text
            .parse::<toml::Table>()
            .map(toml::Value::Table)
            .map_err(|e| {
                ConfigError::new(
                    key,
                    format!("{}: {}", path.display(), e.message().replace('\n', " ")),
                )
            })?;
        serde_path_to_error::deserialize(value).map_err(|e| {
            ConfigError::new(
                key,
                format!(
                    "{}: {}: {}",
                    path.display(),
                    e.path(),
                    e.inner().to_string().replace('\n', " ")
                ),
            )
        })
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
mod tests {
    use super::*;
    use crate::ExperimentConfig;

    #[test]
    fn replayed_rates_equal_the_rates_of_the_kept_samples() {
        let exp = ExperimentConfig::from_toml_str(
            r#"
name = "replay"
seed = 3
trials = 1
steps = 40
dt = 0.05
[graph]
kind = "circulant"
n = 12
k = 2
[formation]
kind = "polygon"
[initial]
low = -0.5
high = 1.5
[noise]
process = { kind = "gaussian", scale = 0.001 }
broadcast = { kind = "gaussian", scale = 0.01 }
[metrics]
v_at = 10
steady_window = [30, 39]
auc_end = 10
bootstrap = 10
[[method]]
kind = "none"
"#,
        )
        .unwrap()
        .validate()
        .unwrap();
        let (warm_up, trials) = (4, 5);
        let kept = calibrate_within(&exp, &Predictor::Nominal, warm_up, trials, usize::MAX);
        let replayed = calibrate_within(&exp, &Predictor::Nominal, warm_up, trials, 0);
        assert_eq!(kept.thresholds, replayed.thresholds);
        for kappa in [0.0, 1.0, 2.0, 3.0] {
            let (a, b) = (
                kept.false_alarm_rates(kappa, 0.0),
                replayed.false_alarm_rates(kappa, 0.0),
            );
            assert_eq!(a, b, "kappa {kappa}");
            assert!(a.link_steps > 0 && a.per_link_step > 0.0);
        }
    }
}
