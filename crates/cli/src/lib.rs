//! The `sosh` command line (also `cargo xtask` in the repository, which names itself `sosh`
//! too), one module per subcommand.
//!
//! [`main`] parses arguments and hands them to a subcommand's `run`; every error is printed
//! as one chain of causes on stderr, never a panic. Every command takes `--quiet` (nothing
//! but errors) and `--json` (one JSON document on stdout), see [`output`]. Exit codes: 0 success, 2 usage or config
//! error, 1 runtime failure, 130 interrupted (SIGINT; 143 for SIGTERM).
//!
//! The commands are thin: experiments are built and run by `sosh-sim`, analysed by
//! `sosh-stability` and written by `sosh-report`.

mod calibrate;
pub mod output;
mod progress;
mod reproduce;

pub use reproduce::PAPER_CONFIG;
mod stability;
mod sweep;
mod sweep_exp;

use sosh_report::export;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// The name the command line gives itself in help texts, usage lines, errors and `run.json`,
/// also when it runs as `cargo xtask`.
pub const BIN_NAME: &str = "sosh";

/// Adversarially robust formation control: experiments, calibration and stability analysis.
#[derive(Debug, Parser)]
#[command(name = "sosh", bin_name = BIN_NAME, version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    #[command(flatten)]
    global: GlobalArgs,
}

/// The flags every command takes: resource limits and the output mode.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct GlobalArgs {
    #[command(flatten)]
    limits: LimitArgs,
    #[command(flatten)]
    output: output::OutputArgs,
}

impl GlobalArgs {
    /// Sets the output mode, then installs the limits (whose errors respect the mode).
    pub fn install(&self) -> anyhow::Result<()> {
        self.output.install();
        self.limits.install()
    }
}

/// Resource limits every command checks its estimate against before computing.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct LimitArgs {
    /// Largest estimated memory of a run, in GB, before it is refused [default: 4].
    #[arg(long, global = true, value_name = "GB")]
    max_memory_gb: Option<f64>,
    /// Largest estimated work of a run, in agent- and link-updates [default: 1e11].
    #[arg(long, global = true, value_name = "UPDATES")]
    max_work: Option<f64>,
}

impl LimitArgs {
    /// Installs the limits for this process (see [`sosh_sim::config::Limits`]).
    pub fn install(&self) -> anyhow::Result<()> {
        let mut limits = sosh_sim::config::Limits::default();
        for (flag, value, slot) in [
            (
                "--max-memory-gb",
                self.max_memory_gb.map(|g| g * 1e9),
                &mut limits.memory_bytes,
            ),
            ("--max-work", self.max_work, &mut limits.work),
        ] {
            if let Some(v) = value {
                if !(v.is_finite() && v > 0.0) {
                    return Err(
                        export::UsageError(format!("{flag}: must be finite and > 0")).into(),
                    );
                }
                *slot = v;
            }
        }
        sosh_sim::config::Limits::set_current(limits);
        Ok(())
    }
}

/// The subcommands of `sosh` (and of `cargo xtask`, which adds its own).
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Reproduce the paper's Table I and Figure 2 (runs configs/paper.toml).
    Reproduce(reproduce::ReproduceArgs),
    /// Run any experiment config and write parquet, a Markdown table and plots.
    Run(reproduce::RunArgs),
    /// Calibrate residual thresholds (δ = r̄ + κσ) from attack-free Monte Carlo runs.
    Calibrate(calibrate::CalibrateArgs),
    /// Stability: the paper's certificate γ_cert and boundary γ* of its theory model, beside the
    /// boundary and bounds of the loop that is simulated.
    Stability(stability::StabilityArgs),
    /// Sweep config values (γ, M, graph family, Δt, ...) and write parquet and plots.
    Sweep(sweep::SweepArgs),
    /// Merge the shard folders of a sweep run with --shard into its unsharded outputs.
    Merge(sweep_exp::MergeArgs),
    /// Print a shell completion script (e.g. `mkdir -p ~/.local/share/bash-completion/completions && sosh completions bash > ~/.local/share/bash-completion/completions/sosh`).
    Completions {
        /// Shell to complete for.
        #[arg(value_enum)]
        shell: clap_complete::Shell,
    },
}

