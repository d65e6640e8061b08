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
//! and any (point, trial) unit can run on any machine: `sosh_study::split_work` hands out contiguous
//! slices of the point-major unit list, balanced by estimated work.

mod axis;
mod error;
mod file;
mod overrides;
mod plan;
#[cfg(test)]
mod tests;

pub use axis::{Axis, Point, expand_axes, expand_axis, product};
pub use error::{SweepError, SweepErrorKind};
pub use file::{AxisSpec, LogspaceSpec, MAX_POINTS, RangeSpec, SweepFile};
pub use overrides::{point_document, set_dotted, with_set};
pub use plan::{Plan, calibration_key, memory_limit, point_config};

/// A swept value as the sweep file gives it (a point's values along its axes).
pub use toml::Value as SweptValue;
