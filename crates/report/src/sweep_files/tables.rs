//! `summary.parquet` and `trials.parquet` of a sweep: the point's graph and size, one typed
//! column per swept scalar, then the method and the values.

use std::collections::BTreeMap;

use anyhow::Result;
use polars::prelude::Column;
use sosh_config::sweep::{Axis, Plan, Point};
use sosh_study::DetectionCounts;
use sosh_study::Experiment;
use sosh_study::{Metric, MetricRow, Source, SweepResults, TrialRow};

use crate::export::{Staging, write_parquet};

#[derive(Debug, Clone, PartialEq)]
enum Cell {
    Int(i64),
    Float(f64),
    Str(String),
    Bool(bool),
}

/// Swept values flattened to named scalar cells: tables by key, arrays by index.
fn flatten(name: &str, v: &sosh_config::SweptValue, out: &mut Vec<(String, Cell)>) {
    match v {
        sosh_config::SweptValue::Integer(i) => out.push((name.into(), Cell::Int(*i))),
        sosh_config::SweptValue::Float(x) => out.push((name.into(), Cell::Float(*x))),
        sosh_config::SweptValue::String(s) => out.push((name.into(), Cell::Str(s.clone()))),
        sosh_config::SweptValue::Boolean(b) => out.push((name.into(), Cell::Bool(*b))),
        sosh_config::SweptValue::Datetime(d) => out.push((name.into(), Cell::Str(d.to_string()))),
        sosh_config::SweptValue::Table(t) => {
            for (k, x) in t {
                flatten(&format!("{name}.{k}"), x, out);
            }
        }
        sosh_config::SweptValue::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                flatten(&format!("{name}.{i}"), x, out);
            }
        }
    }
}

/// Fixed column names a swept column must not shadow.
const FIXED: [&str; 22] = [
    "point",
    "graph",
    "n_agents",
    "method",
    "oracle",
    "metric",
    "trials",
    "diverged",
    "n",
    "value",
    "low",
    "high",
    "mean",
    "ci_low",
    "ci_high",
    "median",
    "q1",
    "q3",
    "trial",
    "diverged_at",
    "T1",
    "V100",
];

/// One typed column per swept scalar, with one entry per point (None where a point lacks it).
pub(crate) struct SweptColumns {
    names: Vec<String>,
    cells: Vec<Vec<Option<Cell>>>,
}

impl SweptColumns {
    /// The swept columns of an experiment sweep's plan.
    fn new(plan: &Plan) -> Self {
        Self::of(&plan.axes, &plan.points, &FIXED)
    }

    /// The swept columns of `points` (indexed by their position) over `axes`: tables
    /// flattened by key, arrays by index, a labelled axis's label as `axis<i>_label`; a name
    /// that is one of `fixed` gets the prefix `sweep.`.
    pub(crate) fn of(axes: &[Axis], points: &[Point], fixed: &[&str]) -> Self {
        let mut names: Vec<String> = Vec::new();
        let mut per_point: Vec<BTreeMap<String, Cell>> = Vec::new();
        for p in points {
            let mut flat = Vec::new();
            let mut a = 0;
            for (axis_i, axis) in axes.iter().enumerate() {
                for path in &axis.paths {
                    flatten(path, &p.assignments[a].1, &mut flat);
                    a += 1;
                }
                if let Some(l) = &axis.labels {
                    flat.push((
                        format!("axis{axis_i}_label"),
                        Cell::Str(l[p.picks[axis_i]].clone()),
                    ));
                }
            }
            let mut m = BTreeMap::new();
            for (k, c) in flat {
                let k = if fixed.contains(&k.as_str()) {
                    format!("sweep.{k}")
                } else {
                    k
                };
                if !names.contains(&k) {
                    names.push(k.clone());
                }
                m.insert(k, c);
            }
            per_point.push(m);
        }
        let cells = names
            .iter()
            .map(|n| per_point.iter().map(|m| m.get(n).cloned()).collect())
            .collect();
        Self { names, cells }
    }

