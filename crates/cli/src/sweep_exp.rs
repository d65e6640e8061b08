//! Experiment sweeps: `sosh sweep FILE` over any experiment config value, `--dry-run`
//! plans, `--shard I/N` slices and `sosh merge`, which turns shard folders into exactly
//! the files an unsharded run writes.
//!
//! This module parses options, prints the plan and the summary, and calls the libraries: the
//! plan and work split are `sosh_config::sweep`'s, running the points, summarising records,
//! winners and findings `sosh_study`'s, and the files (tables, `summary.md`, `findings.md`,
//! figures, shard folders) `sosh_report::sweep_files` and `sosh_report::shard`.

use std::fs;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use sosh_config::sweep::SweepFile;
use sosh_sim::Experiment;
use sosh_study::{
    Metric, MetricRow, PlanEstimate, ShardEstimate, Source, StudyError, SweepResults,
};
use sosh_study::{Shard, edge_updates};

use crate::progress::Progress;
use sosh_report::export::{Provenance, Staging, UsageError, tracked_files};
use sosh_report::shard::{self, Manifest, Shards};
use sosh_report::sweep_files::{self, check_figure_names, winner_text};

/// Options of an experiment sweep (from `sosh sweep`).
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Output folder.
    pub out: Option<PathBuf>,
    /// Slice to run.
    pub shard: Option<Shard>,
    /// Print the plan only.
    pub dry_run: bool,
    /// Replace a committed result, or write beside files sosh did not write.
    pub force: bool,
}

/// The sweep file as recorded beside its results: the text parsed and written back with
/// `base = "base.toml"` (the base is written beside it), its `name` and without `output`
/// (a path relative to the original file), so `sosh sweep OUT/sweep.toml` runs the same
/// sweep again.
pub fn resolved_sweep_text(sweep_text: &str, name: &str) -> Result<String> {
    let mut table: toml::Table = toml::from_str(sweep_text).context("sweep file")?;
    table.insert("base".into(), toml::Value::String("base.toml".into()));
    table.remove("output");
    table.insert("name".into(), toml::Value::String(name.into()));
    toml::to_string(&table).context("serializing the resolved sweep file")
}

/// The provenance of a sweep folder: `sweep.toml` (see [`resolved_sweep_text`]) and
/// `base.toml` (the base text as read), the seed and trials when every point shares them.
pub fn sweep_provenance(
    name: &str,
    sweep_text: &str,
    base_text: &str,
    config_path: &Path,
    seeds: impl IntoIterator<Item = u64>,
    trials: impl IntoIterator<Item = usize>,
) -> Result<Provenance> {
    fn common<T: PartialEq>(v: impl IntoIterator<Item = T>) -> Option<T> {
        let mut it = v.into_iter();
        let first = it.next()?;
        it.all(|x| x == first).then_some(first)
    }
    Ok(Provenance {
        configs: vec![
            ("sweep.toml".into(), resolved_sweep_text(sweep_text, name)?),
            ("base.toml".into(), base_text.to_string()),
        ],
        config_path: config_path.to_path_buf(),
        seed: common(seeds),
        trials: common(trials),
        extra: Vec::new(),
        timings: Vec::new(),
    })
}

/// Refuses to write a command's default output (a run's `results/<name>`, a sweep's
/// `output`) over a committed result, a folder whose files git tracks, without `--force`;
/// an explicit `--out` is the user's choice. Folders outside any git checkout, or holding
/// only untracked files, are protected by their manifest instead (see `Staging`).
pub fn check_default_out(out: &Path, explicit: bool, force: bool) -> Result<()> {
    if explicit || force {
        return Ok(());
    }
    let tracked = tracked_files(out);
    if tracked > 0 {
        return Err(UsageError(format!(
            "{} holds committed results ({tracked} files tracked by git); pass --out DIR to write elsewhere or --force to replace them",
            out.display()
        ))
        .into());
    }
    Ok(())
}

/// A study error as the error it is (a sweep or config error, exit code 2).
fn lift(e: StudyError) -> anyhow::Error {
    match e {
        StudyError::Sweep(e) => e.into(),
        StudyError::Config(e) => e.into(),
    }
}

