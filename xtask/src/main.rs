//! `cargo xtask`: sosh's command line, one module per subcommand.
//!
//! `main` only parses arguments and hands them to a subcommand's `run`; every error is
//! printed as one chain of causes on stderr with a non-zero exit, never a panic.

mod animate;
mod bench;
mod calibrate;
mod detection;
mod export;
mod figures;
mod plot;
mod progress;
mod report;
mod reproduce;
mod stability;
mod sweep;
mod sweep_exp;
mod sweep_plot;
mod trajectory;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Adversarially robust formation control: experiments, calibration and stability analysis.
#[derive(Debug, Parser)]
#[command(name = "cargo xtask", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Reproduce the paper's Table I and Figure 2 (runs configs/paper.toml).
    Reproduce(reproduce::ReproduceArgs),
    /// Run any experiment config and write parquet, a Markdown table and plots.
    Run(reproduce::RunArgs),
    /// Calibrate residual thresholds (δ = r̄ + κσ) from attack-free Monte Carlo runs.
    Calibrate(calibrate::CalibrateArgs),
    /// Print the Lyapunov stability certificate γ_cert and the linearised boundary γ*.
    Stability(stability::StabilityArgs),
    /// Sweep config values (γ, M, graph family, Δt, ...) and write parquet and plots.
    Sweep(sweep::SweepArgs),
    /// Merge the shard folders of a sweep run with --shard into its unsharded outputs.
    Merge(sweep_exp::MergeArgs),
    /// Benchmark the simulator against the NumPy peer (bench/numpy_peer.py).
    Bench(bench::BenchArgs),
}

fn run() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Reproduce(args) => reproduce::reproduce(args),
        Command::Run(args) => reproduce::run(args),
        Command::Calibrate(args) => calibrate::run(args),
        Command::Stability(args) => stability::run(args),
        Command::Sweep(args) => sweep::run(args),
        Command::Merge(args) => sweep_exp::merge(args),
        Command::Bench(args) => bench::run(args),
    }
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            let chain: Vec<String> = err.chain().map(|c| c.to_string()).collect();
            eprintln!("error: {}", chain.join(": "));
            ExitCode::FAILURE
        }
    }
}
