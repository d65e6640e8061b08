//! The standard files of a Monte Carlo run: `curves.parquet`, `trials.parquet`,
//! `summary.parquet`, `table.md`, the AUC violin and the formation-error figure, plus the
//! detection study and the recorded trajectories when the experiment asks for them.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Context;
use polars::prelude::Column;
use sosh_config::spec::Metric;
use sosh_study::{Experiment, MethodSummary, RunResults, TrialOutcome};

use crate::export::write_parquet;
use crate::{figures, table};

/// What [`write_run`] writes besides the always-present files.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunOptions<'a> {
    /// The paper's Table I (see [`table::load_paper_table`]), for the comparison columns.
    pub paper: Option<&'a BTreeMap<String, [f64; 4]>>,
}

/// What [`write_run`] produced besides the files.
#[derive(Debug, Clone)]
pub struct RunReport {
    /// The Markdown table (`table.md`).
    pub table: String,
    /// Detection rows, one line each, when the experiment has `[detection]`.
    pub detection: Option<String>,
}

/// Writes every output of a run into `dir`, creating it (and its parents) if needed.
///
/// `results` are those of [`RunResults::run`] on `exp` (nothing is simulated here). A user's
/// own method appears in every file exactly like a built-in one: files name methods by
/// [`sosh_mitigate::Mitigation::name`].
pub fn write_run(
    dir: &Path,
    exp: &Experiment,
    results: &RunResults,
    opts: RunOptions<'_>,
) -> anyhow::Result<RunReport> {
    let (outcomes, summaries) = (&results.outcomes[..], &results.summaries[..]);
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    // Three independent groups of files, written concurrently (each file's bytes do not
    // depend on it): the tables, the figures, the trajectories with their animation.
    let tables = || -> anyhow::Result<(String, Option<String>)> {
        write_curves(&dir.join("curves.parquet"), exp, outcomes)?;
        write_trials(&dir.join("trials.parquet"), exp, outcomes, summaries)?;
        write_summary(&dir.join("summary.parquet"), exp, summaries, opts.paper)?;
        let table = table::render_table(exp, summaries, opts.paper)?;
        std::fs::write(dir.join("table.md"), &table).context("writing table.md")?;
        let detection = match &results.detection {
            Some(study) => Some(crate::detection::write_outputs(exp, study, dir)?),
            None => None,
        };
        Ok((table, detection))
    };
    let figures = || -> anyhow::Result<()> {
        figures::auc_violin(&dir.join("auc_violin"), exp, summaries)?;
        let title = format!(
            "Formation error ({}, {} trials)",
            exp.config.name, exp.config.trials
        );
        figures::error_curves(&dir.join("error_curves"), &title, exp, outcomes, summaries)
    };
    let trajectories = || -> anyhow::Result<()> {
        if !results.trajectories.is_empty() {
            crate::trajectory::write_outputs(exp, &results.trajectories, dir)?;
        }
        Ok(())
    };
    let ((tables, figures), trajectories) =
        rayon::join(|| rayon::join(tables, figures), trajectories);
    // The first failure in the order the files are listed above.
    let (table, detection) = tables?;
    figures?;
    trajectories?;
    Ok(RunReport { table, detection })
}

fn method_names(exp: &Experiment) -> Vec<String> {
    exp.methods.iter().map(|m| m.name()).collect()
}

/// `curves.parquet`: one row per (method, trial, k) with `V`.
pub fn write_curves(
    path: &Path,
    exp: &Experiment,
    outcomes: &[TrialOutcome],
) -> anyhow::Result<()> {
    write_parquet(path, curves_columns(exp, outcomes))
}

/// The columns of `curves.parquet` ([`write_curves`]), as written (before NaN and ±inf
/// become null).
pub fn curves_columns(exp: &Experiment, outcomes: &[TrialOutcome]) -> Vec<Column> {
    let names = method_names(exp);
    let rows: usize = outcomes.iter().map(|o| o.curve.len()).sum();
    let mut method = Vec::with_capacity(rows);
    let mut trial = Vec::with_capacity(rows);
    let mut k = Vec::with_capacity(rows);
    let mut v = Vec::with_capacity(rows);
    for o in outcomes {
        for (step, val) in o.curve.iter().enumerate() {
            method.push(names[o.method].as_str());
            trial.push(o.trial as u32);
            k.push(step as u32);
            v.push(*val);
        }
    }
    vec![
        Column::new("method".into(), method),
        Column::new("trial".into(), trial),
        Column::new("k".into(), k),
        Column::new("V".into(), v),
    ]
}

/// `trials.parquet`: per-trial metrics; null where a trial diverged or never settled.
pub fn write_trials(
    path: &Path,
    exp: &Experiment,
    outcomes: &[TrialOutcome],
    summaries: &[MethodSummary],
) -> anyhow::Result<()> {
    write_parquet(path, trials_columns(exp, outcomes, summaries))
}

