//! `cargo xtask calibrate` (placeholder: filled by its own issue).

/// Arguments of `cargo xtask calibrate`.
#[derive(Debug, clap::Args)]
pub struct CalibrateArgs {
    /// Config file.
    config: std::path::PathBuf,
}

/// Runs the subcommand.
pub fn run(args: CalibrateArgs) -> anyhow::Result<()> {
    anyhow::bail!(
        "`calibrate` is not available yet (config {})",
        args.config.display()
    )
}
