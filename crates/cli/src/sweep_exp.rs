//! Experiment sweeps: `cargo xtask sweep FILE` over any experiment config value, `--dry-run`
//! plans, `--shard I/N` slices and `cargo xtask merge`, which turns shard folders into exactly
//! the files an unsharded run writes.
//!
//! The engine (plan, work split, per-point summaries) is `sosh_sim::sweep`; this module owns
//! the files. A shard folder holds `shard.json` (the sweep and base texts, the slice),
//! `records.parquet` (per trial: divergence and detection counts) and `curves.parquet` (the
//! curves of the trials that did not diverge), which is everything the summaries are computed
//! from, so a merge recomputes them exactly.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use polars::prelude::{Column, DataFrame, ParquetReader, SerReader};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sosh_sim::sweep::{
    DetectionCounts, MetricRow, Plan, SWEEP_METRICS, Shard, SweepFile, TrialRecord, edge_updates,
    peak_memory_bytes, run_trials, split_work, summarize_point, trial_work,
};
use sosh_sim::{Experiment, METRIC_NAMES, SweepErrorKind};

use crate::progress::Progress;
use sosh_report::export::{Provenance, Staging, UsageError, holds_committed_files, write_parquet};
use sosh_report::sweep_plot::{self, Facets, Line, Panel, XAxis};

/// Options of an experiment sweep (from `cargo xtask sweep`).
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Output folder.
    pub out: Option<PathBuf>,
    /// Slice to run.
    pub shard: Option<Shard>,
    /// Print the plan only.
    pub dry_run: bool,
    /// No progress output.
    pub quiet: bool,
    /// Replace an output folder that does not look like results, or write to the sweep's
    /// default output over committed results.
    pub force: bool,
    /// Print the summary as JSON on stdout.
    pub json: bool,
}

/// A sweep file with its base config, as texts (what shards carry) and parsed.
#[derive(Debug, Clone)]
pub struct Source {
    /// Name used in titles (the sweep file's stem).
    pub name: String,
    /// Sweep file text.
    pub sweep_text: String,
    /// Base config text.
    pub base_text: String,
    /// The plan.
    pub plan: Plan,
}

/// The sweep file as recorded beside its results: the text parsed and written back with
/// `base = "base.toml"` (the base is written beside it) and its `name`, so
/// `cargo xtask sweep OUT/sweep.toml` runs the same sweep again.
pub fn resolved_sweep_text(sweep_text: &str, name: &str) -> Result<String> {
    let mut table: toml::Table = toml::from_str(sweep_text).context("sweep file")?;
    table.insert("base".into(), toml::Value::String("base.toml".into()));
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

/// Refuses to write the sweep's default output over committed results without `--force`
/// (as `run` does); an explicit `--out` is the user's choice.
pub fn check_default_out(out: &Path, explicit: bool, force: bool) -> Result<()> {
    if !explicit && !force && holds_committed_files(out) {
        return Err(UsageError(format!(
            "{} holds committed results; pass --out DIR to write elsewhere or --force to replace them",
            out.display()
        ))
        .into());
    }
    Ok(())
}

impl Source {
    /// The provenance of a folder written from this sweep.
    fn provenance(&self, exps: &[Experiment], config_path: &Path) -> Result<Provenance> {
        let mut p = sweep_provenance(
            &self.name,
            &self.sweep_text,
            &self.base_text,
            config_path,
            exps.iter().map(|e| e.config.seed),
            exps.iter().map(|e| e.config.trials),
        )?;
        p.extra
            .push(("points", serde_json::Value::from(self.plan.points.len())));
        Ok(p)
    }

    /// Parses texts and expands the plan.
    pub fn from_texts(name: &str, sweep_text: &str, base_text: &str) -> Result<Source> {
        let file = SweepFile::parse(sweep_text)?;
        let base = sosh_sim::config::parse_table(base_text)
            .map_err(|e| sosh_sim::ConfigError::with_kind("base", e.kind))?;
        let plan = Plan::new(&file, &base)?;
        check_figure_names(&plan)?;
        Ok(Source {
            name: name.to_string(),
            sweep_text: sweep_text.to_string(),
            base_text: base_text.to_string(),
            plan,
        })
    }
}

/// Runs an experiment sweep whose file text is `sweep_text`.
pub fn run(path: &Path, sweep_text: &str, file: &SweepFile, opts: Options) -> Result<()> {
    let base_path = path.parent().unwrap_or(Path::new(".")).join(&file.base);
    let base_text = sosh_sim::read_input(&base_path).map_err(|e| {
        let reason = e.message();
        sosh_sim::ConfigError::new("base", format!("reading {}: {reason}", base_path.display()))
    })?;
    let name = file.name.clone().unwrap_or_else(|| {
        path.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "sweep".into())
    });
    let src = Source::from_texts(&name, sweep_text, &base_text)?;
    let default_out = PathBuf::from(
        file.output
            .clone()
            .unwrap_or_else(|| format!("results/{name}")),
    );
    let started = std::time::Instant::now();
    let exps = validate(&src.plan, opts.quiet)?;
    let t_validate = started.elapsed().as_secs_f64();
    if opts.dry_run {
        print_plan(&src, &exps, opts.shard);
        return Ok(());
    }
    let slices = split_work(
        &work(&exps),
        &src.plan.trials(),
        opts.shard.unwrap_or(Shard::ALL),
    );
    let units: usize = slices.iter().map(|(_, r)| r.len()).sum();
    let progress = Progress::new_quiet(format!("{name}: points"), slices.len(), opts.quiet);
    let explicit_out = opts.out.is_some();
    let writes_default = opts.out.as_ref().is_none_or(|o| *o == default_out);
    let mut prov = src.provenance(&exps, path)?;
    match opts.shard {
        Some(shard) => {
            let out = opts.out.unwrap_or_else(|| {
                default_out.join(format!("shard-{}-of-{}", shard.index, shard.count))
            });
            check_default_out(&out, explicit_out, opts.force)?;
            // Checked before computing: the folder can be written.
            let staging = Staging::create_for(&out, opts.force, &[path, &base_path])?;
            let records: Vec<Vec<TrialRecord>> = slices
                .par_iter()
                .map(|(p, trials)| {
                    let o = run_trials(&exps[*p], trials.clone(), &|| {});
                    progress.tick();
                    o.into_iter().map(|o| TrialRecord::of(*p, o)).collect()
                })
                .collect();
            progress.finish();
            let records: Vec<TrialRecord> = records.into_iter().flatten().collect();
            let manifest = Manifest {
                format: MANIFEST_FORMAT.into(),
                name,
                shard: shard.index,
                count: shard.count,
                sweep: src.sweep_text.clone(),
                base: src.base_text.clone(),
                units: slices.iter().map(|(p, r)| [*p, r.start, r.end]).collect(),
            };
            let t_simulate = started.elapsed().as_secs_f64() - t_validate;
            write_shard(&staging, &manifest, &records)?;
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
            staging.commit()?;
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
            let per_point: Vec<Result<(Vec<MetricRow>, Vec<TrialRow>)>> = slices
                .par_iter()
                .map(|(p, trials)| {
                    let exp = &exps[*p];
                    let records: Vec<TrialRecord> = run_trials(exp, trials.clone(), &|| {})
                        .into_iter()
                        .map(|o| TrialRecord::of(*p, o))
                        .collect();
                    let r = summarize_records(exp, &records);
                    progress.tick();
                    r
                })
                .collect();
            progress.finish();
            let (rows, trials) = unzip(per_point)?;
            crate::tell!(
                "{name}: {} points, {units} (point, trial) units in {:.1} s",
                slices.len(),
                started.elapsed().as_secs_f64()
            );
            prov.timings = vec![
                ("validate", t_validate),
                ("simulate", started.elapsed().as_secs_f64() - t_validate),
            ];
            let written = write_outputs(staging, &src, &exps, &rows, &trials, prov)?;
            if writes_default {
                refresh_docs(&out)?;
            }
            print_summary(&src, &exps, &rows, &out, &written, opts.json)?;
        }
    }
    Ok(())
}

fn unzip(
    per_point: Vec<Result<(Vec<MetricRow>, Vec<TrialRow>)>>,
) -> Result<(Vec<Vec<MetricRow>>, Vec<TrialRow>)> {
    let mut rows = Vec::with_capacity(per_point.len());
    let mut trials = Vec::new();
    for r in per_point {
        let (m, t) = r?;
        rows.push(m);
        trials.extend(t);
    }
    Ok((rows, trials))
}

fn work(exps: &[Experiment]) -> Vec<u64> {
    exps.iter().map(trial_work).collect()
}

fn validate(plan: &Plan, quiet: bool) -> Result<Vec<Experiment>> {
    let progress = Progress::new_quiet("sweep: validating points", plan.points.len(), quiet);
    let exps = plan.validate_with(&|| progress.tick())?;
    progress.finish();
    Ok(exps)
}

/// The summary rows of a point and its per-trial rows (curves dropped).
fn summarize_records(
    exp: &Experiment,
    records: &[TrialRecord],
) -> Result<(Vec<MetricRow>, Vec<TrialRow>)> {
    let rows = summarize_point(exp, records)?;
    let mut trials: Vec<TrialRow> = records.iter().map(|r| TrialRow::of(exp, r)).collect();
    trials.sort_by_key(|t| (t.method, t.trial));
    Ok((rows, trials))
}

/// Per-trial metrics of one record.
#[derive(Debug, Clone)]
struct TrialRow {
    point: usize,
    method: usize,
    trial: usize,
    diverged_at: Option<usize>,
    metrics: Option<[f64; 4]>,
    detection: Option<DetectionCounts>,
}

