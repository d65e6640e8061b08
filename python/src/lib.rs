//! The native module `sosh._sosh` of the `sosh` Python package (`python/sosh`): experiment
//! configs, runs with the GIL released, methods written in Python (`sosh.Rule`) and the
//! command line's commands in-process. The Python package wraps it; see `docs/python.md`.

use pyo3::prelude::*;

mod cli;
mod convert;
mod errors;
mod graph;
mod rules;
mod runs;

/// The native part of the `sosh` package: use `sosh` itself.
#[pymodule]
fn _sosh(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("PAPER_CONFIG", sosh_cli::PAPER_CONFIG)?;
    m.add_class::<runs::Config>()?;
    m.add_class::<runs::Run>()?;
    m.add_function(wrap_pyfunction!(runs::run, m)?)?;
    m.add_function(wrap_pyfunction!(cli::cli, m)?)?;
    m.add_function(wrap_pyfunction!(graph::graph_edges, m)?)?;
    m.add_function(wrap_pyfunction!(convert::dumps_toml, m)?)?;
    Ok(())
}
