//! `cargo xtask reproduce` and `cargo xtask run` (being written).

use std::path::PathBuf;

/// Arguments of `cargo xtask reproduce`.
#[derive(Debug, clap::Args)]
pub struct ReproduceArgs {
    /// Experiment config.
    #[arg(long, default_value = "configs/paper.toml")]
    config: PathBuf,
}

/// Arguments of `cargo xtask run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Experiment config.
    config: PathBuf,
}

/// Runs `reproduce`.
pub fn reproduce(args: ReproduceArgs) -> anyhow::Result<()> {
    anyhow::bail!("not yet: {}", args.config.display())
}

/// Runs `run`.
pub fn run(args: RunArgs) -> anyhow::Result<()> {
    anyhow::bail!("not yet: {}", args.config.display())
}
