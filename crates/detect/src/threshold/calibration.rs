//! [`Calibration`]: calibrated thresholds with the samples they came from, and their
//! in-sample false-alarm rates.

use std::sync::Arc;

use super::stats::Thresholds;
use super::tail::Tail;
use super::tally::{Exceedance, Replay, Tally};

/// Where the in-sample rates of a calibration come from.
#[derive(Clone)]
pub(super) enum Samples {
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
    pub(super) offsets: Vec<usize>,
    pub(super) samples: Samples,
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
    /// thresholds (see [`Calibrator::tail`](crate::Calibrator::tail)).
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
