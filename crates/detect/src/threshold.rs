//! Threshold calibration `δ = r̄ + κσ` (paper, "Threshold Selection") from attack-free runs.
//!
//! A [`Calibrator`] accumulates residuals per directed link `(i, j)` and per agent `i`
//! (`r_i = Σ_j r_ij`, eq. residual) after the predictor's warm-up; [`Calibrator::finish`]
//! gives the [`Thresholds`] (mean and standard deviation of each). The in-sample false-alarm
//! rate of any `κ` is read off the samples, kept when small; a streaming calibrator keeps only
//! the running statistics (memory `O(links)`) and counts exceedances on a [`Replay`] of the
//! same residuals instead.

use std::sync::Arc;

use sosh_graph::Graph;

use crate::error::DetectError;

/// Welford's running mean and variance, mergeable (Chan et al.).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RunningStats {
    count: u64,
    mean: f64,
    m2: f64,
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

/// Accumulates attack-free residuals per link and agent.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibrator {
    offsets: Vec<usize>,
    targets: Vec<usize>,
    links: Vec<RunningStats>,
    agents: Vec<RunningStats>,
    /// Per agent, rows of `degree` link residuals (one row per agent-step); `None` when
    /// streaming.
    samples: Option<Vec<Vec<f64>>>,
}

impl Calibrator {
    /// An empty calibrator for `graph` that keeps every sample.
    pub fn new(graph: &Graph) -> Self {
        let mut c = Self::streaming(graph);
        c.samples = Some(vec![Vec::new(); graph.n_nodes()]);
        c
    }

    /// An empty calibrator for `graph` that keeps only the running statistics; finish it
    /// with [`Calibrator::finish_replayed`].
    pub fn streaming(graph: &Graph) -> Self {
        let (off, tgt) = graph.csr();
        Self {
            offsets: off.to_vec(),
            targets: tgt.to_vec(),
            links: vec![RunningStats::default(); tgt.len()],
            agents: vec![RunningStats::default(); graph.n_nodes()],
            samples: None,
        }
    }

    /// Records one step of agent `i`: `residuals[s]` is `r_ij` for its `s`-th neighbour
    /// (CSR order). Steps where some link has no prediction are skipped whole.
    ///
    /// # Panics
    /// If `residuals.len()` is not agent `i`'s degree.
    pub fn record(&mut self, agent: usize, residuals: &[Option<f64>]) {
        let (a, b) = (self.offsets[agent], self.offsets[agent + 1]);
        assert_eq!(residuals.len(), b - a, "one residual per neighbour");
        if residuals.iter().any(Option::is_none) {
            return;
        }
        let mut sum = 0.0;
        for (s, r) in residuals.iter().flatten().enumerate() {
            self.links[a + s].push(*r);
            sum += r;
        }
        if let Some(samples) = &mut self.samples {
            samples[agent].extend(residuals.iter().flatten());
        }
        self.agents[agent].push(sum);
    }

    /// Merges another calibrator of the same graph (e.g. another trial), in call order. The
    /// samples are kept only while both sides keep them.
    pub fn merge(&mut self, other: &Calibrator) {
        for (a, b) in self.links.iter_mut().zip(&other.links) {
            a.merge(b);
        }
        for (a, b) in self.agents.iter_mut().zip(&other.agents) {
            a.merge(b);
        }
        match (&mut self.samples, &other.samples) {
            (Some(mine), Some(theirs)) => {
                for (a, b) in mine.iter_mut().zip(theirs) {
                    a.extend_from_slice(b);
                }
            }
            (mine, _) => *mine = None,
        }
    }

    /// The statistics, labelled with the predictor and warm-up used.
    ///
    /// # Panics
    /// If the calibrator is streaming (use [`Calibrator::finish_replayed`]).
    pub fn finish(mut self, predictor: &str, warm_up: usize) -> Calibration {
        let samples = self
            .samples
            .take()
            .expect("a streaming calibrator is finished with finish_replayed");
        self.finish_with(predictor, warm_up, Samples::Stored(samples))
    }

    /// The statistics of a streaming calibrator; in-sample rates are counted on `replay`,
    /// which must feed exactly the residual rows this calibrator recorded.
    pub fn finish_replayed(
        self,
        predictor: &str,
        warm_up: usize,
        replay: Arc<dyn Replay>,
    ) -> Calibration {
        self.finish_with(predictor, warm_up, Samples::Replay(replay))
    }

