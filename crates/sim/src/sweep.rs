//! Monte Carlo sweeps over any config value: sweep files, the expanded plan of points, the
//! deterministic split of the (point × trial) work into shards, and per-point summaries.
//!
//! A sweep file names a `base` experiment config and a list of `[[axis]]`. Each axis sets one
//! dotted `path` or several zipped `paths` to a list of `values`, a linear `range = {start,
//! stop, num}`, an integer `range = {start, stop, step}` or a geometric `logspace = {start,
//! stop, num}`; a range on zipped paths sets every path to the same value. The points are the
//! Cartesian product, first axis outermost. Within a point, shorter paths are written first,
//! so a whole table (`graph`) and one of its fields (`graph.n`) can be swept on separate axes.
//! An optional `[set]` table of `"dotted.path" = value` overrides the base for every point.
//!
//! Every trial draws from the stream of the base seed and its trial index, as in a run, so
//! points that agree in shape see the same initial states and noise (common random numbers)
//! and any (point, trial) unit can run on any machine: [`split_work`] hands out contiguous
//! slices of the point-major unit list, balanced by estimated work.

use std::ops::Range;
use std::str::FromStr;

use rayon::prelude::*;
use serde::Deserialize;

use sosh_detect::Thresholds;

use crate::config::{
    ConfigError, Experiment, ExperimentConfig, Limits, MAX_ADDRESSABLE_BYTES, MAX_LABEL_CHARS,
    check_file_stem, human_bytes, key_and_reason, shown, shown_number,
};
use crate::metrics::Metric;
use crate::runner::run_trial;
use crate::stats::{Spread, spread};
use crate::summary::summarize;
use crate::trial::{AlarmCounts, TrialOutcome};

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
    fn new(key: impl Into<String>, message: impl Into<String>) -> Self {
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
        crate::config::one_line(&message, crate::config::MAX_MESSAGE_CHARS)
    }
}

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
    #[schemars(with = "Option<crate::theory::Theory>")]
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
        let table = crate::config::parse_table(text)
            .map_err(|e| SweepError::new("sweep file", e.message()))?;
        serde_path_to_error::deserialize(toml::Value::Table(table))
            .map_err(|e| {
                let path = e.path().to_string();
                let message = crate::config::tidy_message(&e.inner().to_string());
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

/// One axis after expansion: the paths it sets and, per value, the new values and a label.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Dotted paths set together.
    pub paths: Vec<String>,
    /// For each value: one TOML value per path.
    pub values: Vec<Vec<toml::Value>>,
    /// Optional label per value.
    pub labels: Option<Vec<String>>,
}

/// One point of the product.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// Position in the deterministic product order.
    pub index: usize,
    /// Index of the chosen value on each axis.
    pub picks: Vec<usize>,
    /// (path, value) in axis order.
    pub assignments: Vec<(String, toml::Value)>,
    /// Labels of the labelled axes, in axis order.
    pub labels: Vec<String>,
}

impl Point {
    /// `point 3` or `point 3 (ring, n20)`, for messages.
    pub fn name(&self) -> String {
        if self.labels.is_empty() {
            format!("point {}", self.index)
        } else {
            format!("point {} ({})", self.index, self.labels.join(", "))
        }
    }
}

fn as_number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(x) => Some(*x),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

/// Rounds to 12 significant digits so grid values print as typed (0.1, not
/// 0.10000000000000002).
fn round12(v: f64) -> f64 {
    format!("{v:.12e}").parse().unwrap_or(v)
}

/// Expands `axis[i]`.
pub fn expand_axis(i: usize, spec: AxisSpec) -> Result<Axis, SweepError> {
    let key = format!("axis[{i}]");
    let paths = match (spec.path, spec.paths) {
        (Some(p), None) => vec![p],
        (None, Some(ps)) if !ps.is_empty() => ps,
        _ => {
            return Err(SweepError::new(
                &key,
                "needs exactly one of path or paths (non-empty)",
            ));
        }
    };
    let zipped = paths.len() > 1;
    // A generated scalar goes to every path of a zipped axis.
    let each = |v: toml::Value| vec![v; paths.len()];
    let scalars: Vec<toml::Value> = match (spec.values, spec.range, spec.logspace) {
        (Some(vs), None, None) => {
            let values = vs
                .into_iter()
                .enumerate()
                .map(|(j, v)| {
                    if !zipped {
                        return Ok(vec![v]);
                    }
                    match v {
                        toml::Value::Array(a) if a.len() == paths.len() => Ok(a),
                        // A scalar goes to every path, as a generated value does.
                        toml::Value::Array(_) => Err(SweepError::new(
                            format!("{key}.values[{j}]"),
                            format!(
                                "expected a scalar or a list of {} values (one per path)",
                                paths.len()
                            ),
                        )),
                        v => Ok(each(v)),
                    }
                })
                .collect::<Result<Vec<_>, _>>()?;
            return finish_axis(&key, paths, values, spec.labels);
        }
        (None, Some(r), None) => range_values(&key, &r)?,
        (None, None, Some(l)) => logspace_values(&key, &l)?,
        _ => {
            return Err(SweepError::new(
                &key,
                "needs exactly one of values, range or logspace",
            ));
        }
    };
    let values = scalars.into_iter().map(each).collect();
    finish_axis(&key, paths, values, spec.labels)
}

fn finish_axis(
    key: &str,
    paths: Vec<String>,
    values: Vec<Vec<toml::Value>>,
    labels: Option<Vec<String>>,
) -> Result<Axis, SweepError> {
    if values.is_empty() {
        return Err(SweepError::new(format!("{key}.values"), "empty"));
    }
    if let Some(l) = &labels {
        if l.len() != values.len() {
            return Err(SweepError::new(
                format!("{key}.labels"),
                format!("{} labels for {} values", l.len(), values.len()),
            ));
        }
        // Labels name table rows, figure panels and figure files: checked before anything runs.
        let mut seen = std::collections::HashSet::new();
        for (j, label) in l.iter().enumerate() {
            let bad = |m: String| Err(SweepError::new(format!("{key}.labels[{j}]"), m));
            if label.trim().is_empty() || label.chars().any(char::is_control) {
                return bad(format!(
                    "\"{}\": must be non-blank, without control characters",
                    shown(label)
                ));
            }
            let n = label.chars().count();
            if n > MAX_LABEL_CHARS {
                return bad(format!(
                    "is {n} characters long, at most {MAX_LABEL_CHARS} (it becomes part of file names)"
                ));
            }
            if !seen.insert(label.as_str()) {
                return bad(format!("\"{label}\" is used twice"));
            }
        }
    }
    Ok(Axis {
        paths,
        values,
        labels,
    })
}

