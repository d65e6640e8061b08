//! Experiment configs: TOML read into the spec types, validated once into an
//! [`Experiment`], with the resource estimate checked first and calibration as its own step.
//!
//! Every table rejects unknown keys. Errors are one line naming the config key, e.g.
//! `graph.kind: unknown variant "ring", expected one of complete, cycle, ...`.
//!
//! The spec types live in `spec.rs` and [`Experiment`] in `experiment.rs`; both are
//! re-exported here, so `sosh_sim::config::GraphSpec` is the public path.

use std::path::Path;

use std::sync::Arc;

use sosh_detect::{FlagRule, Thresholds};
use sosh_graph::{Digraph, Formation, Graph};
use sosh_mitigate::{DetectionSetup, Mitigation};

use crate::attack::Attack;
pub use crate::experiment::Experiment;
use crate::metrics::MetricSpec;
pub use crate::spec::*;

mod checks;
mod estimate;
mod limits;
mod load;
mod memory;
mod parse;
mod sizes;
mod terms;
#[cfg(test)]
mod tests;

pub use checks::*;
pub use limits::*;
pub use parse::*;
pub use terms::*;
