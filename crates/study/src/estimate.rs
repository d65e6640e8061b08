//! What a sweep's plan costs before it runs: runs, edge-updates, the peak memory per thread,
//! the ranges of the points' sizes and seeds, and what a shard of it holds.

use std::collections::BTreeSet;
use std::ops::Range;

use sosh_config::sweep::Plan;
use sosh_sim::Experiment;

use crate::shard::{edge_updates, peak_memory_bytes};

/// The smallest and largest value of a size over the points.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Span {
    /// Smallest.
    pub min: usize,
    /// Largest.
    pub max: usize,
}

impl Span {
    fn of(exps: &[Experiment], f: impl Fn(&Experiment) -> usize) -> Self {
        Self {
            min: exps.iter().map(&f).min().unwrap_or(0),
            max: exps.iter().map(&f).max().unwrap_or(0),
        }
    }
}

impl std::fmt::Display for Span {
    /// `n`, or `min..max`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.min == self.max {
            write!(f, "{}", self.min)
        } else {
            write!(f, "{}..{}", self.min, self.max)
        }
    }
}

/// The cost of a sweep's validated points.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlanEstimate {
    /// Trials per point.
    pub trials: Span,
    /// Methods per point.
    pub methods: Span,
    /// Steps per trial.
    pub steps: Span,
    /// Agents per point.
    pub agents: Span,
    /// (point, method, trial) runs in all.
    pub runs: u64,
    /// Edge-updates in all (`crate::shard::edge_updates` per trial).
    pub edge_updates: u128,
    /// Peak memory estimate of one point on one thread, the largest over the points (bytes).
    pub peak_bytes_per_thread: u64,
    /// The points' seeds (one: common random numbers across points).
    pub seeds: BTreeSet<u64>,
}

impl PlanEstimate {
    /// The estimate of the points' experiments `exps`.
    pub fn new(exps: &[Experiment]) -> Self {
        Self {
            trials: Span::of(exps, |e| e.config.trials),
            methods: Span::of(exps, |e| e.methods.len()),
            steps: Span::of(exps, |e| e.config.steps),
            agents: Span::of(exps, |e| e.graph.n_nodes()),
            runs: exps
                .iter()
                .map(|e| (e.config.trials * e.methods.len()) as u64)
                .sum(),
            edge_updates: exps
                .iter()
                .map(|e| u128::from(edge_updates(e)) * e.config.trials as u128)
                .sum(),
            peak_bytes_per_thread: exps
                .iter()
                .map(|e| peak_memory_bytes(e, 1))
                .max()
                .unwrap_or(0),
            seeds: exps.iter().map(|e| e.config.seed).collect(),
        }
    }
}

/// What the `(point, trials)` slices of a shard hold.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ShardEstimate {
    /// (point, trial) units.
    pub units: usize,
    /// Edge-updates of one method over the units.
    pub edge_updates: u128,
}

impl ShardEstimate {
    /// The estimate of `slices` of the points' experiments `exps`.
    pub fn new(exps: &[Experiment], slices: &[(usize, Range<usize>)]) -> Self {
        Self {
            units: slices.iter().map(|(_, r)| r.len()).sum(),
            edge_updates: slices
                .iter()
                .map(|(p, r)| u128::from(edge_updates(&exps[*p])) * r.len() as u128)
                .sum(),
        }
    }
}

/// The points of `plan` that take value `j` of axis `a`, in point order.
pub fn points_with(plan: &Plan, a: usize, j: usize) -> Vec<usize> {
    plan.points
        .iter()
        .filter(|p| p.picks[a] == j)
        .map(|p| p.index)
        .collect()
}
