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
use sosh_detect::{Calibration, Calibrator, Exceedance, Predictor, Replay, Tally, Thresholds};
use sosh_mitigate::{DetectionSetup, Hallucination, SoshPipeline};

use crate::attack::Attack;
use crate::experiment::Experiment;
use crate::runner::simulate_observed;
use crate::spec::{ConfigError, DetectionInfo, DetectionSpec, FalseAlarmRatesSpec, ThresholdsFile};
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
pub(crate) fn calibrate_within(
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
