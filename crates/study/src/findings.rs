//! The findings of a sweep as data: per metric, method and value combination of the axes
//! after the first, where the method starts and ends along the first axis, its range, trend
//! and thresholds of change, and the best method per point with its ties.

use sosh_config::sweep::Plan;
use sosh_sim::Experiment;

use crate::{Metric, MetricRow, Source, best_of, value_text};

/// The points of one value combination of the axes after the first, ordered along the first.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Group {
    /// Value texts of the axes after the first.
    pub label: Vec<String>,
    /// Point per position along the first axis.
    pub points: Vec<usize>,
    /// Value text of the first axis per position.
    pub xs: Vec<String>,
}

/// The groups of `plan` in order of first appearance.
pub fn groups(plan: &Plan) -> Vec<Group> {
    let mut groups: Vec<(Vec<usize>, Group)> = Vec::new();
    for p in &plan.points {
        let rest: Vec<usize> = p.picks[1..].to_vec();
        let i = match groups.iter().position(|(r, _)| *r == rest) {
            Some(i) => i,
            None => {
                let label = rest
                    .iter()
                    .enumerate()
                    .map(|(k, &j)| value_text(&plan.axes[k + 1], j))
                    .collect();
                groups.push((
                    rest,
                    Group {
                        label,
                        points: Vec::new(),
                        xs: Vec::new(),
                    },
                ));
                groups.len() - 1
            }
        };
        groups[i].1.points.push(p.index);
    }
    for (_, g) in &mut groups {
        g.points.sort_by_key(|&p| plan.points[p].picks[0]);
        g.xs = g
            .points
            .iter()
            .map(|&p| value_text(&plan.axes[0], plan.points[p].picks[0]))
            .collect();
    }
    groups.into_iter().map(|(_, g)| g).collect()
}

/// How values change along the first axis (positions without a value skipped).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Trend {
    /// Every value equal.
    Constant,
    /// Never decreasing, not constant.
    NonDecreasing,
    /// Never increasing, not constant.
    NonIncreasing,
    /// Up and down.
    NotMonotone,
}

impl Trend {
    /// The trend of `values`, NaN skipped.
    pub fn of(values: &[f64]) -> Trend {
        let v: Vec<f64> = values.iter().copied().filter(|v| !v.is_nan()).collect();
        let up = v.windows(2).all(|w| w[0] <= w[1]);
        let down = v.windows(2).all(|w| w[0] >= w[1]);
        match (up, down) {
            (true, true) => Trend::Constant,
            (true, false) => Trend::NonDecreasing,
            (false, true) => Trend::NonIncreasing,
            (false, false) => Trend::NotMonotone,
        }
    }

    /// `constant`, `non-decreasing`, `non-increasing` or `not monotone`.
    pub fn text(self) -> &'static str {
        match self {
            Trend::Constant => "constant",
            Trend::NonDecreasing => "non-decreasing",
            Trend::NonIncreasing => "non-increasing",
            Trend::NotMonotone => "not monotone",
        }
    }
}

/// A boundary a method's values cross along the first axis (positions index the group's
/// points), or where it has none.
#[derive(Debug, Clone, PartialEq)]
pub enum Threshold {
    /// `diverged`: the first position with diverged trials (unless all diverge from there).
    FirstDiverged {
        /// Position.
        at: usize,
        /// The fraction there.
        value: f64,
    },
    /// `diverged`: all trials diverge from this position on.
    AllDiverge {
        /// First position.
        from: usize,
    },
    /// `detected`: the first position below 1 (unless nothing is detected from there).
    BelowOne {
        /// Position.
        at: usize,
        /// The fraction there.
        value: f64,
    },
    /// `detected`: nothing detected from this position on.
    NothingDetected {
        /// First position.
        from: usize,
    },
    /// `false_alarms`: none from this position on.
    NoFalseAlarms {
        /// First position.
        from: usize,
    },
    /// A curve metric: the positions where every trial diverged.
    AllTrialsDiverged {
        /// Per position.
        at: Vec<bool>,
    },
    /// The positions without a value (other than those where every trial diverged).
    NoValue {
        /// Per position.
        at: Vec<bool>,
    },
}

