//! sosh's outputs: everything a run writes, and nothing it computes.
//!
//! - [`export`]: parquet tables (NaN written as null, provenance as key-value metadata) and
//!   output folders written complete or not at all ([`export::Staging`]).
//! - [`table`]: the Markdown report, Table I beside the paper's with verdicts.
//! - [`plot`], [`figures`]: SVG and PNG figures with an embedded font (one plotting stack:
//!   one palette, one text pen; the sweep figures of [`sweep_files`] are drawn with it too).
//! - [`trajectory`], [`animate`]: recorded trajectories as parquet, path figures and a GIF.
//! - [`run`]: the standard files of a run ([`run::write_run`]).
//! - [`detection`]: detection delays, false alarms and the κ sweep of a detection study.
//! - [`sweep_files`]: an experiment sweep's tables, `summary.md`, `findings.md` and figures
//!   from `sosh-study`'s result tables; [`shard`]: the shard folders of a split sweep.
//! - [`stability_files`]: a stability sweep's `sweep.parquet`, `boundaries.md` and figures
//!   from `sosh-study`'s stability rows and boundaries.
//!
//! Architecture invariant: this crate formats and writes results that `sosh-sim` and
//! `sosh-study` computed; it runs no simulation (a run's detection study and trajectories
//! come in `sosh_study::RunResults`), and the numeric crates never depend on it (polars and
//! plotters stay out of them).
//!
//! ```no_run
//! use sosh_sim::{ExperimentConfig, Validate};
//! # fn main() -> anyhow::Result<()> {
//! let exp = ExperimentConfig::load("configs/paper.toml".as_ref())?.validate()?;
//! let results = sosh_study::RunResults::run(&exp, true, &|| {})?;
//! let staging = sosh_report::export::Staging::create("out/paper".as_ref(), true)?;
//! sosh_report::run::write_run(staging.dir(), &exp, &results, Default::default())?;
//! staging.commit()?;
//! # Ok(())
//! # }
//! ```

pub mod animate;
pub mod detection;
pub mod export;
pub mod figures;
pub mod folder;
pub mod plot;
pub mod run;
pub mod shard;
pub mod stability_files;
pub mod sweep_files;
pub mod table;
pub mod trajectory;
