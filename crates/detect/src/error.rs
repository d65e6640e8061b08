//! Errors raised when a detection parameter or a thresholds table is invalid.

/// Why a noise model, predictor or detector could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DetectError {
    /// A parameter outside its allowed range.
    #[error("invalid parameter {name}: must be {allowed}, got {value}")]
    OutOfRange {
        /// Parameter name as in the config (`scale`, `order`, `window`).
        name: &'static str,
        /// What is allowed, e.g. `in 2..=64 for order 1`.
        allowed: String,
        /// The value given.
        value: f64,
    },
    /// A thresholds table has no entry for the directed link `(agent, neighbor)`.
    #[error("invalid parameter links: no threshold for link ({agent}, {neighbor})")]
    MissingLink {
        /// Receiving agent `i`.
        agent: usize,
        /// Neighbour `j`.
        neighbor: usize,
    },
    /// A thresholds table has no entry for `agent`.
    #[error("invalid parameter agents: no threshold for agent {agent}")]
    MissingAgent {
        /// The agent.
        agent: usize,
    },
    /// A thresholds table is for a graph of another size.
    #[error("invalid parameter {what}: thresholds for {got} {what}, graph has {expected}")]
    SizeMismatch {
        /// `agents` or `links` (directed).
        what: &'static str,
        /// Entries in the table.
        got: usize,
        /// Entries the graph needs.
        expected: usize,
    },
    /// A vector argument with the wrong number of coordinates (e.g. a drift direction
    /// that does not match the broadcast's dimension).
    #[error("invalid parameter {name}: must have {expected} coordinates, got {got}")]
    LengthMismatch {
        /// Parameter name (`direction`, `truthful`, `out`).
        name: &'static str,
        /// Coordinates required.
        expected: usize,
        /// Coordinates given.
        got: usize,
    },
    /// A calibration input without a single sample to calibrate on.
    #[error("invalid parameter {name}: must hold at least one link-step, got none")]
    NoSamples {
        /// Parameter name (`sequences`).
        name: &'static str,
    },
}

impl DetectError {
    pub(crate) fn out_of_range(name: &'static str, allowed: impl Into<String>, value: f64) -> Self {
        Self::OutOfRange {
            name,
            allowed: allowed.into(),
            value,
        }
    }

    /// The parameter (config key) the error is about.
    pub fn name(&self) -> &'static str {
        match self {
            Self::OutOfRange { name, .. } => name,
            Self::MissingLink { .. } => "links",
            Self::MissingAgent { .. } => "agents",
            Self::SizeMismatch { what, .. } => what,
            Self::LengthMismatch { name, .. } | Self::NoSamples { name } => name,
        }
    }

    /// What is wrong, without the parameter's name.
    pub fn reason(&self) -> String {
        match self {
            Self::OutOfRange { allowed, value, .. } => format!("must be {allowed}, got {value}"),
            Self::MissingLink { agent, neighbor } => {
                format!("no threshold for link ({agent}, {neighbor})")
            }
            Self::MissingAgent { agent } => format!("no threshold for agent {agent}"),
            Self::SizeMismatch {
                what,
                got,
                expected,
            } => {
                let what = if *what == "links" {
                    "directed links"
                } else {
                    what
                };
                format!("thresholds for {got} {what}, graph has {expected}")
            }
            Self::LengthMismatch { expected, got, .. } => {
                format!("must have {expected} coordinates, got {got}")
            }
            Self::NoSamples { .. } => "must hold at least one link-step, got none".to_string(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reasons_omit_the_name_the_message_has() {
        let e = DetectError::out_of_range("window", "in 2..=64 for order 1", 1.0);
        assert_eq!(
            e.to_string(),
            "invalid parameter window: must be in 2..=64 for order 1, got 1"
        );
        assert_eq!(
            (e.name(), e.reason().as_str()),
            ("window", "must be in 2..=64 for order 1, got 1")
        );
        let e = DetectError::SizeMismatch {
            what: "links",
            got: 3,
            expected: 20,
        };
        assert_eq!(e.name(), "links");
        assert_eq!(e.reason(), "thresholds for 3 directed links, graph has 20");
        let e = DetectError::LengthMismatch {
            name: "direction",
            expected: 2,
            got: 3,
        };
        assert_eq!(
            e.to_string(),
            "invalid parameter direction: must have 2 coordinates, got 3"
        );
        assert_eq!(e.name(), "direction");
        let e = DetectError::NoSamples { name: "sequences" };
        assert_eq!(
            e.to_string(),
            format!("invalid parameter sequences: {}", e.reason())
        );
    }
}
