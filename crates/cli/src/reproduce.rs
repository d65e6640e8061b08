//! `sosh reproduce` (the paper's Table I) and `sosh run` (any experiment config).

use sosh_sim::Validate;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::Context;
use sosh_sim::{Experiment, ExperimentConfig, Metric, TrialOutcome};

use sosh_report::export::{Provenance, Staging, parquet_columns};
use sosh_report::run::{RunOptions, write_run};
use sosh_report::table as report;

use crate::progress::Progress;

/// Arguments of `sosh reproduce`.
#[derive(Debug, clap::Args)]
pub struct ReproduceArgs {
    /// Experiment config [default: the paper's, configs/paper.toml, compiled in].
    #[arg(long)]
    config: Option<PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "results/paper")]
    out: PathBuf,
    /// The paper's Table I, for the comparison [default: configs/table1.toml, compiled in].
    #[arg(long)]
    paper_table: Option<PathBuf>,
    /// Document whose generated Table I block is refreshed from the new table.md (only when
    /// writing to the default output folder with the config's own trials and seed).
    #[arg(long, default_value = "docs/reproduction.md")]
    docs: PathBuf,
    #[command(flatten)]
    overrides: Overrides,
}

/// Arguments of `sosh run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Experiment config (TOML).
    config: PathBuf,
    /// Output folder [default: results/NAME, NAME the config's name].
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
    /// Replace a committed result (an output folder whose files git tracks), or write beside
    /// files sosh did not write (they are kept).
    #[arg(long)]
    force: bool,
    /// Skip the config's `[trajectories]` (trajectories.parquet, paths, formation.gif); the
    /// resolved config.toml then has no `[trajectories]` table, so re-running it does the same.
    #[arg(long)]
    no_trajectories: bool,
}

