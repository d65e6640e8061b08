//! Untrusted inputs: tampered shard folders, thresholds files and paper tables fail with exit
//! code 2 and one line naming the file and the field, never a panic and never an output
//! folder; no command writes a non-finite value. A seeded fuzz of `shard.json` and of
//! thresholds files runs `merge` and the calibration step in-process.
//!
//! The fixtures (a small sweep, its shards, a calibrated base) are in `common`.

mod common;
mod fuzz;
mod inputs;
mod merge;
mod outputs;