/// One method along the first axis within one group.
#[derive(Debug, Clone, PartialEq)]
pub struct MethodFindings {
    /// Method name.
    pub name: String,
    /// Whether it is an oracle.
    pub oracle: bool,
    /// Value per position (NaN where the point has no value).
    pub values: Vec<f64>,
    /// Smallest value and its first position (`None` without values).
    pub min: Option<(usize, f64)>,
    /// Largest value and its first position.
    pub max: Option<(usize, f64)>,
    /// Trend of the values (`None` without values).
    pub trend: Option<Trend>,
    /// Thresholds, in the order the findings list them.
    pub thresholds: Vec<Threshold>,
}

/// A run of consecutive positions with the same best methods.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BestRun {
    /// First position.
    pub first: usize,
    /// Last position (inclusive).
    pub last: usize,
    /// The best method and its ties by name, in method order (`None`: no non-oracle has a
    /// value, all diverged).
    pub methods: Option<Vec<String>>,
}

/// One group of one metric.
#[derive(Debug, Clone, PartialEq)]
pub struct GroupFindings {
    /// Methods by name in order of first appearance within the group (those with no row of
    /// the metric, and for `diverged` those that never diverge, left out).
    pub methods: Vec<MethodFindings>,
    /// The best methods along the first axis (curve metrics only).
    pub best: Option<Vec<BestRun>>,
}

/// One metric of the sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricFindings {
    /// The metric.
    pub metric: Metric,
    /// `diverged` only: no trial diverged at any point (the groups are then empty).
    pub none_diverged: bool,
    /// Per examined group, in the order of [`Findings::groups`].
    pub groups: Vec<GroupFindings>,
    /// `diverged` only: some method never diverged along the first axis and is left out.
    pub omitted: bool,
}

/// The findings of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Findings {
    /// Every group of the plan.
    pub groups: Vec<Group>,
    /// The metrics the sweep has rows of, in table order.
    pub metrics: Vec<MetricFindings>,
}

/// The first position from which `pred` holds at every later one.
pub fn from_on(pred: &[bool]) -> Option<usize> {
    let trailing = pred.iter().rev().take_while(|&&b| b).count();
    (trailing > 0).then(|| pred.len() - trailing)
}

/// The thresholds of one method's cells (its row per position) for `metric`.
pub fn thresholds(metric: Metric, cells: &[Option<&MetricRow>]) -> Vec<Threshold> {
    let v: Vec<f64> = cells
        .iter()
        .map(|c| c.map_or(f64::NAN, |r| r.value))
        .collect();
    let mut notes = Vec::new();
    let all_where = |f: &dyn Fn(f64) -> bool| from_on(&v.iter().map(|&x| f(x)).collect::<Vec<_>>());
    match metric {
        Metric::Diverged => {
            let all = all_where(&|x| x == 1.0);
            match v.iter().position(|&x| x > 0.0) {
                Some(i) if Some(i) != all => {
                    notes.push(Threshold::FirstDiverged { at: i, value: v[i] })
                }
                _ => {}
            }
            if let Some(from) = all {
                notes.push(Threshold::AllDiverge { from });
            }
        }
        Metric::Detected => {
            let zero = all_where(&|x| x == 0.0);
            match v.iter().position(|&x| x < 1.0) {
                Some(i) if Some(i) != zero => {
                    notes.push(Threshold::BelowOne { at: i, value: v[i] })
                }
                _ => {}
            }
            if let Some(from) = zero {
                notes.push(Threshold::NothingDetected { from });
            }
        }
        Metric::FalseAlarms => {
            if let Some(from) = all_where(&|x| x == 0.0) {
                notes.push(Threshold::NoFalseAlarms { from });
            }
        }
        _ => {}
    }
    let curve = metric.is_curve();
    let diverged: Vec<bool> = cells
        .iter()
        .map(|c| curve && c.is_some_and(|r| r.n == 0))
        .collect();
    let missing: Vec<bool> = cells
        .iter()
        .zip(&diverged)
        .map(|(c, &d)| !d && c.is_none_or(|r| r.value.is_nan()))
        .collect();
    if diverged.contains(&true) {
        notes.push(Threshold::AllTrialsDiverged { at: diverged });
    }
    if missing.contains(&true) {
        notes.push(Threshold::NoValue { at: missing });
    }
    notes
}

