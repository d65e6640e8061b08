//! The command line's commands in-process (`sweep`, `merge`, `calibrate`, `stability`): the
//! arguments are parsed by `sosh_cli::Command` exactly as `sosh` parses them, and the command
//! runs on a thread of its own with the GIL released.

use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;

use crate::errors;
use crate::rules::Shared;
use crate::runs::detached;

/// Runs `sosh ARGS…` in this process. Its output folder is staged as the command line's is;
/// the commands have no stop hook, so Ctrl-C takes effect when the command returns (its
/// complete results are then in place, and `KeyboardInterrupt` says so).
#[pyfunction]
pub fn cli(py: Python<'_>, args: Vec<String>) -> PyResult<()> {
    use clap::{Args as _, FromArgMatches as _, Subcommand as _};
    let app = sosh_cli::GlobalArgs::augment_args(sosh_cli::Command::augment_subcommands(
        clap::Command::new("sosh")
            .subcommand_required(true)
            .no_binary_name(true),
    ));
    let matches = app
        .try_get_matches_from(&args)
        .map_err(|e| errors::usage(py, &e.to_string()))?;
    let command = sosh_cli::Command::from_arg_matches(&matches)
        .map_err(|e| errors::usage(py, &e.to_string()))?;
    // `--quiet`, `--json` and the limits, as the command line takes them.
    sosh_cli::GlobalArgs::from_arg_matches(&matches)
        .map_err(|e| errors::usage(py, &e.to_string()))?
        .install()
        .map_err(|e| errors::anyhow(py, &e))?;
    let shared = Shared::default();
    let result = detached(py, &shared, None, || command.run());
    // What the command printed is out before Python prints anything else.
    sosh_cli::output::stdout_ok();
    match result {
        Ok(Ok(())) => Ok(()),
        Ok(Err(e)) => Err(errors::anyhow(py, &e)),
        Err(e) if e.is_instance_of::<PyKeyboardInterrupt>(py) => Err(PyKeyboardInterrupt::new_err(
            "interrupted: the command had no stop hook and ran to its end; its results are in place",
        )),
        Err(e) => Err(e),
    }
}
