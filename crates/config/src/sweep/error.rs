//! The error of a sweep file or one of its points.

use crate::spec::{ConfigError, key_and_reason};

/// A sweep error: the key of the sweep file (or the point) it concerns and what is wrong.
///
/// Its message is `key: reason` and already states the cause; [`std::error::Error::source`]
/// gives the point's [`ConfigError`] when a sweep point is not a valid experiment.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepError {
    /// Dotted key, e.g. `axis[1].logspace` or `point 3`.
    pub key: String,
    /// What is wrong, typed.
    pub kind: SweepErrorKind,
}

/// What is wrong with a sweep file or one of its points.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum SweepErrorKind {
    /// A value of the sweep file outside what is allowed; the message says what is allowed.
    Invalid(String),
    /// A point (or the file's `[set]`) is not a valid experiment config.
    Config(ConfigError),
}

impl std::fmt::Display for SweepError {
    /// `key: reason` on one line of bounded length, as [`ConfigError`]'s.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&key_and_reason(&self.key, &self.message()))
    }
}

impl std::error::Error for SweepError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &self.kind {
            SweepErrorKind::Invalid(_) => None,
            SweepErrorKind::Config(e) => Some(e),
        }
    }
}

impl SweepError {
    /// A value of the sweep file at `key` outside what is allowed.
    pub fn new(key: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            kind: SweepErrorKind::Invalid(message.into()),
        }
    }

    /// What is wrong: the message without the key, on one line of bounded length.
    pub fn message(&self) -> String {
        let message = match &self.kind {
            SweepErrorKind::Invalid(message) => message.clone(),
            SweepErrorKind::Config(e) => e.to_string(),
        };
        crate::spec::one_line(&message, crate::spec::MAX_MESSAGE_CHARS)
    }
}