impl TrialRow {
    fn of(exp: &Experiment, r: &TrialRecord) -> Self {
        Self {
            point: r.point,
            method: r.method,
            trial: r.trial,
            diverged_at: r.diverged_at,
            metrics: r
                .diverged_at
                .is_none()
                .then(|| exp.metrics.evaluate(&r.curve).values()),
            detection: r.detection,
        }
    }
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

fn print_plan(src: &Source, exps: &[Experiment], shard: Option<Shard>) {
    let plan = &src.plan;
    let threads = rayon::current_num_threads();
    let trials: u64 = exps
        .iter()
        .map(|e| (e.config.trials * e.methods.len()) as u64)
        .sum();
    let edges: u128 = exps
        .iter()
        .map(|e| u128::from(edge_updates(e)) * e.config.trials as u128)
        .sum();
    let peak = exps
        .iter()
        .map(|e| peak_memory_bytes(e, 1))
        .max()
        .unwrap_or(0);
    let minmax = |f: &dyn Fn(&Experiment) -> usize| {
        let lo = exps.iter().map(f).min().unwrap_or(0);
        let hi = exps.iter().map(f).max().unwrap_or(0);
        if lo == hi {
            lo.to_string()
        } else {
            format!("{lo}..{hi}")
        }
    };
    crate::say!(
        "sweep {}: {} points, all validated",
        src.name,
        plan.points.len()
    );
    crate::say!(
        "  per point: {} trials × {} methods, {} steps, {} agents",
        minmax(&|e| e.config.trials),
        minmax(&|e| e.methods.len()),
        minmax(&|e| e.config.steps),
        minmax(&|e| e.graph.n_nodes()),
    );
    crate::say!("  total: {trials} (point, method, trial) runs, {edges} edge-updates");
    crate::say!(
        "  peak memory (estimate): {} with {threads} threads ({} per point and thread at most)",
        mib(peak.saturating_mul(threads as u64)),
        mib(peak)
    );
    let seeds: std::collections::BTreeSet<u64> = exps.iter().map(|e| e.config.seed).collect();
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
        let slices = split_work(&work(exps), &plan.trials(), s);
        let units: usize = slices.iter().map(|(_, r)| r.len()).sum();
        let e: u128 = slices
            .iter()
            .map(|(p, r)| u128::from(edge_updates(&exps[*p])) * r.len() as u128)
            .sum();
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
            let pts: Vec<usize> = plan
                .points
                .iter()
                .filter(|p| p.picks[a] == j)
                .map(|p| p.index)
                .collect();
            crate::say!(
                "      {} -> points {} ({})",
                value_text(axis, j),
                ranges(&pts),
                pts.len()
            );
        }
    }
    crate::say!("  points:");
    for (p, e) in plan.points.iter().zip(exps).take(40) {
        let set: Vec<String> = p
            .assignments
            .iter()
            .map(|(k, v)| format!("{k} = {}", inline(v)))
            .collect();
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

fn value_text(axis: &sosh_sim::sweep::Axis, j: usize) -> String {
    match &axis.labels {
        Some(l) => l[j].clone(),
        // Zipped paths set to one value (a range or a scalar) show it once.
        None if axis.values[j].windows(2).all(|w| w[0] == w[1]) => inline(&axis.values[j][0]),
        None => axis.values[j]
            .iter()
            .map(inline)
            .collect::<Vec<_>>()
            .join(", "),
    }
}

/// Compact one-line TOML of a value.
fn inline(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string().replace('\n', " "),
    }
}

// ---------------------------------------------------------------------------------------------
// Typed columns of swept values

#[derive(Debug, Clone, PartialEq)]
enum Cell {
    Int(i64),
    Float(f64),
    Str(String),
    Bool(bool),
}

/// Swept values flattened to named scalar cells: tables by key, arrays by index.
fn flatten(name: &str, v: &toml::Value, out: &mut Vec<(String, Cell)>) {
    match v {
        toml::Value::Integer(i) => out.push((name.into(), Cell::Int(*i))),
        toml::Value::Float(x) => out.push((name.into(), Cell::Float(*x))),
        toml::Value::String(s) => out.push((name.into(), Cell::Str(s.clone()))),
        toml::Value::Boolean(b) => out.push((name.into(), Cell::Bool(*b))),
        toml::Value::Datetime(d) => out.push((name.into(), Cell::Str(d.to_string()))),
        toml::Value::Table(t) => {
            for (k, x) in t {
                flatten(&format!("{name}.{k}"), x, out);
            }
        }
        toml::Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                flatten(&format!("{name}.{i}"), x, out);
            }
        }
    }
}

/// Fixed column names a swept column must not shadow.
const FIXED: [&str; 22] = [
    "point",
    "graph",
    "n_agents",
    "method",
    "oracle",
    "metric",
    "trials",
    "diverged",
    "n",
    "value",
    "low",
    "high",
    "mean",
    "ci_low",
    "ci_high",
    "median",
    "q1",
    "q3",
    "trial",
    "diverged_at",
    "T1",
    "V100",
];

/// One typed column per swept scalar, with one entry per point (None where a point lacks it).
struct SweptColumns {
    names: Vec<String>,
    cells: Vec<Vec<Option<Cell>>>,
}

impl SweptColumns {
    fn new(plan: &Plan) -> Self {
        let mut names: Vec<String> = Vec::new();
        let mut per_point: Vec<BTreeMap<String, Cell>> = Vec::new();
        for p in &plan.points {
            let mut flat = Vec::new();
            let mut a = 0;
            for (axis_i, axis) in plan.axes.iter().enumerate() {
                for path in &axis.paths {
                    flatten(path, &p.assignments[a].1, &mut flat);
                    a += 1;
                }
                if let Some(l) = &axis.labels {
                    flat.push((
                        format!("axis{axis_i}_label"),
                        Cell::Str(l[p.picks[axis_i]].clone()),
                    ));
                }
            }
            let mut m = BTreeMap::new();
            for (k, c) in flat {
                let k = if FIXED.contains(&k.as_str()) {
                    format!("sweep.{k}")
                } else {
                    k
                };
                if !names.contains(&k) {
                    names.push(k.clone());
                }
                m.insert(k, c);
            }
            per_point.push(m);
        }
        let cells = names
            .iter()
            .map(|n| per_point.iter().map(|m| m.get(n).cloned()).collect())
            .collect();
        Self { names, cells }
    }

    /// The columns, each repeated per row by `point_of_row`.
    fn columns(&self, point_of_row: &[usize]) -> Vec<Column> {
        self.names
            .iter()
            .zip(&self.cells)
            .map(|(name, cells)| {
                let kinds: Vec<&Cell> = cells.iter().flatten().collect();
                let all = |f: fn(&Cell) -> bool| kinds.iter().all(|c| f(c));
                let at = |r: &usize| cells[*r].as_ref();
                let name = name.as_str().into();
                if all(|c| matches!(c, Cell::Int(_))) {
                    let v: Vec<Option<i64>> = point_of_row
                        .iter()
                        .map(|r| match at(r) {
                            Some(Cell::Int(i)) => Some(*i),
                            _ => None,
                        })
                        .collect();
                    Column::new(name, v)
                } else if all(|c| matches!(c, Cell::Int(_) | Cell::Float(_))) {
                    let v: Vec<Option<f64>> = point_of_row
                        .iter()
                        .map(|r| match at(r) {
                            Some(Cell::Int(i)) => Some(*i as f64),
                            Some(Cell::Float(x)) => Some(*x),
                            _ => None,
                        })
                        .collect();
                    Column::new(name, v)
                } else if all(|c| matches!(c, Cell::Bool(_))) {
                    let v: Vec<Option<bool>> = point_of_row
                        .iter()
                        .map(|r| match at(r) {
                            Some(Cell::Bool(b)) => Some(*b),
                            _ => None,
                        })
                        .collect();
                    Column::new(name, v)
                } else {
                    let v: Vec<Option<String>> = point_of_row
                        .iter()
                        .map(|r| {
                            at(r).map(|c| match c {
                                Cell::Int(i) => i.to_string(),
                                Cell::Float(x) => x.to_string(),
                                Cell::Str(s) => s.clone(),
                                Cell::Bool(b) => b.to_string(),
                            })
                        })
                        .collect();
                    Column::new(name, v)
                }
            })
            .collect()
    }
}