fn range_values(key: &str, r: &RangeSpec) -> Result<Vec<toml::Value>, SweepError> {
    let key = format!("{key}.range");
    match (r.num, r.step) {
        (Some(num), None) => {
            let (Some(start), Some(stop)) = (as_number(&r.start), as_number(&r.stop)) else {
                return Err(SweepError::new(&key, "start and stop must be numbers"));
            };
            if !(start.is_finite() && stop.is_finite()) || num == 0 || num > MAX_POINTS {
                return Err(SweepError::new(
                    &key,
                    format!("needs finite start, stop and 1 <= num <= {MAX_POINTS}"),
                ));
            }
            Ok((0..num)
                .map(|k| {
                    let t = if num == 1 {
                        0.0
                    } else {
                        k as f64 / (num - 1) as f64
                    };
                    toml::Value::Float(round12(start + t * (stop - start)))
                })
                .collect())
        }
        (None, Some(step)) => {
            let (toml::Value::Integer(start), toml::Value::Integer(stop)) = (&r.start, &r.stop)
            else {
                return Err(SweepError::new(
                    &key,
                    "an integer range (step) needs integer start and stop",
                ));
            };
            // In i128: no difference of two i64 overflows.
            let (start, stop, step) = (i128::from(*start), i128::from(*stop), i128::from(step));
            if step == 0 || (stop - start).signum() * step.signum() < 0 {
                return Err(SweepError::new(
                    &key,
                    format!("step {step} does not lead from {start} to {stop}"),
                ));
            }
            let count = (stop - start) / step + 1;
            if count > MAX_POINTS as i128 {
                return Err(SweepError::new(
                    &key,
                    format!("{count} values, at most {MAX_POINTS}"),
                ));
            }
            // Every value lies between start and stop, so it is an i64.
            Ok((0..count)
                .map(|k| toml::Value::Integer((start + k * step) as i64))
                .collect())
        }
        _ => Err(SweepError::new(
            &key,
            "needs exactly one of num (linear, floats) or step (integers)",
        )),
    }
}

fn logspace_values(key: &str, l: &LogspaceSpec) -> Result<Vec<toml::Value>, SweepError> {
    let key = format!("{key}.logspace");
    let ok = |v: f64| v.is_finite() && v > 0.0;
    if !(ok(l.start) && ok(l.stop)) || l.num == 0 || l.num > MAX_POINTS {
        return Err(SweepError::new(
            &key,
            format!(
                "needs finite start, stop > 0 and 1 <= num <= {MAX_POINTS}, got start = {}, stop = {}, num = {}",
                shown_number(l.start),
                shown_number(l.stop),
                l.num
            ),
        ));
    }
    let (a, b) = (l.start.ln(), l.stop.ln());
    Ok((0..l.num)
        .map(|k| {
            // Endpoints exactly as typed; the ratio is constant between them.
            let v = if k == 0 {
                l.start
            } else if k + 1 == l.num {
                l.stop
            } else {
                round12((a + (b - a) * k as f64 / (l.num - 1) as f64).exp())
            };
            toml::Value::Float(v)
        })
        .collect())
}

/// The Cartesian product of the axes, first axis outermost.
pub fn product(axes: &[Axis]) -> Vec<Point> {
    let total: usize = axes.iter().map(|a| a.values.len()).product();
    (0..total)
        .map(|index| {
            let mut rem = index;
            let mut picks = vec![0; axes.len()];
            for (k, a) in axes.iter().enumerate().rev() {
                picks[k] = rem % a.values.len();
                rem /= a.values.len();
            }
            let mut assignments = Vec::new();
            let mut labels = Vec::new();
            for (a, &j) in axes.iter().zip(&picks) {
                for (p, v) in a.paths.iter().zip(&a.values[j]) {
                    assignments.push((p.clone(), v.clone()));
                }
                if let Some(l) = &a.labels {
                    labels.push(l[j].clone());
                }
            }
            Point {
                index,
                picks,
                assignments,
                labels,
            }
        })
        .collect()
}

/// The number of values an axis declares, without expanding it (0 when malformed: its
/// expansion reports why).
fn declared_len(a: &AxisSpec) -> usize {
    match (&a.values, &a.range, &a.logspace) {
        (Some(v), None, None) => v.len(),
        (None, Some(r), None) => match (r.num, r.step, &r.start, &r.stop) {
            (Some(num), None, _, _) => num,
            (None, Some(step), toml::Value::Integer(start), toml::Value::Integer(stop))
                if step != 0 =>
            {
                let count = (i128::from(*stop) - i128::from(*start)) / i128::from(step) + 1;
                usize::try_from(count.max(0)).unwrap_or(usize::MAX)
            }
            _ => 0,
        },
        (None, None, Some(l)) => l.num,
        _ => 0,
    }
}

/// Expands every axis, rejects paths swept twice and products larger than [`MAX_POINTS`].
pub fn expand_axes(specs: Vec<AxisSpec>) -> Result<Vec<Axis>, SweepError> {
    if specs.is_empty() {
        return Err(SweepError::new("axis", "at least one [[axis]] is required"));
    }
    // The product of the declared lengths first: no axis is expanded for a product that is
    // refused anyway.
    let declared = specs
        .iter()
        .try_fold(1usize, |acc, a| {
            acc.checked_mul(declared_len(a).clamp(1, MAX_POINTS))
        })
        .filter(|&t| t <= MAX_POINTS);
    if declared.is_none() {
        return Err(SweepError::new(
            "axis",
            format!("the product has more than {MAX_POINTS} points"),
        ));
    }
    let axes = specs
        .into_iter()
        .enumerate()
        .map(|(i, a)| expand_axis(i, a))
        .collect::<Result<Vec<_>, _>>()?;
    let mut seen = std::collections::HashSet::new();
    for p in axes.iter().flat_map(|a| &a.paths) {
        if !seen.insert(p.as_str()) {
            return Err(SweepError::new(
                "axis",
                format!("path {p:?} is swept twice"),
            ));
        }
    }
    let total = axes
        .iter()
        .try_fold(1usize, |acc, a| acc.checked_mul(a.values.len()))
        .filter(|&t| t <= MAX_POINTS);
    if total.is_none() {
        return Err(SweepError::new(
            "axis",
            format!("the product has more than {MAX_POINTS} points"),
        ));
    }
    Ok(axes)
}

