//! `cargo xtask bench`: the simulator against the NumPy peer (`bench/numpy_peer.py`) on
//! identical work in one invocation, per-core throughput at 10⁵ agents, parallel efficiency,
//! peak memory, proximity graphs and sweeps.
//!
//! Work is counted in edge-updates: one per directed link and step (agent `i` using
//! neighbour `j`'s value once), so `trials × steps × links` per method; for the SOSH pipeline
//! the same count is called link-steps (each also predicts, tests and may hallucinate).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use sosh_config::workload_toml;
use sosh_sim::{Experiment, ExperimentConfig, Parallelism, run_all, run_trial_with};

mod peer;
mod proximity;
mod rows;
mod tables;
mod workloads;

use peer::*;
use proximity::*;
use rows::*;
use workloads::*;

/// Arguments of `cargo xtask bench`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// A representative subset in well under a minute.
    #[arg(long)]
    pub(crate) quick: bool,
    /// Skip the NumPy peer (and the Python package's row).
    #[arg(long)]
    pub(crate) no_peer: bool,
    /// Internal: run one memory workload in this process and print its peak RSS.
    #[arg(long, hide = true)]
    child: Option<String>,
    /// Internal: time one per-core row `graph:n:steps:method` (graph `ring`, `rgg` or
    /// `paper`, which runs configs/paper.toml; the method may end in `+loss`, 10% packet
    /// loss, or `+double`, double integrators) and print it; `sweep` prints the sweep rows,
    /// `proximity` the proximity table.
    #[arg(long, hide = true)]
    row: Option<String>,
}

impl BenchArgs {
    /// Whether this is one of the bench's own child processes (a memory workload or a row).
    pub(crate) fn is_internal(&self) -> bool {
        self.child.is_some() || self.row.is_some()
    }
}

/// Runs `cargo xtask bench`: one of its own child processes, or every section of the report
/// in order.
pub fn run(args: BenchArgs) -> Result<()> {
    if let Some(spec) = &args.child {
        return child(spec);
    }
    if let Some(spec) = &args.row {
        return row(spec);
    }
    let quick = args.quick;
    let peer = Peer::find(args.no_peer);
    let threads = rayon::current_num_threads();
    sosh_cli::say!(
        "# sosh bench{} ({threads} threads available)",
        if quick { " --quick" } else { "" }
    );
    tables::whole_process(&peer, quick)?;
    tables::paper_experiment(&peer, quick)?;
    let steps = if quick { 50 } else { 200 };
    let one = pool(1);
    let none_rate = tables::per_core(&peer, &one, steps, quick)?;
    tables::early_and_late_steps(&one, quick)?;
    // 3a'. Networks and dynamics: lossy links and double integrators against the static
    // single-integrator row of the same method, timed alternately in this run.
    networks_and_dynamics(&one, steps, quick)?;
    proximity_rows(quick)?;
    tables::time_against_size(&one, quick)?;
    tables::parallel_efficiency(&one, threads, quick)?;
    tables::bandwidth_limit(&one, steps, none_rate, quick)?;
    tables::peak_memory(quick)?;
    sweep_rows(quick)?;
    Ok(())
}
