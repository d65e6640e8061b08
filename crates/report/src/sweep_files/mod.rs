//! The files of an experiment sweep from its result tables: `summary.parquet` and
//! `trials.parquet` (a typed column per swept scalar, [`tables`]), `summary.md` (per metric a
//! table of points by method with the best method, [`markdown`]), `findings.md` (rendered
//! from [`sosh_study::Findings`], [`findings`]) and the faceted figures, one per metric
//! ([`figures`]).

use std::fs;
use std::path::PathBuf;

use anyhow::{Context, Result};
use sosh_study::Experiment;
use sosh_study::{Findings, Source, SweepResults};

use crate::export::{Provenance, Staging};

pub mod figures;
pub mod findings;
mod labels;
pub mod markdown;
pub mod tables;

pub use figures::{check_figure_names, feasible};
pub use findings::{FINDINGS_GROUPS, render_findings, sig3, spans};
pub use markdown::{render_markdown, winner_text};

/// Writes summary.parquet, trials.parquet, summary.md, findings.md, the figures and the
/// provenance `prov` (with the time taken to write) into `staging` and switches it in; returns
/// the files written.
pub fn write_sweep(
    staging: Staging,
    src: &Source,
    exps: &[Experiment],
    results: &SweepResults,
    mut prov: Provenance,
) -> Result<Vec<PathBuf>> {
    let started = std::time::Instant::now();
    tables::write_tables(&staging, src, exps, results)?;
    let rows = &results.rows[..];

    let md = render_markdown(src, exps, rows);
    fs::write(staging.path("summary.md"), &md).context("writing summary.md")?;
    let findings = render_findings(src, &Findings::new(src, exps, rows, FINDINGS_GROUPS));
    fs::write(staging.path("findings.md"), &findings).context("writing findings.md")?;
    figures::plot_metrics(&staging, src, exps, rows)?;
    prov.timings
        .push(("write", started.elapsed().as_secs_f64()));
    prov.write(staging.dir())?;
    staging.commit()
}