/// Parses the texts, expands the plan and checks its figure names.
fn source(name: &str, sweep_text: &str, base_text: &str) -> Result<Source> {
    let src = Source::from_texts(name, sweep_text, base_text).map_err(lift)?;
    check_figure_names(&src.plan)?;
    Ok(src)
}

/// The provenance of a folder written from the sweep `src`.
fn provenance(src: &Source, exps: &[Experiment], config_path: &Path) -> Result<Provenance> {
    let mut p = sweep_provenance(
        &src.name,
        &src.sweep_text,
        &src.base_text,
        config_path,
        exps.iter().map(|e| e.config.seed),
        exps.iter().map(|e| e.config.trials),
    )?;
    p.extra
        .push(("points", serde_json::Value::from(src.plan.points.len())));
    Ok(p)
}

/// Runs an experiment sweep whose file text is `sweep_text`.
pub fn run(path: &Path, sweep_text: &str, file: &SweepFile, opts: Options) -> Result<()> {
    let base_path = SweepFile::resolve_path(path, &file.base);
    let base_text = sosh_sim::read_input(&base_path).map_err(|e| {
        let reason = e.message();
        sosh_sim::ConfigError::new("base", format!("reading {}: {reason}", base_path.display()))
    })?;
    let name = file.name.clone().unwrap_or_else(|| {
        path.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "sweep".into())
    });
    let src = source(&name, sweep_text, &base_text)?;
    let default_out = file
        .output_path(path)
        .unwrap_or_else(|| PathBuf::from(format!("results/{name}")));
    let started = std::time::Instant::now();
    let exps = validate(&src)?;
    let t_validate = started.elapsed().as_secs_f64();
    if opts.dry_run {
        if crate::output::json() {
            return crate::output::say_json(&plan_json(&src, &exps, opts.shard));
        }
        print_plan(&src, &exps, opts.shard);
        return Ok(());
    }
    let slices = src.slices(&exps, opts.shard.unwrap_or(Shard::ALL));
    let units: usize = slices.iter().map(|(_, r)| r.len()).sum();
    let progress = Progress::new(format!("{name}: points"), slices.len());
    let explicit_out = opts.out.is_some();
    let writes_default = opts.out.as_ref().is_none_or(|o| *o == default_out);
    let mut prov = provenance(&src, &exps, path)?;
    match opts.shard {
        Some(shard) => {
            let out = opts.out.unwrap_or_else(|| {
                default_out.join(format!("shard-{}-of-{}", shard.index, shard.count))
            });
            check_default_out(&out, explicit_out, opts.force)?;
            // Checked before computing: the folder can be written.
            let staging = Staging::create_for(&out, opts.force, &[path, &base_path])?;
            let records = sosh_study::run_records(&exps, &slices, &|| progress.tick());
            progress.finish();
            let mut manifest = shard::manifest(&src, shard, &slices);
            manifest.output = Some(default_out.display().to_string());
            let t_simulate = started.elapsed().as_secs_f64() - t_validate;
            shard::write_shard(&staging, &manifest, &records)?;
            prov.extra
                .push(("shard", serde_json::Value::from(shard.to_string())));
            prov.timings = vec![
                ("validate", t_validate),
                ("simulate", t_simulate),
                (
                    "write",
                    started.elapsed().as_secs_f64() - t_validate - t_simulate,
                ),
            ];
            prov.write(staging.dir())?;
            let written = staging.commit()?;
            if crate::output::json() {
                crate::output::say_json(&serde_json::json!({
                    "command": "sweep",
                    "kind": "shard",
                    "shard": shard.to_string(),
                    "units": units,
                    "points": slices.len(),
                    "out": out.display().to_string(),
                    "files": written.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
                }))?;
            }
            crate::say!(
                "shard {shard}: {units} (point, trial) units of {} points in {:.1} s, wrote {}",
                slices.len(),
                started.elapsed().as_secs_f64(),
                out.display()
            );
        }
        None => {
            let out = opts.out.unwrap_or(default_out);
            check_default_out(&out, explicit_out, opts.force)?;
            let staging = Staging::create_for(&out, opts.force, &[path, &base_path])?;
            let results = sosh_study::run_summaries(&exps, &slices, &|| progress.tick())?;
            progress.finish();
            crate::tell!(
                "{name}: {} points, {units} (point, trial) units in {:.1} s",
                slices.len(),
                started.elapsed().as_secs_f64()
            );
            prov.timings = vec![
                ("validate", t_validate),
                ("simulate", started.elapsed().as_secs_f64() - t_validate),
            ];
            let written = sweep_files::write_sweep(staging, &src, &exps, &results, prov)?;
            if writes_default {
                refresh_docs(&out)?;
            }
            print_summary(&src, &exps, &results.rows, &out, &written, "sweep")?;
        }
    }
    Ok(())
}

