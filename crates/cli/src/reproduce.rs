//! `cargo xtask reproduce` (the paper's Table I) and `cargo xtask run` (any experiment config).

use std::path::{Path, PathBuf};

use anyhow::Context;
use sosh_sim::{Experiment, ExperimentConfig, METRIC_NAMES, TrialOutcome};

use sosh_report::export::{Provenance, Staging, UsageError, parquet_columns};
use sosh_report::run::{RunOptions, write_run};
use sosh_report::table as report;

use crate::progress::Progress;

/// Arguments of `cargo xtask reproduce`.
#[derive(Debug, clap::Args)]
pub struct ReproduceArgs {
    /// Experiment config.
    #[arg(long, default_value = "configs/paper.toml")]
    config: PathBuf,
    /// Output folder.
    #[arg(long, default_value = "results/paper")]
    out: PathBuf,
    /// The paper's Table I, for the comparison.
    #[arg(long, default_value = "configs/table1.toml")]
    paper_table: PathBuf,
    /// Document whose generated Table I block is refreshed from the new table.md (only when
    /// writing to the default output folder with the config's own trials and seed).
    #[arg(long, default_value = "docs/reproduction.md")]
    docs: PathBuf,
    #[command(flatten)]
    overrides: Overrides,
}

/// Arguments of `cargo xtask run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Experiment config (TOML).
    config: PathBuf,
    /// Output folder [default: results/<config name>].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Compare with a reference table in the format of configs/table1.toml.
    #[arg(long)]
    paper_table: Option<PathBuf>,
    #[command(flatten)]
    overrides: Overrides,
}

/// Command-line overrides of config values.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct Overrides {
    /// Number of Monte Carlo trials (overrides `trials`).
    #[arg(long)]
    trials: Option<usize>,
    /// Master seed (overrides `seed`).
    #[arg(long)]
    seed: Option<u64>,
    /// Replace an output folder that does not look like results, or write a `run` without
    /// `--out` over committed results.
    #[arg(long)]
    force: bool,
    /// Skip the config's `[trajectories]` (trajectories.parquet, paths, formation.gif); the
    /// resolved config.toml then has no `[trajectories]` table, so re-running it does the same.
    #[arg(long)]
    no_trajectories: bool,
}

/// Runs `reproduce`.
pub fn reproduce(args: ReproduceArgs) -> anyhow::Result<()> {
    let table = execute(
        &args.config,
        &args.out,
        Some(&args.paper_table),
        &args.overrides,
    )?;
    let canonical = args.out == Path::new("results/paper")
        && args.config == Path::new("configs/paper.toml")
        && args.overrides.trials.is_none()
        && args.overrides.seed.is_none();
    if canonical && report::sync_doc_block(&args.docs, "table1", &report::docs_excerpt(&table))? {
        println!("Table I block of {} is up to date", args.docs.display());
    }
    Ok(())
}

/// Runs `run`.
pub fn run(args: RunArgs) -> anyhow::Result<()> {
    let config = ExperimentConfig::load(&args.config)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| Path::new("results").join(&config.name));
    if args.out.is_none()
        && !args.overrides.force
        && sosh_report::export::holds_committed_files(&out)
    {
        return Err(UsageError(format!(
            "{} holds committed results; pass --out DIR to write elsewhere or --force to replace them",
            out.display()
        ))
        .into());
    }
    execute(
        &args.config,
        &out,
        args.paper_table.as_deref(),
        &args.overrides,
    )
    .map(|_| ())
}

/// Loads and validates a config with command-line overrides applied.
pub fn load_experiment(path: &Path, overrides: &Overrides) -> anyhow::Result<Experiment> {
    let mut config = ExperimentConfig::load(path)?;
    if let Some(t) = overrides.trials {
        config.trials = t;
    }
    if let Some(s) = overrides.seed {
        config.seed = s;
    }
    if overrides.no_trajectories {
        config.trajectories = None;
    }
    Ok(config.validate()?)
}

