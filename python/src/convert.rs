//! Values across the boundary: Python objects to TOML values (a config given as a dict) and
//! back, and sosh-report's table columns to whole NumPy arrays.

use std::collections::HashMap;

use numpy::PyArray1;
use polars::prelude::{Column, DataType};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use sosh_sim::ConfigError;

/// `parent.key`, or `key` at the top.
fn child(parent: &str, key: &str) -> String {
    if parent.is_empty() {
        key.to_string()
    } else {
        format!("{parent}.{key}")
    }
}

/// A Python value as the TOML value a config file would hold: `dict` → table, `list`/`tuple`
/// and NumPy arrays → arrays, `bool`, `int`, `float`, `str` and NumPy scalars as themselves.
/// `key` is the value's dotted path, named by the error of a value TOML cannot hold.
pub fn to_toml(obj: &Bound<'_, PyAny>, key: &str) -> Result<toml::Value, ConfigError> {
    let at = if key.is_empty() { "config" } else { key };
    if obj.is_none() {
        return Err(ConfigError::new(
            at,
            "None is not a config value: leave the key out instead",
        ));
    }
    if obj.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(obj.is_truthy().unwrap_or(false)));
    }
    if obj.is_instance_of::<PyInt>() {
        return obj.extract::<i64>().map(toml::Value::Integer).map_err(|_| {
            ConfigError::new(
                at,
                format!(
                    "integer {} does not fit a 64-bit signed integer (as in a TOML file)",
                    obj.str().map_or_else(|_| "?".into(), |s| s.to_string())
                ),
            )
        });
    }
    if obj.is_instance_of::<PyFloat>() {
        return obj
            .extract::<f64>()
            .map(toml::Value::Float)
            .map_err(|e| ConfigError::new(at, e.to_string()));
    }
    if obj.is_instance_of::<PyString>() {
        return obj
            .extract::<String>()
            .map(toml::Value::String)
            .map_err(|e| ConfigError::new(at, e.to_string()));
    }
    if let Ok(dict) = obj.cast::<PyDict>() {
        let mut table = toml::Table::new();
        for (k, v) in dict.iter() {
            let Ok(name) = k.extract::<String>() else {
                return Err(ConfigError::new(
                    at,
                    format!(
                        "keys must be strings, got {}",
                        k.repr().map_or_else(|_| "?".into(), |s| s.to_string())
                    ),
                ));
            };
            let value = to_toml(&v, &child(key, &name))?;
            table.insert(name, value);
        }
        return Ok(toml::Value::Table(table));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let mut items = Vec::new();
        for (i, item) in obj
            .try_iter()
            .map_err(|e| ConfigError::new(at, e.to_string()))?
            .enumerate()
        {
            let item = item.map_err(|e| ConfigError::new(at, e.to_string()))?;
            items.push(to_toml(&item, &format!("{at}[{i}]"))?);
        }
        return Ok(toml::Value::Array(items));
    }
    // NumPy arrays and scalars (and anything else with `tolist`) as Python values.
    if let Ok(tolist) = obj.getattr("tolist")
        && let Ok(plain) = tolist.call0()
    {
        return to_toml(&plain, key);
    }
    let type_name = obj
        .get_type()
        .name()
        .map_or_else(|_| "?".into(), |n| n.to_string());
    Err(ConfigError::new(
        at,
        format!("a {type_name} is not a config value (use dict, list, bool, int, float or str)"),
    ))
}

/// A dict of the TOML schema as TOML text (a sweep file given as a dict).
#[pyfunction]
pub fn dumps_toml(py: Python<'_>, d: &Bound<'_, PyAny>) -> PyResult<String> {
    let value = to_toml(d, "").map_err(|e| crate::errors::config(py, &e))?;
    toml::to_string(&value).map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))
}

/// A TOML value as plain Python objects (`dict`, `list`, `int`, `float`, `bool`, `str`).
pub fn from_toml<'py>(py: Python<'py>, value: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match value {
        toml::Value::String(s) => PyString::new(py, s).into_any(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        toml::Value::Float(f) => PyFloat::new(py, *f).into_any(),
        toml::Value::Boolean(b) => PyBool::new(py, *b).to_owned().into_any(),
        toml::Value::Datetime(d) => PyString::new(py, &d.to_string()).into_any(),
        toml::Value::Array(items) => {
            let list = PyList::empty(py);
            for item in items {
                list.append(from_toml(py, item)?)?;
            }
            list.into_any()
        }
        toml::Value::Table(table) => {
            let dict = PyDict::new(py);
            for (k, v) in table {
                dict.set_item(k, from_toml(py, v)?)?;
            }
            dict.into_any()
        }
    })
}

