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

mod calibration;
mod calibrator;
mod stats;
mod tail;
mod tally;
#[cfg(test)]
mod tests;

pub use calibration::{Calibration, FalseAlarmRates};
pub use calibrator::Calibrator;
pub use stats::{LinkStats, RunningStats, Stats, Thresholds};
pub use tally::{Exceedance, Replay, Tally};
