//! Axes expanded into their values, and the points of their Cartesian product.

use crate::spec::{MAX_LABEL_CHARS, shown, shown_number};

use super::error::SweepError;
use super::file::{AxisSpec, LogspaceSpec, MAX_POINTS, RangeSpec};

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