/// Sets the value at a dotted `path` (table keys, or decimal indices into arrays) of `value`.
///
/// Every intermediate segment must exist; the last may be new inside an existing table (the
/// schema check that follows rejects unknown keys). Replacing an existing value with one of a
/// different TOML type is an error, except integer ↔ float.
pub fn set_dotted(value: &mut toml::Value, path: &str, new: toml::Value) -> Result<(), SweepError> {
    let segments: Vec<&str> = path.split('.').collect();
    if path.is_empty() || segments.iter().any(|s| s.is_empty()) {
        return Err(SweepError::new(format!("{path:?}"), "empty path segment"));
    }
    let mut cur = value;
    for (depth, seg) in segments.iter().enumerate() {
        let here = segments[..=depth].join(".");
        let last = depth + 1 == segments.len();
        cur = match cur {
            toml::Value::Table(t) => {
                if last {
                    if let Some(old) = t.get(*seg) {
                        check_same_type(&here, old, &new)?;
                    }
                    t.insert((*seg).to_string(), new);
                    return Ok(());
                }
                t.get_mut(*seg)
                    .ok_or_else(|| SweepError::new(&here, "unknown key"))?
            }
            toml::Value::Array(a) => {
                let i: usize = seg
                    .parse()
                    .map_err(|_| SweepError::new(&here, "expected an array index"))?;
                let len = a.len();
                let slot = a.get_mut(i).ok_or_else(|| {
                    SweepError::new(&here, format!("index {i} out of range (len {len})"))
                })?;
                if last {
                    check_same_type(&here, slot, &new)?;
                    *slot = new;
                    return Ok(());
                }
                slot
            }
            other => {
                return Err(SweepError::new(
                    &here,
                    format!("cannot index into a {}", other.type_str()),
                ));
            }
        };
    }
    unreachable!("the loop returns at the last segment")
}

fn check_same_type(path: &str, old: &toml::Value, new: &toml::Value) -> Result<(), SweepError> {
    let numeric = |v: &toml::Value| matches!(v, toml::Value::Integer(_) | toml::Value::Float(_));
    if old.type_str() != new.type_str() && !(numeric(old) && numeric(new)) {
        return Err(SweepError::new(
            path,
            format!("expected {}, got {}", old.type_str(), new.type_str()),
        ));
    }
    Ok(())
}

/// The base document with a point's values written in, shorter paths first.
pub fn point_document(base: &toml::Value, point: &Point) -> Result<toml::Value, SweepError> {
    let mut v = base.clone();
    let mut order: Vec<&(String, toml::Value)> = point.assignments.iter().collect();
    // Stable: paths of equal depth keep axis order.
    order.sort_by_key(|(p, _)| p.split('.').count());
    for (path, new) in order {
        set_dotted(&mut v, path, new.clone())?;
    }
    Ok(v)
}

/// An experiment sweep expanded into points, each a parsed experiment config.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The axes, outermost first.
    pub axes: Vec<Axis>,
    /// The points in product order.
    pub points: Vec<Point>,
    /// The experiment config of each point.
    pub configs: Vec<ExperimentConfig>,
}

