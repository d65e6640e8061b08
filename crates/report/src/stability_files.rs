//! A stability sweep's files, rendered from sosh-study's tables: `sweep.parquet` (one row per
//! point, [`write_table`]), `boundaries.md` (per (case, Δt) its boundaries and the findings
//! they support, [`boundaries_md`]) and one figure per (case, Δt) ([`write_figures`]).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use anyhow::Result;
use polars::prelude::Column;
use sosh_config::ConfigError;
use sosh_study::{Boundary, BoundaryFindings, Coordinates, FirstGamma, StabilityRow};

use crate::export::{Staging, sanitize, write_parquet};
use crate::plot::{Bounds, Curve, HLine, Marker, Panel, PanelChart, panel_chart};
use crate::sweep_files::tables::SweptColumns;
use sosh_config::sweep::{Axis, Point};

/// Writes `sweep.parquet`: one row per point, the swept values last as typed columns named
/// as in an experiment sweep's tables (`theory.gamma`, `graph.kind`, `graph.n`,
/// `attack.agents.0`, `axis0_label`; `sweep.<name>` where a name is taken). `points` are the
/// plan's points over `axes`, in plan order (a row's `index` is its point's position).
pub fn write_table(
    path: &Path,
    rows: &[StabilityRow],
    axes: &[Axis],
    points: &[Point],
) -> Result<()> {
    write_parquet(path, columns(rows, axes, points))
}

fn columns(rows: &[StabilityRow], axes: &[Axis], points: &[Point]) -> Vec<Column> {
    let f = |name: &str, get: &dyn Fn(&StabilityRow) -> f64| {
        Column::new(name.into(), rows.iter().map(get).collect::<Vec<f64>>())
    };
    let b = |name: &str, get: &dyn Fn(&StabilityRow) -> bool| {
        Column::new(name.into(), rows.iter().map(get).collect::<Vec<bool>>())
    };
    let s = |name: &str, get: &dyn Fn(&StabilityRow) -> String| {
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
        cols.push(f(&format!("gamma_cert_{n}"), &|r| r.cert(c).gamma_cert));
        cols.push(f(&format!("gamma_cert_cross_term_{n}"), &|r| {
            r.cert(c).gamma_cert_cross_term
        }));
    }
    cols.push(f("lyapunov_residual", &|r| r.lyapunov_residual));
    cols.push(f("gamma_star", &|r| r.gamma_star));
    cols.push(f("gamma_star_error_model", &|r| r.gamma_star_error_model));
    cols.push(b("within_cert_but_unstable", &|r| {
        r.within_cert_but_unstable()
    }));
    // The simulated loop, beside the theory model above.
    let ob = |name: &str, get: &dyn Fn(&StabilityRow) -> Option<bool>| {
        Column::new(
            name.into(),
            rows.iter().map(get).collect::<Vec<Option<bool>>>(),
        )
    };
    cols.push(f("loop_rho", &|r| r.loop_rho));
    cols.push(f("loop_decay_rate_sim", &|r| r.loop_decay_rate_sim));
    cols.push(b("loop_stable_linear", &|r| r.loop_stable_linear()));
    cols.push(ob("loop_stable_sim", &|r| r.loop_stable_sim));
    cols.push(ob("loop_diverged_sim", &|r| r.loop_diverged_sim));
    cols.push(f("loop_gamma_star", &|r| r.loop_gamma_star));
    cols.push(f("loop_gamma_cert_paper_form", &|r| {
        r.loop_gamma_cert_paper_form
    }));
    cols.push(f("loop_gamma_cert_cross_term", &|r| {
        r.loop_gamma_cert_cross_term
    }));
    let fixed: Vec<String> = cols.iter().map(|c| c.name().to_string()).collect();
    let fixed: Vec<&str> = fixed.iter().map(String::as_str).collect();
    let point_of_row: Vec<usize> = rows.iter().map(|r| r.index).collect();
    cols.extend(SweptColumns::of(axes, points, &fixed).columns(&point_of_row));
    cols
}