// ---------------------------------------------------------------------------------------------
// Outputs

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// Writes summary.parquet, trials.parquet, summary.md, findings.md, the figures and the
/// provenance (`sweep.toml`, `base.toml`, `run.json`) into `staging` and switches it in for
/// `out`.
fn write_outputs(
    staging: Staging,
    src: &Source,
    exps: &[Experiment],
    rows: &[Vec<MetricRow>],
    trials: &[TrialRow],
    mut prov: Provenance,
) -> Result<Vec<PathBuf>> {
    let started = std::time::Instant::now();
    let swept = SweptColumns::new(&src.plan);

    // summary.parquet
    let flat: Vec<(usize, &MetricRow)> = rows
        .iter()
        .enumerate()
        .flat_map(|(p, r)| r.iter().map(move |m| (p, m)))
        .collect();
    let point_of: Vec<usize> = flat.iter().map(|(p, _)| *p).collect();
    let mut cols = point_columns(&point_of, exps);
    cols.extend(swept.columns(&point_of));
    let name_of = |p: usize, m: usize| exps[p].methods[m].name();
    cols.push(Column::new(
        "method".into(),
        flat.iter()
            .map(|(p, r)| name_of(*p, r.method))
            .collect::<Vec<_>>(),
    ));
    cols.push(Column::new(
        "oracle".into(),
        flat.iter()
            .map(|(p, r)| exps[*p].methods[r.method].is_oracle())
            .collect::<Vec<_>>(),
    ));
    cols.push(Column::new(
        "metric".into(),
        flat.iter()
            .map(|(_, r)| SWEEP_METRICS[r.metric])
            .collect::<Vec<_>>(),
    ));
    let u = |f: &dyn Fn(&MetricRow) -> usize| {
        flat.iter().map(|(_, r)| f(r) as u32).collect::<Vec<u32>>()
    };
    cols.push(Column::new("trials".into(), u(&|r| r.trials)));
    cols.push(Column::new("diverged".into(), u(&|r| r.diverged)));
    cols.push(Column::new("n".into(), u(&|r| r.n)));
    let f = |f: &dyn Fn(&MetricRow) -> f64| {
        flat.iter()
            .map(|(_, r)| finite(f(r)))
            .collect::<Vec<Option<f64>>>()
    };
    let sp = |g: fn(&sosh_sim::stats::Spread) -> f64| {
        flat.iter()
            .map(|(_, r)| r.spread.as_ref().map(g).and_then(finite))
            .collect::<Vec<Option<f64>>>()
    };
    cols.push(Column::new("value".into(), f(&|r| r.value)));
    cols.push(Column::new("low".into(), f(&|r| r.low)));
    cols.push(Column::new("high".into(), f(&|r| r.high)));
    cols.push(Column::new("mean".into(), sp(|s| s.mean)));
    cols.push(Column::new("ci_low".into(), sp(|s| s.ci_low)));
    cols.push(Column::new("ci_high".into(), sp(|s| s.ci_high)));
    cols.push(Column::new("median".into(), sp(|s| s.median)));
    cols.push(Column::new("q1".into(), sp(|s| s.q1)));
    cols.push(Column::new("q3".into(), sp(|s| s.q3)));
    write_parquet(&staging.path("summary.parquet"), cols)?;

    // trials.parquet
    let point_of: Vec<usize> = trials.iter().map(|t| t.point).collect();
    let mut cols = point_columns(&point_of, exps);
    cols.extend(swept.columns(&point_of));
    cols.push(Column::new(
        "method".into(),
        trials
            .iter()
            .map(|t| name_of(t.point, t.method))
            .collect::<Vec<_>>(),
    ));
    cols.push(Column::new(
        "trial".into(),
        trials.iter().map(|t| t.trial as u32).collect::<Vec<_>>(),
    ));
    cols.push(Column::new(
        "diverged".into(),
        trials
            .iter()
            .map(|t| t.diverged_at.is_some())
            .collect::<Vec<_>>(),
    ));
    cols.push(Column::new(
        "diverged_at".into(),
        trials
            .iter()
            .map(|t| t.diverged_at.map(|d| d as u32))
            .collect::<Vec<_>>(),
    ));
    for (q, name) in METRIC_NAMES.iter().enumerate() {
        cols.push(Column::new(
            (*name).into(),
            trials
                .iter()
                .map(|t| t.metrics.and_then(|m| finite(m[q])))
                .collect::<Vec<_>>(),
        ));
    }
    let det = |f: fn(&DetectionCounts) -> f64| {
        trials
            .iter()
            .map(|t| t.detection.as_ref().map(f).and_then(finite))
            .collect::<Vec<Option<f64>>>()
    };
    cols.push(Column::new(
        "detection_pairs".into(),
        trials
            .iter()
            .map(|t| t.detection.map(|d| d.pairs as u32))
            .collect::<Vec<_>>(),
    ));
    cols.push(Column::new(
        "detected".into(),
        det(DetectionCounts::detected_fraction),
    ));
    cols.push(Column::new(
        "delay".into(),
        det(DetectionCounts::delay_mean),
    ));
    cols.push(Column::new(
        "false_alarms".into(),
        det(DetectionCounts::false_alarm_rate),
    ));
    write_parquet(&staging.path("trials.parquet"), cols)?;

    let md = render_markdown(src, exps, rows);
    fs::write(staging.path("summary.md"), &md).context("writing summary.md")?;
    let findings = render_findings(src, exps, rows);
    fs::write(staging.path("findings.md"), &findings).context("writing findings.md")?;
    plot_metrics(&staging, src, exps, rows)?;
    prov.timings
        .push(("write", started.elapsed().as_secs_f64()));
    prov.write(staging.dir())?;
    staging.commit()
}

/// What a finished sweep or merge prints: the files and the best method per point, or
/// [`summary_json`] with `--json`.
fn print_summary(
    src: &Source,
    exps: &[Experiment],
    rows: &[Vec<MetricRow>],
    out: &Path,
    written: &[PathBuf],
    json: bool,
) -> Result<()> {
    if json {
        let v = summary_json(src, exps, rows, out, written);
        crate::say!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    crate::say!("wrote {} files to {}", written.len(), out.display());
    for line in winners(src, exps, rows, 1) {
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
                        "metric": sosh_sim::sweep::SWEEP_METRICS[r.metric],
                        "value": num(r.value),
                        "low": num(r.low),
                        "high": num(r.high),
                        "trials": r.trials,
                        "diverged": r.diverged,
                        "n": r.n,
                    })
                })
                .collect();
            serde_json::json!({ "point": p, "values": point_text(src, p), "metrics": metrics })
        })
        .collect();
    serde_json::json!({
        "out": out.display().to_string(),
        "files": written.iter().map(|f| f.display().to_string()).collect::<Vec<_>>(),
        "points": points,
    })
}

fn point_columns(point_of: &[usize], exps: &[Experiment]) -> Vec<Column> {
    vec![
        Column::new(
            "point".into(),
            point_of.iter().map(|&p| p as u32).collect::<Vec<_>>(),
        ),
        Column::new(
            "graph".into(),
            point_of
                .iter()
                .map(|&p| exps[p].config.graph.label())
                .collect::<Vec<_>>(),
        ),
        Column::new(
            "n_agents".into(),
            point_of
                .iter()
                .map(|&p| exps[p].graph.n_nodes() as u32)
                .collect::<Vec<_>>(),
        ),
    ]
}

fn fmt_v(v: f64) -> String {
    if v.is_nan() {
        "–".into()
    } else if v.is_infinite() {
        "never".into()
    } else {
        sweep_plot::fmt_tick(v)
    }
}

fn point_text(src: &Source, p: usize) -> String {
    let point = &src.plan.points[p];
    src.plan
        .axes
        .iter()
        .enumerate()
        .map(|(a, axis)| value_text(axis, point.picks[a]))
        .collect::<Vec<_>>()
        .join(" | ")
}

/// The best method of a point for one metric: the non-oracle with the lowest finite value, and
/// the non-oracles whose interval overlaps its interval (in order of value). This is the rule
/// of summary.md's `best` column and of findings.md.
struct Best {
    /// Method index of the lowest value.
    best: usize,
    /// Method indices that tie with it.
    ties: Vec<usize>,
}

impl Best {
    /// `best` and its ties, in method order.
    fn set(&self) -> Vec<usize> {
        let mut s: Vec<usize> = std::iter::once(self.best)
            .chain(self.ties.iter().copied())
            .collect();
        s.sort_unstable();
        s
    }
}

/// [`Best`] of `metric` at point `p`; `None` when no non-oracle has a finite value.
fn best_of(exps: &[Experiment], rows: &[MetricRow], p: usize, metric: usize) -> Option<Best> {
    let mut c: Vec<&MetricRow> = rows
        .iter()
        .filter(|r| r.metric == metric && r.value.is_finite())
        .filter(|r| !exps[p].methods[r.method].is_oracle())
        .collect();
    if c.is_empty() {
        return None;
    }
    c.sort_by(|a, b| a.value.total_cmp(&b.value));
    let best = c[0];
    let ties = c[1..]
        .iter()
        .filter(|r| best.high >= r.low || best.high.is_nan() || r.low.is_nan())
        .map(|r| r.method)
        .collect();
    Some(Best {
        best: best.method,
        ties,
    })
}

/// Per point, the method with the lowest value of `metric` among non-oracles, and whether
/// its interval clears every other's ("tie" otherwise): [`best_of`] as text.
fn winner(exps: &[Experiment], rows: &[MetricRow], p: usize, metric: usize) -> String {
    let Some(b) = best_of(exps, rows, p, metric) else {
        return "none (all diverged)".into();
    };
    let name = |m: usize| exps[p].methods[m].name();
    if b.ties.is_empty() {
        name(b.best)
    } else {
        let ties: Vec<String> = b.ties.iter().map(|&m| name(m)).collect();
        format!("{} (tie: {})", name(b.best), ties.join(", "))
    }
}

fn winners(
    src: &Source,
    exps: &[Experiment],
    rows: &[Vec<MetricRow>],
    metric: usize,
) -> Vec<String> {
    rows.iter()
        .enumerate()
        .take(60)
        .map(|(p, r)| {
            format!(
                "{:<40} best {}: {}",
                point_text(src, p),
                SWEEP_METRICS[metric],
                winner(exps, r, p, metric)
            )
        })
        .collect()
}

/// Largest number of points listed in summary.md tables.
const MD_POINTS: usize = 200;