/// The columns of `trials.parquet` ([`write_trials`]), as written (before NaN and ±inf
/// become null).
pub fn trials_columns(
    exp: &Experiment,
    outcomes: &[TrialOutcome],
    summaries: &[MethodSummary],
) -> Vec<Column> {
    let names = method_names(exp);
    let mut method: Vec<&str> = Vec::new();
    let mut trial: Vec<u32> = Vec::new();
    let mut diverged: Vec<bool> = Vec::new();
    let mut diverged_at: Vec<Option<u32>> = Vec::new();
    let mut metrics: [Vec<Option<f64>>; 3] = Default::default();
    let mut t1: Vec<Option<u32>> = Vec::new();
    for o in outcomes {
        method.push(names[o.method].as_str());
        trial.push(o.trial as u32);
        diverged.push(o.diverged());
        diverged_at.push(o.diverged_at.map(|s| s as u32));
        let m = summaries[o.method]
            .per_trial
            .iter()
            .find(|(t, _)| *t == o.trial)
            .map(|(_, m)| m);
        metrics[0].push(m.map(|m| m.v_at));
        metrics[1].push(m.map(|m| m.v_inf));
        metrics[2].push(m.map(|m| m.auc));
        t1.push(m.and_then(|m| m.t_settle.map(|t| t as u32)));
    }
    let [v100, vinf, auc] = metrics;
    vec![
        Column::new("method".into(), method),
        Column::new("trial".into(), trial),
        Column::new("diverged".into(), diverged),
        Column::new("diverged_at".into(), diverged_at),
        Column::new("V100".into(), v100),
        Column::new("Vinf".into(), vinf),
        Column::new("AUC".into(), auc),
        Column::new("T1".into(), t1),
    ]
}

/// `summary.parquet`: one row per (method, metric), long format, with the survivors every
/// trial-mean value is taken over (the columns a sweep's summary.parquet names alike:
/// `value`, `low`, `high`, `mean`, `ci_low`, `ci_high`, `median`, `q1`, `q3`); a null value's `status` says why (`never_reached`,
/// `no_data`).
pub fn write_summary(
    path: &Path,
    exp: &Experiment,
    summaries: &[MethodSummary],
    paper: Option<&BTreeMap<String, [f64; 4]>>,
) -> anyhow::Result<()> {
    write_parquet(path, summary_columns(exp, summaries, paper))
}

/// The columns of `summary.parquet` ([`write_summary`]), as written (before NaN and ±inf
/// become null); `summaries` in the order of `exp`'s methods, whose specs name the paper row
/// each is compared with ([`table::paper_row_for`]).
pub fn summary_columns(
    exp: &Experiment,
    summaries: &[MethodSummary],
    paper: Option<&BTreeMap<String, [f64; 4]>>,
) -> Vec<Column> {
    let finite = |v: f64| v.is_finite().then_some(v);
    let mut method = Vec::new();
    let mut oracle = Vec::new();
    let mut trials = Vec::new();
    let mut diverged = Vec::new();
    let mut survivors = Vec::new();
    let mut enough = Vec::new();
    let mut status = Vec::new();
    let mut metric = Vec::new();
    let mut cols: [Vec<Option<f64>>; 10] = Default::default();
    let mut consistent: Vec<Option<bool>> = Vec::new();
    for (i, sm) in summaries.iter().enumerate() {
        let spec = exp.config.method.get(i);
        for (q, name) in Metric::CURVE.into_iter().enumerate() {
            method.push(sm.name.clone());
            oracle.push(sm.oracle);
            trials.push(sm.trials as u32);
            diverged.push(sm.diverged as u32);
            survivors.push(sm.survivors as u32);
            enough.push(sm.enough_survivors());
            status.push(sm.missing(name).unwrap_or("ok"));
            metric.push(name.name());
            let est = sm.on_mean.and_then(|m| m.get(name));
            let boot = sm.bootstrap.map(|b| b[q]);
            let sp = sm.spread.map(|s| s[q]);
            let pv = paper
                .and_then(|p| spec.and_then(table::paper_row_for).and_then(|r| p.get(r)))
                .map(|v| v[q]);
            let vals = [
                est,
                boot.map(|b| b.0),
                boot.map(|b| b.1),
                sp.map(|s| s.mean),
                sp.map(|s| s.ci_low),
                sp.map(|s| s.ci_high),
                sp.map(|s| s.median),
                sp.map(|s| s.q1),
                sp.map(|s| s.q3),
                pv,
            ];
            for (c, v) in cols.iter_mut().zip(vals) {
                c.push(v.and_then(finite));
            }
            consistent.push(match (pv, est, boot) {
                (Some(p), Some(e), Some(b)) => {
                    Some(table::verdict(p, e, b) == table::Verdict::Consistent)
                }
                _ => None,
            });
        }
    }
    // The names and order of a sweep's summary.parquet: the headline `value` (the metric of
    // the trial-mean curve) with its Monte Carlo interval `low`..`high`, then the per-trial
    // spread.
    let names = [
        "value", "low", "high", "mean", "ci_low", "ci_high", "median", "q1", "q3", "paper",
    ];
    let mut columns = vec![
        Column::new("method".into(), method),
        Column::new("oracle".into(), oracle),
        Column::new("metric".into(), metric),
        Column::new("trials".into(), trials),
        Column::new("diverged".into(), diverged),
        Column::new("survivors".into(), survivors),
        Column::new("enough_survivors".into(), enough),
        Column::new("status".into(), status),
    ];
    for (n, c) in names.iter().zip(cols) {
        columns.push(Column::new((*n).into(), c));
    }
    columns.push(Column::new("consistent".into(), consistent));
    columns
}
