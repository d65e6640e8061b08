//! Experiment configs validated once into an [`Experiment`] ([`Validate`]), with the
//! resource estimate from the engine's layouts checked first ([`Resources`]) and calibration
//! as its own step.
//!
//! The config types and their reading from TOML are sosh-config's (`sosh_config::spec`,
//! `sosh_config::experiment`); both are re-exported here, so `sosh_sim::config::GraphSpec`
//! still names the type. Errors are one line naming the config key, e.g.
//! `graph.kind: unknown variant "ring", expected one of complete, cycle, ...`.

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
mod load;
mod memory;
#[cfg(test)]
mod tests;

pub(crate) use checks::{Checks, check_switching_size};
pub use estimate::Resources;
pub(crate) use load::Build;
pub use load::Validate;
pub(crate) use memory::MemoryParts;
pub use sosh_config::experiment::*;