/// Runs an experiment and writes all its outputs to `out`; returns the Markdown table.
pub fn execute(
    config: &Path,
    out: &Path,
    paper_table: Option<&Path>,
    overrides: &Overrides,
) -> anyhow::Result<String> {
    // Everything that can fail on bad input is checked before anything is computed.
    let t0 = std::time::Instant::now();
    let exp = load_experiment(config, overrides)?;
    for w in &exp.warnings {
        eprintln!("warning: {w}");
    }
    if !exp.graph.is_connected() {
        eprintln!(
            "warning: graph has {} components; the formation can only be held within each",
            exp.graph.components()
        );
    }
    let paper = paper_table.map(report::load_paper_table).transpose()?;
    let config_toml = toml::to_string(&exp.config).context("serializing the resolved config")?;
    let staging = Staging::create(out, overrides.force)?;
    let t_validate = t0.elapsed().as_secs_f64();

    let outcomes = run_with_progress(&exp);
    let summaries = sosh_sim::summarize(&exp, &outcomes);
    let t_simulate = t0.elapsed().as_secs_f64() - t_validate;

    let table = write_run(
        staging.dir(),
        &exp,
        &outcomes,
        &summaries,
        RunOptions {
            paper: paper.as_ref(),
        },
    )?;
    for name in ["curves.parquet", "trials.parquet", "summary.parquet"] {
        let (cols, rows) = parquet_columns(&staging.path(name))?;
        eprintln!("{name}: {rows} rows, columns {}", cols.join(", "));
    }
    let t_write = t0.elapsed().as_secs_f64() - t_validate - t_simulate;
    let mut provenance = Provenance::run(config_toml, config, exp.config.seed, exp.config.trials);
    provenance.extra.push((
        "no_trajectories",
        serde_json::Value::from(overrides.no_trajectories),
    ));
    provenance.timings = vec![
        ("validate", t_validate),
        ("simulate", t_simulate),
        ("write", t_write),
    ];
    provenance.write(staging.dir())?;
    let written = staging.commit()?;
    for sm in &summaries {
        let line = match &sm.on_mean {
            Some(m) => m
                .values()
                .iter()
                .enumerate()
                .map(|(q, v)| format!("{}={}", METRIC_NAMES[q], report::fmt_metric(q, *v)))
                .collect::<Vec<_>>()
                .join("  "),
            None => "all trials diverged".into(),
        };
        println!(
            "{:<16} {line}  diverged={}/{}",
            sm.name, sm.diverged, sm.trials
        );
    }
    println!("wrote {} files to {}", written.len(), out.display());
    Ok(table)
}

/// Runs all trials, printing progress on stderr at most a few times a second.
fn run_with_progress(exp: &Experiment) -> Vec<TrialOutcome> {
    let progress = Progress::new(
        format!("{}: trials", exp.config.name),
        exp.methods.len() * exp.config.trials,
    );
    let outcomes = sosh_sim::run_all(exp, &|| progress.tick());
    progress.finish();
    outcomes
}

#[cfg(test)]
mod tests {
    use super::*;

    fn root() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
    }

    /// The committed results/paper/table.md is what the code produces today, and the docs
    /// quote it verbatim.
    #[test]
    fn committed_paper_results_are_current() {
        let out = std::env::temp_dir().join(format!("sosh-paper-{}", std::process::id()));
        let table = execute(
            &root().join("configs/paper.toml"),
            &out,
            Some(&root().join("configs/table1.toml")),
            // The animation is tested on its own (trajectory.rs); drawing 200 frames in a
            // debug build would dominate the suite.
            &Overrides {
                no_trajectories: true,
                ..Overrides::default()
            },
        )
        .unwrap();
        let committed = std::fs::read_to_string(root().join("results/paper/table.md")).unwrap();
        assert!(
            table == committed,
            "results/paper is stale: run `cargo xtask reproduce`"
        );
        let docs = std::fs::read_to_string(root().join("docs/reproduction.md")).unwrap();
        assert!(
            docs.contains(&report::docs_excerpt(&table)),
            "docs/reproduction.md is stale: run `cargo xtask reproduce`"
        );
        let (cols, rows) = parquet_columns(&out.join("trials.parquet")).unwrap();
        assert_eq!(
            cols,
            [
                "method",
                "trial",
                "diverged",
                "diverged_at",
                "V100",
                "Vinf",
                "AUC",
                "T1"
            ]
        );
        assert_eq!(rows, 7 * 30);
        let meta = sosh_report::export::parquet_metadata(&out.join("summary.parquet")).unwrap();
        let get = |k: &str| {
            meta.iter()
                .find(|(key, _)| key == k)
                .map(|(_, v)| v.clone())
        };
        assert_eq!(get("sosh.seed").as_deref(), Some("20250101"));
        let config = get("sosh.config").unwrap();
        // The run skipped the trajectories, and its config says so.
        let mut paper = ExperimentConfig::load(&root().join("configs/paper.toml")).unwrap();
        assert!(paper.trajectories.is_some());
        paper.trajectories = None;
        assert_eq!(toml::from_str::<ExperimentConfig>(&config).unwrap(), paper);
        std::fs::remove_dir_all(&out).ok();
    }

    /// Bad input fails before anything is written.
    #[test]
    fn bad_config_writes_nothing() {
        let dir = std::env::temp_dir().join(format!("sosh-bad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let cfg = dir.join("bad.toml");
        let text = std::fs::read_to_string(root().join("configs/paper.toml"))
            .unwrap()
            .replace("kind = \"complete\"", "kind = \"ring\"");
        std::fs::write(&cfg, text).unwrap();
        let out = dir.join("out");
        let err = execute(&cfg, &out, None, &Overrides::default()).unwrap_err();
        let msg = format!("{err:#}");
        assert!(
            msg.starts_with("graph.kind:") && msg.contains("complete"),
            "{msg}"
        );
        assert!(!out.exists());
        std::fs::remove_dir_all(&dir).ok();
    }
}