fn render_markdown(src: &Source, exps: &[Experiment], rows: &[Vec<MetricRow>]) -> String {
    let plan = &src.plan;
    let mut s = format!("# Sweep `{}`\n\n", src.name);
    let e0 = &exps[0];
    s.push_str(&format!(
        "{} points; base seed {}, trial t of every point draws from stream t (common random numbers). Axes, outermost first: {}.\n\n",
        plan.points.len(),
        e0.config.seed,
        plan.axes
            .iter()
            .map(|a| format!("`{}` ({} values)", a.paths.join(" + "), a.values.len()))
            .collect::<Vec<_>>()
            .join(", ")
    ));
    s.push_str("Values: V100, Vinf, AUC and T1 are the metrics of the trial-mean curve with a bootstrap 95% interval; `diverged` is the fraction of diverged trials; `detected`, `delay` (steps) and `false_alarms` (per agent-step) are trial means with a Student-t 95% interval. Oracles are marked †.\n\n");
    let methods: Vec<String> = e0.methods.iter().map(|m| m.name()).collect();
    let same_methods = exps.iter().all(|e| {
        e.methods
            .iter()
            .map(|m| m.name())
            .eq(methods.iter().cloned())
    });
    let header_axes: Vec<String> = plan.axes.iter().map(|a| a.paths.join(" + ")).collect();
    for (q, metric) in SWEEP_METRICS.iter().enumerate() {
        if !rows.iter().flatten().any(|r| r.metric == q) {
            continue;
        }
        s.push_str(&format!("## {metric}\n\n"));
        if same_methods {
            let cols: Vec<String> = e0
                .methods
                .iter()
                .map(|m| format!("{}{}", m.name(), if m.is_oracle() { "†" } else { "" }))
                .collect();
            s.push_str(&format!(
                "| {} | {} |",
                header_axes.join(" | "),
                cols.join(" | ")
            ));
            if q < 5 {
                s.push_str(" best |");
            }
            s.push('\n');
            s.push_str(&format!(
                "|{}\n",
                "---|".repeat(header_axes.len() + cols.len() + usize::from(q < 5))
            ));
            for (p, r) in rows.iter().enumerate().take(MD_POINTS) {
                let cells: Vec<String> = (0..methods.len())
                    .map(|m| {
                        r.iter()
                            .find(|x| x.method == m && x.metric == q)
                            .map(|x| {
                                if x.low.is_finite() && x.high.is_finite() {
                                    format!(
                                        "{} [{}, {}]",
                                        fmt_v(x.value),
                                        fmt_v(x.low),
                                        fmt_v(x.high)
                                    )
                                } else {
                                    fmt_v(x.value)
                                }
                            })
                            .unwrap_or_else(|| "".into())
                    })
                    .collect();
                s.push_str(&format!(
                    "| {} | {} |",
                    point_text(src, p),
                    cells.join(" | ")
                ));
                if q < 5 {
                    s.push_str(&format!(" {} |", winner(exps, r, p, q)));
                }
                s.push('\n');
            }
        } else {
            s.push_str("| point | method | value | interval |\n|---|---|---|---|\n");
            for (p, r) in rows.iter().enumerate().take(MD_POINTS) {
                for x in r.iter().filter(|x| x.metric == q) {
                    s.push_str(&format!(
                        "| {} | {} | {} | [{}, {}] |\n",
                        point_text(src, p),
                        exps[p].methods[x.method].name(),
                        fmt_v(x.value),
                        fmt_v(x.low),
                        fmt_v(x.high)
                    ));
                }
            }
        }
        if rows.len() > MD_POINTS {
            s.push_str(&format!(
                "\n({} more points in summary.parquet)\n",
                rows.len() - MD_POINTS
            ));
        }
        s.push('\n');
    }
    s
}

// ---------------------------------------------------------------------------------------------
// Findings

/// The document whose generated blocks quote the findings of sweeps written into their
/// default output folder (relative to the working directory: `cargo xtask` runs from the
/// checkout). Block `<out>/findings.md#<metric>` holds the `## <metric>` section of
/// `<out>/findings.md`.
const SWEEPS_DOC: &str = "docs/sweeps.md";

/// Largest number of value combinations of the axes after the first listed in findings.md.
const FINDINGS_GROUPS: usize = 100;

/// The points of one value combination of the axes after the first, ordered along the first.
struct Group {
    /// Value texts of the axes after the first.
    label: Vec<String>,
    /// Point per position along the first axis.
    points: Vec<usize>,
}

fn groups(plan: &Plan) -> Vec<Group> {
    let mut groups: Vec<(Vec<usize>, Group)> = Vec::new();
    for p in &plan.points {
        let rest: Vec<usize> = p.picks[1..].to_vec();
        let i = match groups.iter().position(|(r, _)| *r == rest) {
            Some(i) => i,
            None => {
                let label = rest
                    .iter()
                    .enumerate()
                    .map(|(k, &j)| value_text(&plan.axes[k + 1], j))
                    .collect();
                groups.push((
                    rest,
                    Group {
                        label,
                        points: Vec::new(),
                    },
                ));
                groups.len() - 1
            }
        };
        groups[i].1.points.push(p.index);
    }
    for (_, g) in &mut groups {
        g.points.sort_by_key(|&p| plan.points[p].picks[0]);
    }
    groups.into_iter().map(|(_, g)| g).collect()
}

/// A value to three significant digits: fixed for 1e-3 <= |v| < 1e4, else scientific
/// (`7.03e-5`), trailing zeros dropped; NaN is `–` and +∞ (T1 not reached) `never`.
fn sig3(v: f64) -> String {
    fn trim(s: &str) -> String {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s.to_string()
        }
    }
    if v.is_nan() {
        return "–".into();
    }
    if v.is_infinite() {
        return if v > 0.0 { "never" } else { "-inf" }.into();
    }
    if v == 0.0 {
        return "0".into();
    }
    // The exponent after rounding to three digits (9.996 is 1.00e1).
    let sci = format!("{v:.2e}");
    let (mantissa, exp) = sci.split_once('e').unwrap_or((&sci, "0"));
    let e: i32 = exp.parse().unwrap_or(0);
    if (-3..4).contains(&e) {
        let decimals = (2 - e).max(0) as usize;
        trim(&format!("{v:.decimals$}"))
    } else {
        format!("{}e{e}", trim(mantissa))
    }
}

/// The positions where `on` holds, as ranges of first-axis values (`1.5–3.0, 5.0`), or
/// `every value`.
fn spans(xs: &[String], on: &[bool]) -> String {
    if !on.is_empty() && on.iter().all(|&b| b) {
        return "every value".into();
    }
    let mut parts = Vec::new();
    let mut i = 0;
    while i < on.len() {
        if !on[i] {
            i += 1;
            continue;
        }
        let mut j = i;
        while j + 1 < on.len() && on[j + 1] {
            j += 1;
        }
        parts.push(if i == j {
            xs[i].clone()
        } else {
            format!("{}–{}", xs[i], xs[j])
        });
        i = j + 1;
    }
    parts.join(", ")
}

/// The first position from which `pred` holds at every later one.
fn from_on(pred: &[bool]) -> Option<usize> {
    let trailing = pred.iter().rev().take_while(|&&b| b).count();
    (trailing > 0).then(|| pred.len() - trailing)
}

/// `from X on`, or `at every value` when it holds from the first.
fn from_text(xs: &[String], i: usize) -> String {
    if i == 0 {
        "at every value".into()
    } else {
        format!("from {} on", xs[i])
    }
}

/// Whether values along the first axis are constant, non-decreasing, non-increasing or
/// neither (positions without a value skipped).
fn trend(values: &[f64]) -> &'static str {
    let v: Vec<f64> = values.iter().copied().filter(|v| !v.is_nan()).collect();
    let up = v.windows(2).all(|w| w[0] <= w[1]);
    let down = v.windows(2).all(|w| w[0] >= w[1]);
    match (up, down) {
        (true, true) => "constant",
        (true, false) => "non-decreasing",
        (false, true) => "non-increasing",
        (false, false) => "not monotone",
    }
}

/// Where a method's values cross the boundaries that matter for `metric`, and where it has
/// none: for `diverged`, the first diverged trials and all trials diverged; for `detected`,
/// the first miss and detection failing; for `false_alarms`, none left.
fn thresholds(metric: usize, xs: &[String], cells: &[Option<&MetricRow>]) -> String {
    let v: Vec<f64> = cells
        .iter()
        .map(|c| c.map_or(f64::NAN, |r| r.value))
        .collect();
    let mut notes = Vec::new();
    let name = SWEEP_METRICS[metric];
    match name {
        "diverged" => {
            let all = from_on(&v.iter().map(|&x| x == 1.0).collect::<Vec<_>>());
            match v.iter().position(|&x| x > 0.0) {
                Some(i) if Some(i) != all => notes.push(format!(
                    "first diverged trials at {} ({})",
                    xs[i],
                    sig3(v[i])
                )),
                _ => {}
            }
            if let Some(i) = all {
                notes.push(format!("all trials diverge {}", from_text(xs, i)));
            }
        }
        "detected" => {
            let zero = from_on(&v.iter().map(|&x| x == 0.0).collect::<Vec<_>>());
            match v.iter().position(|&x| x < 1.0) {
                Some(i) if Some(i) != zero => {
                    notes.push(format!("below 1 first at {} ({})", xs[i], sig3(v[i])))
                }
                _ => {}
            }
            if let Some(i) = zero {
                notes.push(format!("nothing detected {}", from_text(xs, i)));
            }
        }
        "false_alarms" => {
            if let Some(i) = from_on(&v.iter().map(|&x| x == 0.0).collect::<Vec<_>>()) {
                notes.push(format!("0 {}", from_text(xs, i)));
            }
        }
        _ => {}
    }
    let curve = metric < 4;
    let diverged: Vec<bool> = cells
        .iter()
        .map(|c| curve && c.is_some_and(|r| r.n == 0))
        .collect();
    if diverged.contains(&true) {
        notes.push(format!("all trials diverged at {}", spans(xs, &diverged)));
    }
    let missing: Vec<bool> = cells
        .iter()
        .zip(&diverged)
        .map(|(c, &d)| !d && c.is_none_or(|r| r.value.is_nan()))
        .collect();
    if missing.contains(&true) {
        notes.push(format!("no value at {}", spans(xs, &missing)));
    }
    notes.join("; ")
}

