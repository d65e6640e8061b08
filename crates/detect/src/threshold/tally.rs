//! Exceedance counts of residual rows against fixed thresholds, and the replay that feeds
//! them the rows of a streaming calibration.

/// Re-runs a calibration and shows every residual row it recorded to an [`Exceedance`]
/// counter (the second pass of a streaming calibration).
pub trait Replay: Send + Sync {
    /// The exceedance counts of every recorded row, summed (the order does not matter:
    /// the counts are integers).
    fn replay(&self, exceedance: &Exceedance) -> Tally;
}

/// Exceedance counts of residual rows against fixed thresholds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Tally {
    pub(super) link_hits: u64,
    pub(super) links: u64,
    pub(super) agent_any: u64,
    pub(super) agent_sum: u64,
    pub(super) steps: u64,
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
    pub(super) offsets: Vec<usize>,
    pub(super) delta: Vec<f64>,
    pub(super) agent_delta: Vec<f64>,
}

impl Exceedance {
    /// Counts one row as [`Calibrator::record`](crate::Calibrator::record) would record it: `residuals[s]` is `r_ij`
    /// of agent `agent`'s `s`-th neighbour; rows with a missing residual, and agents
    /// without neighbours, are skipped.
    pub fn count(&self, tally: &mut Tally, agent: usize, residuals: &[Option<f64>]) {
        let (a, b) = (self.offsets[agent], self.offsets[agent + 1]);
        if a == b || residuals.iter().any(Option::is_none) {
            return;
        }
        self.count_row(tally, agent, residuals.iter().flatten());
    }

    #[inline]
    pub(super) fn count_row<'a>(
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
