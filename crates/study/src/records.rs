//! What a sweep keeps of each (point, method, trial) and the per-point summaries computed
//! from those records: the trials run in parallel, their [`TrialRecord`]s, and one
//! [`MetricRow`] per (method, metric).

use std::ops::Range;

use crate::stats::{Spread, spread};
use crate::summarize;
use rayon::prelude::*;
use sosh_config::SweepError;
use sosh_sim::{AlarmCounts, TrialOutcome};
use sosh_sim::{Experiment, Metric, run_trial};

/// Runs every method of `exp` on the given trials, in parallel; outcomes ordered by
/// (method, trial), bit-identical for any thread count. `progress` is called per outcome.
pub fn run_trials(
    exp: &Experiment,
    trials: Range<usize>,
    progress: &(dyn Fn() + Sync),
) -> Vec<TrialOutcome> {
    let jobs: Vec<(usize, usize)> = (0..exp.methods.len())
        .flat_map(|m| trials.clone().map(move |t| (m, t)))
        .collect();
    jobs.par_iter()
        .map(|&(m, t)| {
            let o = run_trial(exp, m, t);
            progress();
            o
        })
        .collect()
}

/// Detection counts of one trial of a detecting method, kept as integers so that shards
/// store them exactly.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DetectionCounts {
    /// (attacked agent, normal neighbour) pairs.
    pub pairs: u64,
    /// Of those, flagged at or after the onset.
    pub detected: u64,
    /// Sum of the detected pairs' delays (steps).
    pub delay_sum: u64,
    /// Tested agent-steps on broadcasts that were not spoofed.
    pub agent_steps: u64,
    /// Of those, agent-steps with a false alarm.
    pub false_alarm_steps: u64,
}

fn ratio(a: u64, b: u64) -> f64 {
    if b == 0 {
        f64::NAN
    } else {
        a as f64 / b as f64
    }
}

impl DetectionCounts {
    /// Counts of an outcome, `None` for a rule that does not detect.
    pub fn of(o: &TrialOutcome) -> Option<Self> {
        if o.detections.is_empty() && o.alarms == AlarmCounts::default() {
            return None;
        }
        let delays: Vec<u64> = o
            .detections
            .iter()
            .filter_map(|d| d.delay())
            .map(|d| d as u64)
            .collect();
        Some(Self {
            pairs: o.detections.len() as u64,
            detected: delays.len() as u64,
            delay_sum: delays.iter().sum(),
            agent_steps: o.alarms.agent_steps,
            false_alarm_steps: o.alarms.agent_false_alarm_steps,
        })
    }

    /// Fraction of pairs detected (NaN without pairs).
    pub fn detected_fraction(&self) -> f64 {
        ratio(self.detected, self.pairs)
    }

    /// Mean delay of the detected pairs (NaN if none).
    pub fn delay_mean(&self) -> f64 {
        ratio(self.delay_sum, self.detected)
    }

    /// Agent-steps with a false alarm per tested agent-step (NaN if none tested).
    pub fn false_alarm_rate(&self) -> f64 {
        ratio(self.false_alarm_steps, self.agent_steps)
    }
}

/// What a sweep keeps of one (point, method, trial): enough to recompute every summary.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialRecord {
    /// Point index.
    pub point: usize,
    /// Method index.
    pub method: usize,
    /// Trial index.
    pub trial: usize,
    /// First diverged step.
    pub diverged_at: Option<usize>,
    /// Detection counts of detecting methods.
    pub detection: Option<DetectionCounts>,
    /// `V[k]` (empty for a diverged trial: summaries leave it out).
    pub curve: Vec<f64>,
}

impl TrialRecord {
    /// The record of an outcome of point `point`.
    pub fn of(point: usize, o: TrialOutcome) -> Self {
        let detection = DetectionCounts::of(&o);
        Self {
            point,
            method: o.method,
            trial: o.trial,
            diverged_at: o.diverged_at,
            detection,
            curve: if o.diverged() { Vec::new() } else { o.curve },
        }
    }
}

/// A detection metric of one trial's counts.
type PerTrial = fn(&DetectionCounts) -> f64;

