//! The figures of a sweep: per metric (and value combination of the third and later axes) a
//! grid of panels of the metric against the first axis, one line per method with its Monte
//! Carlo interval as a band, one panel per value of the second axis; and the check of their
//! file names. They are drawn by [`crate::plot`] like every other figure: each method keeps
//! its palette colour (its position in the config) in every figure of the sweep, the legend
//! is one key above the grid, axes stay within the metric's feasible range and are named in
//! words (`labels.rs`).

use std::collections::BTreeMap;

use anyhow::Result;
use sosh_config::SweepError;
use sosh_config::sweep::{Plan, SweepErrorKind};
use sosh_study::Experiment;
use sosh_study::{Metric, MetricRow, Source, value_text};

use super::labels::axis_names;
use crate::export::{Staging, sanitize};
use crate::plot::{self, Bounds, Curve, Legend, Panel, PanelChart, XScale, spans_decades};

/// Largest number of panels in one figure.
const MAX_PANELS: usize = 12;

/// The values a metric can take: what its axis and intervals are held to.
pub fn feasible(metric: Metric) -> Bounds {
    match metric {
        Metric::Diverged | Metric::Detected => Bounds::FRACTION,
        Metric::V100
        | Metric::Vinf
        | Metric::Auc
        | Metric::T1
        | Metric::Delay
        | Metric::FalseAlarms => Bounds::NON_NEGATIVE,
    }
}

/// What every figure of one sweep shares: the x axis, the panels' points and names.
struct Layout<'a> {
    plan: &'a Plan,
    /// The first axis' values as numbers, if they all are (and are not labelled).
    numeric: Option<Vec<f64>>,
    /// The first axis' value texts (its categories when not numeric).
    categories: Vec<String>,
    /// Indices of the second axis' values shown as panels.
    facets: Vec<usize>,
    /// Values of the second axis.
    facet_values: usize,
    x_label: String,
    /// Short name of the second axis, for panel titles.
    facet_name: String,
    /// Which methods the swept parameters are set on, for the subtitle.
    owners: String,
}

impl<'a> Layout<'a> {
    fn new(plan: &'a Plan, exp: &Experiment) -> Self {
        let a0 = &plan.axes[0];
        let numeric: Option<Vec<f64>> = a0
            .values
            .iter()
            .map(|v| match &v[0] {
                sosh_config::SweptValue::Integer(i) => Some(*i as f64),
                sosh_config::SweptValue::Float(x) => Some(*x),
                _ => None,
            })
            .collect();
        let numeric = numeric.filter(|_| a0.labels.is_none());
        let facet_values = plan.axes.get(1).map_or(1, |a| a.values.len());
        // At most MAX_PANELS panels, evenly spaced over the second axis (all are in the tables).
        let facets: Vec<usize> = if facet_values <= MAX_PANELS {
            (0..facet_values).collect()
        } else {
            (0..MAX_PANELS)
                .map(|k| k * (facet_values - 1) / (MAX_PANELS - 1))
                .collect()
        };
        let (_, x_label, owners0) = axis_names(&a0.paths, exp);
        let (facet_name, owners1) = plan.axes.get(1).map_or_else(Default::default, |a| {
            let (short, _, owners) = axis_names(&a.paths, exp);
            (short, owners)
        });
        let owners = if owners0 == owners1 || owners1.is_empty() {
            owners0
        } else if owners0.is_empty() {
            owners1
        } else {
            format!("{owners0}; {owners1}")
        };
        Self {
            plan,
            categories: (0..a0.values.len()).map(|j| value_text(a0, j)).collect(),
            numeric,
            facets,
            facet_values,
            x_label,
            facet_name,
            owners,
        }
    }

    fn x_of(&self, j: usize) -> f64 {
        self.numeric.as_ref().map_or(j as f64, |v| v[j])
    }