fn validate(src: &Source) -> Result<Vec<Experiment>> {
    let progress = Progress::new("sweep: validating points", src.plan.points.len());
    let exps = src.validate(&|| progress.tick())?;
    progress.finish();
    Ok(exps)
}

// ---------------------------------------------------------------------------------------------
// The plan

fn ranges(indices: &[usize]) -> String {
    let mut parts = Vec::new();
    let mut i = 0;
    while i < indices.len() {
        let mut j = i;
        while j + 1 < indices.len() && indices[j + 1] == indices[j] + 1 {
            j += 1;
        }
        parts.push(if i == j {
            indices[i].to_string()
        } else {
            format!("{}-{}", indices[i], indices[j])
        });
        i = j + 1;
    }
    if parts.len() > 6 {
        let n = parts.len();
        parts.truncate(6);
        parts.push(format!("… ({n} runs)"));
    }
    parts.join(", ")
}

fn mib(b: u64) -> String {
    format!("{:.1} MiB", b as f64 / (1024.0 * 1024.0))
}

/// A span of counts over the points as `{min, max}`.
fn span(s: &sosh_study::Span) -> serde_json::Value {
    serde_json::json!({ "min": s.min, "max": s.max })
}

/// `--dry-run --json`: the plan [`print_plan`] prints, as one document.
fn plan_json(src: &Source, exps: &[Experiment], shard: Option<Shard>) -> serde_json::Value {
    let plan = &src.plan;
    let threads = sosh_study::threads();
    let est = PlanEstimate::new(exps);
    let shard_v = shard.map(|s| {
        let slices = src.slices(exps, s);
        let e = ShardEstimate::new(exps, &slices);
        serde_json::json!({
            "shard": s.to_string(),
            "units": e.units,
            "edge_updates": e.edge_updates as f64,
            "slices": slices.iter().map(|(p, r)| [*p, r.start, r.end]).collect::<Vec<_>>(),
        })
    });
    let axes: Vec<serde_json::Value> = plan
        .axes
        .iter()
        .map(|axis| {
            let values: Vec<String> = (0..axis.values.len())
                .map(|j| sosh_study::value_text(axis, j))
                .collect();
            serde_json::json!({ "paths": axis.paths, "values": values })
        })
        .collect();
    let points: Vec<serde_json::Value> = plan
        .points
        .iter()
        .zip(exps)
        .map(|(p, e)| {
            serde_json::json!({
                "point": p.index,
                "values": sosh_study::assignment_texts(p),
                "edge_updates_per_trial": edge_updates(e),
            })
        })
        .collect();
    serde_json::json!({
        "command": "sweep",
        "kind": "plan",
        "name": src.name,
        "trials_per_point": span(&est.trials),
        "methods": span(&est.methods),
        "steps": span(&est.steps),
        "agents": span(&est.agents),
        "runs": est.runs,
        "edge_updates": est.edge_updates as f64,
        "threads": threads,
        "peak_bytes_per_thread": est.peak_bytes_per_thread,
        "seeds": est.seeds.iter().collect::<Vec<_>>(),
        "shard": shard_v,
        "axes": axes,
        "points": points,
    })
}