/// One (method, metric) of a point.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricRow {
    /// Method index.
    pub method: usize,
    /// The metric.
    pub metric: Metric,
    /// Trials run.
    pub trials: usize,
    /// Trials diverged.
    pub diverged: usize,
    /// Trials with a value of this metric.
    pub n: usize,
    /// Headline value: the metric of the trial-mean curve for the paper's metrics (as in
    /// Table I), the fraction for `diverged`, the trial mean for detection metrics.
    pub value: f64,
    /// Monte Carlo interval of `value`: bootstrap 95% for curve metrics, Student-t 95% for
    /// detection metrics (NaN where undefined).
    pub low: f64,
    /// Upper end of the interval.
    pub high: f64,
    /// Spread of the per-trial values.
    pub spread: Option<Spread>,
}

/// Summarizes one point from the records of all its trials (any order), with
/// [`summarize`] for the curve metrics and [`spread`] for detection metrics.
pub fn summarize_point(
    exp: &Experiment,
    records: &[TrialRecord],
) -> Result<Vec<MetricRow>, SweepError> {
    let methods = exp.methods.len();
    let trials = exp.config.trials;
    let mut sorted: Vec<&TrialRecord> = records.iter().collect();
    sorted.sort_by_key(|r| (r.method, r.trial));
    let complete = sorted.len() == methods * trials
        && sorted
            .iter()
            .enumerate()
            .all(|(i, r)| r.method == i / trials && r.trial == i % trials);
    if !complete {
        return Err(SweepError::new(
            format!("point {}", records.first().map_or(0, |r| r.point)),
            format!(
                "{} trial records, expected one per method and trial ({methods} × {trials})",
                records.len()
            ),
        ));
    }
    // Outcomes in run_all order, so the summary is the one a run of the point gives.
    let outcomes: Vec<TrialOutcome> = sorted
        .iter()
        .map(|r| TrialOutcome {
            method: r.method,
            trial: r.trial,
            curve: r.curve.clone(),
            diverged_at: r.diverged_at,
            attackers: Vec::new(),
            flags: Vec::new(),
            detections: Vec::new(),
            alarms: AlarmCounts::default(),
        })
        .collect();
    let summaries = summarize(exp, &outcomes);
    let mut rows = Vec::new();
    for (mi, sm) in summaries.iter().enumerate() {
        let base = MetricRow {
            method: mi,
            metric: Metric::Diverged,
            trials: sm.trials,
            diverged: sm.diverged,
            n: sm.per_trial.len(),
            value: f64::NAN,
            low: f64::NAN,
            high: f64::NAN,
            spread: None,
        };
        for (q, metric) in Metric::CURVE.into_iter().enumerate() {
            let (low, high) = sm.bootstrap.map_or((f64::NAN, f64::NAN), |b| b[q]);
            rows.push(MetricRow {
                metric,
                value: sm.on_mean.and_then(|m| m.get(metric)).unwrap_or(f64::NAN),
                low,
                high,
                spread: sm.spread.map(|s| s[q]),
                ..base.clone()
            });
        }
        rows.push(MetricRow {
            metric: Metric::Diverged,
            n: sm.trials,
            value: sm.diverged as f64 / sm.trials as f64,
            ..base.clone()
        });
        let mine: Vec<DetectionCounts> = sorted[mi * trials..(mi + 1) * trials]
            .iter()
            .filter_map(|r| r.detection)
            .collect();
        if mine.is_empty() {
            continue;
        }
        let per_trial: [(Metric, PerTrial); 3] = [
            (Metric::Detected, DetectionCounts::detected_fraction),
            (Metric::Delay, DetectionCounts::delay_mean),
            (Metric::FalseAlarms, DetectionCounts::false_alarm_rate),
        ];
        for (metric, f) in per_trial {
            let values: Vec<f64> = mine.iter().map(f).filter(|v| !v.is_nan()).collect();
            let (low, high) = metric.feasible();
            let sp = spread(&values).map(|s| s.within(low, high));
            rows.push(MetricRow {
                metric,
                n: values.len(),
                value: sp.map_or(f64::NAN, |s| s.mean),
                low: sp.map_or(f64::NAN, |s| s.ci_low),
                high: sp.map_or(f64::NAN, |s| s.ci_high),
                spread: sp,
                ..base.clone()
            });
        }
    }
    Ok(rows)
}
