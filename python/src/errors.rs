//! Rust errors as Python exceptions: a config error keeps its key (`sosh.ConfigError`), other
//! input errors are `sosh.UsageError`, anything else a `RuntimeError`; the message is the one
//! line the command line prints.

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use sosh_config::SweepError;
use sosh_sim::ConfigError;

/// The exception class `name` of `sosh._errors`, called with `args`.
fn raise<'py, A>(py: Python<'py>, name: &str, args: A) -> PyErr
where
    A: pyo3::call::PyCallArgs<'py>,
{
    let made = py
        .import("sosh._errors")
        .and_then(|m| m.getattr(name))
        .and_then(|class| class.call1(args));
    match made {
        Ok(exc) => PyErr::from_value(exc),
        Err(e) => e,
    }
}

/// `sosh.ConfigError(key, message, text)`.
fn config_error(py: Python<'_>, key: &str, message: &str, text: &str) -> PyErr {
    raise(py, "ConfigError", (key, message, text))
}

/// A config error as `sosh.ConfigError`, with its key and message.
pub fn config(py: Python<'_>, e: &ConfigError) -> PyErr {
    config_error(py, &e.key, &e.message(), &e.to_string())
}

/// Any error of the libraries or of a command: its chain on one line, typed by what it is
/// about (see the module documentation).
pub fn anyhow(py: Python<'_>, err: &anyhow::Error) -> PyErr {
    let text = sosh_cli::error_line(err);
    for cause in err.chain() {
        if let Some(e) = cause.downcast_ref::<ConfigError>() {
            return config_error(py, &e.key, &e.message(), &text);
        }
        if let Some(e) = cause.downcast_ref::<SweepError>() {
            return config_error(py, &e.key, &e.message(), &text);
        }
    }
    if sosh_cli::is_usage_error(err) {
        raise(py, "UsageError", (text,))
    } else {
        PyRuntimeError::new_err(text)
    }
}

/// `sosh.UsageError(text)`: arguments the command line would refuse.
pub fn usage(py: Python<'_>, text: &str) -> PyErr {
    raise(py, "UsageError", (text.trim_end().to_string(),))
}