fn print_plan(src: &Source, exps: &[Experiment], shard: Option<Shard>) {
    let plan = &src.plan;
    let threads = sosh_study::threads();
    let est = PlanEstimate::new(exps);
    let (trials, edges, peak) = (est.runs, est.edge_updates, est.peak_bytes_per_thread);
    crate::say!(
        "sweep {}: {} points, all validated",
        src.name,
        plan.points.len()
    );
    crate::say!(
        "  per point: {} trials × {} methods, {} steps, {} agents",
        est.trials,
        est.methods,
        est.steps,
        est.agents,
    );
    crate::say!("  total: {trials} (point, method, trial) runs, {edges} edge-updates");
    crate::say!(
        "  peak memory (estimate): {} with {threads} threads ({} per point and thread at most)",
        mib(peak.saturating_mul(threads as u64)),
        mib(peak)
    );
    let seeds = &est.seeds;
    if seeds.len() == 1 {
        crate::say!(
            "  common random numbers: every point draws trial t from stream t of seed {}",
            seeds.iter().next().copied().unwrap_or(0)
        );
    } else {
        crate::say!(
            "  {} different seeds: points with different seeds are not paired",
            seeds.len()
        );
    }
    if let Some(s) = shard {
        let slices = src.slices(exps, s);
        let ShardEstimate {
            units,
            edge_updates: e,
        } = ShardEstimate::new(exps, &slices);
        crate::say!(
            "  shard {s}: {units} (point, trial) units of {} points, {e} edge-updates",
            slices.len()
        );
        for (p, r) in slices.iter().take(40) {
            crate::say!("    point {p}: trials {}..{}", r.start, r.end);
        }
        if slices.len() > 40 {
            crate::say!("    … {} more points", slices.len() - 40);
        }
    }
    crate::say!("  axes (points sharing a value):");
    for (a, axis) in plan.axes.iter().enumerate() {
        crate::say!("    axis {a}: {}", axis.paths.join(" + "));
        for j in 0..axis.values.len() {
            let pts = sosh_study::points_with(plan, a, j);
            crate::say!(
                "      {} -> points {} ({})",
                sosh_study::value_text(axis, j),
                ranges(&pts),
                pts.len()
            );
        }
    }
    crate::say!("  points:");
    for (p, e) in plan.points.iter().zip(exps).take(40) {
        let set = sosh_study::assignment_texts(p);
        crate::say!(
            "    {}: {} [{} edge-updates/trial]",
            p.name(),
            set.join(", "),
            edge_updates(e)
        );
    }
    if plan.points.len() > 40 {
        crate::say!("    … {} more", plan.points.len() - 40);
    }
}

/// What a finished sweep or merge prints: the files and the best method per point, or
/// [`summary_json`] with `--json`.
fn print_summary(
    src: &Source,
    exps: &[Experiment],
    rows: &[Vec<MetricRow>],
    out: &Path,
    written: &[PathBuf],
    command: &str,
) -> Result<()> {
    if crate::output::json() {
        let mut v = summary_json(src, exps, rows, out, written);
        v["command"] = command.into();
        v["kind"] = "experiment".into();
        return crate::output::say_json(&v);
    }
    crate::say!("wrote {} files to {}", written.len(), out.display());
    for line in winners(src, exps, rows, Metric::Vinf) {
        crate::say!("{line}");
    }
    Ok(())
}

/// `--json`: per point its values and, per method and metric, the headline value with its
/// Monte Carlo interval and the trials it is taken over (null where undefined).
fn summary_json(
    src: &Source,
    exps: &[Experiment],
    rows: &[Vec<MetricRow>],
    out: &Path,
    written: &[PathBuf],
) -> serde_json::Value {
    let num = |v: f64| {
        if v.is_finite() {
            serde_json::json!(v)
        } else {
            serde_json::Value::Null
        }
    };
    let points: Vec<serde_json::Value> = rows
        .iter()
        .enumerate()
        .map(|(p, point_rows)| {
            let metrics: Vec<serde_json::Value> = point_rows
                .iter()
                .map(|r| {
                    serde_json::json!({
                        "method": exps[p].methods[r.method].name(),
                        "metric": r.metric.name(),
                        "value": num(r.value),
                        "low": num(r.low),
                        "high": num(r.high),
                        "trials": r.trials,
                        "diverged": r.diverged,
                        "n": r.n,
                    })
                })
                .collect();
            serde_json::json!({ "point": p, "values": src.point_text(p), "metrics": metrics })
        })
        .collect();
    serde_json::json!({
        "out": out.display().to_string(),
        "files": written.iter().map(|f| f.display().to_string()).collect::<Vec<_>>(),
        "points": points,
    })
}

