//! `sosh sweep`: with a `[theory]` table, evaluates the stability analysis over the
//! Cartesian product of config values and writes one parquet row per point plus one plot per
//! case; without one, runs an experiment sweep (`sweep_exp`).
//!
//! The sweep file syntax (base config, `[[axis]]` with `path`/`paths`, `values`, `range`,
//! `logspace`, `labels`) is parsed by `sosh_config::sweep`. `[theory]` holds the parameters of
//! the attacked theory dynamics (see [`Theory`]). The product is taken in axis order, first
//! axis outermost, so rows are deterministic. Any path of the merged document (the experiment
//! config plus `theory`) can be swept, and every point is validated by the experiment schema
//! before anything is computed or written.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use sosh_config::sweep::{Axis, Point, SweepFile, expand_axes, point_document, product};
use sosh_report::export::{Staging, UsageError, parquet_columns};
use sosh_report::stability_files;
use sosh_sim::ConfigError;
use sosh_sim::config::ExperimentConfig;
use sosh_sim::theory::{Case, Theory};
use sosh_study::Shard;
use sosh_study::{Coordinates, StabilityPoint, StabilityRow};

use crate::progress::Progress;

/// Arguments of `sosh sweep` (`sosh sweep` in the repository).
#[derive(Debug, clap::Args)]
pub struct SweepArgs {
    /// Sweep file (e.g. configs/gamma_sweep.toml).
    config: PathBuf,
    /// Output folder [default: the sweep file's `output`, relative to the sweep file, else
    /// results/NAME for an experiment sweep, results/gamma for a stability sweep].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Run only slice I of N of the (point × trial) work and write a shard folder for
    /// `sosh merge` (experiment sweeps).
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Print the expanded plan (points, trials, work, memory, shared values) and stop.
    #[arg(long)]
    dry_run: bool,
    /// Replace a committed result (an output folder whose files git tracks), or write beside
    /// files sosh did not write (they are kept).
    #[arg(long)]
    force: bool,
}

/// Validates a point into a stability point: the experiment config, the theory parameters,
/// the built case and the key of everything the certificate depends on (the document without
/// γ, M and the simulation settings), so certificates are computed once per distinct system.
fn resolve(doc: &toml::Value, point: Point, swept_paths: &[String]) -> Result<StabilityPoint> {
    let v = point_document(doc, &point)?;
    let toml::Value::Table(mut table) = v else {
        bail!("base config is not a table")
    };
    let theory_v = table
        .remove("theory")
        .unwrap_or(toml::Value::Table(toml::Table::new()));
    let cfg = ExperimentConfig::from_value(toml::Value::Table(table.clone()))?;
    // γ and M default to the base config's first sosh_oracle method, like `xtask stability`.
    let toml::Value::Table(mut theory_t) = theory_v else {
        return Err(ConfigError::new("theory", "expected a table").into());
    };
    let defaults = Theory::from_config(&cfg);
    theory_t
        .entry("gamma")
        .or_insert(toml::Value::Float(defaults.gamma));
    theory_t
        .entry("m")
        .or_insert(toml::Value::Float(defaults.m));
    let theory: Theory =
        serde_path_to_error::deserialize(toml::Value::Table(theory_t)).map_err(|e| {
            let key = match e.path().to_string() {
                p if p == "." => "theory".to_string(),
                p => format!("theory.{p}"),
            };
            ConfigError::new(key, sosh_sim::config::tidy_message(&e.inner().to_string()))
        })?;
    theory.validate("theory")?;
    let case = Case::from_config(&cfg, &theory)?;
    let mut key_table = table;
    let mut key_theory = toml::Table::new();
    key_theory.insert("alpha".into(), toml::Value::Float(theory.alpha));
    key_table.insert("theory".into(), toml::Value::Table(key_theory));
    let mut system_key = toml::to_string(&key_table)?;
    system_key.push_str(&format!("dt_used = {:e}\n", case.dt));
    Ok(StabilityPoint::new(
        &point,
        theory,
        case,
        system_key,
        swept_paths,
    ))
}

