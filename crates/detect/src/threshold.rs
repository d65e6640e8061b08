//! Threshold calibration `δ = r̄ + κσ` (paper, "Threshold Selection") from attack-free runs.
//!
//! A [`Calibrator`] accumulates residuals per directed link `(i, j)` and per agent `i`
//! (`r_i = Σ_j r_ij`, eq. residual) after the predictor's warm-up; [`Calibrator::finish`]
//! gives the [`Thresholds`] (mean and standard deviation of each). The in-sample false-alarm
//! rate of any `κ` is read off the samples, kept when small; a streaming calibrator keeps only
//! the running statistics (memory `O(links)`) and counts exceedances on a [`Replay`] of the
//! same residuals instead. A tail calibrator ([`Calibrator::tail`]) keeps, within a byte
//! budget, the residuals above a cut per link and per agent, exactly: the counts of any
//! threshold at or above the cuts are those of every sample (a residual at or below its cut
//! exceeds no such threshold), and only a threshold below a cut needs the replay.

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
    /// The upper tail of the residuals, kept exactly (a calibration too large to keep).
    tail: Option<Tail>,
}

/// The residuals above a cut per link and per agent, kept exactly, with the rows they
/// belong to: enough to count the exceedances of any threshold that is at least the cut,
/// without the samples below it (`r ≤ cut ≤ δ` is never an exceedance).
#[derive(Debug, Clone, PartialEq)]
struct Tail {
    /// Per link, the cut (`-∞`: every sample kept).
    link_cut: Vec<f64>,
    /// Per agent, the cut of the summed residual.
    agent_cut: Vec<f64>,
    /// Kept link residuals above their cut: global link index and value, row after row.
    link: Vec<u32>,
    value: Vec<f64>,
    /// Number of entries of each row that kept at least one.
    rows: Vec<u32>,
    /// Kept summed residuals above their agent's cut: agent and value.
    sum_agent: Vec<u32>,
    sum: Vec<f64>,
    /// Link-steps and agent-steps recorded (agents with neighbours).
    links: u64,
    steps: u64,
    /// Bytes of kept entries allowed before the cuts are raised.
    budget: usize,
    /// Multiple of σ above the mean at which a raised cut starts.
    sigmas: f64,
    /// The tail outgrew its budget: nothing is kept, rates come from a replay.
    failed: bool,
}

/// `mean + s·σ` of the samples so far, less twelve standard errors of that estimate (about
/// `σ·√((1 + s²/2)/n)` for independent samples; successive residuals are not, and thousands
/// of links each need their cut below their threshold): a cut that the final `mean + s·σ`
/// of more samples of the same kind stays above. Only the speed depends on it (a threshold below a cut is counted on a
/// replay); `-∞` below two samples.
fn lower_bound(st: &RunningStats, s: f64) -> f64 {
    if st.count < 2 {
        return f64::NEG_INFINITY;
    }
    let st = st.stats();
    let n = st.count as f64;
    st.mean + st.std * (s - 12.0 * ((1.0 + 0.5 * s * s) / n).sqrt())
}

impl Tail {
    fn bytes(&self) -> usize {
        12 * self.value.len() + 4 * self.rows.len() + 12 * self.sum.len()
    }

    /// Drops every entry at or below the present cuts.
    fn filter(&mut self) {
        let (mut w, mut r_out, mut at) = (0, 0, 0);
        for r in 0..self.rows.len() {
            let len = self.rows[r] as usize;
            let start = w;
            for e in at..at + len {
                let l = self.link[e] as usize;
                // NaN never exceeds a cut nor a threshold: dropped.
                if self.value[e] > self.link_cut[l] {
                    self.link[w] = self.link[e];
                    self.value[w] = self.value[e];
                    w += 1;
                }
            }
            at += len;
            if w > start {
                self.rows[r_out] = (w - start) as u32;
                r_out += 1;
            }
        }
        self.link.truncate(w);
        self.value.truncate(w);
        self.rows.truncate(r_out);
        let mut w = 0;
        for e in 0..self.sum.len() {
            if self.sum[e] > self.agent_cut[self.sum_agent[e] as usize] {
                self.sum_agent[w] = self.sum_agent[e];
                self.sum[w] = self.sum[e];
                w += 1;
            }
        }
        self.sum_agent.truncate(w);
        self.sum.truncate(w);
    }

