//! Running statistics, the per-link and per-agent statistics and the thresholds they give.

use sosh_graph::Graph;

use crate::error::DetectError;

/// Welford's running mean and variance, mergeable (Chan et al.).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RunningStats {
    pub(super) count: u64,
    pub(super) mean: f64,
    pub(super) m2: f64,
}

impl RunningStats {
    /// Adds one sample.
    pub fn push(&mut self, x: f64) {
        self.count += 1;
        let d = x - self.mean;
        self.mean += d / self.count as f64;
        self.m2 += d * (x - self.mean);
    }

    /// Merges another accumulator into this one.
    pub fn merge(&mut self, o: &RunningStats) {
        if o.count == 0 {
            return;
        }
        if self.count == 0 {
            *self = *o;
            return;
        }
        let n = (self.count + o.count) as f64;
        let d = o.mean - self.mean;
        self.mean += d * o.count as f64 / n;
        self.m2 += o.m2 + d * d * self.count as f64 * o.count as f64 / n;
        self.count += o.count;
    }

    /// The summary: count, mean and sample standard deviation (`n − 1` denominator; `0`
    /// below two samples).
    pub fn stats(&self) -> Stats {
        let std = if self.count > 1 {
            (self.m2 / (self.count - 1) as f64).sqrt()
        } else {
            0.0
        };
        Stats {
            count: self.count,
            mean: self.mean,
            std,
        }
    }
}

/// Mean `r̄` and standard deviation `σ` of a residual under nominal conditions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stats {
    /// Samples.
    pub count: u64,
    /// `r̄`.
    pub mean: f64,
    /// `σ_r` (sample standard deviation).
    pub std: f64,
}

impl Stats {
    /// `δ = max(r̄ + κσ, floor)`. The floor keeps noise-free runs from flagging round-off.
    pub fn threshold(&self, kappa: f64, floor: f64) -> f64 {
        (self.mean + kappa * self.std).max(floor)
    }
}

/// Statistics of one directed link: agent `agent` watching neighbour `neighbor`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkStats {
    /// Watching agent `i`.
    pub agent: usize,
    /// Watched neighbour `j`.
    pub neighbor: usize,
    /// Statistics of `r_ij`.
    pub stats: Stats,
}

/// Calibrated residual statistics of a whole network.
#[derive(Debug, Clone, PartialEq)]
pub struct Thresholds {
    /// Predictor the residuals were computed with (`nominal`, `taylor2`, ...).
    pub predictor: String,
    /// First step whose residuals were used.
    pub warm_up: usize,
    /// Per directed link, sorted by `(agent, neighbor)`.
    pub links: Vec<LinkStats>,
    /// Per agent, statistics of `r_i = Σ_j r_ij`, indexed by agent.
    pub agents: Vec<Stats>,
}

impl Thresholds {
    /// Statistics of link `(i, j)`.
    pub fn link(&self, i: usize, j: usize) -> Option<&Stats> {
        self.links
            .binary_search_by(|l| (l.agent, l.neighbor).cmp(&(i, j)))
            .ok()
            .map(|p| &self.links[p].stats)
    }

    /// Checks that every directed link of `graph` (and only those) is present.
    pub fn check_graph(&self, graph: &Graph) -> Result<(), DetectError> {
        let n = graph.n_nodes();
        if self.agents.len() != n {
            return Err(DetectError::SizeMismatch {
                what: "agents",
                got: self.agents.len(),
                expected: n,
            });
        }
        let (off, tgt) = graph.csr();
        if self.links.len() != tgt.len() {
            return Err(DetectError::SizeMismatch {
                what: "links",
                got: self.links.len(),
                expected: tgt.len(),
            });
        }
        for i in 0..n {
            for &j in &tgt[off[i]..off[i + 1]] {
                if self.link(i, j).is_none() {
                    return Err(DetectError::MissingLink {
                        agent: i,
                        neighbor: j,
                    });
                }
            }
        }
        Ok(())
    }
}
