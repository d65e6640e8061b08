//! `cargo xtask`: the repository's task runner. Every `sosh` command, plus `bench`, which
//! needs the checkout (the NumPy peer in `bench/`). It names itself `sosh` (help texts, usage
//! lines, errors, `run.json`), since it runs the same commands.

mod bench;
mod bench_python;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// sosh's commands run from the repository, plus its benchmark.
#[derive(Debug, Parser)]
#[command(name = "sosh", bin_name = sosh_cli::BIN_NAME, version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    #[command(flatten)]
    global: sosh_cli::GlobalArgs,
}

#[derive(Debug, Subcommand)]
enum Command {
    #[command(flatten)]
    Sosh(sosh_cli::Command),
    /// Benchmark the simulator against the NumPy peer (bench/numpy_peer.py).
    Bench(bench::BenchArgs),
}

fn main() -> ExitCode {
    sosh_cli::exit_code(|| {
        let cli = Cli::parse();
        cli.global.install()?;
        match cli.command {
            Command::Sosh(cmd) => cmd.run(),
            Command::Bench(args) => {
                let (quick, no_peer) = (args.quick, args.no_peer);
                let internal = args.is_internal();
                bench::run(args)?;
                if internal {
                    return Ok(());
                }
                bench_python::run(quick, no_peer)
            }
        }
    })
}
