//! An experiment sweep expanded into points, each a parsed config (their validation into
//! experiments, with shared inline calibrations, is sosh-study's).

use crate::experiment::{Limits, MAX_ADDRESSABLE_BYTES, human_bytes};
use crate::spec::{ConfigError, ExperimentConfig};

use super::axis::{Axis, Point, expand_axes, product};
use super::error::{SweepError, SweepErrorKind};
use super::file::SweepFile;
use super::overrides::{point_document, with_set};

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
    /// is parsed by the experiment schema; sosh-study's `validate_plan` then checks values.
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
pub fn memory_limit() -> f64 {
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
pub fn point_config(p: &Point, e: ConfigError) -> SweepError {
    SweepError {
        key: p.name(),
        kind: SweepErrorKind::Config(e),
    }
}