/// The boundaries of every (case, Δt) as a Markdown table followed by the findings it
/// supports (`boundaries.md`, and the generated block of docs/theory.md): the theory model's
/// certificate, boundary and simulated instability beside the simulated loop's boundary,
/// bounds and simulated divergence.
pub fn boundaries_md(boundaries: &[Boundary], findings: &BoundaryFindings) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "| case | Δt | Δt/(2/λ_max) | model γ_cert | model γ* | model: first unstable γ simulated | model: certified but unstable | loop γ* | loop paper-form bound | loop proven bound | loop: first non-decaying γ simulated | loop: paper-form bound certifies unstable γ |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    let first = |firsts: &[FirstGamma]| {
        firsts
            .iter()
            .map(|f| {
                let g = f
                    .gamma
                    .map_or_else(|| "none".to_string(), |g| format!("{g:.2}"));
                format!("M = {}: {g}", f.m)
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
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
    for b in boundaries {
        let _ = writeln!(
            md,
            "| {} | {:.4} | {:.3} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            b.case,
            b.dt,
            b.dt_fraction,
            num(b.gamma_cert),
            num(b.gamma_star),
            first(&b.model_first_unstable),
            yes_no(b.model_certified_unstable),
            num(b.loop_gamma_star),
            num(b.loop_gamma_cert_paper_form),
            num(b.loop_gamma_cert_cross_term),
            first(&b.loop_first_non_decaying),
            yes_no(b.loop_certified_unstable),
        );
    }
    md.push('\n');
    md.push_str(&findings_md(boundaries, findings));
    md
}

/// The findings as generated sentences.
fn findings_md(boundaries: &[Boundary], f: &BoundaryFindings) -> String {
    let label = |k: usize| {
        let b = &boundaries[k];
        format!("{} at Δt/(2/λ_max) = {:.3}", b.case, b.dt_fraction)
    };
    let mut out = String::new();
    let n = f.cases;
    let wrong: Vec<String> = f
        .model_certifies_unstable
        .iter()
        .map(|&k| label(k))
        .collect();
    out.push_str(&format!(
        "- Theory model: the paper's bound certifies a linearly unstable γ in {} of {n} cases{}.\n",
        wrong.len(),
        if wrong.is_empty() {
            String::new()
        } else {
            format!(" ({})", wrong.join("; "))
        }
    ));
    if let Some((lo, hi)) = f.ratio_range {
        out.push_str(&format!(
            "- Theory model, where the bound holds: γ*/γ_cert from {:.2} ({}) to {:.2} ({}).\n",
            lo.0,
            label(lo.1),
            hi.0,
            label(hi.1)
        ));
    }
    let (smin, smax) = f.loop_gamma_star_range;
    out.push_str(&format!(
        "- Simulated loop: γ* from {smin:.6} to {smax:.6} over the {n} cases.\n"
    ));
    out.push_str(&format!(
        "- Simulated loop: the paper's bound in the loop's terms certifies a linearly unstable γ in {} of {n} cases; the proven bound lies below γ* in {} of {n}.\n",
        f.loop_certifies_unstable, f.proven_below
    ));
    out
}

/// Upper end of the plotted y range: beyond it every curve just says "diverges".
const Y_CLIP: f64 = 1.5;

/// One figure per (case, Δt), SVG and PNG: the theory model's ρ(Γ − γP) and simulated rate,
/// and the simulated loop's ρ(J(γ)) and simulated rate, against γ at every swept M, the
/// stability boundary ρ = 1, and γ_cert and both boundaries γ* marked. A (case, Δt) with
/// fewer than two γ at its first M has no figure.
pub fn write_figures(rows: &[StabilityRow], staging: &Staging) -> Result<()> {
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
            let mut g: Vec<&StabilityRow> = rows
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
        // The linearisation does not depend on M (it only enters through Δ). It is drawn as
        // a wide translucent halo under the simulated rates, which often lie right on it.
        let mut curves = vec![Curve {
            halo: true,
            ..Curve::new(
                "ρ(Γ − γP), theory model, linearised",
                g.iter()
                    .map(|r| (r.gamma, r.rho_linear.min(Y_CLIP)))
                    .collect(),
            )
        }];
        for &m in &ms {
            curves.push(Curve::new(
                format!("theory model's simulated rate, M = {m}"),
                at(m)
                    .iter()
                    .filter(|r| r.decay_rate_sim.is_finite())
                    .map(|r| (r.gamma, r.decay_rate_sim.min(Y_CLIP)))
                    .collect(),
            ));
        }
        curves.push(Curve {
            halo: true,
            ..Curve::new(
                "ρ(J(γ)), simulated loop, linearised",
                g.iter()
                    .map(|r| (r.gamma, r.loop_rho.min(Y_CLIP)))
                    .collect(),
            )
        });
        for &m in &ms {
            curves.push(Curve::new(
                format!("simulated loop's rate, M = {m}"),
                at(m)
                    .iter()
                    .filter(|r| r.loop_decay_rate_sim.is_finite())
                    .map(|r| (r.gamma, r.loop_decay_rate_sim.min(Y_CLIP)))
                    .collect(),
            ));
        }
        let r0 = g[0];
        let mut markers = Vec::new();
        let gc = r0.gamma_cert();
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
        let stem = staging.path(&figure_stem(case, dt));
        let panel = Panel {
            curves,
            note: "no finite rate".into(),
            ..Panel::default()
        };
        panel_chart(
            &stem,
            &PanelChart {
                title: &format!("{case}, Δt = {dt:.4}"),
                subtitle: &format!(
                    "per-step growth factor of ‖z‖ · wide pale lines: linearisations · values above {Y_CLIP} clipped"
                ),
                x_label: "γ (hallucination gain)",
                y_label: "per-step factor ρ",
                columns: 1,
                shared_y: true,
                markers: &markers,
                h_lines: &[HLine {
                    y: 1.0,
                    label: "ρ = 1: stability boundary".into(),
                }],
                panels: std::slice::from_ref(&panel),
                y_bounds: Bounds::NON_NEGATIVE,
                ..PanelChart::default()
            },
        )?;
    }
    Ok(())
}

