//! `cargo xtask sweep`: with a `[theory]` table, evaluates the stability analysis over the
//! Cartesian product of config values and writes one parquet row per point plus one plot per
//! case; without one, runs an experiment sweep (`sweep_exp`).
//!
//! The sweep file syntax (base config, `[[axis]]` with `path`/`paths`, `values`, `range`,
//! `logspace`, `labels`) is parsed by `sosh_sim::sweep`. `[theory]` holds the parameters of
//! the attacked theory dynamics (see [`Theory`]). The product is taken in axis order, first
//! axis outermost, so rows are deterministic. Any path of the merged document (the experiment
//! config plus `theory`) can be swept, and every point is validated by the experiment schema
//! before anything is computed or written.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use polars::prelude::Column;
use rayon::prelude::*;
use sosh_sim::ConfigError;
use sosh_sim::config::ExperimentConfig;
use sosh_sim::sweep::{Point, Shard, SweepFile, expand_axes, point_document, product};
use sosh_stability::{Analysis, Coordinates};

use crate::progress::Progress;
use sosh_report::export::{Staging, UsageError, parquet_columns, write_parquet};
use sosh_report::plot::{Curve, HLine, Marker, Panel, PanelChart, Series, panel_chart};
use sosh_sim::theory::{Case, LoopPoint, Theory};
use sosh_stability::LoopReport;

/// Arguments of `sosh sweep` (`cargo xtask sweep` in the repository).
#[derive(Debug, clap::Args)]
pub struct SweepArgs {
    /// Sweep file (e.g. configs/gamma_sweep.toml).
    config: PathBuf,
    /// Output folder (default: the sweep file's `output`, else results/gamma).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Run only slice I of N of the (point × trial) work and write a shard folder for
    /// `cargo xtask merge` (experiment sweeps).
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Print the expanded plan (points, trials, work, memory, shared values) and stop.
    #[arg(long)]
    dry_run: bool,
    /// No progress output on stderr.
    #[arg(long)]
    quiet: bool,
    /// Replace an output folder that does not look like results, or write to the sweep's
    /// default output (`output`, else `results/<name>`) over committed results.
    #[arg(long)]
    force: bool,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    json: bool,
}

/// A validated point: the experiment config, the theory parameters and the built case.
struct Resolved {
    point: Point,
    theory: Theory,
    case: Case,
    /// Key of everything the certificate depends on (the document without γ, M and the
    /// simulation settings), so certificates are computed once per distinct system.
    analysis_key: String,
}

fn resolve(doc: &toml::Value, point: Point) -> Result<Resolved> {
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
    let mut analysis_key = toml::to_string(&key_table)?;
    analysis_key.push_str(&format!("dt_used = {:e}\n", case.dt));
    Ok(Resolved {
        point,
        theory,
        case,
        analysis_key,
    })
}

fn point_name(p: &Point) -> String {
    p.name()
}

/// One output row.
struct Row {
    index: usize,
    case: String,
    graph: String,
    attacked: String,
    n_agents: u32,
    dt: f64,
    dt_fraction: f64,
    m: f64,
    gamma: f64,
    rho_linear: f64,
    decay_rate_sim: f64,
    stable_linear: bool,
    stable_sim: bool,
    diverged_sim: bool,
    rho_nominal: f64,
    certs: BTreeMap<&'static str, (f64, f64)>,
    lambda_max_q: f64,
    lyapunov_residual: f64,
    gamma_star: f64,
    gamma_star_error_model: f64,
    lambda_max_l: f64,
    /// The simulated loop (the SOSH oracle as sosh runs it): ρ(J(γ)).
    loop_rho: f64,
    loop_decay_rate_sim: f64,
    loop_stable_sim: Option<bool>,
    loop_diverged_sim: Option<bool>,
    loop_gamma_star: f64,
    loop_gamma_cert_paper_form: f64,
    loop_gamma_cert_cross_term: f64,
    swept: Vec<String>,
}

fn case_label(r: &Resolved) -> String {
    if r.point.labels.is_empty() {
        let a: Vec<String> = r.case.attacked.iter().map(|a| a.to_string()).collect();
        format!("{}_a{}", r.case.graph, a.join("-"))
    } else {
        // Labels of axes other than the γ, M and Δt axes identify the case (the plot file).
        r.point.labels.join("_")
    }
}

