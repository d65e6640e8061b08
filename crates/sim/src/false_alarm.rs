//! A sequential detector's threshold parameter set to an attack-free false-alarm rate, from
//! the normalised residuals of the calibration trials.

use rayon::prelude::*;
use sosh_detect::{AnyDetector, Calibrate, calibrate_false_alarm, normalise};
use sosh_mitigate::DetectionSetup;

use crate::calibrate::CalibrationRun;
use crate::experiment::Experiment;
use crate::spec::{ConfigError, DetectorSpec};

/// Most normalised residuals kept to calibrate one detector (2²⁵ values, 256 MB).
pub const SEQUENCE_BUDGET: usize = 1 << 25;

/// `spec`'s detector (key `key`) with its threshold parameter chosen so that at most the
/// fraction `rate` of link-steps is flagged on the normalised residuals
/// `z = (r − r̄)/σ` of `trials` attack-free calibration trials (the trials, streams and
/// statistics of the thresholds, so the rate is in-sample; a run's attack-free scenario
/// measures it out of sample). One sequence per (trial, link), in that order.
///
/// The parameter is fitted with a zero threshold floor (the floor is in residual units)
/// and then applied with `setup.floor`.
pub(crate) fn calibrate_detector(
    exp: &Experiment,
    setup: &DetectionSetup,
    trials: usize,
    spec: &DetectorSpec,
    rate: f64,
    key: &str,
) -> Result<AnyDetector, ConfigError> {
    let th = setup
        .thresholds
        .as_ref()
        .expect("a detector is calibrated after the thresholds");
    let (offsets, targets) = exp.graph.csr();
    let links = targets.len();
    let samples = links
        .saturating_mul(exp.config.steps.saturating_sub(setup.warm_up))
        .saturating_mul(trials);
    if samples > SEQUENCE_BUDGET {
        return Err(ConfigError::new(
            format!("{key}.false_alarm_rate"),
            format!(
                "calibrating it keeps {samples} residuals (links × steps × detection.calibration_trials), more than {SEQUENCE_BUDGET}: give the threshold parameter instead, or fewer trials"
            ),
        ));
    }
    if trials == 0 {
        return Err(ConfigError::new(
            "detection.calibration_trials",
            format!("must be >= 1 to calibrate {key}.false_alarm_rate, got 0"),
        ));
    }
    let mut stats = vec![sosh_detect::UNIT_STATS; links];
    for i in 0..exp.graph.n_nodes() {
        for l in offsets[i]..offsets[i + 1] {
            stats[l] = *th
                .link(i, targets[l])
                .expect("thresholds were checked against the graph");
        }
    }
    let run = CalibrationRun::new(exp, &setup.predictor, setup.warm_up, trials);
    let sequences: Vec<Vec<f64>> = (0..trials)
        .into_par_iter()
        .map(|t| {
            let mut seqs = vec![Vec::new(); links];
            run.trial(t, &mut |i, row| {
                for (q, r) in row.iter().enumerate() {
                    if let Some(r) = r {
                        let l = offsets[i] + q;
                        seqs[l].push(normalise(*r, &stats[l]));
                    }
                }
            });
            seqs
        })
        .collect::<Vec<_>>()
        .into_iter()
        .flatten()
        .collect();
    let err = |e| ConfigError::detect(key, e);
    let fit = calibrate_false_alarm(&spec.build(key, 0.0)?, &sequences, rate).map_err(err)?;
    spec.build(key, setup.floor)?
        .with_threshold(fit.value)
        .map_err(err)
}