impl Findings {
    /// The findings of a sweep from its metric rows (`rows[p]` of point `p`, whose experiment
    /// is `exps[p]`), examining the first `max_groups` groups.
    pub fn new(
        src: &Source,
        exps: &[Experiment],
        rows: &[Vec<MetricRow>],
        max_groups: usize,
    ) -> Self {
        let groups = groups(&src.plan);
        let method_names: Vec<Vec<String>> = exps
            .iter()
            .map(|e| e.methods.iter().map(|m| m.name()).collect())
            .collect();
        let metrics = Metric::ALL
            .iter()
            .filter(|&&q| rows.iter().flatten().any(|r| r.metric == q))
            .map(|&q| {
                metric_findings(
                    exps,
                    rows,
                    &groups[..groups.len().min(max_groups)],
                    &method_names,
                    q,
                )
            })
            .collect();
        Self { groups, metrics }
    }
}

fn metric_findings(
    exps: &[Experiment],
    rows: &[Vec<MetricRow>],
    groups: &[Group],
    method_names: &[Vec<String>],
    metric: Metric,
) -> MetricFindings {
    let mut out = MetricFindings {
        metric,
        none_diverged: false,
        groups: Vec::new(),
        omitted: false,
    };
    if metric == Metric::Diverged
        && rows
            .iter()
            .flatten()
            .all(|r| r.metric != metric || r.value == 0.0)
    {
        out.none_diverged = true;
        return out;
    }
    for g in groups {
        // Methods by name in order of first appearance within the group.
        let mut names: Vec<(&str, bool)> = Vec::new();
        for &p in &g.points {
            for (m, name) in exps[p].methods.iter().zip(&method_names[p]) {
                if !names.iter().any(|(n, _)| n == name) {
                    names.push((name, m.is_oracle()));
                }
            }
        }
        let mut methods = Vec::new();
        for (method, oracle) in &names {
            let cells: Vec<Option<&MetricRow>> = g
                .points
                .iter()
                .map(|&p| {
                    let m = method_names[p].iter().position(|n| n == method)?;
                    rows[p].iter().find(|r| r.metric == metric && r.method == m)
                })
                .collect();
            if cells.iter().all(Option::is_none) {
                continue;
            }
            let values: Vec<f64> = cells
                .iter()
                .map(|c| c.map_or(f64::NAN, |r| r.value))
                .collect();
            if metric == Metric::Diverged && values.iter().all(|&x| x == 0.0) {
                out.omitted = true;
                continue;
            }
            let present: Vec<(usize, f64)> = values
                .iter()
                .copied()
                .enumerate()
                .filter(|(_, x)| !x.is_nan())
                .collect();
            let extreme = |pick: fn(f64, f64) -> bool| {
                let &(mut i, mut best) = present.first()?;
                for &(j, x) in &present[1..] {
                    if pick(x, best) {
                        (i, best) = (j, x);
                    }
                }
                Some((i, best))
            };
            methods.push(MethodFindings {
                name: method.to_string(),
                oracle: *oracle,
                min: extreme(|x, b| x < b),
                max: extreme(|x, b| x > b),
                trend: (!present.is_empty()).then(|| Trend::of(&values)),
                thresholds: thresholds(metric, &cells),
                values,
            });
        }
        let best = metric.is_curve().then(|| best_runs(exps, rows, g, metric));
        out.groups.push(GroupFindings { methods, best });
    }
    out
}

