//! The best method of a point: the interval-overlap rule of summary.md's `best` column and of
//! findings.md.

use sosh_sim::Experiment;

use crate::{Metric, MetricRow};

/// The best method of a point for one metric: the non-oracle with the lowest finite value, and
/// the non-oracles whose interval overlaps its interval (in order of value).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Best {
    /// Method index of the lowest value.
    pub best: usize,
    /// Method indices that tie with it, in order of value.
    pub ties: Vec<usize>,
}

impl Best {
    /// `best` and its ties, in method order.
    pub fn set(&self) -> Vec<usize> {
        let mut s: Vec<usize> = std::iter::once(self.best)
            .chain(self.ties.iter().copied())
            .collect();
        s.sort_unstable();
        s
    }
}

/// [`Best`] of `metric` among the rows of one point whose experiment is `exp`; `None` when no
/// non-oracle has a finite value. A method ties when the best one's upper end reaches its
/// lower end, or either end is undefined.
pub fn best_of(exp: &Experiment, rows: &[MetricRow], metric: Metric) -> Option<Best> {
    let mut c: Vec<&MetricRow> = rows
        .iter()
        .filter(|r| r.metric == metric && r.value.is_finite())
        .filter(|r| !exp.methods[r.method].is_oracle())
        .collect();
    if c.is_empty() {
        return None;
    }
    c.sort_by(|a, b| a.value.total_cmp(&b.value));
    let best = c[0];
    let ties = c[1..]
        .iter()
        .filter(|r| best.high >= r.low || best.high.is_nan() || r.low.is_nan())
        .map(|r| r.method)
        .collect();
    Some(Best {
        best: best.method,
        ties,
    })
}