/// Runs `reproduce`.
pub fn reproduce(args: ReproduceArgs) -> anyhow::Result<()> {
    let source = match &args.config {
        Some(path) => ConfigSource::File(path.clone()),
        None => ConfigSource::Paper,
    };
    let paper = match &args.paper_table {
        Some(path) => report::load_paper_table(path)?,
        None => report::parse_paper_table(report::PAPER_TABLE)?,
    };
    let inputs: Vec<&Path> = args.paper_table.iter().map(PathBuf::as_path).collect();
    let (table, mut summary) = execute(&source, &args.out, Some(&paper), &inputs, &args.overrides)?;
    let canonical = args.out == Path::new("results/paper")
        && args.config.is_none()
        && args.overrides.trials.is_none()
        && args.overrides.seed.is_none();
    let synced =
        canonical && report::sync_doc_block(&args.docs, "table1", &report::docs_excerpt(&table))?;
    if synced {
        crate::say!("Table I block of {} is up to date", args.docs.display());
    }
    if crate::output::json() {
        summary["command"] = "reproduce".into();
        summary["docs"] = if synced {
            args.docs.display().to_string().into()
        } else {
            serde_json::Value::Null
        };
        crate::output::say_json(&summary)?;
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
    crate::sweep_exp::check_default_out(&out, args.out.is_some(), args.overrides.force)?;
    let paper = args
        .paper_table
        .as_deref()
        .map(report::load_paper_table)
        .transpose()?;
    let inputs: Vec<&Path> = args.paper_table.iter().map(PathBuf::as_path).collect();
    // The config read above, not read again (a FIFO or process substitution is read once).
    execute(
        &ConfigSource::Loaded(args.config.clone(), Box::new(config)),
        &out,
        paper.as_ref(),
        &inputs,
        &args.overrides,
    )
    .and_then(|(_, mut summary)| {
        if crate::output::json() {
            summary["command"] = "run".into();
            crate::output::say_json(&summary)?;
        }
        Ok(())
    })
}

/// The paper's experiment config (`configs/paper.toml`), compiled in so that
/// `sosh reproduce` works from any directory.
pub const PAPER_CONFIG: &str = include_str!("../../../configs/paper.toml");

/// Where a command's experiment config comes from.
#[derive(Debug, Clone)]
pub enum ConfigSource {
    /// A TOML file; paths inside it are relative to its folder.
    File(PathBuf),
    /// The compiled-in [`PAPER_CONFIG`].
    Paper,
    /// A TOML file already read and parsed (its paths resolved), recorded by its path.
    Loaded(PathBuf, Box<ExperimentConfig>),
}

impl ConfigSource {
    /// Reads and parses the config.
    pub fn load(&self) -> Result<ExperimentConfig, sosh_sim::ConfigError> {
        match self {
            ConfigSource::File(path) => ExperimentConfig::load(path),
            ConfigSource::Paper => ExperimentConfig::from_toml_str(PAPER_CONFIG),
            ConfigSource::Loaded(_, config) => Ok((**config).clone()),
        }
    }

    /// The path recorded in `run.json`.
    pub fn label(&self) -> PathBuf {
        match self {
            ConfigSource::File(path) | ConfigSource::Loaded(path, _) => path.clone(),
            ConfigSource::Paper => PathBuf::from("configs/paper.toml (compiled in)"),
        }
    }
}

/// Loads and validates a config with command-line overrides applied.
pub fn load_experiment(source: &ConfigSource, overrides: &Overrides) -> anyhow::Result<Experiment> {
    let mut config = source.load()?;
    if let Some(t) = overrides.trials {
        config.trials = t;
    }
    if let Some(s) = overrides.seed {
        config.seed = s;
    }
    if overrides.no_trajectories {
        config.trajectories = None;
    }
    Ok(config.validate()?.calibrate()?)
}

/// Runs an experiment and writes all its outputs to `out`; returns the Markdown table and the
/// summary that `--json` prints (the caller prints it, adding what it did besides).
/// `inputs` are files read besides the config and its thresholds file (a paper table): none
/// of them may lie inside `out`.
pub fn execute(
    source: &ConfigSource,
    out: &Path,
    paper: Option<&BTreeMap<String, [f64; 4]>>,
    inputs: &[&Path],
    overrides: &Overrides,
) -> anyhow::Result<(String, serde_json::Value)> {
    // Everything that can fail on bad input is checked before anything is computed.
    let t0 = std::time::Instant::now();
    let exp = load_experiment(source, overrides)?;
    for w in &exp.warnings {
        crate::tell!("warning: {w}");
    }
    if !exp.graph.is_connected() {
        crate::tell!(
            "warning: graph has {} components; the formation can only be held within each",
            exp.graph.components()
        );
    }
    let config_toml = toml::to_string(&exp.config).context("serializing the resolved config")?;
    let mut read: Vec<&Path> = inputs.to_vec();
    if let ConfigSource::File(path) | ConfigSource::Loaded(path, _) = source {
        read.push(path);
    }
    if let Some(det) = exp
        .config
        .detection
        .as_ref()
        .filter(|d| d.thresholds != "inline")
    {
        read.push(Path::new(&det.thresholds));
    }
    let staging = Staging::create_for(out, overrides.force, &read)?;
    let t_validate = t0.elapsed().as_secs_f64();

    let outcomes = run_with_progress(&exp);
    // The detection study's scenarios and κ sweep and the trajectories are simulated here too.
    let results = sosh_study::RunResults::of(&exp, outcomes, !overrides.no_trajectories)?;
    let summaries = &results.summaries;
    let t_simulate = t0.elapsed().as_secs_f64() - t_validate;

    let report = write_run(staging.dir(), &exp, &results, RunOptions { paper })?;
    for name in ["curves.parquet", "trials.parquet", "summary.parquet"] {
        let (cols, rows) = parquet_columns(&staging.path(name))?;
        crate::tell!("{name}: {rows} rows, columns {}", cols.join(", "));
    }
    let t_write = t0.elapsed().as_secs_f64() - t_validate - t_simulate;
    let mut provenance = Provenance::run(
        config_toml,
        &source.label(),
        exp.config.seed,
        exp.config.trials,
    );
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
    if results.detection.is_some() && out.ends_with("results/detect") {
        refresh_detection_doc(out)?;
    }
    let methods: Vec<serde_json::Value> = summaries.iter().map(summary_json).collect();
    let summary = serde_json::json!({
        "out": out.display().to_string(),
        "files": written.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
        "trials": exp.config.trials,
        "seed": exp.config.seed,
        "methods": methods,
    });
    if let Some(lines) = &report.detection {
        crate::say_raw!("{lines}");
    }
    for sm in summaries {
        let line = match &sm.on_mean {
            Some(m) => m
                .values()
                .iter()
                .zip(Metric::CURVE)
                .map(|(v, metric)| format!("{}={}", metric.name(), report::fmt_value(metric, *v)))
                .collect::<Vec<_>>()
                .join("  "),
            None => "all trials diverged".into(),
        };
        crate::say!(
            "{:<16} {line}  diverged={}/{}",
            sm.name,
            sm.diverged,
            sm.trials
        );
    }
    crate::say!("wrote {} files to {}", written.len(), out.display());
    Ok((report.table, summary))
}

/// One method's summary for `--json`: trial-mean metrics (null where never reached or no
/// trial survived) and the survivors they are taken over.
fn summary_json(sm: &sosh_study::MethodSummary) -> serde_json::Value {
    let metrics = sm.on_mean.map(|m| {
        let mut map = serde_json::Map::new();
        for (v, metric) in m.values().iter().zip(Metric::CURVE) {
            let value = if v.is_finite() {
                serde_json::json!(v)
            } else {
                serde_json::Value::Null
            };
            map.insert(metric.name().to_string(), value);
        }
        serde_json::Value::Object(map)
    });
    serde_json::json!({
        "name": sm.name,
        "oracle": sm.oracle,
        "trials": sm.trials,
        "diverged": sm.diverged,
        "survivors": sm.survivors,
        "enough_survivors": sm.enough_survivors(),
        "metrics": metrics,
    })
}

/// Refreshes the generated block of `docs/detection.md` (when it exists) from the
/// `detection.md` just written to `out`, so the page and the committed study agree.
fn refresh_detection_doc(out: &Path) -> anyhow::Result<()> {
    let doc = Path::new("docs/detection.md");
    if !doc.exists() {
        return Ok(());
    }
    let md = std::fs::read_to_string(out.join("detection.md"))
        .with_context(|| format!("reading {}", out.join("detection.md").display()))?;
    if report::sync_doc_block(doc, "detection", &sosh_report::detection::demote(&md))? {
        crate::say!("refreshed the generated block of {}", doc.display());
    }
    Ok(())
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
        let (table, _) = execute(
            &ConfigSource::Paper,
            &out,
            Some(&report::load_paper_table(&root().join("configs/table1.toml")).unwrap()),
            &[],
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
        let err = execute(
            &ConfigSource::File(cfg.clone()),
            &out,
            None,
            &[],
            &Overrides::default(),
        )
        .unwrap_err();
        let msg = format!("{err:#}");
        assert!(
            msg.starts_with("graph.kind:") && msg.contains("complete"),
            "{msg}"
        );
        assert!(!out.exists());
        std::fs::remove_dir_all(&dir).ok();
    }
}
