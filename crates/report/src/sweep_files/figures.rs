//! The figures of a sweep: per metric (and value combination of the third and later axes) a
//! faceted figure of the metric against the first axis, and the check of their file names.

use std::collections::BTreeMap;

use anyhow::Result;
use sosh_sim::Experiment;
use sosh_sim::SweepError;
use sosh_sim::sweep::{Plan, SweepErrorKind};
use sosh_study::{Metric, MetricRow, Source, value_text};

use crate::export::{Staging, sanitize};
use crate::sweep_plot::{self, Facets, Line, Panel, XAxis};

/// Largest number of panels in one figure.
const MAX_PANELS: usize = 12;

/// One figure per metric (and per value combination of the third and later axes): the metric
/// against the first axis, one line per method, one panel per value of the second axis.
pub(super) fn plot_metrics(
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