impl Plan {
    /// Expands an experiment sweep over `base` (the base config as a TOML table). Every point
    /// is parsed by the experiment schema; [`Plan::validate`] then checks values.
    pub fn new(file: &SweepFile, base: &toml::Table) -> Result<Plan, SweepError> {
        if file.theory.is_some() {
            return Err(SweepError::new(
                "theory",
                "only for stability sweeps, not experiment sweeps",
            ));
        }
        let axes = expand_axes(file.axis.clone())?;
        check_plan_size(&axes, base)?;
        let points = product(&axes);
        let base = with_set(base, &file.set)?;
        let configs = points
            .iter()
            .map(|p| {
                let doc = point_document(&base, p).map_err(|e| in_point(p, e.to_string()))?;
                ExperimentConfig::from_value(doc).map_err(|e| point_config(p, e))
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Plan {
            axes,
            points,
            configs,
        })
    }

    /// Validates every point like a run (inline calibration included), in parallel. The
    /// error reported is that of the first failing point in plan order.
    pub fn validate(&self) -> Result<Vec<Experiment>, SweepError> {
        self.validate_with(&|| {})
    }

    /// As [`Plan::validate`], calling `progress` once per validated point.
    ///
    /// Inline calibration runs once per distinct calibration scenario ([`calibration_key`]):
    /// points that differ only in κ, the attack, the methods or the metrics reuse the
    /// thresholds of the first such point, which is what their own calibration would give.
    pub fn validate_with(
        &self,
        progress: &(dyn Fn() + Sync),
    ) -> Result<Vec<Experiment>, SweepError> {
        // Every point's experiment is held at once: together they must fit the limit.
        let held: f64 = self.configs.iter().map(|c| c.resident_bytes()).sum();
        let limit = memory_limit();
        if held.is_nan() || held > limit {
            return Err(SweepError::new(
                "axis",
                format!(
                    "{} points need an estimated {} of memory for their experiments, above the limit of {} (raise it with --max-memory-gb)",
                    self.configs.len(),
                    human_bytes(held),
                    human_bytes(limit)
                ),
            ));
        }
        let keys: Vec<Option<String>> = self.configs.iter().map(calibration_key).collect();
        // The first point of each calibration key, in plan order.
        let mut first: Vec<usize> = Vec::new();
        let mut first_of: std::collections::HashMap<&str, usize> = Default::default();
        for (i, k) in keys.iter().enumerate() {
            if let Some(k) = k
                && !first_of.contains_key(k.as_str())
            {
                first_of.insert(k, first.len());
                first.push(i);
            }
        }
        let is_first: std::collections::HashSet<usize> = first.iter().copied().collect();
        let check = |i: usize, thresholds: Option<Thresholds>| {
            let r = self.configs[i]
                .clone()
                .validate_with_thresholds(thresholds)
                .map_err(|e| point_config(&self.points[i], e));
            progress();
            r
        };
        let calibrated: Vec<Result<Experiment, SweepError>> =
            first.par_iter().map(|&i| check(i, None)).collect();
        let thresholds = |i: usize| -> Option<Thresholds> {
            let j = *first_of.get(keys[i].as_deref()?)?;
            let exp = calibrated[j].as_ref().ok()?;
            let th = exp.detection.as_ref()?.setup.thresholds.as_ref()?;
            Some((**th).clone())
        };
        let mut results: Vec<Option<Result<Experiment, SweepError>>> = (0..self.configs.len())
            .into_par_iter()
            .map(|i| (!is_first.contains(&i)).then(|| check(i, thresholds(i))))
            .collect();
        for (j, r) in first.iter().zip(calibrated) {
            results[*j] = Some(r);
        }
        // The first failing point in plan order is reported.
        results.into_iter().flatten().collect()
    }

    /// Trials of each point.
    pub fn trials(&self) -> Vec<usize> {
        self.configs.iter().map(|c| c.trials).collect()
    }
}

/// Bytes per value of a TOML document or parsed config held in memory (the value, its key
/// and its share of the table it sits in), with margin.
const TOML_VALUE_BYTES: f64 = 128.0;

/// Values in a TOML document (every table entry and array element, nested).
fn toml_values(v: &toml::Value) -> f64 {
    1.0 + match v {
        toml::Value::Table(t) => t.values().map(toml_values).sum(),
        toml::Value::Array(a) => a.iter().map(toml_values).sum(),
        _ => 0.0,
    }
}

/// The memory limit of this process, never beyond [`MAX_ADDRESSABLE_BYTES`].
fn memory_limit() -> f64 {
    let limit = Limits::current().memory_bytes;
    if limit.is_nan() {
        Limits::default().memory_bytes
    } else {
        limit.min(MAX_ADDRESSABLE_BYTES)
    }
}

/// Refuses a plan whose points (each a copy of the base with its values, then a parsed
/// config) would not fit the memory limit, before any point is built.
fn check_plan_size(axes: &[Axis], base: &toml::Table) -> Result<(), SweepError> {
    let points: f64 = axes.iter().map(|a| a.values.len() as f64).product();
    let base_values: f64 = base.values().map(toml_values).sum();
    // Per point: its assignments (the largest value of each axis) and the config.
    let assigned: f64 = axes
        .iter()
        .map(|a| {
            a.values
                .iter()
                .map(|vs| vs.iter().map(toml_values).sum::<f64>())
                .fold(0.0, f64::max)
        })
        .sum();
    let bytes = points * TOML_VALUE_BYTES * (base_values + 2.0 * assigned);
    let limit = memory_limit();
    if bytes.is_nan() || bytes > limit {
        return Err(SweepError::new(
            "axis",
            format!(
                "{points} points of a base of {base_values} values need an estimated {} of memory, above the limit of {} (raise it with --max-memory-gb)",
                human_bytes(bytes),
                human_bytes(limit)
            ),
        ));
    }
    Ok(())
}

/// The base with the `[set]` overrides written in, shorter paths first.
pub fn with_set(base: &toml::Table, set: &toml::Table) -> Result<toml::Value, SweepError> {
    let mut v = toml::Value::Table(base.clone());
    let mut order: Vec<(&String, &toml::Value)> = set.iter().collect();
    order.sort_by_key(|(p, _)| p.split('.').count());
    for (path, new) in order {
        set_dotted(&mut v, path, new.clone()).map_err(|e| SweepError {
            key: format!("set.{}", e.key),
            kind: e.kind,
        })?;
    }
    Ok(v)
}

/// What inline calibration depends on: the config without the values it does not read
/// (name, trials, attack, metrics, methods, κ and the response policy). `None` when the point
/// does not calibrate inline.
pub fn calibration_key(config: &ExperimentConfig) -> Option<String> {
    let det = config.detection.as_ref()?;
    if det.thresholds != "inline" {
        return None;
    }
    let mut c = config.clone();
    c.name = String::new();
    c.trials = 0;
    c.attack = None;
    c.metrics = Default::default();
    c.method = Vec::new();
    if let Some(d) = c.detection.as_mut() {
        d.kappa = 0.0;
        d.floor = 0.0;
        d.reconnect = None;
        d.flag_rule = Default::default();
        d.kappa_sweep = Vec::new();
        d.scenario = Vec::new();
    }
    toml::to_string(&c).ok()
}

fn in_point(p: &Point, message: String) -> SweepError {
    SweepError::new(p.name(), message)
}

/// Point `p` is not a valid experiment.
fn point_config(p: &Point, e: ConfigError) -> SweepError {
    SweepError {
        key: p.name(),
        kind: SweepErrorKind::Config(e),
    }
}

/// Estimated work of one trial of every method of `exp`: agent updates plus link updates
/// (each undirected edge is read from both ends) over all steps.
pub fn trial_work(exp: &Experiment) -> u64 {
    let n = exp.graph.n_nodes() as u64;
    let links = 2 * exp.graph.n_edges() as u64;
    (exp.config.steps as u64)
        .saturating_mul(n + links)
        .saturating_mul(exp.methods.len() as u64)
}

/// Link updates of one trial of every method (the dry run's "edge-updates").
pub fn edge_updates(exp: &Experiment) -> u64 {
    (exp.config.steps as u64)
        .saturating_mul(2 * exp.graph.n_edges() as u64)
        .saturating_mul(exp.methods.len() as u64)
}

/// Estimated peak memory of running one point with at most `threads` trials at once: the
/// sum of [`ExperimentConfig::memory_with`], the terms config validation checks (with
/// [`crate::config::ESTIMATE_THREADS`] trials at once) and a sweep's held experiments
/// ([`ExperimentConfig::resident_bytes`]) add up.
pub fn peak_memory_bytes(exp: &Experiment, threads: usize) -> u64 {
    // Saturating: an estimate beyond u64 reads as u64::MAX.
    exp.config.memory_with(threads).total() as u64
}

/// A slice `I/N` of a sweep's work (`0 <= I < N`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This shard, from 0.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl Shard {
    /// The whole sweep.
    pub const ALL: Shard = Shard { index: 0, count: 1 };
}