    fn finish_with(self, predictor: &str, warm_up: usize, samples: Samples) -> Calibration {
        let n = self.agents.len();
        let mut links = Vec::with_capacity(self.targets.len());
        for i in 0..n {
            for l in self.offsets[i]..self.offsets[i + 1] {
                links.push(LinkStats {
                    agent: i,
                    neighbor: self.targets[l],
                    stats: self.links[l].stats(),
                });
            }
        }
        Calibration {
            thresholds: Thresholds {
                predictor: predictor.to_string(),
                warm_up,
                links,
                agents: self.agents.iter().map(RunningStats::stats).collect(),
            },
            offsets: self.offsets,
            samples,
        }
    }
}

/// Re-runs a calibration and shows every residual row it recorded to an [`Exceedance`]
/// counter (the second pass of a streaming calibration).
pub trait Replay: Send + Sync {
    /// The exceedance counts of every recorded row, summed (the order does not matter:
    /// the counts are integers).
    fn replay(&self, exceedance: &Exceedance) -> Tally;
}

/// Where the in-sample rates of a calibration come from.
#[derive(Clone)]
enum Samples {
    Stored(Vec<Vec<f64>>),
    Replay(Arc<dyn Replay>),
}

impl std::fmt::Debug for Samples {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Samples::Stored(s) => f.debug_tuple("Stored").field(&s.len()).finish(),
            Samples::Replay(_) => f.write_str("Replay"),
        }
    }
}

impl PartialEq for Samples {
    fn eq(&self, other: &Self) -> bool {
        match (self, other) {
            (Samples::Stored(a), Samples::Stored(b)) => a == b,
            (Samples::Replay(a), Samples::Replay(b)) => Arc::ptr_eq(a, b),
            _ => false,
        }
    }
}

/// Calibrated thresholds together with the samples they came from (or a replay of them).
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// The statistics.
    pub thresholds: Thresholds,
    offsets: Vec<usize>,
    samples: Samples,
}

/// Exceedance counts of residual rows against fixed thresholds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Tally {
    link_hits: u64,
    links: u64,
    agent_any: u64,
    agent_sum: u64,
    steps: u64,
}

impl Tally {
    /// Adds another tally.
    pub fn add(&mut self, o: &Tally) {
        self.link_hits += o.link_hits;
        self.links += o.links;
        self.agent_any += o.agent_any;
        self.agent_sum += o.agent_sum;
        self.steps += o.steps;
    }
}

/// Thresholds `δ_ij` and `δ_i` at one `κ`, for counting exceedances row by row.
#[derive(Debug, Clone, PartialEq)]
pub struct Exceedance {
    offsets: Vec<usize>,
    delta: Vec<f64>,
    agent_delta: Vec<f64>,
}

impl Exceedance {
    /// Counts one row as [`Calibrator::record`] would record it: `residuals[s]` is `r_ij`
    /// of agent `agent`'s `s`-th neighbour; rows with a missing residual, and agents
    /// without neighbours, are skipped.
    pub fn count(&self, tally: &mut Tally, agent: usize, residuals: &[Option<f64>]) {
        let (a, b) = (self.offsets[agent], self.offsets[agent + 1]);
        if a == b || residuals.iter().any(Option::is_none) {
            return;
        }
        self.count_row(tally, agent, residuals.iter().flatten());
    }

    fn count_row<'a>(
        &self,
        tally: &mut Tally,
        agent: usize,
        row: impl Iterator<Item = &'a f64> + Clone,
    ) {
        let (a, b) = (self.offsets[agent], self.offsets[agent + 1]);
        let hits = row
            .clone()
            .zip(&self.delta[a..b])
            .filter(|(r, d)| r > d)
            .count() as u64;
        tally.link_hits += hits;
        tally.links += (b - a) as u64;
        tally.agent_any += u64::from(hits > 0);
        tally.agent_sum += u64::from(row.sum::<f64>() > self.agent_delta[agent]);
        tally.steps += 1;
    }
}

/// In-sample exceedance rates of a threshold choice on the calibration samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FalseAlarmRates {
    /// Fraction of link-steps with `r_ij > δ_ij`.
    pub per_link_step: f64,
    /// Fraction of agent-steps in which some link exceeds its threshold.
    pub per_agent_step: f64,
    /// Fraction of agent-steps with `r_i > δ_i` (the paper's agent-level test).
    pub agent_sum_per_agent_step: f64,
    /// Link-steps in the sample.
    pub link_steps: u64,
    /// Agent-steps in the sample.
    pub agent_steps: u64,
}