/// Runs the subcommand: a stability sweep when the file has a `[theory]` table, else an
/// experiment sweep (see `sweep_exp`).
pub fn run(args: SweepArgs) -> Result<()> {
    let started = Instant::now();
    // Read once (a FIFO or process substitution works), at most 16 MiB.
    let text = sosh_sim::read_input(&args.config)?;
    let file = SweepFile::parse(&text).with_context(|| args.config.display().to_string())?;
    let shard = args.shard.as_deref().map(str::parse::<Shard>).transpose()?;
    if file.theory.is_none() {
        let opts = crate::sweep_exp::Options {
            out: args.out,
            shard,
            dry_run: args.dry_run,
            force: args.force,
        };
        return crate::sweep_exp::run(&args.config, &text, &file, opts);
    }
    if !file.set.is_empty() {
        return Err(ConfigError::new(
            "set",
            "only for experiment sweeps (this file has a [theory] table)",
        )
        .into());
    }
    if shard.is_some() || args.dry_run {
        return Err(UsageError(
            "--shard and --dry-run: only for experiment sweeps (this file has a [theory] table)"
                .into(),
        )
        .into());
    }
    run_stability(args, &text, file, started)
}

/// The base config of a stability sweep, read and merged with the sweep's `[theory]` table.
struct Base {
    /// Where the base config was read from.
    path: PathBuf,
    /// Its text, as read (for the provenance).
    text: String,
    /// The merged document every point overrides.
    doc: toml::Value,
}

impl Base {
    /// Reads the sweep file's base config and puts the `[theory]` table into it.
    fn load(config: &Path, file: &SweepFile) -> Result<Self> {
        let path = SweepFile::resolve_path(config, &file.base);
        let text = sosh_sim::read_input(&path).map_err(|e| e.within("base"))?;
        let mut doc: toml::Value = sosh_sim::config::parse_table(&text)
            .map(toml::Value::Table)
            .map_err(|e| ConfigError::with_kind(format!("base {}", path.display()), e.kind))?;
        if let toml::Value::Table(t) = &mut doc {
            t.insert(
                "theory".into(),
                toml::Value::Table(file.theory.clone().unwrap_or_default()),
            );
        }
        Ok(Self { path, text, doc })
    }
}

/// What a stability sweep wrote, for its summary.
struct Outcome {
    /// The output folder.
    out: PathBuf,
    /// Every file written, as `Staging::commit` lists them.
    written: Vec<PathBuf>,
    /// One row per point, in plan order.
    rows: Vec<StabilityRow>,
    /// The text of `boundaries.md`.
    boundaries: String,
    /// Whether the block of [`THEORY_DOC`] quoting the boundaries was refreshed.
    synced: bool,
}

/// The stability sweep: validates every point, then computes, writes and reports.
fn run_stability(args: SweepArgs, text: &str, file: SweepFile, started: Instant) -> Result<()> {
    let base = Base::load(&args.config, &file)?;
    let default_out = file.output_path(&args.config);
    let axes = expand_axes(file.axis)?;
    let swept_paths: Vec<String> = axes.iter().flat_map(|a| a.paths.clone()).collect();
    let points = product(&axes);
    // Validate every point before computing or writing anything.
    let resolved: Vec<StabilityPoint> = points
        .iter()
        .cloned()
        .map(|p| {
            let name = p.name();
            resolve(&base.doc, p, &swept_paths).with_context(|| name)
        })
        .collect::<Result<_>>()?;
    stability_files::check_figure_names(
        resolved
            .iter()
            .map(|r| (r.name.as_str(), r.case_label.as_str(), r.case.dt)),
    )?;
    let explicit_out = args.out.is_some();
    let out = args
        .out
        .or(default_out)
        .unwrap_or_else(|| PathBuf::from("results/gamma"));
    crate::sweep_exp::check_default_out(&out, explicit_out, args.force)?;
    // The committed γ sweep, run from the repository, refreshes the page that quotes it.
    let refresh_docs = !explicit_out && out == Path::new("results/gamma");
    // Checked before computing: the folder can be written.
    let staging = Staging::create_for(&out, args.force, &[&args.config, &base.path])?;
    let name = file.name.clone().unwrap_or_else(|| {
        args.config
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "sweep".into())
    });
    let mut prov = crate::sweep_exp::sweep_provenance(
        &name,
        text,
        &base.text,
        &args.config,
        resolved.iter().map(|r| r.theory.seed),
        std::iter::empty(),
    )?;
    prov.extra
        .push(("points", serde_json::Value::from(resolved.len())));
    let t_validate = started.elapsed().as_secs_f64();
    let rows = analyse(&resolved)?;
    let t_analyse = started.elapsed().as_secs_f64() - t_validate;
    let boundaries = write_tables(&staging, &rows, &axes, &points)?;
    prov.timings = vec![
        ("validate", t_validate),
        ("analyse", t_analyse),
        (
            "write",
            started.elapsed().as_secs_f64() - t_validate - t_analyse,
        ),
    ];
    prov.write(staging.dir())?;
    let written = staging.commit()?;
    let synced = refresh_docs
        && sosh_report::table::sync_doc_block(
            Path::new(THEORY_DOC),
            "gamma-boundaries",
            boundaries.trim_end(),
        )?;
    report(Outcome {
        out,
        written,
        rows,
        boundaries,
        synced,
    })
}