impl Command {
    /// Runs the command.
    pub fn run(self) -> anyhow::Result<()> {
        match self {
            Command::Reproduce(args) => reproduce::reproduce(args),
            Command::Run(args) => reproduce::run(args),
            Command::Calibrate(args) => calibrate::run(args),
            Command::Stability(args) => stability::run(args),
            Command::Sweep(args) => sweep::run(args),
            Command::Merge(args) => sweep_exp::merge(args),
            Command::Completions { shell } => {
                let mut cmd = <Cli as clap::CommandFactory>::command();
                // Into memory first: the generator panics on a failed write.
                let mut script = Vec::new();
                clap_complete::generate(shell, &mut cmd, BIN_NAME, &mut script);
                let script = String::from_utf8_lossy(&script);
                if output::json() {
                    return output::say_json(&serde_json::json!({
                        "command": "completions",
                        "shell": shell.to_string(),
                        "script": script,
                    }));
                }
                crate::say_raw!("{script}");
                Ok(())
            }
        }
    }
}

/// Exit code of usage and config errors.
const USAGE: u8 = 2;

/// Whether an error is about the input (a config key, a flag, a TOML file) rather than a
/// failure while running.
pub fn is_usage_error(err: &anyhow::Error) -> bool {
    err.chain().any(|c| {
        c.is::<sosh_sim::ConfigError>()
            || c.is::<sosh_config::SweepError>()
            || c.is::<export::UsageError>()
            || c.is::<toml::de::Error>()
            || matches!(
                c.downcast_ref::<sosh_sim::theory::TheoryError>(),
                Some(sosh_sim::theory::TheoryError::Config(_))
            )
    })
}

/// Termination signals remove the run's staging folders and exit with 128 + signal. SIGXFSZ
/// (a file-size limit reached) is one of them: its default action would kill the process
/// without a message and leave the lock and staging folder behind.
pub fn install_signal_handler() {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM, SIGXFSZ};
    match signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP, SIGXFSZ]) {
        Ok(mut signals) => {
            std::thread::spawn(move || {
                if let Some(sig) = signals.forever().next() {
                    export::abort_in_flight_and_exit(128 + sig);
                }
            });
        }
        Err(e) => crate::tell!("warning: cannot install signal handlers: {e}"),
    }
}

/// Runs a command line's work with the signal handler installed, prints an error as one
/// chain of causes and maps it to the exit code (2 for usage and config errors, 1 otherwise).
pub fn exit_code(work: impl FnOnce() -> anyhow::Result<()>) -> ExitCode {
    // Rust ignores SIGPIPE, so a write to a closed pipe would panic in `println!`; the
    // default action ends the process quietly instead (a run's staging folder is then
    // removed by the next run, as for any dead process).
    sigpipe::reset();
    install_signal_handler();
    match work() {
        Ok(()) if output::stdout_ok() => ExitCode::SUCCESS,
        Ok(()) => {
            output::tell_error(format_args!(
                "error: writing to stdout failed; the results were written"
            ));
            ExitCode::FAILURE
        }
        // The handler is removing our staging folder and exits with the signal's code.
        Err(_) if export::interrupted() => loop {
            std::thread::park();
        },
        Err(err) => {
            output::tell_error(format_args!("error: {}", error_line(&err)));
            if is_usage_error(&err) {
                ExitCode::from(USAGE)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

/// An error and its causes on one line, `a: b: c`. The chain stops at a config or sweep
/// error, whose message already states its cause (its `source` is for programs).
pub fn error_line(err: &anyhow::Error) -> String {
    let mut line = Vec::new();
    for c in err.chain() {
        line.push(c.to_string());
        let states_its_cause = c.is::<sosh_sim::ConfigError>()
            || c.is::<sosh_config::SweepError>()
            || matches!(
                c.downcast_ref::<sosh_sim::theory::TheoryError>(),
                Some(sosh_sim::theory::TheoryError::Config(_))
            );
        if states_its_cause {
            break;
        }
    }
    line.join(": ")
}

/// The `sosh` binary's `main`.
pub fn main() -> ExitCode {
    exit_code(|| {
        let cli = Cli::parse();
        cli.global.install()?;
        cli.command.run()
    })
}
