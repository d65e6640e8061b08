//! Errors raised when a mitigation's parameters are invalid.

/// Why a mitigation could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MitigationError {
    /// A parameter outside its allowed range.
    #[error("invalid parameter {name}: must be {allowed}, got {value}")]
    OutOfRange {
        /// Parameter name as in the config (`c`, `gamma`, `m`, `f`, `kappa`, ...).
        name: &'static str,
        /// What is allowed, e.g. `finite and > 0`.
        allowed: &'static str,
        /// The value given.
        value: f64,
    },
}

impl MitigationError {
    pub(crate) fn out_of_range(name: &'static str, allowed: &'static str, value: f64) -> Self {
        Self::OutOfRange {
            name,
            allowed,
            value,
        }
    }

    /// The parameter the error is about.
    pub fn name(&self) -> &'static str {
        match self {
            Self::OutOfRange { name, .. } => name,
        }
    }

    /// What is wrong, without the parameter's name (`must be finite and > 0, got -1`).
    pub fn reason(&self) -> String {
        match self {
            Self::OutOfRange { allowed, value, .. } => format!("must be {allowed}, got {value}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn message_names_the_parameter_range_and_value() {
        let e = MitigationError::out_of_range("c", "finite and > 0", -1.0);
        assert_eq!(
            e.to_string(),
            "invalid parameter c: must be finite and > 0, got -1"
        );
        assert_eq!(e.name(), "c");
        assert_eq!(e.reason(), "must be finite and > 0, got -1");
    }
}
