//! Claims that cannot drift from the data: every number and comparison of docs/sweeps.md,
//! docs/reproduction.md and docs/detection.md outside a generated block, checked against the
//! committed results, and every generated block checked against the file it is copied from.
//!
//! One module per page (and one for the generated blocks of all three), over the readers of
//! the committed files in `data`.

mod data;
mod detection;
mod generated;
mod reproduction;
mod sweeps;
