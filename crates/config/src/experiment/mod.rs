//! Experiment configs as text: TOML read into the spec types with key paths in errors
//! (`load.rs`, `parse.rs`), the sizes a config implies and the terms of its resource
//! estimate (`sizes.rs`, `terms.rs`), and the limits an estimate is checked against
//! (`limits.rs`). The estimate itself and the validation into an experiment are
//! sosh-sim's, which knows the engine's layouts.

use std::path::Path;

use crate::spec::*;

mod limits;
mod load;
mod parse;
mod sizes;
mod terms;
mod thresholds;

pub use limits::*;
pub use parse::*;
pub use sizes::*;
pub use terms::*;