/// File stem of the figure of one (case, Δt).
fn figure_stem(case: &str, dt: f64) -> String {
    sanitize(&format!("{case}_dt{dt:.4}"))
}

/// Longest figure file name (most filesystems allow 255 bytes).
const MAX_FILE_NAME: usize = 240;

/// Checks, before anything is computed, that every figure file name fits the filesystem and
/// that no two (case, Δt) share one (labels that differ only in characters replaced by `_`).
/// `points` are each point's name, case label and Δt; the error names the point.
pub fn check_figure_names<'a>(
    points: impl IntoIterator<Item = (&'a str, &'a str, f64)>,
) -> Result<(), ConfigError> {
    let mut seen: BTreeMap<String, (String, u64)> = BTreeMap::new();
    for (name, case, dt) in points {
        let stem = figure_stem(case, dt);
        let len = stem.len() + ".svg".len();
        if len > MAX_FILE_NAME {
            return Err(ConfigError::new(
                name,
                format!(
                    "its plot file name \"{stem}.svg\" is {len} bytes, at most {MAX_FILE_NAME}; shorten the axis labels"
                ),
            ));
        }
        let id = (case.to_string(), dt.to_bits());
        match seen.get(&stem) {
            Some(other) if *other != id => {
                return Err(ConfigError::new(
                    name,
                    format!(
                        "cases \"{}\" and \"{case}\" would share the plot file \"{stem}.svg\"; give them distinct labels",
                        other.0
                    ),
                ));
            }
            _ => {
                seen.insert(stem, id);
            }
        }
    }
    Ok(())
}