fn winners(
    src: &Source,
    exps: &[Experiment],
    rows: &[Vec<MetricRow>],
    metric: Metric,
) -> Vec<String> {
    rows.iter()
        .enumerate()
        .take(60)
        .map(|(p, r)| {
            format!(
                "{:<40} best {}: {}",
                src.point_text(p),
                metric,
                winner_text(&exps[p], r, metric)
            )
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Findings

/// The document whose generated blocks quote the findings of sweeps written into their
/// default output folder (relative to the working directory: `cargo xtask` runs from the
/// checkout, and the configs' `output` paths resolve to `results/<name>` from there). Block `<out>/findings.md#<metric>` holds the `## <metric>` section of
/// `<out>/findings.md`.
const SWEEPS_DOC: &str = "docs/sweeps.md";

/// After a sweep or merge wrote `out`, its default output folder: refreshes every generated
/// block of [`SWEEPS_DOC`] named `<out>/findings.md#<metric>` with that section of the
/// findings.md just written.
fn refresh_docs(out: &Path) -> Result<()> {
    let doc = Path::new(SWEEPS_DOC);
    if !doc.exists() {
        return Ok(());
    }
    let path = out.join("findings.md");
    let findings =
        fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let mut refreshed = 0;
    for metric in Metric::ALL.map(Metric::name) {
        let Some(body) = sosh_report::table::markdown_section(&findings, metric) else {
            continue;
        };
        let block = format!("{}/findings.md#{metric}", out.display());
        if sosh_report::table::sync_doc_block(doc, &block, body)? {
            refreshed += 1;
        }
    }
    if refreshed > 0 {
        crate::tell!(
            "refreshed {refreshed} generated block(s) of {} from {}/findings.md",
            doc.display(),
            out.display()
        );
    }
    Ok(())
}

/// Arguments of `sosh merge`.
#[derive(Debug, clap::Args)]
pub struct MergeArgs {
    /// Output folder of the merged sweep.
    #[arg(long)]
    out: PathBuf,
    /// Write beside files sosh did not write (they are kept).
    #[arg(long)]
    force: bool,
    /// Shard folders written by `sosh sweep FILE --shard I/N`.
    #[arg(required = true)]
    shards: Vec<PathBuf>,
}

/// Runs `sosh merge`.
pub fn merge(args: MergeArgs) -> Result<()> {
    let started = std::time::Instant::now();
    // Every shard is read and checked before the output folder is touched.
    let Shards {
        src,
        exps,
        by_point,
    } = shard::read_shards(&args.shards, |m: &Manifest| {
        let src = source(&m.name, &m.sweep, &m.base)?;
        let exps = validate(&src)?;
        Ok((src, exps))
    })?;
    let shards: Vec<&Path> = args.shards.iter().map(PathBuf::as_path).collect();
    let staging = Staging::create_for(&args.out, args.force, &shards)?;
    let t_validate = started.elapsed().as_secs_f64();
    let results: SweepResults = sosh_study::summarize_all(&exps, &by_point)?;
    let mut prov = provenance(&src, &exps, &args.shards[0].join("shard.json"))?;
    prov.extra.push((
        "shards",
        args.shards
            .iter()
            .map(|d| d.display().to_string())
            .collect::<Vec<_>>()
            .into(),
    ));
    prov.timings = vec![
        ("validate", t_validate),
        ("summarize", started.elapsed().as_secs_f64() - t_validate),
    ];
    let written = sweep_files::write_sweep(staging, &src, &exps, &results, prov)?;
    let default_out = shard::read_manifest(&args.shards[0])?
        .output
        .unwrap_or_else(|| format!("results/{}", src.name));
    if args.out == Path::new(&default_out) {
        refresh_docs(&args.out)?;
    }
    print_summary(&src, &exps, &results.rows, &args.out, &written, "merge")
}