impl FromStr for Shard {
    type Err = SweepError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || {
            SweepError::new(
                "--shard",
                format!("expected I/N with integers 0 <= I < N, got {s:?}"),
            )
        };
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// The (point, trials) slices of `shard`, in point order.
///
/// The units (point, trial) are listed point-major; unit `u` of weight `w_p` (the point's
/// [`trial_work`]) goes to shard `⌊N (W_<u + w_p/2) / W⌋`, `W` the total weight and `W_<u`
/// the weight before it. Shards are thus contiguous, balanced by work, disjoint and together
/// cover every unit; with more shards than units some are empty. Integer arithmetic keeps
/// the split identical on every machine.
pub fn split_work(work: &[u64], trials: &[usize], shard: Shard) -> Vec<(usize, Range<usize>)> {
    assert_eq!(work.len(), trials.len(), "one work estimate per point");
    let n = shard.count as u128;
    let w: Vec<u128> = work.iter().map(|&c| u128::from(c.max(1))).collect();
    let total: u128 = w.iter().zip(trials).map(|(c, &t)| c * t as u128).sum();
    let owner = |before: u128, c: u128| ((2 * before + c) * n / (2 * total.max(1))).min(n - 1);
    let mut out = Vec::new();
    let mut acc = 0u128;
    for (p, (&c, &t)) in w.iter().zip(trials).enumerate() {
        // Owners increase with the trial, so this shard's trials form one range; find its
        // ends by bisection.
        let first_at_least = |s: u128| {
            let (mut lo, mut hi) = (0usize, t);
            while lo < hi {
                let mid = (lo + hi) / 2;
                if owner(acc + mid as u128 * c, c) >= s {
                    hi = mid;
                } else {
                    lo = mid + 1;
                }
            }
            lo
        };
        let s = shard.index as u128;
        let (a, b) = (first_at_least(s), first_at_least(s + 1));
        if a < b {
            out.push((p, a..b));
        }
        acc += c * t as u128;
    }
    out
}

/// Runs every method of `exp` on the given trials, in parallel; outcomes ordered by
/// (method, trial), bit-identical for any thread count. `progress` is called per outcome.
pub fn run_trials(
    exp: &Experiment,
    trials: Range<usize>,
    progress: &(dyn Fn() + Sync),
) -> Vec<TrialOutcome> {
    let jobs: Vec<(usize, usize)> = (0..exp.methods.len())
        .flat_map(|m| trials.clone().map(move |t| (m, t)))
        .collect();
    jobs.par_iter()
        .map(|&(m, t)| {
            let o = run_trial(exp, m, t);
            progress();
            o
        })
        .collect()
}

/// Detection counts of one trial of a detecting method, kept as integers so that shards
/// store them exactly.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DetectionCounts {
    /// (attacked agent, normal neighbour) pairs.
    pub pairs: u64,
    /// Of those, flagged at or after the onset.
    pub detected: u64,
    /// Sum of the detected pairs' delays (steps).
    pub delay_sum: u64,
    /// Tested agent-steps on broadcasts that were not spoofed.
    pub agent_steps: u64,
    /// Of those, agent-steps with a false alarm.
    pub false_alarm_steps: u64,
}

fn ratio(a: u64, b: u64) -> f64 {
    if b == 0 {
        f64::NAN
    } else {
        a as f64 / b as f64
    }
}

impl DetectionCounts {
    /// Counts of an outcome, `None` for a rule that does not detect.
    pub fn of(o: &TrialOutcome) -> Option<Self> {
        if o.detections.is_empty() && o.alarms == AlarmCounts::default() {
            return None;
        }
        let delays: Vec<u64> = o
            .detections
            .iter()
            .filter_map(|d| d.delay())
            .map(|d| d as u64)
            .collect();
        Some(Self {
            pairs: o.detections.len() as u64,
            detected: delays.len() as u64,
            delay_sum: delays.iter().sum(),
            agent_steps: o.alarms.agent_steps,
            false_alarm_steps: o.alarms.agent_false_alarm_steps,
        })
    }

    /// Fraction of pairs detected (NaN without pairs).
    pub fn detected_fraction(&self) -> f64 {
        ratio(self.detected, self.pairs)
    }

    /// Mean delay of the detected pairs (NaN if none).
    pub fn delay_mean(&self) -> f64 {
        ratio(self.delay_sum, self.detected)
    }

    /// Agent-steps with a false alarm per tested agent-step (NaN if none tested).
    pub fn false_alarm_rate(&self) -> f64 {
        ratio(self.false_alarm_steps, self.agent_steps)
    }
}

/// What a sweep keeps of one (point, method, trial): enough to recompute every summary.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialRecord {
    /// Point index.
    pub point: usize,
    /// Method index.
    pub method: usize,
    /// Trial index.
    pub trial: usize,
    /// First diverged step.
    pub diverged_at: Option<usize>,
    /// Detection counts of detecting methods.
    pub detection: Option<DetectionCounts>,
    /// `V[k]` (empty for a diverged trial: summaries leave it out).
    pub curve: Vec<f64>,
}

impl TrialRecord {
    /// The record of an outcome of point `point`.
    pub fn of(point: usize, o: TrialOutcome) -> Self {
        let detection = DetectionCounts::of(&o);
        Self {
            point,
            method: o.method,
            trial: o.trial,
            diverged_at: o.diverged_at,
            detection,
            curve: if o.diverged() { Vec::new() } else { o.curve },
        }
    }
}

/// A detection metric of one trial's counts.
type PerTrial = fn(&DetectionCounts) -> f64;

/// One (method, metric) of a point.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricRow {
    /// Method index.
    pub method: usize,
    /// The metric.
    pub metric: Metric,
    /// Trials run.
    pub trials: usize,
    /// Trials diverged.
    pub diverged: usize,
    /// Trials with a value of this metric.
    pub n: usize,
    /// Headline value: the metric of the trial-mean curve for the paper's metrics (as in
    /// Table I), the fraction for `diverged`, the trial mean for detection metrics.
    pub value: f64,
    /// Monte Carlo interval of `value`: bootstrap 95% for curve metrics, Student-t 95% for
    /// detection metrics (NaN where undefined).
    pub low: f64,
    /// Upper end of the interval.
    pub high: f64,
    /// Spread of the per-trial values.
    pub spread: Option<Spread>,
}

