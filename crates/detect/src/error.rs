//! Errors raised when a detection parameter is invalid.

/// A detection parameter outside its allowed range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid parameter {name}: {reason}")]
pub struct DetectError {
    /// Parameter name as in the config (`scale`, `order`, `window`, `kappa`, ...).
    pub name: &'static str,
    /// What is allowed and what was given.
    pub reason: String,
}

impl DetectError {
    pub(crate) fn new(name: &'static str, reason: impl Into<String>) -> Self {
        Self {
            name,
            reason: reason.into(),
        }
    }
}