/// Every point's row: certificates and γ* once per distinct system, then each point.
fn analyse(resolved: &[StabilityPoint]) -> Result<Vec<StabilityRow>> {
    let systems = sosh_study::analyse_systems(resolved)?;
    crate::tell!(
        "sweep: {} points, {} distinct systems",
        resolved.len(),
        systems.len()
    );
    let progress = Progress::new("sweep: points", resolved.len());
    let rows = sosh_study::stability_rows(resolved, &systems, &|| progress.tick())?;
    progress.finish();
    Ok(rows)
}

/// Stages `sweep.parquet`, `boundaries.md` and the figures; returns the boundaries' text.
fn write_tables(
    staging: &Staging,
    rows: &[StabilityRow],
    axes: &[Axis],
    points: &[Point],
) -> Result<String> {
    stability_files::write_table(&staging.path("sweep.parquet"), rows, axes, points)?;
    let bounds = sosh_study::boundaries(rows);
    let boundaries =
        stability_files::boundaries_md(&bounds, &sosh_study::BoundaryFindings::new(&bounds));
    std::fs::write(staging.path("boundaries.md"), &boundaries).context("writing boundaries.md")?;
    stability_files::write_figures(rows, staging)?;
    Ok(boundaries)
}

/// Reports what was written: one JSON object with `--json`, else the files, the table read
/// back and the boundaries.
fn report(o: Outcome) -> Result<()> {
    if crate::output::json() {
        let v = serde_json::json!({
            "command": "sweep",
            "kind": "stability",
            "out": o.out.display().to_string(),
            "files": o.written.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
            "points": points_json(&o.rows),
            "docs": if o.synced { serde_json::Value::from(THEORY_DOC) } else { serde_json::Value::Null },
        });
        return crate::output::say_json(&v);
    }
    for p in &o.written {
        crate::say!("wrote {}", p.display());
    }
    // Read the table back so the summary below is known to describe what was written.
    let (names, height) = parquet_columns(&o.out.join("sweep.parquet"))?;
    anyhow::ensure!(
        height == o.rows.len(),
        "sweep.parquet: {height} rows read back, {} written",
        o.rows.len()
    );
    crate::say!("sweep.parquet: {height} rows, {} columns", names.len());
    crate::say!();
    crate::say_raw!("{}", o.boundaries);
    if o.synced {
        crate::say!("the boundaries block of {THEORY_DOC} is up to date");
    }
    Ok(())
}

/// The `points` array of the JSON report: one object per row, non-finite numbers as null.
fn points_json(rows: &[StabilityRow]) -> Vec<serde_json::Value> {
    let num = |v: f64| {
        if v.is_finite() {
            serde_json::json!(v)
        } else {
            serde_json::Value::Null
        }
    };
    rows.iter()
        .map(|r| {
            // In the order of the names, as ever.
            let by_name: BTreeMap<&str, f64> = Coordinates::ALL
                .iter()
                .map(|&c| (c.name(), r.cert(c).gamma_cert))
                .collect();
            let certs: serde_json::Map<String, serde_json::Value> = by_name
                .into_iter()
                .map(|(k, g)| (k.to_string(), num(g)))
                .collect();
            serde_json::json!({
                "case": r.case, "graph": r.graph, "attacked": r.attacked, "dt": r.dt,
                "gamma": r.gamma, "m": r.m, "rho_linear": num(r.rho_linear),
                "stable_linear": r.stable_linear, "stable_sim": r.stable_sim,
                "gamma_star": num(r.gamma_star), "gamma_cert": certs,
            })
        })
        .collect()
}

/// The page whose `gamma-boundaries` block is `boundaries.md` of the committed γ sweep.
const THEORY_DOC: &str = "docs/theory.md";