impl Calibration {
    /// In-sample false-alarm rates at `κ` (and threshold floor). On a streaming
    /// calibration this re-runs it.
    pub fn false_alarm_rates(&self, kappa: f64, floor: f64) -> FalseAlarmRates {
        let th = &self.thresholds;
        let exc = Exceedance {
            offsets: self.offsets.clone(),
            delta: th
                .links
                .iter()
                .map(|l| l.stats.threshold(kappa, floor))
                .collect(),
            agent_delta: th
                .agents
                .iter()
                .map(|s| s.threshold(kappa, floor))
                .collect(),
        };
        let t = match &self.samples {
            Samples::Stored(samples) => {
                let mut t = Tally::default();
                for (i, rows) in samples.iter().enumerate() {
                    let deg = self.offsets[i + 1] - self.offsets[i];
                    if deg == 0 {
                        continue;
                    }
                    for row in rows.chunks(deg) {
                        exc.count_row(&mut t, i, row.iter());
                    }
                }
                t
            }
            Samples::Replay(r) => r.replay(&exc),
        };
        let frac = |a: u64, b: u64| if b == 0 { 0.0 } else { a as f64 / b as f64 };
        FalseAlarmRates {
            per_link_step: frac(t.link_hits, t.links),
            per_agent_step: frac(t.agent_any, t.steps),
            agent_sum_per_agent_step: frac(t.agent_sum, t.steps),
            link_steps: t.links,
            agent_steps: t.steps,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn running_stats_match_the_textbook_sample() {
        let xs = [2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0];
        let mut s = RunningStats::default();
        xs.iter().for_each(|&x| s.push(x));
        let st = s.stats();
        assert_eq!(st.count, 8);
        assert!((st.mean - 5.0).abs() < 1e-15);
        // Σ(x − 5)² = 32, sample variance 32/7.
        assert!((st.std - (32.0f64 / 7.0).sqrt()).abs() < 1e-14);
        assert!((st.threshold(3.0, 0.0) - (5.0 + 3.0 * (32.0f64 / 7.0).sqrt())).abs() < 1e-13);
        assert_eq!(st.threshold(-100.0, 0.25), 0.25);
    }

    #[test]
    fn merging_equals_pushing_everything() {
        let (mut a, mut b, mut all) = (
            RunningStats::default(),
            RunningStats::default(),
            RunningStats::default(),
        );
        for i in 0..50 {
            let x = (i as f64 * 0.37).sin() * 3.0 + i as f64 * 0.01;
            if i < 17 {
                a.push(x)
            } else {
                b.push(x)
            }
            all.push(x);
        }
        a.merge(&b);
        let (m, w) = (a.stats(), all.stats());
        assert_eq!(m.count, w.count);
        assert!((m.mean - w.mean).abs() < 1e-13 && (m.std - w.std).abs() < 1e-13);
    }

    #[test]
    fn thresholds_are_per_link_and_per_agent() {
        // Path 0 – 1 – 2: agent 1 watches 0 and 2.
        let g = Graph::path(3).unwrap();
        let mut c = Calibrator::new(&g);
        for k in 0..4 {
            let k = k as f64;
            c.record(0, &[Some(1.0 + k)]); // 1, 2, 3, 4
            c.record(1, &[Some(10.0), Some(2.0 * k)]); // 10 always; 0, 2, 4, 6
            c.record(2, &[Some(0.5)]);
        }
        c.record(1, &[Some(100.0), None]); // skipped: not all links predicted
        let cal = c.finish("nominal", 3);
        let th = &cal.thresholds;
        assert!(th.check_graph(&g).is_ok());
        let l10 = th.link(1, 0).unwrap();
        assert_eq!((l10.count, l10.mean, l10.std), (4, 10.0, 0.0));
        let l12 = th.link(1, 2).unwrap();
        assert!((l12.mean - 3.0).abs() < 1e-15);
        assert!((l12.std - (20.0f64 / 3.0).sqrt()).abs() < 1e-14);
        let l01 = th.link(0, 1).unwrap();
        assert!((l01.mean - 2.5).abs() < 1e-15);
        assert!(th.link(0, 2).is_none());
        // Agent 1's sum: 10, 12, 14, 16.
        assert!((th.agents[1].mean - 13.0).abs() < 1e-15);
        // κ = 0: link (0,1) exceeds its mean 2.5 at 3 and 4; (1,2) at 4 and 6; others never.
        let r = cal.false_alarm_rates(0.0, 0.0);
        assert_eq!((r.link_steps, r.agent_steps), (16, 12));
        assert!((r.per_link_step - 4.0 / 16.0).abs() < 1e-15);
        assert!((r.per_agent_step - 4.0 / 12.0).abs() < 1e-15);
        assert!(th.check_graph(&Graph::complete(3).unwrap()).is_err());
    }
}