    /// The columns, each repeated per row by `point_of_row`.
    pub(crate) fn columns(&self, point_of_row: &[usize]) -> Vec<Column> {
        self.names
            .iter()
            .zip(&self.cells)
            .map(|(name, cells)| {
                let kinds: Vec<&Cell> = cells.iter().flatten().collect();
                let all = |f: fn(&Cell) -> bool| kinds.iter().all(|c| f(c));
                let at = |r: &usize| cells[*r].as_ref();
                let name = name.as_str().into();
                if all(|c| matches!(c, Cell::Int(_))) {
                    let v: Vec<Option<i64>> = point_of_row
                        .iter()
                        .map(|r| match at(r) {
                            Some(Cell::Int(i)) => Some(*i),
                            _ => None,
                        })
                        .collect();
                    Column::new(name, v)
                } else if all(|c| matches!(c, Cell::Int(_) | Cell::Float(_))) {
                    let v: Vec<Option<f64>> = point_of_row
                        .iter()
                        .map(|r| match at(r) {
                            Some(Cell::Int(i)) => Some(*i as f64),
                            Some(Cell::Float(x)) => Some(*x),
                            _ => None,
                        })
                        .collect();
                    Column::new(name, v)
                } else if all(|c| matches!(c, Cell::Bool(_))) {
                    let v: Vec<Option<bool>> = point_of_row
                        .iter()
                        .map(|r| match at(r) {
                            Some(Cell::Bool(b)) => Some(*b),
                            _ => None,
                        })
                        .collect();
                    Column::new(name, v)
                } else {
                    let v: Vec<Option<String>> = point_of_row
                        .iter()
                        .map(|r| {
                            at(r).map(|c| match c {
                                Cell::Int(i) => i.to_string(),
                                Cell::Float(x) => x.to_string(),
                                Cell::Str(s) => s.clone(),
                                Cell::Bool(b) => b.to_string(),
                            })
                        })
                        .collect();
                    Column::new(name, v)
                }
            })
            .collect()
    }
}

// ---------------------------------------------------------------------------------------------
// Outputs

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// Writes `summary.parquet` (one row per point, method and metric) and `trials.parquet` (one
/// row per point, method and trial) into `staging`.
pub(super) fn write_tables(
    staging: &Staging,
    src: &Source,
    exps: &[Experiment],
    results: &SweepResults,
) -> Result<()> {
    let swept = SweptColumns::new(&src.plan);
    write_parquet(
        &staging.path("summary.parquet"),
        summary_columns(exps, &swept, &results.rows),
    )?;
    write_parquet(
        &staging.path("trials.parquet"),
        trial_columns(exps, &swept, &results.trials),
    )?;
    Ok(())
}

/// The columns of `summary.parquet`: per point (in order) its metric rows, each with the
/// point's columns, the swept ones, the method and the metric's estimate and spread.
fn summary_columns(
    exps: &[Experiment],
    swept: &SweptColumns,
    rows: &[Vec<MetricRow>],
) -> Vec<Column> {
    let flat: Vec<(usize, &MetricRow)> = rows
        .iter()
        .enumerate()
        .flat_map(|(p, r)| r.iter().map(move |m| (p, m)))
        .collect();
    let point_of: Vec<usize> = flat.iter().map(|(p, _)| *p).collect();
    let mut cols = point_columns(&point_of, exps);
    cols.extend(swept.columns(&point_of));
    cols.push(Column::new(
        "method".into(),
        flat.iter()
            .map(|(p, r)| exps[*p].methods[r.method].name())
            .collect::<Vec<_>>(),
    ));
    cols.push(Column::new(
        "oracle".into(),
        flat.iter()
            .map(|(p, r)| exps[*p].methods[r.method].is_oracle())
            .collect::<Vec<_>>(),
    ));
    cols.push(Column::new(
        "metric".into(),
        flat.iter()
            .map(|(_, r)| r.metric.name())
            .collect::<Vec<_>>(),
    ));
    let u = |f: &dyn Fn(&MetricRow) -> usize| {
        flat.iter().map(|(_, r)| f(r) as u32).collect::<Vec<u32>>()
    };
    cols.push(Column::new("trials".into(), u(&|r| r.trials)));
    cols.push(Column::new("diverged".into(), u(&|r| r.diverged)));
    cols.push(Column::new("n".into(), u(&|r| r.n)));
    let f = |f: &dyn Fn(&MetricRow) -> f64| {
        flat.iter()
            .map(|(_, r)| finite(f(r)))
            .collect::<Vec<Option<f64>>>()
    };
    let sp = |g: fn(&sosh_study::stats::Spread) -> f64| {
        flat.iter()
            .map(|(_, r)| r.spread.as_ref().map(g).and_then(finite))
            .collect::<Vec<Option<f64>>>()
    };
    cols.push(Column::new("value".into(), f(&|r| r.value)));
    cols.push(Column::new("low".into(), f(&|r| r.low)));
    cols.push(Column::new("high".into(), f(&|r| r.high)));
    cols.push(Column::new("mean".into(), sp(|s| s.mean)));
    cols.push(Column::new("ci_low".into(), sp(|s| s.ci_low)));
    cols.push(Column::new("ci_high".into(), sp(|s| s.ci_high)));
    cols.push(Column::new("median".into(), sp(|s| s.median)));
    cols.push(Column::new("q1".into(), sp(|s| s.q1)));
    cols.push(Column::new("q3".into(), sp(|s| s.q3)));
    cols
}

