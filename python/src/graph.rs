//! Graphs of any family as edge lists, built by sosh-graph exactly as a run builds them.

use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use serde::Deserialize as _;
use sosh_sim::config::GraphSpec;

use crate::convert;
use crate::errors;

/// `(n, edges)` of the graph a config's `graph` table describes: `edges` is an `(E, 2)`
/// `int64` array of `[i, j]` with `i < j`, in sosh-graph's order.
#[pyfunction]
pub fn graph_edges<'py>(
    py: Python<'py>,
    spec: &Bound<'py, PyAny>,
) -> PyResult<(usize, Bound<'py, PyAny>)> {
    let value = convert::to_toml(spec, "graph").map_err(|e| errors::config(py, &e))?;
    let spec = GraphSpec::deserialize(value)
        .map_err(|e| errors::config(py, &sosh_sim::ConfigError::new("graph", e.to_string())))?;
    let g = spec.build().map_err(|e| errors::config(py, &e))?;
    let flat: Vec<i64> = g
        .edges()
        .iter()
        .flat_map(|&(i, j)| [i.min(j) as i64, i.max(j) as i64])
        .collect();
    let edges = PyArray1::from_vec(py, flat).reshape([g.n_edges(), 2])?;
    Ok((g.n_nodes(), edges.into_any()))
}
