//! The sweep file as written in TOML: its base, `[set]`, `[theory]` and `[[axis]]` tables.

use serde::Deserialize;

use crate::spec::check_file_stem;

use super::error::SweepError;

/// Largest number of points a sweep may expand to (a typo in `num` should fail, not OOM).
pub const MAX_POINTS: usize = 10_000_000;

/// The sweep file as written in TOML: a base experiment config, optional fixed overrides
/// (`[set]`) or stability-analysis parameters (`[theory]`), and the axes swept.
#[derive(Debug, Clone, PartialEq, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(title = "sosh sweep file")]
pub struct SweepFile {
    /// Path of the base experiment config, relative to the folder of the sweep file.
    pub base: String,
    /// Name in titles and in the default output folder `results/<name>` (default: the
    /// sweep file's stem; a sweep's resolved `sweep.toml` records it). Letters, digits,
    /// `_`, `-` and `.`, not starting with `.`.
    #[serde(default)]
    #[schemars(
        length(min = 1, max = 100),
        pattern(r"^[A-Za-z0-9_-][A-Za-z0-9_.-]*$"),
        extend("x-default" = "the sweep file's stem")
    )]
    pub name: Option<String>,
    /// Default output folder, relative to the folder of the sweep file like `base` (a
    /// command line's `--out` overrides it).
    #[serde(default)]
    #[schemars(extend("x-default" = "`results/<name>`"))]
    pub output: Option<String>,
    /// Parameters of the attacked theory dynamics: with this table the file is a stability
    /// sweep (the analysis is swept, nothing is simulated) and axes may set `theory.*` keys.
    #[serde(default)]
    #[schemars(with = "Option<crate::spec::Theory>")]
    pub theory: Option<toml::Table>,
    /// Fixed overrides of the base for every point, `"dotted.path" = value`, written before
    /// the axes (experiment sweeps only).
    #[serde(default)]
    #[schemars(with = "std::collections::BTreeMap<String, serde_json::Value>")]
    pub set: toml::Table,
    /// The axes, outermost first; the points are their Cartesian product.
    #[schemars(length(min = 1))]
    pub axis: Vec<AxisSpec>,
}

impl SweepFile {
    /// Where a path written in the sweep file at `sweep_path` (`base`, `output`) lies: in the
    /// folder of the sweep file unless absolute, with `.` and `name/..` steps removed so that
    /// `configs/../results/x` reads `results/x`.
    pub fn resolve_path(sweep_path: &std::path::Path, written: &str) -> std::path::PathBuf {
        use std::path::{Component, Path, PathBuf};
        let joined = sweep_path.parent().unwrap_or(Path::new("")).join(written);
        let mut out = PathBuf::new();
        for c in joined.components() {
            match c {
                Component::CurDir => {}
                Component::ParentDir
                    if matches!(out.components().next_back(), Some(Component::Normal(_))) =>
                {
                    out.pop();
                }
                c => out.push(c),
            }
        }
        if out.as_os_str().is_empty() {
            PathBuf::from(".")
        } else {
            out
        }
    }

    /// The default output folder: `output` resolved like `base` (see
    /// [`SweepFile::resolve_path`]), if the file sets one.
    pub fn output_path(&self, sweep_path: &std::path::Path) -> Option<std::path::PathBuf> {
        self.output
            .as_deref()
            .map(|o| Self::resolve_path(sweep_path, o))
    }

    /// Parses sweep-file text.
    /// Syntax errors name their line and column, schema errors the key path (e.g.
    /// `axis[1].bogus`).
    pub fn parse(text: &str) -> Result<Self, SweepError> {
        let table = crate::experiment::parse_table(text)
            .map_err(|e| SweepError::new("sweep file", e.message()))?;
        serde_path_to_error::deserialize(toml::Value::Table(table))
            .map_err(|e| {
                let path = e.path().to_string();
                let message = crate::experiment::tidy_message(&e.inner().to_string());
                let key = if path == "." {
                    "sweep file".to_string()
                } else {
                    path
                };
                SweepError::new(key, message)
            })
            .and_then(|file: SweepFile| {
                if let Some(name) = &file.name {
                    check_file_stem("name", name)
                        .map_err(|e| SweepError::new(e.key.clone(), e.message()))?;
                }
                Ok(file)
            })
    }
}

/// One `[[axis]]`: the dotted path (or zipped paths) it sets and the values it takes,
/// exactly one of `values`, `range` or `logspace`.
#[derive(Debug, Clone, PartialEq, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(extend("allOf" = [
    { "oneOf": [{ "required": ["path"] }, { "required": ["paths"] }] },
    { "oneOf": [{ "required": ["values"] }, { "required": ["range"] }, { "required": ["logspace"] }] }
]))]
pub struct AxisSpec {
    /// Dotted path into the experiment config set by this axis: table keys and decimal
    /// indices into arrays (`method.3.gamma`, `attack.vector.0`); `theory.*` in a stability
    /// sweep. Either `path` or `paths`.
    pub path: Option<String>,
    /// Several dotted paths set together (zipped): each value is a list with one entry per
    /// path, or a scalar that goes to every path. No path may be swept twice.
    #[schemars(length(min = 1))]
    pub paths: Option<Vec<String>>,
    /// Explicit values, each of the TOML type of the value it replaces (integers and floats
    /// mix); a whole table is allowed (`{ kind = "cycle", n = 8 }`).
    #[schemars(with = "Option<Vec<serde_json::Value>>", length(min = 1))]
    pub values: Option<Vec<toml::Value>>,
    /// Evenly spaced values: `{ start, stop, num }` (floats, endpoints included) or
    /// `{ start, stop, step }` (integers, `stop` included when the step reaches it).
    pub range: Option<RangeSpec>,
    /// Geometric range `{ start, stop, num }`: positive floats at a constant ratio,
    /// endpoints exact.
    pub logspace: Option<LogspaceSpec>,
    /// Names of the values, one per value, in tables, figure panels and the
    /// `axis<i>_label` column: non-blank, without control characters, distinct.
    #[schemars(inner(length(min = 1, max = 100)))]
    pub labels: Option<Vec<String>>,
}

/// `range = { start, stop, num }` (linear, floats) or `{ start, stop, step }` (integers):
/// exactly one of `num` and `step`. Generated floats are rounded to 12 significant digits.
#[derive(Debug, Clone, PartialEq, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(extend("oneOf" = [{ "required": ["num"] }, { "required": ["step"] }]))]
pub struct RangeSpec {
    /// First value (an integer with `step`).
    #[schemars(with = "f64")]
    pub start: toml::Value,
    /// Last value: included with `num`; with `step`, included when the step reaches it.
    #[schemars(with = "f64")]
    pub stop: toml::Value,
    /// Number of evenly spaced values (floats).
    #[schemars(range(min = 1, max = 10_000_000))]
    pub num: Option<usize>,
    /// Integer increment, non-zero and leading from `start` to `stop` (negative to count
    /// down).
    #[schemars(extend("not" = { "const": 0 }))]
    pub step: Option<i64>,
}

/// `logspace = { start, stop, num }`: `num` values from `start` to `stop` at a constant ratio.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct LogspaceSpec {
    /// First value.
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub start: f64,
    /// Last value.
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub stop: f64,
    /// Number of values.
    #[schemars(range(min = 1, max = 10_000_000))]
    pub num: usize,
}
