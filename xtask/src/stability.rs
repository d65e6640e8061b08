//! `cargo xtask stability` (placeholder: filled by its own issue).

/// Arguments of `cargo xtask stability`.
#[derive(Debug, clap::Args)]
pub struct StabilityArgs {
    /// Config file.
    config: std::path::PathBuf,
}

/// Runs the subcommand.
pub fn run(args: StabilityArgs) -> anyhow::Result<()> {
    anyhow::bail!(
        "`stability` is not available yet (config {})",
        args.config.display()
    )
}
