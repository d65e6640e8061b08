//! Errors raised when a mitigation's parameters are invalid.

/// A mitigation parameter outside its allowed range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid parameter {name}: {reason}")]
pub struct MitigationError {
    /// Parameter name as in the config (`c`, `gamma`, `m`, `f`, ...).
    pub name: &'static str,
    /// What is allowed and what was given.
    pub reason: String,
}

impl MitigationError {
    pub(crate) fn new(name: &'static str, reason: impl Into<String>) -> Self {
        Self {
            name,
            reason: reason.into(),
        }
    }
}