    fn x_scale(&self) -> XScale<'_> {
        match &self.numeric {
            Some(v) if spans_decades(v.iter().copied()) => XScale::Log,
            Some(_) => XScale::Linear,
            None => XScale::Categories(&self.categories),
        }
    }

    /// The panels of metric `q` for the later-axes combination `rest`: one curve per method
    /// with rows, coloured by the method's position.
    fn panels(
        &self,
        q: Metric,
        rest: &[usize],
        names: &[String],
        rows: &[Vec<MetricRow>],
    ) -> Vec<Panel> {
        let plan = self.plan;
        let mut panels = Vec::new();
        for f in self.facets.iter().copied() {
            let pts: Vec<usize> = plan
                .points
                .iter()
                .filter(|p| p.picks.iter().skip(2).eq(rest.iter()))
                .filter(|p| p.picks.get(1).is_none_or(|&x| x == f))
                .map(|p| p.index)
                .collect();
            let curves: Vec<Curve> = names
                .iter()
                .enumerate()
                .filter_map(|(m, name)| {
                    let found: Vec<(f64, &MetricRow)> = pts
                        .iter()
                        .filter_map(|&p| {
                            let r = rows[p].iter().find(|r| r.method == m && r.metric == q)?;
                            Some((self.x_of(plan.points[p].picks[0]), r))
                        })
                        .collect();
                    (!found.is_empty()).then(|| Curve {
                        // An interval only where there is a value: an undefined mean
                        // (nothing detected) has no interval to show either.
                        band: found
                            .iter()
                            .filter(|(_, r)| r.value.is_finite())
                            .map(|(x, r)| (*x, r.low, r.high))
                            .collect(),
                        color: Some(m),
                        ..Curve::new(
                            name.clone(),
                            found.iter().map(|(x, r)| (*x, r.value)).collect(),
                        )
                    })
                })
                .collect();
            let title = plan.axes.get(1).map_or(String::new(), |a| {
                format!("{} = {}", self.facet_name, value_text(a, f))
            });
            panels.push(Panel {
                title,
                curves,
                note: format!("no {} at any point", q.name()),
            });
        }
        panels
    }
}

/// One figure per metric (and per value combination of the third and later axes): the metric
/// against the first axis, one line per method, one panel per value of the second axis.
pub(super) fn plot_metrics(
    staging: &Staging,
    src: &Source,
    exps: &[Experiment],
    rows: &[Vec<MetricRow>],
) -> Result<()> {
    let plan = &src.plan;
    let layout = Layout::new(plan, &exps[0]);
    // Figures for every combination of the axes after the second.
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for p in &plan.points {
        let rest = p.picks.iter().skip(2).copied().collect::<Vec<_>>();
        if !groups.contains(&rest) {
            groups.push(rest);
        }
    }
    let method_names: Vec<String> = exps[0].methods.iter().map(|m| m.name()).collect();
    for q in Metric::ALL {
        if !rows.iter().flatten().any(|r| r.metric == q) {
            continue;
        }
        for rest in &groups {
            let panels = layout.panels(q, rest, &method_names, rows);
            if panels.iter().all(|p| p.curves.is_empty()) {
                continue;
            }
            let rest_text = rest_texts(plan, rest);
            let mut title = format!("{}: {}", src.name, q.name());
            if layout.facets.len() < layout.facet_values {
                title.push_str(&format!(
                    " ({} of {} panels)",
                    layout.facets.len(),
                    layout.facet_values
                ));
            }
            let mut stem = q.name().to_string();
            if !rest_text.is_empty() {
                title.push_str(&format!(" ({})", rest_text.join(", ")));
                stem.push('_');
                stem.push_str(&rest_text.join("_"));
            }
            let bounds = feasible(q);
            let log_y = bounds.hi.is_infinite()
                && spans_decades(
                    panels
                        .iter()
                        .flat_map(|p| &p.curves)
                        .flat_map(|c| c.points.iter().map(|p| p.1)),
                );
            let subtitle = subtitle(log_y, &layout.owners);
            let columns = match panels.len() {
                0 | 1 => 1,
                2..=4 => 2,
                _ => 3,
            };
            plot::panel_chart(
                &staging.path(&sanitize(&stem)),
                &PanelChart {
                    title: &title,
                    subtitle: &subtitle,
                    x_label: &layout.x_label,
                    y_label: q.label(),
                    log_y,
                    columns,
                    shared_y: true,
                    panels: &panels,
                    x_scale: layout.x_scale(),
                    y_bounds: bounds,
                    legend: Legend::Shared,
                    ..PanelChart::default()
                },
            )?;
        }
    }
    Ok(())
}