/// The runs of equal best-method sets along the group's first axis.
fn best_runs(
    exps: &[Experiment],
    rows: &[Vec<MetricRow>],
    g: &Group,
    metric: Metric,
) -> Vec<BestRun> {
    let sets: Vec<Option<Vec<String>>> = g
        .points
        .iter()
        .map(|&p| {
            best_of(&exps[p], &rows[p], metric).map(|b| {
                b.set()
                    .into_iter()
                    .map(|m| exps[p].methods[m].name())
                    .collect()
            })
        })
        .collect();
    let mut runs = Vec::new();
    let mut i = 0;
    while i < sets.len() {
        let mut j = i;
        while j + 1 < sets.len() && sets[j + 1] == sets[i] {
            j += 1;
        }
        runs.push(BestRun {
            first: i,
            last: j,
            methods: sets[i].clone(),
        });
        i = j + 1;
    }
    runs
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(metric: Metric, value: f64, n: usize) -> MetricRow {
        MetricRow {
            method: 0,
            metric,
            trials: 30,
            diverged: 30 - n,
            n,
            value,
            low: value,
            high: value,
            spread: None,
        }
    }

    #[test]
    fn trends_and_trailing_runs() {
        assert_eq!(from_on(&[true, false, true, true]), Some(2));
        assert_eq!(from_on(&[true, true]), Some(0));
        assert_eq!(from_on(&[true, false]), None);
        assert_eq!(Trend::of(&[1.0, 1.0, f64::NAN, 1.0]), Trend::Constant);
        assert_eq!(Trend::of(&[1.0, 2.0, f64::NAN, 2.0]), Trend::NonDecreasing);
        assert_eq!(Trend::of(&[3.0, 2.0, 2.0]), Trend::NonIncreasing);
        assert_eq!(Trend::of(&[1.0, 3.0, 2.0]), Trend::NotMonotone);
    }

    #[test]
    fn thresholds_name_where_fractions_cross_and_values_are_missing() {
        let d = Metric::Diverged;
        let rows = [
            row(d, 0.0, 30),
            row(d, 0.1, 27),
            row(d, 1.0, 0),
            row(d, 1.0, 0),
        ];
        let cells: Vec<Option<&MetricRow>> = rows.iter().map(Some).collect();
        assert_eq!(
            thresholds(d, &cells),
            [
                Threshold::FirstDiverged { at: 1, value: 0.1 },
                Threshold::AllDiverge { from: 2 }
            ]
        );
        let q = Metric::Detected;
        let rows = [
            row(q, 1.0, 30),
            row(q, 0.5, 30),
            row(q, 0.0, 30),
            row(q, 0.0, 30),
        ];
        let cells: Vec<Option<&MetricRow>> = rows.iter().map(Some).collect();
        assert_eq!(
            thresholds(q, &cells),
            [
                Threshold::BelowOne { at: 1, value: 0.5 },
                Threshold::NothingDetected { from: 2 }
            ]
        );
        let vinf = [row(Metric::Vinf, 0.1, 30), row(Metric::Vinf, f64::NAN, 0)];
        let cells = [Some(&vinf[0]), Some(&vinf[1]), Some(&vinf[1]), None];
        assert_eq!(
            thresholds(Metric::Vinf, &cells),
            [
                Threshold::AllTrialsDiverged {
                    at: vec![false, true, true, false]
                },
                Threshold::NoValue {
                    at: vec![false, false, false, true]
                }
            ]
        );
        let f = Metric::FalseAlarms;
        let fa = [row(f, 0.2, 30), row(f, 0.0, 30)];
        let cells = [Some(&fa[0]), Some(&fa[1]), Some(&fa[0]), Some(&fa[1])];
        assert_eq!(
            thresholds(f, &cells),
            [Threshold::NoFalseAlarms { from: 3 }]
        );
    }
}
