//! The project's own files besides configs, as typed values with their (de)serialization:
//! a folder's `run.json` ([`RunRecord`]), the output manifest `sosh-manifest.json`
//! ([`OutputManifest`]), a sweep shard's `shard.json` ([`ShardManifest`]) and the paper's
//! reference table (`configs/table1.toml`, [`parse_paper_table`]).
//!
//! What goes into these files (checksums, git state, the shard's slices) is worked out by
//! the crates that write them; this module only knows their layout, so that serde stays in
//! this crate.

mod output;
mod paper;
mod run;
mod shard;

pub use output::{FileSum, OutputManifest};
pub use paper::parse_paper_table;
pub use run::{JsonValue, RunRecord};
pub use shard::{SHARD_FORMAT, ShardManifest};
