//! Detection outputs of `cargo xtask run` (placeholder: filled by the detection issue).

use std::path::Path;

use sosh_sim::{Experiment, TrialOutcome};

/// Writes detection-specific outputs (detection delays, false alarms, ROC) for experiments
/// that use detection; does nothing otherwise.
pub fn write_outputs(
    _exp: &Experiment,
    _outcomes: &[TrialOutcome],
    _out: &Path,
) -> anyhow::Result<()> {
    Ok(())
}
