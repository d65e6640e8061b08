//! `cargo xtask sweep` (placeholder: filled by its own issue).

/// Arguments of `cargo xtask sweep`.
#[derive(Debug, clap::Args)]
pub struct SweepArgs {
    /// Config file.
    config: std::path::PathBuf,
}

/// Runs the subcommand.
pub fn run(args: SweepArgs) -> anyhow::Result<()> {
    anyhow::bail!(
        "`sweep` is not available yet (config {})",
        args.config.display()
    )
}
