//! The errors of a study: a bad sweep file or point, or a bad base config.

use sosh_config::SweepError;
use sosh_sim::ConfigError;

/// Why a study could not be set up or summarised. Both variants are about the input; their
/// messages name the key and already state the cause.
#[derive(Debug, Clone, thiserror::Error)]
pub enum StudyError {
    /// A key of the sweep file, or a point and what is wrong with its records.
    #[error(transparent)]
    Sweep(#[from] SweepError),
    /// A key of the base config.
    #[error(transparent)]
    Config(#[from] ConfigError),
}