/// Summarizes one point from the records of all its trials (any order), with
/// [`summarize`] for the curve metrics and [`spread`] for detection metrics.
pub fn summarize_point(
    exp: &Experiment,
    records: &[TrialRecord],
) -> Result<Vec<MetricRow>, SweepError> {
    let methods = exp.methods.len();
    let trials = exp.config.trials;
    let mut sorted: Vec<&TrialRecord> = records.iter().collect();
    sorted.sort_by_key(|r| (r.method, r.trial));
    let complete = sorted.len() == methods * trials
        && sorted
            .iter()
            .enumerate()
            .all(|(i, r)| r.method == i / trials && r.trial == i % trials);
    if !complete {
        return Err(SweepError::new(
            format!("point {}", records.first().map_or(0, |r| r.point)),
            format!(
                "{} trial records, expected one per method and trial ({methods} × {trials})",
                records.len()
            ),
        ));
    }
    // Outcomes in run_all order, so the summary is the one a run of the point gives.
    let outcomes: Vec<TrialOutcome> = sorted
        .iter()
        .map(|r| TrialOutcome {
            method: r.method,
            trial: r.trial,
            curve: r.curve.clone(),
            diverged_at: r.diverged_at,
            attackers: Vec::new(),
            flags: Vec::new(),
            detections: Vec::new(),
            alarms: AlarmCounts::default(),
        })
        .collect();
    let summaries = summarize(exp, &outcomes);
    let mut rows = Vec::new();
    for (mi, sm) in summaries.iter().enumerate() {
        let base = MetricRow {
            method: mi,
            metric: Metric::Diverged,
            trials: sm.trials,
            diverged: sm.diverged,
            n: sm.per_trial.len(),
            value: f64::NAN,
            low: f64::NAN,
            high: f64::NAN,
            spread: None,
        };
        for (q, metric) in Metric::CURVE.into_iter().enumerate() {
            let (low, high) = sm.bootstrap.map_or((f64::NAN, f64::NAN), |b| b[q]);
            rows.push(MetricRow {
                metric,
                value: sm.on_mean.and_then(|m| m.get(metric)).unwrap_or(f64::NAN),
                low,
                high,
                spread: sm.spread.map(|s| s[q]),
                ..base.clone()
            });
        }
        rows.push(MetricRow {
            metric: Metric::Diverged,
            n: sm.trials,
            value: sm.diverged as f64 / sm.trials as f64,
            ..base.clone()
        });
        let mine: Vec<DetectionCounts> = sorted[mi * trials..(mi + 1) * trials]
            .iter()
            .filter_map(|r| r.detection)
            .collect();
        if mine.is_empty() {
            continue;
        }
        let per_trial: [(Metric, PerTrial); 3] = [
            (Metric::Detected, DetectionCounts::detected_fraction),
            (Metric::Delay, DetectionCounts::delay_mean),
            (Metric::FalseAlarms, DetectionCounts::false_alarm_rate),
        ];
        for (metric, f) in per_trial {
            let values: Vec<f64> = mine.iter().map(f).filter(|v| !v.is_nan()).collect();
            let sp = spread(&values);
            rows.push(MetricRow {
                metric,
                n: values.len(),
                value: sp.map_or(f64::NAN, |s| s.mean),
                low: sp.map_or(f64::NAN, |s| s.ci_low),
                high: sp.map_or(f64::NAN, |s| s.ci_high),
                spread: sp,
                ..base.clone()
            });
        }
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_in_a_sweep_file_are_relative_to_it() {
        use std::path::{Path, PathBuf};
        let at = |file: &str, written: &str| SweepFile::resolve_path(Path::new(file), written);
        assert_eq!(
            at("configs/sweep_kappa.toml", "../results/sweep_kappa"),
            PathBuf::from("results/sweep_kappa")
        );
        assert_eq!(
            at("configs/sweep_kappa.toml", "sweep_base.toml"),
            PathBuf::from("configs/sweep_base.toml")
        );
        assert_eq!(at("a/b/s.toml", "./../../x"), PathBuf::from("x"));
        assert_eq!(at("s.toml", "../x"), PathBuf::from("../x"));
        assert_eq!(at("s.toml", "."), PathBuf::from("."));
        assert_eq!(at("/cfg/s.toml", "/abs/out"), PathBuf::from("/abs/out"));
        assert_eq!(at("/cfg/s.toml", "../out"), PathBuf::from("/out"));
        let file = SweepFile::parse(
            "base = \"b.toml\"\noutput = \"../results/o\"\n[[axis]]\npath = \"dt\"\nvalues = [0.1]\n",
        )
        .unwrap();
        assert_eq!(
            file.output_path(Path::new("configs/s.toml")),
            Some(PathBuf::from("results/o"))
        );
    }

    #[test]
    fn sweep_file_errors_name_the_key_path_or_line() {
        let axis = "base = \"b.toml\"\n[[axis]]\npath = \"dt\"\nvalues = [0.1]\n";
        let e =
            SweepFile::parse(&format!("{axis}[[axis]]\npath = \"seed\"\nbogus = 1\n")).unwrap_err();
        assert_eq!(e.key, "axis[1].bogus", "{e}");
        let e = SweepFile::parse(&format!("{axis}[[axis]]\npath = 3\n")).unwrap_err();
        assert_eq!(e.key, "axis[1].path", "{e}");
        let e = SweepFile::parse(&format!("{axis}output = 1\n")).unwrap_err();
        assert_eq!(e.key, "axis[0].output", "{e}");
        let e = SweepFile::parse(&format!("{axis}path = \"x\"\n")).unwrap_err();
        assert!(
            e.message().starts_with("line 5, column 1: duplicate key"),
            "{e}"
        );
        let e = SweepFile::parse("[[axis]]\npath = \"dt\"\n").unwrap_err();
        assert_eq!(e.to_string(), "sweep file: missing field \"base\"");
    }

    fn doc() -> toml::Value {
        toml::from_str::<toml::Table>("dt = 0.05\n[graph]\nkind = \"complete\"\nn = 5\n[[method]]\nkind = \"x\"\ngamma = 0.3\n")
            .map(toml::Value::Table)
            .unwrap()
    }

    fn axis(text: &str) -> Result<Axis, SweepError> {
        let spec: AxisSpec = toml::from_str(text).unwrap();
        expand_axis(0, spec)
    }

    #[test]
    fn set_dotted_replaces_nested_and_indexed_values() {
        let mut d = doc();
        set_dotted(&mut d, "graph.n", toml::Value::Integer(7)).unwrap();
        set_dotted(&mut d, "method.0.gamma", toml::Value::Float(0.9)).unwrap();
        set_dotted(&mut d, "dt", toml::Value::Integer(1)).unwrap();
        assert_eq!(d["graph"]["n"].as_integer(), Some(7));
        assert_eq!(d["method"][0]["gamma"].as_float(), Some(0.9));
        assert_eq!(d["dt"].as_integer(), Some(1));
    }

    #[test]
    fn set_dotted_names_the_key_on_bad_input() {
        let mut d = doc();
        let e = |d: &mut toml::Value, p: &str, v: toml::Value| {
            set_dotted(d, p, v).unwrap_err().to_string()
        };
        assert_eq!(
            e(&mut d, "grph.n", toml::Value::Integer(7)),
            "grph: unknown key"
        );
        assert_eq!(
            e(&mut d, "dt", toml::Value::String("x".into())),
            "dt: expected float, got string"
        );
        let m = e(&mut d, "method.3.gamma", toml::Value::Float(1.0));
        assert!(m.starts_with("method.3: index 3 out of range"), "{m}");
        assert_eq!(
            e(&mut d, "dt.x", toml::Value::Float(1.0)),
            "dt.x: cannot index into a float"
        );
    }

    #[test]
    fn product_is_deterministic_first_axis_outermost() {
        let a = axis("path = \"a\"\nvalues = [1, 2]").unwrap();
        let b = axis("paths = [\"b\", \"c\"]\nvalues = [[10, 11], [20, 21], [30, 31]]\nlabels = [\"x\", \"y\", \"z\"]").unwrap();
        let pts = product(&[a, b]);
        assert_eq!(pts.len(), 6);
        let g = |p: &Point, k: usize| p.assignments[k].1.as_integer().unwrap();
        assert_eq!((g(&pts[0], 0), g(&pts[0], 1), g(&pts[0], 2)), (1, 10, 11));
        assert_eq!((g(&pts[1], 0), g(&pts[1], 1)), (1, 20));
        assert_eq!((g(&pts[3], 0), g(&pts[3], 1)), (2, 10));
        assert_eq!(pts[4].labels, vec!["y".to_string()]);
        assert_eq!(pts[4].picks, vec![1, 1]);
    }

    #[test]
    fn ranges_expand_endpoints_and_steps() {
        let ax = axis("path = \"g\"\nrange = { start = 0.0, stop = 1.0, num = 11 }").unwrap();
        assert_eq!(ax.values.len(), 11);
        assert_eq!(ax.values[1][0].as_float(), Some(0.1));
        assert_eq!(ax.values[10][0].as_float(), Some(1.0));
        let ax = axis("path = \"n\"\nrange = { start = 5, stop = 20, step = 5 }").unwrap();
        let v: Vec<i64> = ax
            .values
            .iter()
            .map(|v| v[0].as_integer().unwrap())
            .collect();
        assert_eq!(v, [5, 10, 15, 20]);
        // The stop is included only when the step reaches it.
        let ax = axis("path = \"n\"\nrange = { start = 10, stop = 1, step = -4 }").unwrap();
        let v: Vec<i64> = ax
            .values
            .iter()
            .map(|v| v[0].as_integer().unwrap())
            .collect();
        assert_eq!(v, [10, 6, 2]);
        let ax = axis("path = \"b\"\nlogspace = { start = 0.01, stop = 100.0, num = 5 }").unwrap();
        let v: Vec<f64> = ax.values.iter().map(|v| v[0].as_float().unwrap()).collect();
        assert_eq!(v, [0.01, 0.1, 1.0, 10.0, 100.0]);
        // A generated value goes to every zipped path.
        let ax =
            axis("paths = [\"a.0\", \"a.1\"]\nlogspace = { start = 1.0, stop = 4.0, num = 3 }")
                .unwrap();
        assert_eq!(ax.values[1], vec![toml::Value::Float(2.0); 2]);
    }

    #[test]
    fn bad_axes_name_their_key() {
        let e = |t: &str| axis(t).unwrap_err().to_string();
        assert!(
            e("path = \"n\"\nrange = { start = 1.5, stop = 4, step = 1 }")
                .starts_with("axis[0].range: an integer range")
        );
        assert!(
            e("path = \"n\"\nrange = { start = 1, stop = 4, step = -1 }").contains("does not lead")
        );
        assert!(e("path = \"n\"\nrange = { start = 1, stop = 4 }").contains("num"));
        assert!(
            e("path = \"b\"\nlogspace = { start = 0.0, stop = 1.0, num = 3 }")
                .starts_with("axis[0].logspace: needs finite start, stop > 0")
        );
        assert!(
            e("path = \"b\"\nvalues = [1]\nlogspace = { start = 1.0, stop = 2.0, num = 3 }")
                .contains("exactly one of values, range or logspace")
        );
        assert!(e("path = \"b\"\nvalues = [1, 2]\nlabels = [\"a\"]").starts_with("axis[0].labels"));
        let long = "x".repeat(MAX_LABEL_CHARS + 1);
        let two = |a: &str, b: &str| {
            format!("path = \"b\"\nvalues = [1, 2]\nlabels = [\"{a}\", \"{b}\"]")
        };
        assert!(e(&two("a", &long)).starts_with("axis[0].labels[1]: is 101 characters long"));
        assert!(e(&two("a", "a")).starts_with("axis[0].labels[1]: \"a\" is used twice"));
        assert!(e(&two(" ", "a")).starts_with("axis[0].labels[0]"));
        assert!(e("paths = [\"a\", \"b\"]\nvalues = [[1]]").starts_with("axis[0].values[0]"));
        let ax = axis("paths = [\"a\", \"b\"]\nvalues = [1, [2, 3]]").unwrap();
        assert_eq!(ax.values[0], vec![toml::Value::Integer(1); 2]);
        assert_eq!(ax.values[1][1], toml::Value::Integer(3));
        let twice = vec![
            toml::from_str::<AxisSpec>("path = \"a\"\nvalues = [1]").unwrap(),
            toml::from_str::<AxisSpec>("paths = [\"b\", \"a\"]\nvalues = [[1, 2]]").unwrap(),
        ];
        assert_eq!(
            expand_axes(twice).unwrap_err().to_string(),
            "axis: path \"a\" is swept twice"
        );
    }

    #[test]
    fn extreme_ranges_are_refused_without_overflow() {
        let e = |t: &str| axis(t).unwrap_err().to_string();
        let m = e(
            "path = \"n\"\nrange = { start = -9223372036854775808, stop = 9223372036854775807, step = 1 }",
        );
        assert!(
            m.starts_with("axis[0].range: 18446744073709551616 values, at most"),
            "{m}"
        );
        let m = e(
            "path = \"n\"\nrange = { start = 9223372036854775807, stop = -9223372036854775808, step = 1 }",
        );
        assert!(m.contains("does not lead"), "{m}");
        // A step beyond half the i64 range: three values, computed without overflow.
        let ax = axis("path = \"n\"\nrange = { start = -4611686018427387904, stop = 4611686018427387904, step = 4611686018427387904 }").unwrap();
        let v: Vec<i64> = ax
            .values
            .iter()
            .map(|v| v[0].as_integer().unwrap())
            .collect();
        assert_eq!(v, [-4611686018427387904, 0, 4611686018427387904]);
        // Axes whose product is too large are refused before any is expanded.
        let specs: Vec<AxisSpec> = (0..8)
            .map(|i| {
                toml::from_str(&format!(
                    "path = \"a{i}\"\nrange = {{ start = 0.0, stop = 1.0, num = 10000 }}"
                ))
                .unwrap()
            })
            .collect();
        let m = expand_axes(specs).unwrap_err().to_string();
        assert!(m.starts_with("axis: the product has more than"), "{m}");
        // Many labels are checked in linear time.
        let labels: Vec<String> = (0..200_000).map(|i| format!("\"l{i}\"")).collect();
        let values = vec!["1"; 200_000].join(", ");
        let ax = axis(&format!(
            "path = \"b\"\nvalues = [{values}]\nlabels = [{}]",
            labels.join(", ")
        ))
        .unwrap();
        assert_eq!(ax.values.len(), 200_000);
    }

    #[test]
    fn sweep_messages_are_one_short_line() {
        let long = format!("a\\n{}", "b".repeat(100_000));
        let e = axis(&format!(
            "path = \"b\"\nvalues = [1, 2]\nlabels = [\"{long}\", \"c\"]"
        ))
        .unwrap_err();
        let m = e.to_string();
        assert!(!m.contains('\n') && m.chars().count() <= 400, "{m}");
        let mut d = doc();
        let path = format!("{}.x", "p".repeat(100_000));
        let m = set_dotted(&mut d, &path, toml::Value::Integer(1))
            .unwrap_err()
            .to_string();
        assert!(
            m.chars().count() <= 400 && m.ends_with("unknown key"),
            "{m}"
        );
    }

    #[test]
    fn plans_beyond_the_memory_limit_are_refused_before_any_point_is_built() {
        let base: toml::Table = toml::from_str(&format!(
            "dt = 0.05\nedges = [{}]\n",
            vec!["[0, 1]"; 100_000].join(", ")
        ))
        .unwrap();
        let file = SweepFile::parse(
            "base = \"b.toml\"\n[[axis]]\npath = \"dt\"\nrange = { start = 0.01, stop = 0.1, num = 1000000 }\n",
        )
        .unwrap();
        let e = Plan::new(&file, &base).unwrap_err();
        assert_eq!(e.key, "axis", "{e}");
        assert!(
            e.message().starts_with("1000000 points of a base of"),
            "{e}"
        );
    }

    #[test]
    fn shorter_paths_are_written_first() {
        let whole = axis("path = \"graph.n\"\nvalues = [9]").unwrap();
        let table = axis("path = \"graph\"\nvalues = [{ kind = \"cycle\", n = 4 }]").unwrap();
        let p = &product(&[whole, table])[0];
        let d = point_document(&doc(), p).unwrap();
        assert_eq!(d["graph"]["kind"].as_str(), Some("cycle"));
        assert_eq!(d["graph"]["n"].as_integer(), Some(9));
    }

    #[test]
    fn shard_parsing_checks_bounds() {
        assert_eq!(
            "2/5".parse::<Shard>().unwrap(),
            Shard { index: 2, count: 5 }
        );
        for bad in ["5/5", "1/0", "x/3", "3", "-1/2"] {
            let e = bad.parse::<Shard>().unwrap_err();
            assert_eq!(e.key, "--shard", "{bad}");
        }
    }

    /// Every unit goes to exactly one shard, shards are contiguous and balanced by work.
    fn check_split(work: &[u64], trials: &[usize], n: usize) -> Vec<Vec<(usize, Range<usize>)>> {
        let shards: Vec<_> = (0..n)
            .map(|i| split_work(work, trials, Shard { index: i, count: n }))
            .collect();
        let mut seen: Vec<Vec<u32>> = trials.iter().map(|&t| vec![0; t]).collect();
        let mut last = (0usize, 0usize);
        for s in &shards {
            for (p, r) in s {
                assert!((*p, r.start) >= last, "shards are contiguous in unit order");
                last = (*p, r.end);
                for t in r.clone() {
                    seen[*p][t] += 1;
                }
            }
        }
        assert!(seen.iter().flatten().all(|&c| c == 1), "{seen:?}");
        shards
    }

    #[test]
    fn split_is_a_balanced_partition() {
        // Uneven: 7 points × 3 trials in 4 shards.
        let shards = check_split(&[1; 7], &[3; 7], 4);
        let sizes: Vec<usize> = shards
            .iter()
            .map(|s| s.iter().map(|(_, r)| r.len()).sum())
            .collect();
        assert_eq!(sizes.iter().sum::<usize>(), 21);
        assert!(sizes.iter().all(|&s| s == 5 || s == 6), "{sizes:?}");
        // More shards than points and than units: some shards are empty, none overlap.
        let shards = check_split(&[10, 10], &[2, 2], 9);
        assert!(shards.iter().any(|s| s.is_empty()));
        check_split(&[3, 1, 100, 7], &[5, 1, 2, 4], 5);
        check_split(&[0, 0], &[3, 3], 2);
        // Work-weighted: a heavy point's trials are spread over several shards.
        let shards = check_split(&[1, 1, 1, 1000], &[4, 4, 4, 4], 4);
        assert_eq!(shards[0], vec![(0, 0..4), (1, 0..4), (2, 0..4), (3, 0..1)]);
        assert_eq!(shards[3], vec![(3, 3..4)]);
        // One shard is everything.
        assert_eq!(
            split_work(&[5, 5], &[2, 3], Shard::ALL),
            vec![(0, 0..2), (1, 0..3)]
        );
    }
}
