//! `summary.md` of a sweep: per metric a table of points by method, with the best method.

use sosh_study::Experiment;
use sosh_study::{Metric, MetricRow, Source, best_of};

/// Short number text: 3 significant digits, scientific outside [1e-3, 1e4).
fn short_number(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e4).contains(&a) {
        return format!("{v:.1e}");
    }
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

fn fmt_v(v: f64) -> String {
    if v.is_nan() {
        "–".into()
    } else if v.is_infinite() {
        "never".into()
    } else {
        short_number(v)
    }
}

/// The best method of a point (whose experiment is `exp` and metric rows `rows`) for
/// `metric` by [`best_of`], with its ties: `name`, `name (tie: a, b)` or
/// `none (all diverged)`.
pub fn winner_text(exp: &Experiment, rows: &[MetricRow], metric: Metric) -> String {
    let Some(b) = best_of(exp, rows, metric) else {
        return "none (all diverged)".into();
    };
    let name = |m: usize| exp.methods[m].name();
    if b.ties.is_empty() {
        name(b.best)
    } else {
        let ties: Vec<String> = b.ties.iter().map(|&m| name(m)).collect();
        format!("{} (tie: {})", name(b.best), ties.join(", "))
    }
}

/// Largest number of points listed in summary.md tables.
const MD_POINTS: usize = 200;

/// Renders summary.md: per metric a table of points by method, each value with its
/// interval, and for the metrics that rank methods the best one ([`winner_text`]).
pub fn render_markdown(src: &Source, exps: &[Experiment], rows: &[Vec<MetricRow>]) -> String {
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
    s.push_str("Values: V100, Vinf, AUC and T1 are the metrics of the trial-mean curve with a bootstrap 95% interval; `diverged` is the fraction of diverged trials (a trial diverges when a coordinate of an agent's state leaves ±`divergence_bound` or stops being finite; V itself is not bounded, so a large V∞ can come with no diverged trial); `detected`, `delay` (steps) and `false_alarms` (per agent-step) are trial means with a Student-t 95% interval clipped to what the metric can take (fractions to [0, 1], delays to ≥ 0). Oracles are marked †.\n\n");
    let methods: Vec<String> = e0.methods.iter().map(|m| m.name()).collect();
    let same_methods = exps.iter().all(|e| {
        e.methods
            .iter()
            .map(|m| m.name())
            .eq(methods.iter().cloned())
    });
    let header_axes: Vec<String> = plan.axes.iter().map(|a| a.paths.join(" + ")).collect();
    for q in Metric::ALL {
        if !rows.iter().flatten().any(|r| r.metric == q) {
            continue;
        }
        s.push_str(&format!("## {q}\n\n"));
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
            if q.ranks_methods() {
                s.push_str(" best |");
            }
            s.push('\n');
            s.push_str(&format!(
                "|{}\n",
                "---|".repeat(header_axes.len() + cols.len() + usize::from(q.ranks_methods()))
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
                    src.point_text(p),
                    cells.join(" | ")
                ));
                if q.ranks_methods() {
                    s.push_str(&format!(" {} |", winner_text(&exps[p], r, q)));
                }
                s.push('\n');
            }
        } else {
            s.push_str("| point | method | value | interval |\n|---|---|---|---|\n");
            for (p, r) in rows.iter().enumerate().take(MD_POINTS) {
                for x in r.iter().filter(|x| x.metric == q) {
                    s.push_str(&format!(
                        "| {} | {} | {} | [{}, {}] |\n",
                        src.point_text(p),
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
