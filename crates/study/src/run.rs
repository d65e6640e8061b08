//! Running a sweep's experiments and summarising their records: the (point, trials) slices
//! in parallel on the rayon pool, per-point metric rows and per-trial rows.

use std::ops::Range;

use rayon::prelude::*;
use sosh_config::SweepError;
use sosh_sim::Experiment;

use crate::records::{DetectionCounts, TrialRecord, run_trials, summarize_point};

use crate::Metric;

/// One (method, metric) of a point: the headline value with its Monte Carlo interval (the
/// engine's row, whose metric is a [`Metric`]).
pub use crate::records::MetricRow;

/// Per-trial metrics of one (point, method, trial).
#[derive(Debug, Clone, PartialEq)]
pub struct TrialRow {
    /// Point index.
    pub point: usize,
    /// Method index.
    pub method: usize,
    /// Trial index.
    pub trial: usize,
    /// First diverged step.
    pub diverged_at: Option<usize>,
    /// The curve metrics in [`Metric::CURVE`] order (`None` for a diverged trial).
    pub metrics: Option<[f64; 4]>,
    /// Detection counts of detecting methods.
    pub detection: Option<DetectionCounts>,
}

impl TrialRow {
    /// The row of record `r` of a point whose experiment is `exp`.
    pub fn of(exp: &Experiment, r: &TrialRecord) -> Self {
        Self {
            point: r.point,
            method: r.method,
            trial: r.trial,
            diverged_at: r.diverged_at,
            metrics: r
                .diverged_at
                .is_none()
                .then(|| exp.metrics.evaluate(&r.curve).values()),
            detection: r.detection,
        }
    }

    /// The value of a curve metric (`None` for a diverged trial or another metric).
    pub fn metric(&self, metric: Metric) -> Option<f64> {
        let q = metric.curve_index()?;
        self.metrics.map(|m| m[q])
    }
}

/// What a sweep's summaries are: per point its metric rows (by method, in table order), and
/// every trial's row by point, method and trial.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SweepResults {
    /// Metric rows per point.
    pub rows: Vec<Vec<MetricRow>>,
    /// Trial rows.
    pub trials: Vec<TrialRow>,
}

/// The number of threads a study's slices run on (the rayon pool's).
pub fn threads() -> usize {
    rayon::current_num_threads()
}

/// The summaries of one point, or why its records do not make one.
type PointResult = Result<(Vec<MetricRow>, Vec<TrialRow>), SweepError>;

/// Runs the `(point, trials)` slices of a sweep whose points' experiments are `exps`, slices
/// in parallel, and returns their records in slice order (by method and trial within a
/// slice). `progress` is called once per finished slice.
pub fn run_records(
    exps: &[Experiment],
    slices: &[(usize, Range<usize>)],
    progress: &(dyn Fn() + Sync),
) -> Vec<TrialRecord> {
    let records: Vec<Vec<TrialRecord>> = slices
        .par_iter()
        .map(|(p, trials)| {
            let o = run_trials(&exps[*p], trials.clone(), &|| {});
            progress();
            o.into_iter().map(|o| TrialRecord::of(*p, o)).collect()
        })
        .collect();
    records.into_iter().flatten().collect()
}

/// Runs whole points (each slice holding all trials of its point, as `Shard::ALL` splits
/// them) and summarises each as soon as it is done, so that no curve outlives its point.
/// The rows are in slice order; `progress` is called once per finished point.
pub fn run_summaries(
    exps: &[Experiment],
    slices: &[(usize, Range<usize>)],
    progress: &(dyn Fn() + Sync),
) -> Result<SweepResults, SweepError> {
    let per_point: Vec<PointResult> = slices
        .par_iter()
        .map(|(p, trials)| {
            let exp = &exps[*p];
            let records: Vec<TrialRecord> = run_trials(exp, trials.clone(), &|| {})
                .into_iter()
                .map(|o| TrialRecord::of(*p, o))
                .collect();
            let r = summarize_records(exp, &records);
            progress();
            r
        })
        .collect();
    collect(per_point)
}

/// Summarises the records of every point (`by_point[p]` holding all of point `p`'s, in any
/// order), points in parallel, as [`run_summaries`] would have.
pub fn summarize_all(
    exps: &[Experiment],
    by_point: &[Vec<TrialRecord>],
) -> Result<SweepResults, SweepError> {
    let per_point: Vec<_> = by_point
        .par_iter()
        .enumerate()
        .map(|(p, recs)| summarize_records(&exps[p], recs))
        .collect();
    collect(per_point)
}

/// The metric rows of a point and its trial rows sorted by method and trial (curves dropped).
pub fn summarize_records(
    exp: &Experiment,
    records: &[TrialRecord],
) -> Result<(Vec<MetricRow>, Vec<TrialRow>), SweepError> {
    let rows = summarize_point(exp, records)?;
    let mut trials: Vec<TrialRow> = records.iter().map(|r| TrialRow::of(exp, r)).collect();
    trials.sort_by_key(|t| (t.method, t.trial));
    Ok((rows, trials))
}

fn collect(per_point: Vec<PointResult>) -> Result<SweepResults, SweepError> {
    let mut out = SweepResults {
        rows: Vec::with_capacity(per_point.len()),
        trials: Vec::new(),
    };
    for r in per_point {
        let (m, t) = r?;
        out.rows.push(m);
        out.trials.extend(t);
    }
    Ok(out)
}