/// The `## <metric>` section of findings.md (without its heading), or `None` when the sweep
/// has no rows of it.
fn findings_section(
    src: &Source,
    exps: &[Experiment],
    rows: &[Vec<MetricRow>],
    groups: &[Group],
    method_names: &[Vec<String>],
    metric: usize,
) -> Option<String> {
    if !rows.iter().flatten().any(|r| r.metric == metric) {
        return None;
    }
    let plan = &src.plan;
    let a0 = &plan.axes[0];
    let x_name = a0.paths.join(" + ");
    let name = SWEEP_METRICS[metric];
    let label = metric_label(metric);
    let mut s = label[..1].to_uppercase() + &label[1..];
    s.push_str(if name == "detected" {
        ", higher is better.\n\n"
    } else {
        ", lower is better.\n\n"
    });
    if name == "diverged"
        && rows
            .iter()
            .flatten()
            .all(|r| r.metric != metric || r.value == 0.0)
    {
        s.push_str("No trial diverged at any point.");
        return Some(s);
    }
    let other_axes: Vec<String> = plan.axes[1..].iter().map(|a| a.paths.join(" + ")).collect();
    let mut header = other_axes.clone();
    let xs_of = |g: &Group| -> Vec<String> {
        g.points
            .iter()
            .map(|&p| value_text(a0, plan.points[p].picks[0]))
            .collect()
    };
    let (first, last) = groups.first().map_or((String::new(), String::new()), |g| {
        let xs = xs_of(g);
        (xs[0].clone(), xs[xs.len() - 1].clone())
    });
    header.extend([
        "method".to_string(),
        format!("at {first}"),
        format!("at {last}"),
        "min (at)".into(),
        "max (at)".into(),
        "trend".into(),
        "thresholds".into(),
    ]);
    s.push_str(&format!(
        "Along `{x_name}`, per method{}:\n\n",
        if other_axes.is_empty() {
            String::new()
        } else {
            format!(" and value of `{}`", other_axes.join("`, `"))
        }
    ));
    s.push_str(&format!(
        "| {} |\n|{}\n",
        header.join(" | "),
        "---|".repeat(header.len())
    ));
    let mut omitted = false;
    let mut best_lines = Vec::new();
    for g in groups.iter().take(FINDINGS_GROUPS) {
        let xs = xs_of(g);
        // Methods by name in order of first appearance within the group.
        let mut names: Vec<(&str, bool)> = Vec::new();
        for &p in &g.points {
            for (m, name) in exps[p].methods.iter().zip(&method_names[p]) {
                if !names.iter().any(|(n, _)| n == name) {
                    names.push((name, m.is_oracle()));
                }
            }
        }
        for (method, oracle) in &names {
            let cells: Vec<Option<&MetricRow>> = g
                .points
                .iter()
                .map(|&p| {
                    let m = method_names[p].iter().position(|n| n == method)?;
                    rows[p].iter().find(|r| r.metric == metric && r.method == m)
                })
                .collect();
            if cells.iter().all(Option::is_none) {
                continue;
            }
            let v: Vec<f64> = cells
                .iter()
                .map(|c| c.map_or(f64::NAN, |r| r.value))
                .collect();
            if name == "diverged" && v.iter().all(|&x| x == 0.0) {
                omitted = true;
                continue;
            }
            let present: Vec<(usize, f64)> = v
                .iter()
                .copied()
                .enumerate()
                .filter(|(_, x)| !x.is_nan())
                .collect();
            let tr = trend(&v);
            let extreme = |pick: fn(f64, f64) -> bool| -> String {
                let Some(&(mut i, mut best)) = present.first() else {
                    return "–".into();
                };
                for &(j, x) in &present[1..] {
                    if pick(x, best) {
                        (i, best) = (j, x);
                    }
                }
                if tr == "constant" {
                    sig3(best)
                } else {
                    format!("{} ({})", sig3(best), xs[i])
                }
            };
            let mut line: Vec<String> = g.label.clone();
            line.extend([
                format!("{method}{}", if *oracle { "†" } else { "" }),
                sig3(v[0]),
                sig3(v[v.len() - 1]),
                extreme(|x, b| x < b),
                extreme(|x, b| x > b),
                if present.is_empty() { "–" } else { tr }.into(),
                thresholds(metric, &xs, &cells),
            ]);
            s.push_str(&format!("| {} |\n", line.join(" | ")));
        }
        if metric < 4 {
            let sets: Vec<Option<Vec<String>>> = g
                .points
                .iter()
                .map(|&p| {
                    best_of(exps, &rows[p], p, metric).map(|b| {
                        b.set()
                            .into_iter()
                            .map(|m| exps[p].methods[m].name())
                            .collect()
                    })
                })
                .collect();
            let mut runs: Vec<String> = Vec::new();
            let mut i = 0;
            while i < sets.len() {
                let mut j = i;
                while j + 1 < sets.len() && sets[j + 1] == sets[i] {
                    j += 1;
                }
                let at: Vec<bool> = (0..sets.len()).map(|k| (i..=j).contains(&k)).collect();
                let who = match &sets[i] {
                    None => "no non-oracle value (all diverged)".to_string(),
                    Some(set) if set.len() == 1 => set[0].clone(),
                    Some(set) => format!("tie of {}", set.join(", ")),
                };
                runs.push(format!("{}: {who}", spans(&xs, &at)));
                i = j + 1;
            }
            let label = if g.label.is_empty() {
                String::new()
            } else {
                format!(
                    "{}: ",
                    other_axes
                        .iter()
                        .zip(&g.label)
                        .map(|(a, v)| format!("`{a}` = {v}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            };
            best_lines.push(format!("- {label}{}", runs.join("; ")));
        }
    }
    if omitted {
        s.push_str(&format!(
            "\nRows not listed: no diverged trial at any value of `{x_name}`.\n"
        ));
    }
    if groups.len() > FINDINGS_GROUPS {
        s.push_str(&format!(
            "\n({} more values of `{}` in summary.parquet.)\n",
            groups.len() - FINDINGS_GROUPS,
            other_axes.join("`, `")
        ));
    }
    if !best_lines.is_empty() {
        s.push_str(&format!(
            "\nBest along `{x_name}` (the non-oracle method with the lowest value; methods whose interval overlaps it tie):\n\n{}\n",
            best_lines.join("\n")
        ));
    }
    Some(s.trim_end().to_string())
}

/// Renders findings.md: per metric of the sweep, where each method starts and ends along the
/// first axis, its range, trend and thresholds, and the best method per point by
/// summary.md's rule ([`best_of`]), all from `rows`.
fn render_findings(src: &Source, exps: &[Experiment], rows: &[Vec<MetricRow>]) -> String {
    let plan = &src.plan;
    let groups = groups(plan);
    let method_names: Vec<Vec<String>> = exps
        .iter()
        .map(|e| e.methods.iter().map(|m| m.name()).collect())
        .collect();
    let a0 = &plan.axes[0];
    let mut s = format!("# Findings: sweep `{}`\n\n", src.name);
    s.push_str(&format!(
        "Generated from the summary rows that also make summary.parquet and summary.md (nothing here is typed by hand); values to three significant digits. {} points: `{}` ({} values, {}–{}){}. Per metric and method: the value at the first and the last value of `{}`, the smallest and largest value (at the first value where it occurs), whether the values are constant, non-decreasing, non-increasing or not monotone along it, and thresholds: for `diverged` the first diverged trials and from where all trials diverge, for `detected` the first miss and from where nothing is detected, for `false_alarms` from where none are left, and where a method has no value. Oracles are marked †.\n",
        plan.points.len(),
        a0.paths.join(" + "),
        a0.values.len(),
        value_text(a0, 0),
        value_text(a0, a0.values.len() - 1),
        plan.axes[1..]
            .iter()
            .map(|a| format!(" × `{}` ({} values)", a.paths.join(" + "), a.values.len()))
            .collect::<String>(),
        a0.paths.join(" + "),
    ));
    for (q, metric) in SWEEP_METRICS.iter().enumerate() {
        if let Some(body) = findings_section(src, exps, rows, &groups, &method_names, q) {
            s.push_str(&format!("\n## {metric}\n\n{body}\n"));
        }
    }
    s
}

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
    for metric in SWEEP_METRICS {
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

/// Largest number of panels in one figure.
const MAX_PANELS: usize = 12;

/// One figure per metric (and per value combination of the third and later axes): the metric
/// against the first axis, one line per method, one panel per value of the second axis.
fn plot_metrics(
    staging: &Staging,
    src: &Source,
    exps: &[Experiment],
    rows: &[Vec<MetricRow>],
) -> Result<()> {
    let plan = &src.plan;
    let a0 = &plan.axes[0];
    let numeric: Option<Vec<f64>> = a0
        .values
        .iter()
        .map(|v| match &v[0] {
            toml::Value::Integer(i) => Some(*i as f64),
            toml::Value::Float(x) => Some(*x),
            _ => None,
        })
        .collect();
    let numeric = numeric.filter(|_| a0.labels.is_none());
    let x_of = |j: usize| numeric.as_ref().map_or(j as f64, |v| v[j]);
    let x_axis = match &numeric {
        Some(v) => XAxis::Numeric {
            log: sweep_plot::spans_decades(v.iter().copied()),
        },
        None => XAxis::Categories((0..a0.values.len()).map(|j| value_text(a0, j)).collect()),
    };
    // Figures for every combination of the axes after the second.
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for p in &plan.points {
        let rest = p.picks.iter().skip(2).copied().collect::<Vec<_>>();
        if !groups.contains(&rest) {
            groups.push(rest);
        }
    }
    let facet_values = plan.axes.get(1).map_or(1, |a| a.values.len());
    // At most MAX_PANELS panels, evenly spaced over the second axis (all are in the tables).
    let facets: Vec<usize> = if facet_values <= MAX_PANELS {
        (0..facet_values).collect()
    } else {
        (0..MAX_PANELS)
            .map(|k| k * (facet_values - 1) / (MAX_PANELS - 1))
            .collect()
    };
    let method_names: Vec<String> = exps[0].methods.iter().map(|m| m.name()).collect();
    for (q, metric) in SWEEP_METRICS.iter().enumerate() {
        if !rows.iter().flatten().any(|r| r.metric == q) {
            continue;
        }
        for rest in &groups {
            let mut panels = Vec::new();
            for f in facets.iter().copied() {
                let pts: Vec<usize> = plan
                    .points
                    .iter()
                    .filter(|p| p.picks.iter().skip(2).eq(rest.iter()))
                    .filter(|p| p.picks.get(1).is_none_or(|&x| x == f))
                    .map(|p| p.index)
                    .collect();
                let lines: Vec<Line> = method_names
                    .iter()
                    .enumerate()
                    .map(|(m, name)| Line {
                        label: name.clone(),
                        points: pts
                            .iter()
                            .filter_map(|&p| {
                                let r = rows[p].iter().find(|r| r.method == m && r.metric == q)?;
                                Some((x_of(plan.points[p].picks[0]), r.value, r.low, r.high))
                            })
                            .collect(),
                    })
                    .filter(|l| !l.points.is_empty())
                    .collect();
                let title = plan.axes.get(1).map_or(String::new(), |a| {
                    format!("{} = {}", a.paths.join(" + "), value_text(a, f))
                });
                panels.push(Panel { title, lines });
            }
            if panels.iter().all(|p| p.lines.is_empty()) {
                continue;
            }
            let rest_text = rest_texts(plan, rest);
            let mut title = format!("{}: {metric}", src.name);
            if facets.len() < facet_values {
                title.push_str(&format!(" ({} of {} panels)", facets.len(), facet_values));
            }
            let mut stem = metric.to_string();
            if !rest_text.is_empty() {
                title.push_str(&format!(" ({})", rest_text.join(", ")));
                stem.push('_');
                stem.push_str(&rest_text.join("_"));
            }
            let fig = Facets {
                title,
                x_label: a0.paths.join(" + "),
                y_label: metric_label(q).into(),
                x: x_axis.clone(),
                panels,
            };
            sweep_plot::facets(&staging.path(&sosh_report::export::sanitize(&stem)), &fig)?;
        }
    }
    Ok(())
}

/// The values of the third and later axes of a figure, as in its title and file name.
fn rest_texts(plan: &Plan, rest: &[usize]) -> Vec<String> {
    rest.iter()
        .enumerate()
        .map(|(k, &j)| value_text(&plan.axes[k + 2], j))
        .collect()
}

/// Longest file name the figures may have (most filesystems allow 255 bytes).
const MAX_FILE_NAME: usize = 240;

/// Checks, before anything runs, that every figure file name (`<metric>_<values of the third
/// and later axes>.svg`) fits the filesystem and that no two figures share one.
fn check_figure_names(plan: &Plan) -> Result<(), sosh_sim::SweepError> {
    let longest_metric = SWEEP_METRICS.iter().map(|m| m.len()).max().unwrap_or(0);
    let mut seen: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    for p in &plan.points {
        let rest: Vec<usize> = p.picks.iter().skip(2).copied().collect();
        if rest.is_empty() {
            return Ok(());
        }
        let stem = sosh_report::export::sanitize(&rest_texts(plan, &rest).join("_"));
        let key = || {
            // The axis with the longest value text is the one to shorten.
            let k = (0..rest.len())
                .max_by_key(|&k| value_text(&plan.axes[k + 2], rest[k]).len())
                .unwrap_or(0);
            let what = if plan.axes[k + 2].labels.is_some() {
                "labels"
            } else {
                "values"
            };
            format!("axis[{}].{what}[{}]", k + 2, rest[k])
        };
        let len = longest_metric + 1 + stem.len() + ".svg".len();
        if len > MAX_FILE_NAME {
            return Err(sosh_sim::SweepError {
                key: key(),
                kind: SweepErrorKind::Invalid(format!(
                    "gives figure file names of {len} bytes (\"<metric>_{stem}.svg\"), at most {MAX_FILE_NAME}; shorten or label the values"
                )),
            });
        }
        match seen.get(&stem) {
            Some(other) if *other != rest => {
                return Err(sosh_sim::SweepError {
                    key: key(),
                    kind: SweepErrorKind::Invalid(format!(
                        "two figures would share the file name \"<metric>_{stem}.svg\"; give the values distinct labels"
                    )),
                });
            }
            _ => {
                seen.insert(stem, rest);
            }
        }
    }
    Ok(())
}

fn metric_label(q: usize) -> &'static str {
    match q {
        0 => "V100 of the trial-mean curve",
        1 => "Vinf of the trial-mean curve",
        2 => "AUC of the trial-mean curve",
        3 => "T1 (steps) of the trial-mean curve",
        4 => "fraction of trials diverged",
        5 => "fraction of attacker links detected",
        6 => "mean detection delay (steps)",
        _ => "false alarms per agent-step",
    }
}

// ---------------------------------------------------------------------------------------------
// Shards and merge

const MANIFEST_FORMAT: &str = "sosh-sweep-shard/1";

/// `shard.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Manifest {
    format: String,
    name: String,
    shard: usize,
    count: usize,
    sweep: String,
    base: String,
    /// `[point, first trial, end trial)` slices.
    units: Vec<[usize; 3]>,
}

fn write_shard(staging: &Staging, manifest: &Manifest, records: &[TrialRecord]) -> Result<()> {
    fs::write(
        staging.path("shard.json"),
        serde_json::to_string_pretty(manifest)?,
    )
    .context("writing shard.json")?;
    let u32s = |f: &dyn Fn(&TrialRecord) -> usize| {
        records.iter().map(|r| f(r) as u32).collect::<Vec<u32>>()
    };
    let det = |f: fn(&DetectionCounts) -> u64| {
        records
            .iter()
            .map(|r| r.detection.as_ref().map(f))
            .collect::<Vec<Option<u64>>>()
    };
    write_parquet(
        &staging.path("records.parquet"),
        vec![
            Column::new("point".into(), u32s(&|r| r.point)),
            Column::new("method".into(), u32s(&|r| r.method)),
            Column::new("trial".into(), u32s(&|r| r.trial)),
            Column::new(
                "diverged_at".into(),
                records
                    .iter()
                    .map(|r| r.diverged_at.map(|d| d as u64))
                    .collect::<Vec<_>>(),
            ),
            Column::new("pairs".into(), det(|d| d.pairs)),
            Column::new("detected".into(), det(|d| d.detected)),
            Column::new("delay_sum".into(), det(|d| d.delay_sum)),
            Column::new("agent_steps".into(), det(|d| d.agent_steps)),
            Column::new("false_alarm_steps".into(), det(|d| d.false_alarm_steps)),
        ],
    )?;
    let len: usize = records.iter().map(|r| r.curve.len()).sum();
    let (mut p, mut m, mut t, mut v) = (
        Vec::with_capacity(len),
        Vec::with_capacity(len),
        Vec::with_capacity(len),
        Vec::with_capacity(len),
    );
    for r in records {
        for x in &r.curve {
            p.push(r.point as u32);
            m.push(r.method as u32);
            t.push(r.trial as u32);
            v.push(*x);
        }
    }
    write_parquet(
        &staging.path("curves.parquet"),
        vec![
            Column::new("point".into(), p),
            Column::new("method".into(), m),
            Column::new("trial".into(), t),
            Column::new("V".into(), v),
        ],
    )
}

fn read_df(path: &Path) -> Result<DataFrame> {
    let file = fs::File::open(path).map_err(|e| sosh_sim::ConfigError::read(path, e))?;
    ParquetReader::new(file).finish().map_err(|e| {
        bad(
            path,
            "",
            format!(
                "not a readable parquet file: {}",
                e.to_string().replace('\n', " ")
            ),
        )
    })
}

/// An error about `field` of the shard file at `path`: `path: field: reason`, exit code 2
/// like any other bad input.
fn bad(path: &Path, field: impl std::fmt::Display, reason: impl Into<String>) -> anyhow::Error {
    let field = field.to_string();
    let key = if field.is_empty() {
        path.display().to_string()
    } else {
        format!("{}: {field}", path.display())
    };
    sosh_sim::ConfigError::new(key, reason).into()
}

/// Reads `shard.json` of the shard folder `dir` (bounded, see [`sosh_sim::read_input`]) and
/// checks the fields that do not need the sweep: the format, `count >= 1`, `shard < count`.
fn read_manifest(dir: &Path) -> Result<Manifest> {
    let p = dir.join("shard.json");
    let text = sosh_sim::read_input(&p)?;
    let mut de = serde_json::Deserializer::from_str(&text);
    let m: Manifest = serde_path_to_error::deserialize(&mut de)
        .map_err(|e| {
            let field = e.path().to_string();
            let field = if field == "." { String::new() } else { field };
            bad(
                &p,
                field,
                sosh_sim::config::tidy_message(&e.inner().to_string()),
            )
        })
        .and_then(|m| de.end().map_err(|e| bad(&p, "", e.to_string())).map(|()| m))?;
    if m.format != MANIFEST_FORMAT {
        return Err(bad(
            &p,
            "format",
            format!("expected {MANIFEST_FORMAT:?}, got {:?}", m.format),
        ));
    }
    if m.name.is_empty() || m.name.chars().any(char::is_control) {
        return Err(bad(
            &p,
            "name",
            format!("must be a non-empty line, got {:?}", m.name),
        ));
    }
    if m.count == 0 {
        return Err(bad(&p, "count", "must be >= 1, got 0"));
    }
    if m.shard >= m.count {
        return Err(bad(
            &p,
            "shard",
            format!("must be < count = {}, got {}", m.count, m.shard),
        ));
    }
    Ok(m)
}

/// `missing shards 1, 3-5 of 6` for the sorted distinct `given` indices (all `< count`),
/// from the gaps between them, so a huge `count` costs nothing.
fn missing_shards(given: &[usize], count: usize) -> String {
    let mut parts = Vec::new();
    let mut runs = 0usize;
    let mut next = 0usize;
    let ends = given.iter().copied().chain(std::iter::once(count));
    for g in ends {
        if g > next {
            runs += 1;
            if parts.len() < 6 {
                parts.push(if g - 1 == next {
                    next.to_string()
                } else {
                    format!("{next}-{}", g - 1)
                });
            }
        }
        next = g.saturating_add(1);
    }
    if runs > parts.len() {
        parts.push(format!("… ({runs} runs)"));
    }
    format!("missing shards {} of {count}", parts.join(", "))
}

/// The shards of one sweep, read and checked: the recomputed plan, its experiments, and the
/// records of every (point, method, trial), by point.
struct Shards {
    src: Source,
    exps: Vec<Experiment>,
    by_point: Vec<Vec<TrialRecord>>,
}

/// Reads every shard folder and checks each field against the others and against the plan
/// and split recomputed from the shards' own texts, before anything is allocated by a
/// number read from a file: errors name the file and the field (exit code 2).
fn read_shards(dirs: &[PathBuf], quiet: bool) -> Result<Shards> {
    let manifests: Vec<Manifest> = dirs
        .iter()
        .map(|d| read_manifest(d))
        .collect::<Result<_>>()?;
    let (Some(first), Some(first_dir)) = (manifests.first(), dirs.first()) else {
        return Err(UsageError("merge: no shard folders given".into()).into());
    };
    let first_path = first_dir.join("shard.json");
    for (m, d) in manifests.iter().zip(dirs) {
        let differs = [
            ("sweep", m.sweep != first.sweep),
            ("base", m.base != first.base),
            ("count", m.count != first.count),
        ];
        if let Some((field, _)) = differs.iter().find(|(_, d)| *d) {
            let value = |m: &Manifest| match *field {
                "count" => m.count.to_string(),
                _ => "its text".to_string(),
            };
            return Err(bad(
                &d.join("shard.json"),
                field,
                format!(
                    "differs from {} ({} against {}): a shard of another sweep or split",
                    first_path.display(),
                    value(m),
                    value(first)
                ),
            ));
        }
    }
    let mut given: Vec<(usize, &PathBuf)> = manifests.iter().map(|m| m.shard).zip(dirs).collect();
    given.sort_by_key(|g| g.0);
    if let Some(w) = given.windows(2).find(|w| w[0].0 == w[1].0) {
        return Err(UsageError(format!(
            "shard {}/{} given twice: {} and {}",
            w[0].0,
            first.count,
            w[0].1.display(),
            w[1].1.display()
        ))
        .into());
    }
    // Distinct indices below `count`: all are there exactly when there are `count` of them.
    if first.count != given.len() {
        let indices: Vec<usize> = given.iter().map(|g| g.0).collect();
        return Err(bad(
            &first_path,
            "count",
            format!(
                "{} shards, {} given: {}",
                first.count,
                given.len(),
                missing_shards(&indices, first.count)
            ),
        ));
    }
    let src = Source::from_texts(&first.name, &first.sweep, &first.base)
        .with_context(|| first_path.display().to_string())?;
    let exps = validate(&src.plan, quiet).with_context(|| first_path.display().to_string())?;
    let w = work(&exps);
    let trials = src.plan.trials();
    let mut by_point: Vec<Vec<TrialRecord>> = vec![Vec::new(); exps.len()];
    for (m, d) in manifests.iter().zip(dirs) {
        let expected: Vec<[usize; 3]> = split_work(
            &w,
            &trials,
            Shard {
                index: m.shard,
                count: m.count,
            },
        )
        .iter()
        .map(|(p, r)| [*p, r.start, r.end])
        .collect();
        if let Some(i) =
            (0..expected.len().max(m.units.len())).find(|&i| expected.get(i) != m.units.get(i))
        {
            let show = |u: Option<&[usize; 3]>| {
                u.map_or("nothing".to_string(), |[p, a, b]| {
                    format!("[{p}, {a}, {b}]")
                })
            };
            return Err(bad(
                &d.join("shard.json"),
                format!("units[{i}]"),
                format!(
                    "expected {} (the split of this sweep into {} shards), got {}",
                    show(expected.get(i)),
                    m.count,
                    show(m.units.get(i))
                ),
            ));
        }
        for r in read_shard_records(d, &exps, &expected)? {
            let p = r.point;
            by_point[p].push(r);
        }
    }
    Ok(Shards {
        src,
        exps,
        by_point,
    })
}

/// A column of `df` (read from `path`) as `u32` without nulls.
fn u32_column(df: &DataFrame, path: &Path, name: &str) -> Result<Vec<u32>> {
    let c = df
        .column(name)
        .map_err(|_| bad(path, name, "missing column"))?;
    let ca = c.u32().map_err(|_| {
        bad(
            path,
            name,
            format!("expected u32 values, got {}", c.dtype()),
        )
    })?;
    ca.iter()
        .enumerate()
        .map(|(i, v)| v.ok_or_else(|| bad(path, format!("{name}[{i}]"), "null")))
        .collect()
}

/// A column of `df` (read from `path`) as optional `u64`.
fn u64_column(df: &DataFrame, path: &Path, name: &str) -> Result<Vec<Option<u64>>> {
    let c = df
        .column(name)
        .map_err(|_| bad(path, name, "missing column"))?;
    let ca = c.u64().map_err(|_| {
        bad(
            path,
            name,
            format!("expected u64 values, got {}", c.dtype()),
        )
    })?;
    Ok(ca.iter().collect())
}

/// The records of the shard folder `dir`, whose slice is `units` (checked to be the split of
/// the sweep): one row of `records.parquet` per (point, method, trial) of the slice in
/// point, method, trial order, counts consistent with each other and the horizon, and in
/// `curves.parquet` `steps + 1` finite values of `V` per trial that did not diverge (a
/// diverged trial has none), record by record.
fn read_shard_records(
    dir: &Path,
    exps: &[Experiment],
    units: &[[usize; 3]],
) -> Result<Vec<TrialRecord>> {
    let keys = || {
        units.iter().flat_map(|&[p, a, b]| {
            (0..exps[p].methods.len()).flat_map(move |m| (a..b).map(move |t| (p, m, t)))
        })
    };
    let expected: u128 = units
        .iter()
        .map(|&[p, a, b]| exps[p].methods.len() as u128 * (b - a) as u128)
        .sum();
    let rp = dir.join("records.parquet");
    let df = read_df(&rp)?;
    if df.height() as u128 != expected {
        return Err(bad(
            &rp,
            "rows",
            format!(
                "expected {expected} (one per method and trial of the shard's units), got {}",
                df.height()
            ),
        ));
    }
    let (point, method, trial) = (
        u32_column(&df, &rp, "point")?,
        u32_column(&df, &rp, "method")?,
        u32_column(&df, &rp, "trial")?,
    );
    let diverged = u64_column(&df, &rp, "diverged_at")?;
    const COUNTS: [&str; 5] = [
        "pairs",
        "detected",
        "delay_sum",
        "agent_steps",
        "false_alarm_steps",
    ];
    let d: Vec<Vec<Option<u64>>> = COUNTS
        .iter()
        .map(|n| u64_column(&df, &rp, n))
        .collect::<Result<_>>()?;
    let mut records = Vec::with_capacity(df.height());
    for (i, (p, m, t)) in keys().enumerate() {
        for (name, want, got) in [
            ("point", p, point[i]),
            ("method", m, method[i]),
            ("trial", t, trial[i]),
        ] {
            if want as u64 != u64::from(got) {
                return Err(bad(
                    &rp,
                    format!("{name}[{i}]"),
                    format!(
                        "expected {want}, got {got} (rows list the shard's units by point, method, trial)"
                    ),
                ));
            }
        }
        let steps = exps[p].config.steps;
        let diverged_at = match diverged[i] {
            Some(s) if s > steps as u64 => {
                return Err(bad(
                    &rp,
                    format!("diverged_at[{i}]"),
                    format!("must be <= steps = {steps}, got {s}"),
                ));
            }
            s => s.map(|s| s as usize),
        };
        let c: Vec<Option<u64>> = d.iter().map(|col| col[i]).collect();
        let detection = match c[..] {
            [
                Some(pairs),
                Some(detected),
                Some(delay_sum),
                Some(agent_steps),
                Some(false_alarm_steps),
            ] => {
                let check = |ok: bool, name: &str, reason: String| {
                    if ok {
                        Ok(())
                    } else {
                        Err(bad(&rp, format!("{name}[{i}]"), reason))
                    }
                };
                check(
                    detected <= pairs,
                    "detected",
                    format!("must be <= pairs = {pairs}, got {detected}"),
                )?;
                let most = u128::from(detected) * steps as u128;
                check(
                    u128::from(delay_sum) <= most,
                    "delay_sum",
                    format!(
                        "must be <= detected × steps = {most} (a delay is at most the horizon), got {delay_sum}"
                    ),
                )?;
                check(
                    false_alarm_steps <= agent_steps,
                    "false_alarm_steps",
                    format!("must be <= agent_steps = {agent_steps}, got {false_alarm_steps}"),
                )?;
                Some(DetectionCounts {
                    pairs,
                    detected,
                    delay_sum,
                    agent_steps,
                    false_alarm_steps,
                })
            }
            [None, None, None, None, None] => None,
            _ => {
                let k = c.iter().position(Option::is_none).unwrap_or(0);
                return Err(bad(
                    &rp,
                    format!("{}[{i}]", COUNTS[k]),
                    "null while other detection counts of the row are set",
                ));
            }
        };
        records.push(TrialRecord {
            point: p,
            method: m,
            trial: t,
            diverged_at,
            detection,
            curve: Vec::new(),
        });
    }
    // Curves are stored record by record in record order, `steps + 1` values each.
    let cp = dir.join("curves.parquet");
    let cf = read_df(&cp)?;
    let expected: u128 = records
        .iter()
        .filter(|r| r.diverged_at.is_none())
        .map(|r| exps[r.point].config.steps as u128 + 1)
        .sum();
    if cf.height() as u128 != expected {
        return Err(bad(
            &cp,
            "rows",
            format!(
                "expected {expected} (steps + 1 values of V per trial that did not diverge), got {}",
                cf.height()
            ),
        ));
    }
    let (cpt, cm, ct) = (
        u32_column(&cf, &cp, "point")?,
        u32_column(&cf, &cp, "method")?,
        u32_column(&cf, &cp, "trial")?,
    );
    let v = cf
        .column("V")
        .map_err(|_| bad(&cp, "V", "missing column"))?;
    let cv = v
        .f64()
        .map_err(|_| bad(&cp, "V", format!("expected f64 values, got {}", v.dtype())))?;
    let mut k = 0usize;
    for r in records.iter_mut().filter(|r| r.diverged_at.is_none()) {
        let len = exps[r.point].config.steps + 1;
        r.curve.reserve_exact(len);
        for _ in 0..len {
            for (name, want, got) in [
                ("point", r.point, cpt[k]),
                ("method", r.method, cm[k]),
                ("trial", r.trial, ct[k]),
            ] {
                if want as u64 != u64::from(got) {
                    return Err(bad(
                        &cp,
                        format!("{name}[{k}]"),
                        format!(
                            "expected {want}, got {got} (curves follow records.parquet, steps + 1 rows per trial that did not diverge)"
                        ),
                    ));
                }
            }
            match cv.get(k) {
                Some(x) if x.is_finite() && x >= 0.0 => r.curve.push(x),
                x => {
                    return Err(bad(
                        &cp,
                        format!("V[{k}]"),
                        format!(
                            "must be finite and >= 0 (a trial that did not diverge), got {}",
                            x.map_or("null".to_string(), |x| x.to_string())
                        ),
                    ));
                }
            }
            k += 1;
        }
    }
    Ok(records)
}

/// Arguments of `cargo xtask merge`.
#[derive(Debug, clap::Args)]
pub struct MergeArgs {
    /// Output folder of the merged sweep.
    #[arg(long)]
    out: PathBuf,
    /// Do not report progress.
    #[arg(long)]
    quiet: bool,
    /// Replace an output folder that does not look like results.
    #[arg(long)]
    force: bool,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    json: bool,
    /// Shard folders written by `cargo xtask sweep FILE --shard I/N`.
    #[arg(required = true)]
    shards: Vec<PathBuf>,
}

/// Runs `cargo xtask merge`.
pub fn merge(args: MergeArgs) -> Result<()> {
    let started = std::time::Instant::now();
    // Every shard is read and checked before the output folder is touched.
    let Shards {
        src,
        exps,
        by_point,
    } = read_shards(&args.shards, args.quiet)?;
    let shards: Vec<&Path> = args.shards.iter().map(PathBuf::as_path).collect();
    let staging = Staging::create_for(&args.out, args.force, &shards)?;
    let t_validate = started.elapsed().as_secs_f64();
    let per_point: Vec<Result<(Vec<MetricRow>, Vec<TrialRow>)>> = by_point
        .par_iter()
        .enumerate()
        .map(|(p, recs)| summarize_records(&exps[p], recs))
        .collect();
    let (rows, trials) = unzip(per_point)?;
    let mut prov = src.provenance(&exps, &args.shards[0].join("shard.json"))?;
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
    let written = write_outputs(staging, &src, &exps, &rows, &trials, prov)?;
    let default_out = SweepFile::parse(&src.sweep_text)?
        .output
        .unwrap_or_else(|| format!("results/{}", src.name));
    if args.out == Path::new(&default_out) {
        refresh_docs(&args.out)?;
    }
    print_summary(&src, &exps, &rows, &args.out, &written, args.json)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn three_significant_digits() {
        for (v, text) in [
            (1.44, "1.44"),
            (0.125, "0.125"),
            (511.614, "512"),
            (1600.0, "1600"),
            (0.004021, "0.00402"),
            (1.0 / 30.0, "0.0333"),
            (1.0, "1"),
            (0.9, "0.9"),
            (7.0349e-5, "7.03e-5"),
            (1.5632e7, "1.56e7"),
            (9.996, "10"),
            (9999.6, "1e4"),
            (0.0, "0"),
            (f64::NAN, "–"),
            (f64::INFINITY, "never"),
        ] {
            assert_eq!(sig3(v), text, "{v}");
        }
    }

    #[test]
    fn spans_thresholds_and_trends() {
        let xs: Vec<String> = ["1", "2", "3", "4", "5"].map(String::from).into();
        assert_eq!(spans(&xs, &[true, true, false, true, false]), "1–2, 4");
        assert_eq!(spans(&xs, &[true; 5]), "every value");
        assert_eq!(spans(&xs, &[false, false, false, false, true]), "5");
        assert_eq!(from_on(&[true, false, true, true]), Some(2));
        assert_eq!(from_on(&[true, true]), Some(0));
        assert_eq!(from_on(&[true, false]), None);
        assert_eq!(from_text(&xs, 0), "at every value");
        assert_eq!(from_text(&xs, 3), "from 4 on");
        assert_eq!(trend(&[1.0, 1.0, f64::NAN, 1.0]), "constant");
        assert_eq!(trend(&[1.0, 2.0, f64::NAN, 2.0]), "non-decreasing");
        assert_eq!(trend(&[3.0, 2.0, 2.0]), "non-increasing");
        assert_eq!(trend(&[1.0, 3.0, 2.0]), "not monotone");
    }

    fn row(method: usize, metric: usize, value: f64, n: usize) -> MetricRow {
        MetricRow {
            method,
            metric,
            trials: 30,
            diverged: 30 - n,
            n,
            value,
            low: value,
            high: value,
            spread: None,
        }
    }

    #[test]
    fn thresholds_name_where_fractions_cross_and_values_are_missing() {
        let xs: Vec<String> = ["0.2", "0.4", "0.6", "0.8"].map(String::from).into();
        let rows = [
            row(0, 4, 0.0, 30),
            row(0, 4, 0.1, 27),
            row(0, 4, 1.0, 0),
            row(0, 4, 1.0, 0),
        ];
        let cells: Vec<Option<&MetricRow>> = rows.iter().map(Some).collect();
        assert_eq!(
            thresholds(4, &xs, &cells),
            "first diverged trials at 0.4 (0.1); all trials diverge from 0.6 on"
        );
        let detected = [
            row(0, 5, 1.0, 30),
            row(0, 5, 0.5, 30),
            row(0, 5, 0.0, 30),
            row(0, 5, 0.0, 30),
        ];
        let cells: Vec<Option<&MetricRow>> = detected.iter().map(Some).collect();
        assert_eq!(
            thresholds(5, &xs, &cells),
            "below 1 first at 0.4 (0.5); nothing detected from 0.6 on"
        );
        let vinf = [row(0, 1, 0.1, 30), row(0, 1, f64::NAN, 0)];
        let cells = [Some(&vinf[0]), Some(&vinf[1]), Some(&vinf[1]), None];
        assert_eq!(
            thresholds(1, &xs, &cells),
            "all trials diverged at 0.4–0.6; no value at 0.8"
        );
        let fa = [row(0, 7, 0.2, 30), row(0, 7, 0.0, 30)];
        let cells = [Some(&fa[0]), Some(&fa[1]), Some(&fa[0]), Some(&fa[1])];
        assert_eq!(thresholds(7, &xs, &cells), "0 from 0.8 on");
    }
}