/// How to read a sweep figure, and which methods the swept parameters are set on.
fn subtitle(log_y: bool, owners: &str) -> String {
    let mut s = String::from("lines: value per point · bands: 95 % Monte Carlo interval");
    if log_y {
        s.push_str(" · log scale");
    }
    if !owners.is_empty() {
        s.push_str(&format!(" · set on {owners}"));
    }
    s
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

    const BASE: &str = r#"
name = "colours"
seed = 1
trials = 2
steps = 20
dt = 0.05

[graph]
kind = "complete"
n = 4

[formation]
kind = "polygon"
radius = 1.0

[initial]
low = -0.5
high = 1.5

[attack]
agents = [1]
kind = "bias"
vector = [1.0, 1.0]
start = 5

[metrics]
v_at = 10
steady_window = [15, 19]
auc_end = 10
settle_fraction = 0.01
bootstrap = 10

[[method]]
kind = "none"

[[method]]
kind = "huber"
c = 1.0

[[method]]
kind = "sosh_oracle"
gamma = 0.3
m = 0.5
"#;

    const SWEEP: &str = r#"
base = "base.toml"

[[axis]]
path = "method.2.gamma"
values = [0.1, 0.5, 0.9]

[[axis]]
path = "method.1.c"
values = [0.5, 2.0]
"#;

    fn row(method: usize, value: f64) -> MetricRow {
        MetricRow {
            method,
            metric: Metric::V100,
            trials: 2,
            diverged: 0,
            n: 2,
            value,
            low: value - 1.0,
            high: value + 1.0,
            spread: None,
        }
    }

    #[test]
    fn methods_keep_their_colour_and_axes_read_as_words() {
        let src = Source::from_texts("colours", SWEEP, BASE).unwrap();
        let exps = src.validate(&|| {}).unwrap();
        let names: Vec<String> = exps[0].methods.iter().map(|m| m.name()).collect();
        // Method 0 has no value anywhere in the second panel, method 1 none in the first:
        // the others must not shift into their colours.
        let rows: Vec<Vec<MetricRow>> = src
            .plan
            .points
            .iter()
            .map(|p| {
                let facet = p.picks[1];
                (0..3)
                    .filter(|&m| !(m == 0 && facet == 1 || m == 1 && facet == 0))
                    .map(|m| row(m, 1.0 + m as f64))
                    .collect()
            })
            .collect();
        let layout = Layout::new(&src.plan, &exps[0]);
        let panels = layout.panels(Metric::V100, &[], &names, &rows);
        assert_eq!(panels.len(), 2);
        for p in &panels {
            for c in &p.curves {
                let m = names.iter().position(|n| *n == c.label).unwrap();
                assert_eq!(c.color, Some(m), "{} in {}", c.label, p.title);
            }
        }
        assert_eq!(layout.x_label, "γ (hallucination gain)");
        assert_eq!(panels[0].title, "c = 0.5");
        assert!(layout.owners.contains("sosh_oracle") && layout.owners.contains("huber"));
        assert!(!layout.x_label.contains("method."));
    }

    #[test]
    fn metrics_have_feasible_ranges() {
        assert_eq!(feasible(Metric::Detected), Bounds::FRACTION);
        assert_eq!(feasible(Metric::Diverged), Bounds::FRACTION);
        assert_eq!(feasible(Metric::Delay), Bounds::NON_NEGATIVE);
        for m in Metric::ALL {
            assert!(feasible(m).lo >= 0.0, "{m:?}");
        }
    }
}