/// One column of a sosh-report table as whole arrays, for `sosh._frames` to assemble into a
/// polars Series: `(name, kind, values, valid, categories)`.
///
/// `kind` is `str`, `u32`, `f64` or `bool`. Strings are dictionary-coded (`values` are
/// `uint32` codes into `categories`). `valid` is a boolean array where some values are
/// missing, else `None`; as in the parquet files (`sosh_report::export::write_parquet`), a
/// NaN or ±inf float is missing.
pub fn column<'py>(py: Python<'py>, col: &Column) -> PyResult<Bound<'py, PyTuple>> {
    let name = col.name().to_string();
    let err = |e: polars::error::PolarsError| {
        pyo3::exceptions::PyRuntimeError::new_err(format!("column {name}: {e}"))
    };
    let none = py.None().into_bound(py);
    let valid_array = |valid: Vec<bool>| -> Bound<'py, PyAny> {
        if valid.iter().all(|&v| v) {
            py.None().into_bound(py)
        } else {
            PyArray1::from_vec(py, valid).into_any()
        }
    };
    let (kind, values, valid, categories): (
        &str,
        Bound<'py, PyAny>,
        Bound<'py, PyAny>,
        Bound<'py, PyAny>,
    ) = match col.dtype() {
        DataType::String => {
            let ca = col.str().map_err(err)?;
            let mut codes = Vec::with_capacity(ca.len());
            let mut valid = Vec::with_capacity(ca.len());
            let mut index: HashMap<&str, u32> = HashMap::new();
            let mut names: Vec<&str> = Vec::new();
            for v in ca.iter() {
                valid.push(v.is_some());
                let s = v.unwrap_or("");
                let next = names.len() as u32;
                let code = *index.entry(s).or_insert_with(|| {
                    names.push(s);
                    next
                });
                codes.push(code);
            }
            (
                "str",
                PyArray1::from_vec(py, codes).into_any(),
                valid_array(valid),
                PyList::new(py, names)?.into_any(),
            )
        }
        DataType::UInt32 => {
            let ca = col.u32().map_err(err)?;
            let values: Vec<u32> = ca.iter().map(|v| v.unwrap_or(0)).collect();
            let valid: Vec<bool> = ca.iter().map(|v| v.is_some()).collect();
            (
                "u32",
                PyArray1::from_vec(py, values).into_any(),
                valid_array(valid),
                none.clone(),
            )
        }
        DataType::Float64 => {
            let ca = col.f64().map_err(err)?;
            let values: Vec<f64> = ca.iter().map(|v| v.unwrap_or(0.0)).collect();
            let valid: Vec<bool> = ca.iter().map(|v| v.is_some_and(f64::is_finite)).collect();
            (
                "f64",
                PyArray1::from_vec(py, values).into_any(),
                valid_array(valid),
                none.clone(),
            )
        }
        DataType::Boolean => {
            let ca = col.bool().map_err(err)?;
            let values: Vec<bool> = ca.iter().map(|v| v.unwrap_or(false)).collect();
            let valid: Vec<bool> = ca.iter().map(|v| v.is_some()).collect();
            (
                "bool",
                PyArray1::from_vec(py, values).into_any(),
                valid_array(valid),
                none.clone(),
            )
        }
        other => {
            return Err(pyo3::exceptions::PyRuntimeError::new_err(format!(
                "column {name}: no conversion for {other}"
            )));
        }
    };
    PyTuple::new(
        py,
        [
            PyString::new(py, &name).into_any(),
            PyString::new(py, kind).into_any(),
            values,
            valid,
            categories,
        ],
    )
}

/// Every column of a table, in order (see [`column()`]).
pub fn columns<'py>(py: Python<'py>, cols: &[Column]) -> PyResult<Bound<'py, PyList>> {
    let list = PyList::empty(py);
    for c in cols {
        list.append(column(py, c)?)?;
    }
    Ok(list)
}