/// The columns of `trials.parquet`: per trial the point's columns, the swept ones, the
/// method, divergence, the curve metrics and the detection counts.
fn trial_columns(exps: &[Experiment], swept: &SweptColumns, trials: &[TrialRow]) -> Vec<Column> {
    let point_of: Vec<usize> = trials.iter().map(|t| t.point).collect();
    let mut cols = point_columns(&point_of, exps);
    cols.extend(swept.columns(&point_of));
    cols.push(Column::new(
        "method".into(),
        trials
            .iter()
            .map(|t| exps[t.point].methods[t.method].name())
            .collect::<Vec<_>>(),
    ));
    cols.push(Column::new(
        "trial".into(),
        trials.iter().map(|t| t.trial as u32).collect::<Vec<_>>(),
    ));
    cols.push(Column::new(
        "diverged".into(),
        trials
            .iter()
            .map(|t| t.diverged_at.is_some())
            .collect::<Vec<_>>(),
    ));
    cols.push(Column::new(
        "diverged_at".into(),
        trials
            .iter()
            .map(|t| t.diverged_at.map(|d| d as u32))
            .collect::<Vec<_>>(),
    ));
    cols.extend(metric_columns(trials));
    cols.extend(detection_columns(trials));
    cols
}

/// A column per curve metric of `trials`, null where not finite.
fn metric_columns(trials: &[TrialRow]) -> Vec<Column> {
    Metric::CURVE
        .into_iter()
        .map(|metric| {
            let values = trials.iter().map(|t| t.metric(metric).and_then(finite));
            if metric == Metric::T1 {
                // A step index, UInt32 as in a run's trials.parquet (null where never reached).
                Column::new(
                    metric.name().into(),
                    values.map(|v| v.map(|k| k as u32)).collect::<Vec<_>>(),
                )
            } else {
                Column::new(metric.name().into(), values.collect::<Vec<_>>())
            }
        })
        .collect()
}

/// The detection columns of `trials`: attacked-neighbour pairs, detected fraction, mean
/// delay and false-alarm rate (null without a detection study or where not finite).
fn detection_columns(trials: &[TrialRow]) -> Vec<Column> {
    let det = |f: fn(&DetectionCounts) -> f64| {
        trials
            .iter()
            .map(|t| t.detection.as_ref().map(f).and_then(finite))
            .collect::<Vec<Option<f64>>>()
    };
    vec![
        Column::new(
            "detection_pairs".into(),
            trials
                .iter()
                .map(|t| t.detection.map(|d| d.pairs as u32))
                .collect::<Vec<_>>(),
        ),
        Column::new("detected".into(), det(DetectionCounts::detected_fraction)),
        Column::new("delay".into(), det(DetectionCounts::delay_mean)),
        Column::new(
            "false_alarms".into(),
            det(DetectionCounts::false_alarm_rate),
        ),
    ]
}

fn point_columns(point_of: &[usize], exps: &[Experiment]) -> Vec<Column> {
    vec![
        Column::new(
            "point".into(),
            point_of.iter().map(|&p| p as u32).collect::<Vec<_>>(),
        ),
        Column::new(
            "graph".into(),
            point_of
                .iter()
                .map(|&p| exps[p].config.graph.label())
                .collect::<Vec<_>>(),
        ),
        Column::new(
            "n_agents".into(),
            point_of
                .iter()
                .map(|&p| exps[p].graph.n_nodes() as u32)
                .collect::<Vec<_>>(),
        ),
    ]
}
