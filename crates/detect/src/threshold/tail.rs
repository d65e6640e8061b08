//! The kept upper tail of a calibration's residuals.

use super::stats::RunningStats;
use super::tally::Tally;

/// The residuals above a cut per link and per agent, kept exactly, with the rows they
/// belong to: enough to count the exceedances of any threshold that is at least the cut,
/// without the samples below it (`r ≤ cut ≤ δ` is never an exceedance).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Tail {
    /// Per link, the cut (`-∞`: every sample kept).
    pub(super) link_cut: Vec<f64>,
    /// Per agent, the cut of the summed residual.
    pub(super) agent_cut: Vec<f64>,
    /// Kept link residuals above their cut: global link index and value, row after row.
    pub(super) link: Vec<u32>,
    pub(super) value: Vec<f64>,
    /// Number of entries of each row that kept at least one.
    pub(super) rows: Vec<u32>,
    /// Kept summed residuals above their agent's cut: agent and value.
    pub(super) sum_agent: Vec<u32>,
    pub(super) sum: Vec<f64>,
    /// Link-steps and agent-steps recorded (agents with neighbours).
    pub(super) links: u64,
    pub(super) steps: u64,
    /// Bytes of kept entries allowed before the cuts are raised.
    pub(super) budget: usize,
    /// Multiple of σ above the mean at which a raised cut starts.
    pub(super) sigmas: f64,
    /// The tail outgrew its budget: nothing is kept, rates come from a replay.
    pub(super) failed: bool,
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
    pub(super) fn bytes(&self) -> usize {
        12 * self.value.len() + 4 * self.rows.len() + 12 * self.sum.len()
    }

    /// Drops every entry at or below the present cuts.
    pub(super) fn filter(&mut self) {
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
    pub(super) fn shrink(&mut self, links: &[RunningStats], agents: &[RunningStats]) {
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

    pub(super) fn fail(&mut self) {
        self.failed = true;
        for v in [&mut self.link, &mut self.rows, &mut self.sum_agent] {
            *v = Vec::new();
        }
        self.value = Vec::new();
        self.sum = Vec::new();
    }

    #[inline]
    pub(super) fn record(&mut self, a: usize, agent: usize, row: &[Option<f64>], sum: f64) {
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
    pub(super) fn merge(&mut self, o: &Tail) {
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
    pub(super) fn tally(&self, delta: &[f64], agent_delta: &[f64]) -> Option<Tally> {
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