    /// Raises the cuts towards `mean + s·σ` of `links` and `agents` ([`lower_bound`]; never
    /// lowers them), `s` from `sigmas` to `sigmas + 1` by half a σ, until the entries fit
    /// half the budget; then gives up (keeps nothing) if they fill more than three quarters
    /// of it.
    fn shrink(&mut self, links: &[RunningStats], agents: &[RunningStats]) {
        let mut s = self.sigmas;
        while !self.failed && self.bytes() > self.budget / 2 {
            if s > self.sigmas + 1.0 {
                // Room for a quarter of the budget before the next try.
                if self.bytes() > self.budget / 4 * 3 {
                    self.fail();
                }
                return;
            }
            for (c, st) in self.link_cut.iter_mut().zip(links) {
                *c = c.max(lower_bound(st, s));
            }
            for (c, st) in self.agent_cut.iter_mut().zip(agents) {
                *c = c.max(lower_bound(st, s));
            }
            self.filter();
            s += 0.5;
        }
    }

    fn fail(&mut self) {
        self.failed = true;
        for v in [&mut self.link, &mut self.rows, &mut self.sum_agent] {
            *v = Vec::new();
        }
        self.value = Vec::new();
        self.sum = Vec::new();
    }

    fn record(&mut self, a: usize, agent: usize, row: &[Option<f64>], sum: f64) {
        self.links += row.len() as u64;
        self.steps += 1;
        if self.failed {
            return;
        }
        let before = self.value.len();
        for (s, &r) in row.iter().flatten().enumerate() {
            if r > self.link_cut[a + s] {
                self.link.push((a + s) as u32);
                self.value.push(r);
            }
        }
        if self.value.len() > before {
            self.rows.push((self.value.len() - before) as u32);
        }
        if sum > self.agent_cut[agent] {
            self.sum_agent.push(agent as u32);
            self.sum.push(sum);
        }
    }

    /// Appends `o`'s entries, both sides first cut at the larger of their cuts.
    fn merge(&mut self, o: &Tail) {
        self.links += o.links;
        self.steps += o.steps;
        if self.failed || o.failed {
            self.fail();
            return;
        }
        let mut o = o.clone();
        for (a, b) in self.link_cut.iter_mut().zip(o.link_cut.iter_mut()) {
            *a = a.max(*b);
            *b = *a;
        }
        for (a, b) in self.agent_cut.iter_mut().zip(o.agent_cut.iter_mut()) {
            *a = a.max(*b);
            *b = *a;
        }
        self.filter();
        o.filter();
        self.link.extend_from_slice(&o.link);
        self.value.extend_from_slice(&o.value);
        self.rows.extend_from_slice(&o.rows);
        self.sum_agent.extend_from_slice(&o.sum_agent);
        self.sum.extend_from_slice(&o.sum);
    }

    /// The counts at thresholds `delta`, `agent_delta`, or `None` when some threshold is
    /// below its cut (or the tail was given up).
    fn tally(&self, delta: &[f64], agent_delta: &[f64]) -> Option<Tally> {
        // A NaN threshold is below every cut.
        let below = |d: &[f64], c: &[f64]| {
            d.iter()
                .zip(c)
                .any(|(d, c)| d.partial_cmp(c).is_none_or(|o| o.is_lt()))
        };
        if self.failed || below(delta, &self.link_cut) || below(agent_delta, &self.agent_cut) {
            return None;
        }
        let mut t = Tally {
            links: self.links,
            steps: self.steps,
            ..Tally::default()
        };
        let mut at = 0;
        for &len in &self.rows {
            let hits = (at..at + len as usize)
                .filter(|&e| self.value[e] > delta[self.link[e] as usize])
                .count() as u64;
            t.link_hits += hits;
            t.agent_any += u64::from(hits > 0);
            at += len as usize;
        }
        t.agent_sum = self
            .sum
            .iter()
            .zip(&self.sum_agent)
            .filter(|(s, a)| **s > agent_delta[**a as usize])
            .count() as u64;
        Some(t)
    }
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
    /// The kept tail, and a replay for thresholds below its cuts.
    Tail(Box<Tail>, Arc<dyn Replay>),
}