/// Runs the subcommand: a stability sweep when the file has a `[theory]` table, else an
/// experiment sweep (see `sweep_exp`).
pub fn run(args: SweepArgs) -> Result<()> {
    let started = std::time::Instant::now();
    // Read once (a FIFO or process substitution works), at most 16 MiB.
    let text = sosh_sim::read_input(&args.config)?;
    let file = SweepFile::parse(&text).with_context(|| args.config.display().to_string())?;
    let shard = args.shard.as_deref().map(str::parse::<Shard>).transpose()?;
    if file.theory.is_none() {
        let opts = crate::sweep_exp::Options {
            out: args.out,
            shard,
            dry_run: args.dry_run,
            quiet: args.quiet,
            json: args.json,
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
    let base_path = args
        .config
        .parent()
        .unwrap_or(Path::new("."))
        .join(&file.base);
    let base_text = sosh_sim::read_input(&base_path).map_err(|e| e.within("base"))?;
    let mut doc: toml::Value = sosh_sim::config::parse_table(&base_text)
        .map(toml::Value::Table)
        .map_err(|e| ConfigError::with_kind(format!("base {}", base_path.display()), e.kind))?;
    if let toml::Value::Table(t) = &mut doc {
        t.insert(
            "theory".into(),
            toml::Value::Table(file.theory.clone().unwrap_or_default()),
        );
    }
    let axes = expand_axes(file.axis)?;
    let swept_paths: Vec<String> = axes.iter().flat_map(|a| a.paths.clone()).collect();
    let points = product(&axes);
    // Validate every point before computing or writing anything.
    let resolved: Vec<Resolved> = points
        .into_iter()
        .map(|p| {
            let name = point_name(&p);
            resolve(&doc, p).with_context(|| name)
        })
        .collect::<Result<_>>()?;
    check_plot_names(&resolved)?;
    let explicit_out = args.out.is_some();
    let out = args
        .out
        .or(file.output.clone().map(PathBuf::from))
        .unwrap_or_else(|| PathBuf::from("results/gamma"));
    crate::sweep_exp::check_default_out(&out, explicit_out, args.force)?;
    // The committed γ sweep, run from the repository, refreshes the page that quotes it.
    let refresh_docs = !explicit_out && out == Path::new("results/gamma");
    // Checked before computing: the folder can be written.
    let staging = Staging::create_for(&out, args.force, &[&args.config, &base_path])?;
    let name = file.name.clone().unwrap_or_else(|| {
        args.config
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "sweep".into())
    });
    let mut prov = crate::sweep_exp::sweep_provenance(
        &name,
        &text,
        &base_text,
        &args.config,
        resolved.iter().map(|r| r.theory.seed),
        std::iter::empty(),
    )?;
    prov.extra
        .push(("points", serde_json::Value::from(resolved.len())));
    let t_validate = started.elapsed().as_secs_f64();

    // Certificates and γ*, once per distinct system.
    let mut keys: Vec<(&String, &Resolved)> = Vec::new();
    let mut key_index: BTreeMap<&String, usize> = BTreeMap::new();
    for r in &resolved {
        if !key_index.contains_key(&r.analysis_key) {
            key_index.insert(&r.analysis_key, keys.len());
            keys.push((&r.analysis_key, r));
        }
    }
    // The theory model's analysis and the simulated loop's boundary and bounds, which depend
    // on the system only.
    let analyses: Vec<(Analysis, LoopReport)> = keys
        .par_iter()
        .map(|(_, r)| -> Result<(Analysis, LoopReport)> {
            let name = || point_name(&r.point);
            let a = r.case.analyse(r.theory.alpha).with_context(name)?;
            let lp = r.case.oracle_loop(&r.theory).with_context(name)?;
            Ok((a, lp.report))
        })
        .collect::<Result<_>>()?;
    crate::tell!(
        "sweep: {} points, {} distinct systems",
        resolved.len(),
        analyses.len()
    );

    let progress = Progress::new_quiet("sweep: points", resolved.len(), args.quiet);
    let rows: Vec<Row> = resolved
        .par_iter()
        .map(|r| {
            let (a, lp) = &analyses[key_index[&r.analysis_key]];
            let at = r
                .case
                .at_gamma(&r.theory)
                .with_context(|| point_name(&r.point))?;
            let point = r
                .case
                .oracle_loop_point(&r.theory)
                .with_context(|| point_name(&r.point))?;
            progress.tick();
            Ok(make_row(r, a, at, (lp, point), &swept_paths))
        })
        .collect::<Result<_>>()?;
    progress.finish();

    let t_analyse = started.elapsed().as_secs_f64() - t_validate;
    write_parquet(&staging.path("sweep.parquet"), columns(&rows, &swept_paths))?;
    let boundaries = boundaries_md(&rows);
    std::fs::write(staging.path("boundaries.md"), &boundaries).context("writing boundaries.md")?;
    plot_cases(&rows, &staging)?;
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
    if args.json {
        let num = |v: f64| {
            if v.is_finite() {
                serde_json::json!(v)
            } else {
                serde_json::Value::Null
            }
        };
        let points: Vec<serde_json::Value> = rows
            .iter()
            .map(|r| {
                let certs: serde_json::Map<String, serde_json::Value> = r
                    .certs
                    .iter()
                    .map(|(k, (g, _))| (k.to_string(), num(*g)))
                    .collect();
                serde_json::json!({
                    "case": r.case, "graph": r.graph, "attacked": r.attacked, "dt": r.dt,
                    "gamma": r.gamma, "m": r.m, "rho_linear": num(r.rho_linear),
                    "stable_linear": r.stable_linear, "stable_sim": r.stable_sim,
                    "gamma_star": num(r.gamma_star), "gamma_cert": certs,
                })
            })
            .collect();
        let v = serde_json::json!({
            "out": out.display().to_string(),
            "files": written.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
            "points": points,
        });
        crate::say!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    for p in &written {
        crate::say!("wrote {}", p.display());
    }
    // Read the table back so the summary below is known to describe what was written.
    let (names, height) = parquet_columns(&out.join("sweep.parquet"))?;
    anyhow::ensure!(
        height == rows.len(),
        "sweep.parquet: {height} rows read back, {} written",
        rows.len()
    );
    crate::say!("sweep.parquet: {height} rows, {} columns", names.len());
    crate::say!();
    crate::say_raw!("{boundaries}");
    if refresh_docs
        && sosh_report::table::sync_doc_block(
            Path::new(THEORY_DOC),
            "gamma-boundaries",
            boundaries.trim_end(),
        )?
    {
        crate::say!("the boundaries block of {THEORY_DOC} is up to date");
    }
    Ok(())
}

fn make_row(
    r: &Resolved,
    a: &Analysis,
    at: sosh_sim::theory::AtGamma,
    (lp, point): (&LoopReport, LoopPoint),
    swept: &[String],
) -> Row {
    let mut certs = BTreeMap::new();
    for c in Coordinates::ALL {
        let rep = a.coordinate(c);
        let v = rep
            .certificate
            .as_ref()
            .map(|c| (c.gamma_cert, c.gamma_cert_cross_term))
            .unwrap_or((f64::NAN, f64::NAN));
        certs.insert(c.name(), v);
    }
    let dis = a.coordinate(Coordinates::Disagreement);
    let residual = a
        .coordinates
        .iter()
        .filter_map(|c| c.certificate.as_ref().ok().map(|c| c.residual))
        .fold(0.0, f64::max);
    let swept_values = swept
        .iter()
        .map(|p| {
            r.point
                .assignments
                .iter()
                .find(|(q, _)| q == p)
                .map(|(_, v)| inline(v))
                .unwrap_or_default()
        })
        .collect();
    Row {
        index: r.point.index,
        case: case_label(r),
        graph: r.case.graph.clone(),
        attacked: r
            .case
            .attacked
            .iter()
            .map(|a| a.to_string())
            .collect::<Vec<_>>()
            .join(","),
        n_agents: r.case.network.n_agents() as u32,
        dt: r.case.dt,
        dt_fraction: r.case.dt / a.step_size_limit,
        m: r.theory.m,
        gamma: r.theory.gamma,
        rho_linear: at.rho_linear,
        decay_rate_sim: at.decay_rate_sim,
        stable_linear: at.rho_linear < 1.0,
        stable_sim: at.stable_sim,
        diverged_sim: at.diverged_sim,
        rho_nominal: dis.rho_nominal,
        certs,
        lambda_max_q: dis
            .certificate
            .as_ref()
            .map(|c| c.lambda_max_q)
            .unwrap_or(f64::NAN),
        lyapunov_residual: residual,
        gamma_star: a.gamma_star.unwrap_or(f64::NAN),
        gamma_star_error_model: a.gamma_star_error_model.unwrap_or(f64::NAN),
        lambda_max_l: a.lambda_max_l,
        loop_rho: point.rho,
        loop_decay_rate_sim: point.decay_rate_sim.unwrap_or(f64::NAN),
        loop_stable_sim: point.stable_sim,
        loop_diverged_sim: point.diverged_sim,
        loop_gamma_star: lp.gamma_star.unwrap_or(f64::NAN),
        loop_gamma_cert_paper_form: lp.gamma_cert_paper_form.unwrap_or(f64::NAN),
        loop_gamma_cert_cross_term: lp.gamma_cert_cross_term.unwrap_or(f64::NAN),
        swept: swept_values,
    }
}

/// Compact one-line TOML rendering of a swept value.
fn inline(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string().replace('\n', " "),
    }
}

fn columns(rows: &[Row], swept: &[String]) -> Vec<Column> {
    let f = |name: &str, get: &dyn Fn(&Row) -> f64| {
        Column::new(name.into(), rows.iter().map(get).collect::<Vec<f64>>())
    };
    let b = |name: &str, get: &dyn Fn(&Row) -> bool| {
        Column::new(name.into(), rows.iter().map(get).collect::<Vec<bool>>())
    };
    let s = |name: &str, get: &dyn Fn(&Row) -> String| {
        Column::new(name.into(), rows.iter().map(get).collect::<Vec<String>>())
    };
    let mut cols = vec![
        Column::new(
            "point".into(),
            rows.iter().map(|r| r.index as u32).collect::<Vec<u32>>(),
        ),
        s("case", &|r| r.case.clone()),
        s("graph", &|r| r.graph.clone()),
        s("attacked", &|r| r.attacked.clone()),
        Column::new(
            "n_agents".into(),
            rows.iter().map(|r| r.n_agents).collect::<Vec<u32>>(),
        ),
        f("dt", &|r| r.dt),
        f("dt_fraction", &|r| r.dt_fraction),
        f("m", &|r| r.m),
        f("gamma", &|r| r.gamma),
        f("rho_linear", &|r| r.rho_linear),
        // Infinite for a run that diverged before its rate could be fitted: written as null
        // (as every non-finite float, see `write_parquet`), `diverged_sim` saying why.
        f("decay_rate_sim", &|r| r.decay_rate_sim),
        b("stable_linear", &|r| r.stable_linear),
        b("stable_sim", &|r| r.stable_sim),
        b("diverged_sim", &|r| r.diverged_sim),
        f("rho_nominal", &|r| r.rho_nominal),
        f("lambda_max_q", &|r| r.lambda_max_q),
        f("lambda_max_l", &|r| r.lambda_max_l),
    ];
    for c in Coordinates::ALL {
        let n = c.name();
        cols.push(f(&format!("gamma_cert_{n}"), &|r| r.certs[n].0));
        cols.push(f(&format!("gamma_cert_cross_term_{n}"), &|r| r.certs[n].1));
    }
    cols.push(f("lyapunov_residual", &|r| r.lyapunov_residual));
    cols.push(f("gamma_star", &|r| r.gamma_star));
    cols.push(f("gamma_star_error_model", &|r| r.gamma_star_error_model));
    cols.push(b("within_cert_but_unstable", &|r| {
        r.gamma < r.certs["disagreement"].0 && !r.stable_linear && r.gamma > 0.0
    }));
    // The simulated loop, beside the theory model above.
    let ob = |name: &str, get: &dyn Fn(&Row) -> Option<bool>| {
        Column::new(
            name.into(),
            rows.iter().map(get).collect::<Vec<Option<bool>>>(),
        )
    };
    cols.push(f("loop_rho", &|r| r.loop_rho));
    cols.push(f("loop_decay_rate_sim", &|r| r.loop_decay_rate_sim));
    cols.push(b("loop_stable_linear", &|r| r.loop_rho < 1.0));
    cols.push(ob("loop_stable_sim", &|r| r.loop_stable_sim));
    cols.push(ob("loop_diverged_sim", &|r| r.loop_diverged_sim));
    cols.push(f("loop_gamma_star", &|r| r.loop_gamma_star));
    cols.push(f("loop_gamma_cert_paper_form", &|r| {
        r.loop_gamma_cert_paper_form
    }));
    cols.push(f("loop_gamma_cert_cross_term", &|r| {
        r.loop_gamma_cert_cross_term
    }));
    for (k, p) in swept.iter().enumerate() {
        cols.push(s(&format!("sweep.{p}"), &|r| r.swept[k].clone()));
    }
    cols
}

/// The page whose `gamma-boundaries` block is [`boundaries_md`] of the committed γ sweep.
const THEORY_DOC: &str = "docs/theory.md";

/// Upper end of the plotted y range: beyond it every curve just says "diverges".
const Y_CLIP: f64 = 1.5;

/// One plot per (case, Δt): the theory model's ρ(Γ − γP) and simulated rate, and the
/// simulated loop's ρ(J(γ)) and simulated rate, against γ at every swept M, the stability
/// boundary ρ = 1, and γ_cert and both boundaries γ* marked.
fn plot_cases(rows: &[Row], staging: &Staging) -> Result<()> {
    let mut keys: Vec<(&str, f64)> = Vec::new();
    let mut ms: Vec<f64> = Vec::new();
    for r in rows {
        if !keys.iter().any(|(c, dt)| *c == r.case && *dt == r.dt) {
            keys.push((&r.case, r.dt));
        }
        if !ms.contains(&r.m) {
            ms.push(r.m);
        }
    }
    for (case, dt) in keys {
        let at = |m: f64| {
            let mut g: Vec<&Row> = rows
                .iter()
                .filter(|r| r.case == case && r.dt == dt && r.m == m)
                .collect();
            g.sort_by(|a, b| a.gamma.total_cmp(&b.gamma));
            g
        };
        let g = at(ms[0]);
        if g.len() < 2 {
            continue;
        }
        // The linearisation does not depend on M (it only enters through Δ).
        let mut series = vec![Series {
            label: "ρ(Γ − γP), theory model, linearised".into(),
            points: g
                .iter()
                .map(|r| (r.gamma, r.rho_linear.min(Y_CLIP)))
                .collect(),
        }];
        for &m in &ms {
            series.push(Series {
                label: format!("theory model's simulated rate, M = {m}"),
                points: at(m)
                    .iter()
                    .filter(|r| r.decay_rate_sim.is_finite())
                    .map(|r| (r.gamma, r.decay_rate_sim.min(Y_CLIP)))
                    .collect(),
            });
        }
        series.push(Series {
            label: "ρ(J(γ)), simulated loop, linearised".into(),
            points: g
                .iter()
                .map(|r| (r.gamma, r.loop_rho.min(Y_CLIP)))
                .collect(),
        });
        for &m in &ms {
            series.push(Series {
                label: format!("simulated loop's rate, M = {m}"),
                points: at(m)
                    .iter()
                    .filter(|r| r.loop_decay_rate_sim.is_finite())
                    .map(|r| (r.gamma, r.loop_decay_rate_sim.min(Y_CLIP)))
                    .collect(),
            });
        }
        let r0 = g[0];
        let mut markers = Vec::new();
        let gc = r0.certs["disagreement"].0;
        if gc.is_finite() {
            markers.push(Marker {
                x: gc,
                label: format!("γ_cert = {gc:.3}"),
            });
        }
        if r0.gamma_star.is_finite() {
            markers.push(Marker {
                x: r0.gamma_star,
                label: format!("γ* model = {:.3}", r0.gamma_star),
            });
        }
        if r0.loop_gamma_star.is_finite() {
            markers.push(Marker {
                x: r0.loop_gamma_star,
                label: format!("γ* loop = {:.3}", r0.loop_gamma_star),
            });
        }
        let stem = staging.path(&plot_stem(case, dt));
        let panel = Panel {
            title: String::new(),
            curves: series
                .into_iter()
                .map(|s| Curve::new(s.label, s.points))
                .collect(),
        };
        panel_chart(
            &stem,
            &PanelChart {
                title: &format!("{case}, Δt = {dt:.4}"),
                subtitle: &format!("per-step growth factor of ‖z‖; values above {Y_CLIP} clipped"),
                x_label: "γ (hallucination gain)",
                y_label: "per-step factor ρ",
                log_y: false,
                columns: 1,
                shared_y: true,
                markers: &markers,
                h_lines: &[HLine {
                    y: 1.0,
                    label: "ρ = 1: stability boundary".into(),
                }],
                panels: std::slice::from_ref(&panel),
            },
        )?;
    }
    Ok(())
}

/// File stem of the plot of one (case, Δt).
fn plot_stem(case: &str, dt: f64) -> String {
    sosh_report::export::sanitize(&format!("{case}_dt{dt:.4}"))
}

/// Longest plot file name (most filesystems allow 255 bytes).
const MAX_FILE_NAME: usize = 240;

/// Checks, before anything is computed, that every plot file name fits the filesystem and
/// that no two (case, Δt) share one (labels that differ only in characters replaced by `_`).
fn check_plot_names(resolved: &[Resolved]) -> Result<()> {
    let mut seen: BTreeMap<String, (String, u64)> = BTreeMap::new();
    for r in resolved {
        let case = case_label(r);
        let stem = plot_stem(&case, r.case.dt);
        let len = stem.len() + ".svg".len();
        if len > MAX_FILE_NAME {
            return Err(ConfigError::new(
                r.point.name(),
                format!(
                    "its plot file name \"{stem}.svg\" is {len} bytes, at most {MAX_FILE_NAME}; shorten the axis labels"
                ),
            )
            .into());
        }
        let id = (case.clone(), r.case.dt.to_bits());
        match seen.get(&stem) {
            Some(other) if *other != id => {
                return Err(ConfigError::new(
                    r.point.name(),
                    format!(
                        "cases \"{}\" and \"{case}\" would share the plot file \"{stem}.svg\"; give them distinct labels",
                        other.0
                    ),
                )
                .into());
            }
            _ => {
                seen.insert(stem, id);
            }
        }
    }
    Ok(())
}

/// Prints, per case and Δt, γ_cert beside γ* (the comparison table in docs/theory.md).
/// The boundaries of every (case, Δt) as a Markdown table (`boundaries.md`, and the
/// generated block of docs/theory.md): the theory model's certificate, boundary and simulated
/// instability beside the simulated loop's boundary, bounds and simulated divergence.
fn boundaries_md(rows: &[Row]) -> String {
    use std::fmt::Write as _;
    let mut md = String::new();
    let _ = writeln!(
        md,
        "| case | Δt | Δt/(2/λ_max) | model γ_cert | model γ* | model: first unstable γ simulated | model: certified but unstable | loop γ* | loop paper-form bound | loop proven bound | loop: first non-decaying γ simulated | loop: paper-form bound certifies unstable γ |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut seen: Vec<(String, u64)> = Vec::new();
    for r in rows {
        let key = (r.case.clone(), r.dt.to_bits());
        if seen.contains(&key) {
            continue;
        }
        seen.push(key);
        let same = |q: &&Row| q.case == r.case && q.dt == r.dt;
        let mut ms: Vec<f64> = Vec::new();
        for q in rows.iter().filter(same) {
            if !ms.contains(&q.m) {
                ms.push(q.m);
            }
        }
        // Per M, the first grid γ > 0 at which `bad` holds.
        let first = |bad: &dyn Fn(&Row) -> bool| {
            ms.iter()
                .map(|&m| {
                    let mut grid: Vec<&Row> =
                        rows.iter().filter(same).filter(|q| q.m == m).collect();
                    grid.sort_by(|a, b| a.gamma.total_cmp(&b.gamma));
                    let g = grid
                        .iter()
                        .filter(|q| q.gamma > 0.0)
                        .find(|q| bad(q))
                        .map_or_else(|| "none".to_string(), |q| format!("{:.2}", q.gamma));
                    format!("M = {m}: {g}")
                })
                .collect::<Vec<_>>()
                .join(", ")
        };
        let grid_first_m: Vec<&Row> = rows.iter().filter(same).filter(|q| q.m == r.m).collect();
        let certified_unstable = grid_first_m
            .iter()
            .filter(|q| q.gamma > 0.0 && q.gamma < q.certs["disagreement"].0 && !q.stable_linear)
            .count();
        let loop_wrong = grid_first_m
            .iter()
            .filter(|q| {
                q.gamma > 0.0 && q.gamma < q.loop_gamma_cert_paper_form && q.loop_rho >= 1.0
            })
            .count();
        let yes_no = |n: usize| {
            if n == 0 {
                "no".to_string()
            } else {
                format!("yes ({n} grid values)")
            }
        };
        let num = |v: f64| {
            if v.is_finite() {
                format!("{v:.3}")
            } else {
                "—".to_string()
            }
        };
        let _ = writeln!(
            md,
            "| {} | {:.4} | {:.3} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            r.case,
            r.dt,
            r.dt_fraction,
            num(r.certs["disagreement"].0),
            num(r.gamma_star),
            first(&|q| !q.stable_sim),
            yes_no(certified_unstable),
            num(r.loop_gamma_star),
            num(r.loop_gamma_cert_paper_form),
            num(r.loop_gamma_cert_cross_term),
            first(&|q| q.loop_stable_sim == Some(false)),
            yes_no(loop_wrong),
        );
    }
    md.push('\n');
    md.push_str(&boundary_findings(rows));
    md
}

/// The findings the boundaries table supports, as generated sentences (one row per
/// (case, Δt) at its first M).
fn boundary_findings(rows: &[Row]) -> String {
    let mut cases: Vec<&Row> = Vec::new();
    for r in rows {
        if !cases.iter().any(|c| c.case == r.case && c.dt == r.dt) {
            cases.push(r);
        }
    }
    let label = |r: &Row| format!("{} at Δt/(2/λ_max) = {:.3}", r.case, r.dt_fraction);
    let grid = |r: &Row| -> Vec<&Row> {
        rows.iter()
            .filter(|q| q.case == r.case && q.dt == r.dt && q.m == r.m && q.gamma > 0.0)
            .collect()
    };
    let model_wrong: Vec<String> = cases
        .iter()
        .filter(|r| {
            grid(r)
                .iter()
                .any(|q| q.gamma < q.certs["disagreement"].0 && !q.stable_linear)
        })
        .map(|r| label(r))
        .collect();
    let ratios: Vec<(f64, String)> = cases
        .iter()
        .filter(|r| r.gamma_star.is_finite() && r.certs["disagreement"].0 > 0.0)
        .filter(|r| !model_wrong.contains(&label(r)))
        .map(|r| (r.gamma_star / r.certs["disagreement"].0, label(r)))
        .collect();
    let loop_stars: Vec<f64> = cases.iter().map(|r| r.loop_gamma_star).collect();
    let loop_wrong: Vec<String> = cases
        .iter()
        .filter(|r| {
            grid(r)
                .iter()
                .any(|q| q.gamma < q.loop_gamma_cert_paper_form && q.loop_rho >= 1.0)
        })
        .map(|r| label(r))
        .collect();
    let proven_below = cases
        .iter()
        .filter(|r| r.loop_gamma_cert_cross_term < r.loop_gamma_star)
        .count();
    let mut out = String::new();
    let n = cases.len();
    out.push_str(&format!(
        "- Theory model: the paper's bound certifies a linearly unstable γ in {} of {n} cases{}.\n",
        model_wrong.len(),
        if model_wrong.is_empty() {
            String::new()
        } else {
            format!(" ({})", model_wrong.join("; "))
        }
    ));
    if let (Some(lo), Some(hi)) = (
        ratios.iter().min_by(|a, b| a.0.total_cmp(&b.0)),
        ratios.iter().max_by(|a, b| a.0.total_cmp(&b.0)),
    ) {
        out.push_str(&format!(
            "- Theory model, where the bound holds: γ*/γ_cert from {:.2} ({}) to {:.2} ({}).\n",
            lo.0, lo.1, hi.0, hi.1
        ));
    }
    let (smin, smax) = loop_stars
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    out.push_str(&format!(
        "- Simulated loop: γ* from {smin:.6} to {smax:.6} over the {n} cases.\n"
    ));
    out.push_str(&format!(
        "- Simulated loop: the paper's bound in the loop's terms certifies a linearly unstable γ in {} of {n} cases; the proven bound lies below γ* in {proven_below} of {n}.\n",
        loop_wrong.len()
    ));
    out
}
