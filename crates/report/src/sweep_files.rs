//! The files of an experiment sweep from its result tables: `summary.parquet` and
//! `trials.parquet` (a typed column per swept scalar), `summary.md` (per metric a table of
//! points by method with the best method), `findings.md` (rendered from
//! [`sosh_study::Findings`]) and the faceted figures, one per metric.

use std::collections::BTreeMap;
use std::fs;
use std::path::PathBuf;

use anyhow::{Context, Result};
use polars::prelude::Column;
use sosh_sim::sweep::{DetectionCounts, Plan, SweepErrorKind};
use sosh_sim::{Experiment, SweepError};
use sosh_study::{
    Findings, Metric, MetricFindings, MetricRow, Source, SweepResults, Threshold, best_of,
    value_text,
};

use crate::export::{Provenance, Staging, sanitize, write_parquet};
use crate::sweep_plot::{self, Facets, Line, Panel, XAxis};

// ---------------------------------------------------------------------------------------------
// Typed columns of swept values

#[derive(Debug, Clone, PartialEq)]
enum Cell {
    Int(i64),
    Float(f64),
    Str(String),
    Bool(bool),
}

/// Swept values flattened to named scalar cells: tables by key, arrays by index.
fn flatten(name: &str, v: &toml::Value, out: &mut Vec<(String, Cell)>) {
    match v {
        toml::Value::Integer(i) => out.push((name.into(), Cell::Int(*i))),
        toml::Value::Float(x) => out.push((name.into(), Cell::Float(*x))),
        toml::Value::String(s) => out.push((name.into(), Cell::Str(s.clone()))),
        toml::Value::Boolean(b) => out.push((name.into(), Cell::Bool(*b))),
        toml::Value::Datetime(d) => out.push((name.into(), Cell::Str(d.to_string()))),
        toml::Value::Table(t) => {
            for (k, x) in t {
                flatten(&format!("{name}.{k}"), x, out);
            }
        }
        toml::Value::Array(a) => {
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
struct SweptColumns {
    names: Vec<String>,
    cells: Vec<Vec<Option<Cell>>>,
}

impl SweptColumns {
    fn new(plan: &Plan) -> Self {
        let mut names: Vec<String> = Vec::new();
        let mut per_point: Vec<BTreeMap<String, Cell>> = Vec::new();
        for p in &plan.points {
            let mut flat = Vec::new();
            let mut a = 0;
            for (axis_i, axis) in plan.axes.iter().enumerate() {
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
                let k = if FIXED.contains(&k.as_str()) {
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
    fn columns(&self, point_of_row: &[usize]) -> Vec<Column> {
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

/// Writes summary.parquet, trials.parquet, summary.md, findings.md, the figures and the
/// provenance `prov` (with the time taken to write) into `staging` and switches it in; returns
/// the files written.
pub fn write_sweep(
    staging: Staging,
    src: &Source,
    exps: &[Experiment],
    results: &SweepResults,
    mut prov: Provenance,
) -> Result<Vec<PathBuf>> {
    let started = std::time::Instant::now();
    let (rows, trials) = (&results.rows[..], &results.trials[..]);
    let swept = SweptColumns::new(&src.plan);

    // summary.parquet
    let flat: Vec<(usize, &MetricRow)> = rows
        .iter()
        .enumerate()
        .flat_map(|(p, r)| r.iter().map(move |m| (p, m)))
        .collect();
    let point_of: Vec<usize> = flat.iter().map(|(p, _)| *p).collect();
    let mut cols = point_columns(&point_of, exps);
    cols.extend(swept.columns(&point_of));
    let name_of = |p: usize, m: usize| exps[p].methods[m].name();
    cols.push(Column::new(
        "method".into(),
        flat.iter()
            .map(|(p, r)| name_of(*p, r.method))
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
    let sp = |g: fn(&sosh_sim::stats::Spread) -> f64| {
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
    write_parquet(&staging.path("summary.parquet"), cols)?;

    // trials.parquet
    let point_of: Vec<usize> = trials.iter().map(|t| t.point).collect();
    let mut cols = point_columns(&point_of, exps);
    cols.extend(swept.columns(&point_of));
    cols.push(Column::new(
        "method".into(),
        trials
            .iter()
            .map(|t| name_of(t.point, t.method))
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
    for metric in Metric::CURVE {
        cols.push(Column::new(
            metric.name().into(),
            trials
                .iter()
                .map(|t| t.metric(metric).and_then(finite))
                .collect::<Vec<_>>(),
        ));
    }
    let det = |f: fn(&DetectionCounts) -> f64| {
        trials
            .iter()
            .map(|t| t.detection.as_ref().map(f).and_then(finite))
            .collect::<Vec<Option<f64>>>()
    };
    cols.push(Column::new(
        "detection_pairs".into(),
        trials
            .iter()
            .map(|t| t.detection.map(|d| d.pairs as u32))
            .collect::<Vec<_>>(),
    ));
    cols.push(Column::new(
        "detected".into(),
        det(DetectionCounts::detected_fraction),
    ));
    cols.push(Column::new(
        "delay".into(),
        det(DetectionCounts::delay_mean),
    ));
    cols.push(Column::new(
        "false_alarms".into(),
        det(DetectionCounts::false_alarm_rate),
    ));
    write_parquet(&staging.path("trials.parquet"), cols)?;

    let md = render_markdown(src, exps, rows);
    fs::write(staging.path("summary.md"), &md).context("writing summary.md")?;
    let findings = render_findings(src, &Findings::new(src, exps, rows, FINDINGS_GROUPS));
    fs::write(staging.path("findings.md"), &findings).context("writing findings.md")?;
    plot_metrics(&staging, src, exps, rows)?;
    prov.timings
        .push(("write", started.elapsed().as_secs_f64()));
    prov.write(staging.dir())?;
    staging.commit()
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

fn fmt_v(v: f64) -> String {
    if v.is_nan() {
        "–".into()
    } else if v.is_infinite() {
        "never".into()
    } else {
        sweep_plot::fmt_tick(v)
    }
}

/// The best method of a point (whose experiment is `exp` and metric rows `rows`) for
/// `metric` by [`best_of`], with its ties: `name`, `name (tie: a, b)` or
/// `none (all diverged)`.
pub fn winner_text(exp: &Experiment, rows: &[MetricRow], metric: Metric) -> String {
    let Some(b) = best_of(exp, rows, metric) else {
        return "none (all diverged)".into();
    };
    let name = |m: usize| exp.methods[m].name();
    if b.ties.is_empty() {
        name(b.best)
    } else {
        let ties: Vec<String> = b.ties.iter().map(|&m| name(m)).collect();
        format!("{} (tie: {})", name(b.best), ties.join(", "))
    }
}

/// Largest number of points listed in summary.md tables.
const MD_POINTS: usize = 200;

/// Renders summary.md: per metric a table of points by method, each value with its
/// interval, and for the metrics that rank methods the best one ([`winner_text`]).
pub fn render_markdown(src: &Source, exps: &[Experiment], rows: &[Vec<MetricRow>]) -> String {
    let plan = &src.plan;
    let mut s = format!("# Sweep `{}`\n\n", src.name);
    let e0 = &exps[0];
    s.push_str(&format!(
        "{} points; base seed {}, trial t of every point draws from stream t (common random numbers). Axes, outermost first: {}.\n\n",
        plan.points.len(),
        e0.config.seed,
        plan.axes
            .iter()
            .map(|a| format!("`{}` ({} values)", a.paths.join(" + "), a.values.len()))
            .collect::<Vec<_>>()
            .join(", ")
    ));
    s.push_str("Values: V100, Vinf, AUC and T1 are the metrics of the trial-mean curve with a bootstrap 95% interval; `diverged` is the fraction of diverged trials; `detected`, `delay` (steps) and `false_alarms` (per agent-step) are trial means with a Student-t 95% interval. Oracles are marked †.\n\n");
    let methods: Vec<String> = e0.methods.iter().map(|m| m.name()).collect();
    let same_methods = exps.iter().all(|e| {
        e.methods
            .iter()
            .map(|m| m.name())
            .eq(methods.iter().cloned())
    });
    let header_axes: Vec<String> = plan.axes.iter().map(|a| a.paths.join(" + ")).collect();
    for q in Metric::ALL {
        if !rows.iter().flatten().any(|r| r.metric == q) {
            continue;
        }
        s.push_str(&format!("## {q}\n\n"));
        if same_methods {
            let cols: Vec<String> = e0
                .methods
                .iter()
                .map(|m| format!("{}{}", m.name(), if m.is_oracle() { "†" } else { "" }))
                .collect();
            s.push_str(&format!(
                "| {} | {} |",
                header_axes.join(" | "),
                cols.join(" | ")
            ));
            if q.ranks_methods() {
                s.push_str(" best |");
            }
            s.push('\n');
            s.push_str(&format!(
                "|{}\n",
                "---|".repeat(header_axes.len() + cols.len() + usize::from(q.ranks_methods()))
            ));
            for (p, r) in rows.iter().enumerate().take(MD_POINTS) {
                let cells: Vec<String> = (0..methods.len())
                    .map(|m| {
                        r.iter()
                            .find(|x| x.method == m && x.metric == q)
                            .map(|x| {
                                if x.low.is_finite() && x.high.is_finite() {
                                    format!(
                                        "{} [{}, {}]",
                                        fmt_v(x.value),
                                        fmt_v(x.low),
                                        fmt_v(x.high)
                                    )
                                } else {
                                    fmt_v(x.value)
                                }
                            })
                            .unwrap_or_else(|| "".into())
                    })
                    .collect();
                s.push_str(&format!(
                    "| {} | {} |",
                    src.point_text(p),
                    cells.join(" | ")
                ));
                if q.ranks_methods() {
                    s.push_str(&format!(" {} |", winner_text(&exps[p], r, q)));
                }
                s.push('\n');
            }
        } else {
            s.push_str("| point | method | value | interval |\n|---|---|---|---|\n");
            for (p, r) in rows.iter().enumerate().take(MD_POINTS) {
                for x in r.iter().filter(|x| x.metric == q) {
                    s.push_str(&format!(
                        "| {} | {} | {} | [{}, {}] |\n",
                        src.point_text(p),
                        exps[p].methods[x.method].name(),
                        fmt_v(x.value),
                        fmt_v(x.low),
                        fmt_v(x.high)
                    ));
                }
            }
        }
        if rows.len() > MD_POINTS {
            s.push_str(&format!(
                "\n({} more points in summary.parquet)\n",
                rows.len() - MD_POINTS
            ));
        }
        s.push('\n');
    }
    s
}

/// Largest number of value combinations of the axes after the first listed in findings.md.
const FINDINGS_GROUPS: usize = 100;

/// A value to three significant digits: fixed for 1e-3 <= |v| < 1e4, else scientific
/// (`7.03e-5`), trailing zeros dropped; NaN is `–` and +∞ (T1 not reached) `never`.
pub fn sig3(v: f64) -> String {
    fn trim(s: &str) -> String {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s.to_string()
        }
    }
    if v.is_nan() {
        return "–".into();
    }
    if v.is_infinite() {
        return if v > 0.0 { "never" } else { "-inf" }.into();
    }
    if v == 0.0 {
        return "0".into();
    }
    // The exponent after rounding to three digits (9.996 is 1.00e1).
    let sci = format!("{v:.2e}");
    let (mantissa, exp) = sci.split_once('e').unwrap_or((&sci, "0"));
    let e: i32 = exp.parse().unwrap_or(0);
    if (-3..4).contains(&e) {
        let decimals = (2 - e).max(0) as usize;
        trim(&format!("{v:.decimals$}"))
    } else {
        format!("{}e{e}", trim(mantissa))
    }
}

/// The positions where `on` holds, as ranges of first-axis values (`1.5–3.0, 5.0`), or
/// `every value`.
pub fn spans(xs: &[String], on: &[bool]) -> String {
    if !on.is_empty() && on.iter().all(|&b| b) {
        return "every value".into();
    }
    let mut parts = Vec::new();
    let mut i = 0;
    while i < on.len() {
        if !on[i] {
            i += 1;
            continue;
        }
        let mut j = i;
        while j + 1 < on.len() && on[j + 1] {
            j += 1;
        }
        parts.push(if i == j {
            xs[i].clone()
        } else {
            format!("{}–{}", xs[i], xs[j])
        });
        i = j + 1;
    }
    parts.join(", ")
}

/// `from X on`, or `at every value` when it holds from the first.
fn from_text(xs: &[String], i: usize) -> String {
    if i == 0 {
        "at every value".into()
    } else {
        format!("from {} on", xs[i])
    }
}

/// A threshold as findings.md states it (`xs` the group's first-axis values).
fn threshold_text(t: &Threshold, xs: &[String]) -> String {
    match t {
        Threshold::FirstDiverged { at, value } => {
            format!("first diverged trials at {} ({})", xs[*at], sig3(*value))
        }
        Threshold::AllDiverge { from } => format!("all trials diverge {}", from_text(xs, *from)),
        Threshold::BelowOne { at, value } => {
            format!("below 1 first at {} ({})", xs[*at], sig3(*value))
        }
        Threshold::NothingDetected { from } => {
            format!("nothing detected {}", from_text(xs, *from))
        }
        Threshold::NoFalseAlarms { from } => format!("0 {}", from_text(xs, *from)),
        Threshold::AllTrialsDiverged { at } => {
            format!("all trials diverged at {}", spans(xs, at))
        }
        Threshold::NoValue { at } => format!("no value at {}", spans(xs, at)),
    }
}

/// The `## <metric>` section of findings.md (without its heading).
fn findings_section(src: &Source, findings: &Findings, mf: &MetricFindings) -> String {
    let plan = &src.plan;
    let x_name = plan.axes[0].paths.join(" + ");
    let metric = mf.metric;
    let label = metric.label();
    let mut s = label[..1].to_uppercase() + &label[1..];
    s.push_str(if metric.higher_is_better() {
        ", higher is better.\n\n"
    } else {
        ", lower is better.\n\n"
    });
    if mf.none_diverged {
        s.push_str("No trial diverged at any point.");
        return s;
    }
    let other_axes: Vec<String> = plan.axes[1..].iter().map(|a| a.paths.join(" + ")).collect();
    let mut header = other_axes.clone();
    let (first, last) = findings
        .groups
        .first()
        .map_or((String::new(), String::new()), |g| {
            (g.xs[0].clone(), g.xs[g.xs.len() - 1].clone())
        });
    header.extend([
        "method".to_string(),
        format!("at {first}"),
        format!("at {last}"),
        "min (at)".into(),
        "max (at)".into(),
        "trend".into(),
        "thresholds".into(),
    ]);
    s.push_str(&format!(
        "Along `{x_name}`, per method{}:\n\n",
        if other_axes.is_empty() {
            String::new()
        } else {
            format!(" and value of `{}`", other_axes.join("`, `"))
        }
    ));
    s.push_str(&format!(
        "| {} |\n|{}\n",
        header.join(" | "),
        "---|".repeat(header.len())
    ));
    let mut best_lines = Vec::new();
    for (g, gf) in findings.groups.iter().zip(&mf.groups) {
        let xs = &g.xs;
        for m in &gf.methods {
            let constant = m.trend == Some(sosh_study::Trend::Constant);
            let extreme = |e: Option<(usize, f64)>| match e {
                None => "–".to_string(),
                Some((_, v)) if constant => sig3(v),
                Some((i, v)) => format!("{} ({})", sig3(v), xs[i]),
            };
            let thresholds: Vec<String> =
                m.thresholds.iter().map(|t| threshold_text(t, xs)).collect();
            let mut line: Vec<String> = g.label.clone();
            line.extend([
                format!("{}{}", m.name, if m.oracle { "†" } else { "" }),
                sig3(m.values[0]),
                sig3(m.values[m.values.len() - 1]),
                extreme(m.min),
                extreme(m.max),
                m.trend.map_or("–", sosh_study::Trend::text).into(),
                thresholds.join("; "),
            ]);
            s.push_str(&format!("| {} |\n", line.join(" | ")));
        }
        if let Some(runs) = &gf.best {
            let runs: Vec<String> = runs
                .iter()
                .map(|r| {
                    let at: Vec<bool> = (0..xs.len())
                        .map(|k| (r.first..=r.last).contains(&k))
                        .collect();
                    let who = match &r.methods {
                        None => "no non-oracle value (all diverged)".to_string(),
                        Some(set) if set.len() == 1 => set[0].clone(),
                        Some(set) => format!("tie of {}", set.join(", ")),
                    };
                    format!("{}: {who}", spans(xs, &at))
                })
                .collect();
            let label = if g.label.is_empty() {
                String::new()
            } else {
                format!(
                    "{}: ",
                    other_axes
                        .iter()
                        .zip(&g.label)
                        .map(|(a, v)| format!("`{a}` = {v}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            };
            best_lines.push(format!("- {label}{}", runs.join("; ")));
        }
    }
    if mf.omitted {
        s.push_str(&format!(
            "\nRows not listed: no diverged trial at any value of `{x_name}`.\n"
        ));
    }
    if findings.groups.len() > mf.groups.len() {
        s.push_str(&format!(
            "\n({} more values of `{}` in summary.parquet.)\n",
            findings.groups.len() - mf.groups.len(),
            other_axes.join("`, `")
        ));
    }
    if !best_lines.is_empty() {
        s.push_str(&format!(
            "\nBest along `{x_name}` (the non-oracle method with the lowest value; methods whose interval overlaps it tie):\n\n{}\n",
            best_lines.join("\n")
        ));
    }
    s.trim_end().to_string()
}

/// Renders findings.md: per metric of the sweep, where each method starts and ends along the
/// first axis, its range, trend and thresholds, and the best method per point by
/// summary.md's rule ([`best_of`]), all from `findings`.
pub fn render_findings(src: &Source, findings: &Findings) -> String {
    let plan = &src.plan;
    let a0 = &plan.axes[0];
    let mut s = format!("# Findings: sweep `{}`\n\n", src.name);
    s.push_str(&format!(
        "Generated from the summary rows that also make summary.parquet and summary.md (nothing here is typed by hand); values to three significant digits. {} points: `{}` ({} values, {}–{}){}. Per metric and method: the value at the first and the last value of `{}`, the smallest and largest value (at the first value where it occurs), whether the values are constant, non-decreasing, non-increasing or not monotone along it, and thresholds: for `diverged` the first diverged trials and from where all trials diverge, for `detected` the first miss and from where nothing is detected, for `false_alarms` from where none are left, and where a method has no value. Oracles are marked †.\n",
        plan.points.len(),
        a0.paths.join(" + "),
        a0.values.len(),
        value_text(a0, 0),
        value_text(a0, a0.values.len() - 1),
        plan.axes[1..]
            .iter()
            .map(|a| format!(" × `{}` ({} values)", a.paths.join(" + "), a.values.len()))
            .collect::<String>(),
        a0.paths.join(" + "),
    ));
    for mf in &findings.metrics {
        let body = findings_section(src, findings, mf);
        s.push_str(&format!("\n## {}\n\n{body}\n", mf.metric));
    }
    s
}

/// Largest number of panels in one figure.
const MAX_PANELS: usize = 12;

/// One figure per metric (and per value combination of the third and later axes): the metric
/// against the first axis, one line per method, one panel per value of the second axis.
fn plot_metrics(
    staging: &Staging,
    src: &Source,
    exps: &[Experiment],
    rows: &[Vec<MetricRow>],
) -> Result<()> {
    let plan = &src.plan;
    let a0 = &plan.axes[0];
    let numeric: Option<Vec<f64>> = a0
        .values
        .iter()
        .map(|v| match &v[0] {
            toml::Value::Integer(i) => Some(*i as f64),
            toml::Value::Float(x) => Some(*x),
            _ => None,
        })
        .collect();
    let numeric = numeric.filter(|_| a0.labels.is_none());
    let x_of = |j: usize| numeric.as_ref().map_or(j as f64, |v| v[j]);
    let x_axis = match &numeric {
        Some(v) => XAxis::Numeric {
            log: sweep_plot::spans_decades(v.iter().copied()),
        },
        None => XAxis::Categories((0..a0.values.len()).map(|j| value_text(a0, j)).collect()),
    };
    // Figures for every combination of the axes after the second.
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for p in &plan.points {
        let rest = p.picks.iter().skip(2).copied().collect::<Vec<_>>();
        if !groups.contains(&rest) {
            groups.push(rest);
        }
    }
    let facet_values = plan.axes.get(1).map_or(1, |a| a.values.len());
    // At most MAX_PANELS panels, evenly spaced over the second axis (all are in the tables).
    let facets: Vec<usize> = if facet_values <= MAX_PANELS {
        (0..facet_values).collect()
    } else {
        (0..MAX_PANELS)
            .map(|k| k * (facet_values - 1) / (MAX_PANELS - 1))
            .collect()
    };
    let method_names: Vec<String> = exps[0].methods.iter().map(|m| m.name()).collect();
    for q in Metric::ALL {
        let metric = q.name();
        if !rows.iter().flatten().any(|r| r.metric == q) {
            continue;
        }
        for rest in &groups {
            let mut panels = Vec::new();
            for f in facets.iter().copied() {
                let pts: Vec<usize> = plan
                    .points
                    .iter()
                    .filter(|p| p.picks.iter().skip(2).eq(rest.iter()))
                    .filter(|p| p.picks.get(1).is_none_or(|&x| x == f))
                    .map(|p| p.index)
                    .collect();
                let lines: Vec<Line> = method_names
                    .iter()
                    .enumerate()
                    .map(|(m, name)| Line {
                        label: name.clone(),
                        points: pts
                            .iter()
                            .filter_map(|&p| {
                                let r = rows[p].iter().find(|r| r.method == m && r.metric == q)?;
                                Some((x_of(plan.points[p].picks[0]), r.value, r.low, r.high))
                            })
                            .collect(),
                    })
                    .filter(|l| !l.points.is_empty())
                    .collect();
                let title = plan.axes.get(1).map_or(String::new(), |a| {
                    format!("{} = {}", a.paths.join(" + "), value_text(a, f))
                });
                panels.push(Panel { title, lines });
            }
            if panels.iter().all(|p| p.lines.is_empty()) {
                continue;
            }
            let rest_text = rest_texts(plan, rest);
            let mut title = format!("{}: {metric}", src.name);
            if facets.len() < facet_values {
                title.push_str(&format!(" ({} of {} panels)", facets.len(), facet_values));
            }
            let mut stem = metric.to_string();
            if !rest_text.is_empty() {
                title.push_str(&format!(" ({})", rest_text.join(", ")));
                stem.push('_');
                stem.push_str(&rest_text.join("_"));
            }
            let fig = Facets {
                title,
                x_label: a0.paths.join(" + "),
                y_label: q.label().into(),
                x: x_axis.clone(),
                panels,
            };
            sweep_plot::facets(&staging.path(&sanitize(&stem)), &fig)?;
        }
    }
    Ok(())
}

/// The values of the third and later axes of a figure, as in its title and file name.
fn rest_texts(plan: &Plan, rest: &[usize]) -> Vec<String> {
    rest.iter()
        .enumerate()
        .map(|(k, &j)| value_text(&plan.axes[k + 2], j))
        .collect()
}

/// Longest file name the figures may have (most filesystems allow 255 bytes).
const MAX_FILE_NAME: usize = 240;

/// Checks, before anything runs, that every figure file name (`<metric>_<values of the third
/// and later axes>.svg`) fits the filesystem and that no two figures share one.
pub fn check_figure_names(plan: &Plan) -> Result<(), SweepError> {
    let longest_metric = Metric::ALL
        .iter()
        .map(|m| m.name().len())
        .max()
        .unwrap_or(0);
    let mut seen: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    for p in &plan.points {
        let rest: Vec<usize> = p.picks.iter().skip(2).copied().collect();
        if rest.is_empty() {
            return Ok(());
        }
        let stem = sanitize(&rest_texts(plan, &rest).join("_"));
        let key = || {
            // The axis with the longest value text is the one to shorten.
            let k = (0..rest.len())
                .max_by_key(|&k| value_text(&plan.axes[k + 2], rest[k]).len())
                .unwrap_or(0);
            let what = if plan.axes[k + 2].labels.is_some() {
                "labels"
            } else {
                "values"
            };
            format!("axis[{}].{what}[{}]", k + 2, rest[k])
        };
        let len = longest_metric + 1 + stem.len() + ".svg".len();
        if len > MAX_FILE_NAME {
            return Err(SweepError {
                key: key(),
                kind: SweepErrorKind::Invalid(format!(
                    "gives figure file names of {len} bytes (\"<metric>_{stem}.svg\"), at most {MAX_FILE_NAME}; shorten or label the values"
                )),
            });
        }
        match seen.get(&stem) {
            Some(other) if *other != rest => {
                return Err(SweepError {
                    key: key(),
                    kind: SweepErrorKind::Invalid(format!(
                        "two figures would share the file name \"<metric>_{stem}.svg\"; give the values distinct labels"
                    )),
                });
            }
            _ => {
                seen.insert(stem, rest);
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn three_significant_digits() {
        for (v, text) in [
            (1.44, "1.44"),
            (0.125, "0.125"),
            (511.614, "512"),
            (1600.0, "1600"),
            (0.004021, "0.00402"),
            (1.0 / 30.0, "0.0333"),
            (1.0, "1"),
            (0.9, "0.9"),
            (7.0349e-5, "7.03e-5"),
            (1.5632e7, "1.56e7"),
            (9.996, "10"),
            (9999.6, "1e4"),
            (0.0, "0"),
            (f64::NAN, "–"),
            (f64::INFINITY, "never"),
        ] {
            assert_eq!(sig3(v), text, "{v}");
        }
    }

    #[test]
    fn spans_and_thresholds_as_text() {
        let xs: Vec<String> = ["1", "2", "3", "4", "5"].map(String::from).into();
        assert_eq!(spans(&xs, &[true, true, false, true, false]), "1–2, 4");
        assert_eq!(spans(&xs, &[true; 5]), "every value");
        assert_eq!(spans(&xs, &[false, false, false, false, true]), "5");
        assert_eq!(from_text(&xs, 0), "at every value");
        assert_eq!(from_text(&xs, 3), "from 4 on");
        let text = |t: Threshold| threshold_text(&t, &xs);
        assert_eq!(
            text(Threshold::FirstDiverged { at: 1, value: 0.1 }),
            "first diverged trials at 2 (0.1)"
        );
        assert_eq!(
            text(Threshold::AllDiverge { from: 2 }),
            "all trials diverge from 3 on"
        );
        assert_eq!(
            text(Threshold::BelowOne { at: 1, value: 0.5 }),
            "below 1 first at 2 (0.5)"
        );
        assert_eq!(
            text(Threshold::NothingDetected { from: 0 }),
            "nothing detected at every value"
        );
        assert_eq!(text(Threshold::NoFalseAlarms { from: 4 }), "0 from 5 on");
        assert_eq!(
            text(Threshold::AllTrialsDiverged {
                at: vec![false, true, true, false, false]
            }),
            "all trials diverged at 2–3"
        );
        assert_eq!(
            text(Threshold::NoValue {
                at: vec![false, false, false, false, true]
            }),
            "no value at 5"
        );
    }
}