impl std::fmt::Debug for Samples {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Samples::Stored(s) => f.debug_tuple("Stored").field(&s.len()).finish(),
            Samples::Replay(_) => f.write_str("Replay"),
            Samples::Tail(t, _) => f.debug_tuple("Tail").field(&t.value.len()).finish(),
        }
    }
}

impl PartialEq for Samples {
    fn eq(&self, other: &Self) -> bool {
        match (self, other) {
            (Samples::Stored(a), Samples::Stored(b)) => a == b,
            (Samples::Replay(a), Samples::Replay(b)) => Arc::ptr_eq(a, b),
            (Samples::Tail(a, r), Samples::Tail(b, s)) => a == b && Arc::ptr_eq(r, s),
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
    /// Whether [`Calibration::false_alarm_rates`] at `κ` and `floor` is counted on a kept
    /// tail (rather than on the kept samples or a replay).
    pub fn tail_counts(&self, kappa: f64, floor: f64) -> bool {
        let Samples::Tail(tail, _) = &self.samples else {
            return false;
        };
        let th = &self.thresholds;
        let delta: Vec<f64> = th
            .links
            .iter()
            .map(|l| l.stats.threshold(kappa, floor))
            .collect();
        let agent: Vec<f64> = th
            .agents
            .iter()
            .map(|s| s.threshold(kappa, floor))
            .collect();
        tail.tally(&delta, &agent).is_some()
    }

    /// In-sample false-alarm rates at `κ` (and threshold floor). On a streaming
    /// calibration this re-runs it, unless it kept a tail whose cuts are at most the
    /// thresholds (see [`Calibrator::tail`]).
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
            Samples::Tail(tail, r) => tail
                .tally(&exc.delta, &exc.agent_delta)
                .unwrap_or_else(|| r.replay(&exc)),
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

    /// Rows of a path of 4 agents (degrees 1, 2, 2, 1), a cheap deterministic stream with a
    /// drift (so early statistics are off) and ties.
    fn rows(steps: usize, seed: u64) -> Vec<(usize, Vec<Option<f64>>)> {
        let mut x = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut out = Vec::new();
        for k in 0..steps {
            for (i, deg) in [(0, 1), (1, 2), (2, 2), (3, 1)] {
                let row = (0..deg)
                    .map(|_| {
                        let u = next();
                        Some(if u < 0.05 {
                            0.5
                        } else {
                            u * u * 2.0 + k as f64 * 1e-4
                        })
                    })
                    .collect();
                out.push((i, row));
            }
        }
        out
    }

    struct Rows(Vec<Vec<(usize, Vec<Option<f64>>)>>);

    impl Replay for Rows {
        fn replay(&self, exceedance: &Exceedance) -> Tally {
            let mut t = Tally::default();
            for (i, row) in self.0.iter().flatten() {
                exceedance.count(&mut t, *i, row);
            }
            t
        }
    }

    #[test]
    fn a_kept_tail_counts_as_every_sample() {
        let g = Graph::path(4).unwrap();
        let trials: Vec<_> = (0..6).map(|t| rows(400, t + 1)).collect();
        let mut kept = Calibrator::new(&g);
        for budget in [600, 4000, 40_000, 150_000, 400_000] {
            let mut all = Calibrator::tail(&g, budget, 1.0);
            for trial in &trials {
                let mut part = all.empty_like(budget / 2);
                let mut k = Calibrator::new(&g);
                for (i, row) in trial {
                    part.record(*i, row);
                    k.record(*i, row);
                }
                all.merge(&part);
                if budget == 600 {
                    kept.merge(&k);
                }
            }
            let kept = kept.clone().finish("nominal", 0);
            let cal = all.finish_replayed("nominal", 0, Arc::new(Rows(trials.clone())));
            assert_eq!(cal.thresholds, kept.thresholds);
            let mut answered = 0;
            for kappa in [0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 5.0] {
                for floor in [0.0, 1.0, 2.5] {
                    let r = kept.false_alarm_rates(kappa, floor);
                    assert_eq!(cal.false_alarm_rates(kappa, floor), r, "{budget} {kappa}");
                    answered += usize::from(cal.tail_counts(kappa, floor));
                }
            }
            if budget >= 150_000 {
                assert!(answered >= 3, "{budget}: {answered}");
            }
        }
    }
}
