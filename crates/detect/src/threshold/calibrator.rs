//! [`Calibrator`]: accumulates attack-free residuals per link and per agent.

use std::sync::Arc;

use sosh_graph::Graph;

use super::calibration::{Calibration, Samples};
use super::stats::{LinkStats, RunningStats, Thresholds};
use super::tail::Tail;
use super::tally::Replay;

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
    /// The upper tail of the residuals, kept exactly (a calibration too large to keep).
    tail: Option<Tail>,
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
            tail: None,
        }
    }

    /// An empty calibrator for `graph` that keeps the residuals exactly while they fit
    /// `budget` bytes, and beyond keeps only those above a cut per link and per agent, raised
    /// to `mean + s·σ` of the statistics so far (`s` from `sigmas` on) whenever the kept
    /// ones outgrow half the budget. Its in-sample rates at any threshold at least the cuts
    /// come from the kept tail, exactly as from every sample; others from a replay. Finish
    /// it with [`Calibrator::finish_replayed`].
    pub fn tail(graph: &Graph, budget: usize, sigmas: f64) -> Self {
        let mut c = Self::streaming(graph);
        c.tail = Some(Tail {
            link_cut: vec![f64::NEG_INFINITY; c.links.len()],
            agent_cut: vec![f64::NEG_INFINITY; c.agents.len()],
            link: Vec::new(),
            value: Vec::new(),
            rows: Vec::new(),
            sum_agent: Vec::new(),
            sum: Vec::new(),
            links: 0,
            steps: 0,
            budget,
            sigmas,
            failed: false,
        });
        c
    }

    /// An empty calibrator of the same graph and kind, a tail one starting from this one's
    /// cuts with `budget` bytes (for the next trial of the same calibration).
    pub fn empty_like(&self, budget: usize) -> Self {
        let mut c = Self {
            offsets: self.offsets.clone(),
            targets: self.targets.clone(),
            links: vec![RunningStats::default(); self.links.len()],
            agents: vec![RunningStats::default(); self.agents.len()],
            samples: self.samples.as_ref().map(|s| vec![Vec::new(); s.len()]),
            tail: None,
        };
        if let Some(t) = &self.tail {
            let mut t = t.clone();
            for v in [&mut t.link, &mut t.rows, &mut t.sum_agent] {
                *v = Vec::new();
            }
            t.value = Vec::new();
            t.sum = Vec::new();
            (t.links, t.steps, t.budget) = (0, 0, budget);
            c.tail = Some(t);
        }
        c
    }

    /// Whether this calibrator keeps a tail that has not been given up.
    pub fn keeps_tail(&self) -> bool {
        self.tail.as_ref().is_some_and(|t| !t.failed)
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
        if let Some(tail) = &mut self.tail
            && b > a
        {
            // The sum as the exceedance count takes it.
            let sum = residuals.iter().flatten().sum::<f64>();
            tail.record(a, agent, residuals, sum);
            if tail.bytes() > tail.budget {
                tail.shrink(&self.links, &self.agents);
            }
        }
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
        match (&mut self.tail, &other.tail) {
            (Some(mine), Some(theirs)) => {
                mine.merge(theirs);
                if mine.bytes() > mine.budget / 2 {
                    mine.shrink(&self.links, &self.agents);
                }
            }
            (Some(mine), None) => mine.fail(),
            _ => {}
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
        mut self,
        predictor: &str,
        warm_up: usize,
        replay: Arc<dyn Replay>,
    ) -> Calibration {
        let samples = match self.tail.take() {
            Some(tail) if !tail.failed => Samples::Tail(Box::new(tail), replay),
            _ => Samples::Replay(replay),
        };
        self.finish_with(predictor, warm_up, samples)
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
