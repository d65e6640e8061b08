//! Detection outputs of `cargo xtask run` for configs with a `[detection]` section: detection
//! delays, false alarms and missed detections per scenario and method, formation error over
//! time with the attack onset marked, and a κ sweep (ROC: detection rate against false-alarm
//! rate; detection delay against κ).
//!
//! Files (next to the standard outputs): `detection.parquet` (one row per scenario × method),
//! `detection_events.parquet` (one row per trial × attacked agent × normal neighbour),
//! `scenario_curves.parquet` (trial-mean `V[k]` and its interquartile range over trials per
//! scenario × method), `roc.parquet`, `detection.md`, `formation_error_<scenario>.{svg,png}`,
//! `roc.{svg,png}` and `detection_delay.{svg,png}`. The command line refreshes the generated
//! block of `docs/detection.md` from `detection.md` ([`demote`]) when it writes
//! `results/detect`.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context;
use polars::prelude::Column;
use sosh_config::spec::DetectionSpec;
use sosh_study::Experiment;
use sosh_study::detection::{ATTACK_FREE, AlarmsOrDelays, DetectionStudy, Row, Scenario};

use crate::export::write_parquet;
use crate::plot::{self, Bounds, Curve, Panel, PanelChart};

/// Writes the detection study's outputs (detection delays, false alarms, ROC) of `exp`, as
/// `sosh_study::DetectionStudy::run` computed them, and returns a one-line-per-row summary.
pub fn write_outputs(
    exp: &Experiment,
    study: &DetectionStudy,
    out: &Path,
) -> anyhow::Result<String> {
    let (Some(info), Some(spec)) = (&exp.detection, &exp.config.detection) else {
        anyhow::bail!("a detection study of an experiment without [detection]");
    };
    let DetectionStudy {
        scenarios,
        scenario_experiments,
        rows,
        roc,
        roc_method,
        calibration: cal,
    } = study;
    write_detection_table(&out.join("detection.parquet"), rows)?;
    write_events(&out.join("detection_events.parquet"), scenarios)?;
    write_scenario_curves(&out.join("scenario_curves.parquet"), scenarios)?;
    let roc_method_name = roc_method
        .map(|m| exp.methods[m].name())
        .unwrap_or_default();
    write_roc(
        &out.join("roc.parquet"),
        roc,
        &roc_method_name,
        cal.as_ref(),
        spec,
    )?;
    let scenario_exps = std::iter::once(exp).chain(scenario_experiments.iter());
    for (s, e) in scenarios.iter().zip(scenario_exps) {
        crate::figures::error_curves(
            &out.join(format!("formation_error_{}", s.label)),
            &format!("Formation error, {} ({} trials)", s.label, e.config.trials),
            e,
            &s.outcomes,
            &s.summaries,
        )?;
    }
    plot_roc(&out.join("roc"), roc, &roc_method_name)?;
    plot_delays(&out.join("detection_delay"), roc, &roc_method_name)?;
    let md = render_markdown(exp, info, spec, rows, roc, &roc_method_name, cal.as_ref());
    std::fs::write(out.join("detection.md"), &md).context("writing detection.md")?;
    Ok(summary_lines(rows))
}

/// A detection.md as docs/detection.md quotes it in its `detection` block: every heading one
/// level lower.
pub fn demote(md: &str) -> String {
    md.lines()
        .map(|l| {
            if l.starts_with('#') {
                format!("#{l}")
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
        + "\n"
}

fn write_detection_table(path: &Path, rows: &[Row]) -> anyhow::Result<()> {
    let s = |f: fn(&Row) -> String| rows.iter().map(f).collect::<Vec<String>>();
    let f = |f: fn(&Row) -> f64| rows.iter().map(f).collect::<Vec<f64>>();
    let u = |f: fn(&Row) -> usize| rows.iter().map(|r| f(r) as u32).collect::<Vec<u32>>();
    write_parquet(
        path,
        vec![
            Column::new("scenario".into(), s(|r| r.scenario.clone())),
            Column::new("attack_kind".into(), s(|r| r.kind.clone())),
            Column::new("method".into(), s(|r| r.method.clone())),
            Column::new(
                "detecting".into(),
                rows.iter().map(|r| r.detecting).collect::<Vec<bool>>(),
            ),
            Column::new(
                "oracle".into(),
                rows.iter().map(|r| r.oracle).collect::<Vec<bool>>(),
            ),
            Column::new("pairs".into(), u(|r| r.pairs)),
            Column::new("detected".into(), u(|r| r.detected)),
            Column::new("missed".into(), u(|r| r.pairs - r.detected)),
            Column::new("within_one_step".into(), u(|r| r.within_one)),
            Column::new("delay_mean".into(), f(|r| r.delay_mean)),
            Column::new("delay_median".into(), f(|r| r.delay_median)),
            Column::new("delay_max".into(), f(|r| r.delay_max)),
            Column::new("false_alarms_per_link_step".into(), f(|r| r.fa_link)),
            Column::new("false_alarms_per_agent_step".into(), f(|r| r.fa_agent)),
            Column::new(
                "false_alarms_per_agent_step_pre_onset".into(),
                f(|r| r.fa_pre_onset),
            ),
            Column::new("V100".into(), f(|r| r.v100)),
            Column::new("Vinf".into(), f(|r| r.vinf)),
            Column::new("AUC".into(), f(|r| r.auc)),
            Column::new("diverged".into(), u(|r| r.diverged)),
        ],
    )
}

fn write_events(path: &Path, scenarios: &[Scenario]) -> anyhow::Result<()> {
    let (mut sc, mut me, mut tr, mut at, mut ob, mut on, mut de) =
        (vec![], vec![], vec![], vec![], vec![], vec![], vec![]);
    for s in scenarios {
        for o in &s.outcomes {
            for d in &o.detections {
                sc.push(s.label.clone());
                me.push(s.names[o.method].clone());
                tr.push(o.trial as u32);
                at.push(d.attacker as u32);
                ob.push(d.observer as u32);
                on.push(d.onset as u32);
                de.push(d.detected_at.map(|k| k as u32));
            }
        }
    }
    write_parquet(
        path,
        vec![
            Column::new("scenario".into(), sc),
            Column::new("method".into(), me),
            Column::new("trial".into(), tr),
            Column::new("attacker".into(), at),
            Column::new("observer".into(), ob),
            Column::new("onset".into(), on),
            Column::new("detected_at".into(), de),
        ],
    )
}

fn write_scenario_curves(path: &Path, scenarios: &[Scenario]) -> anyhow::Result<()> {
    let (mut sc, mut me, mut ks, mut vs) = (vec![], vec![], vec![], vec![]);
    let (mut q1, mut q3) = (vec![], vec![]);
    for s in scenarios {
        for (i, m) in s.summaries.iter().enumerate() {
            let band = crate::figures::iqr_band(&s.outcomes, i);
            for (k, v) in m.mean_curve.iter().enumerate() {
                sc.push(s.label.clone());
                me.push(m.name.clone());
                ks.push(k as u32);
                vs.push(*v);
                q1.push(band.get(k).map(|b| b.0));
                q3.push(band.get(k).map(|b| b.1));
            }
        }
    }
    write_parquet(
        path,
        vec![
            Column::new("scenario".into(), sc),
            Column::new("method".into(), me),
            Column::new("k".into(), ks),
            Column::new("V_mean".into(), vs),
            Column::new("V_q1".into(), q1),
            Column::new("V_q3".into(), q3),
        ],
    )
}

fn write_roc(
    path: &Path,
    roc: &[(f64, String, AlarmsOrDelays)],
    method: &str,
    cal: Option<&sosh_detect::Calibration>,
    spec: &DetectionSpec,
) -> anyhow::Result<()> {
    let in_sample = |k: f64| {
        cal.map_or(f64::NAN, |c| {
            c.false_alarm_rates(k, spec.floor).per_link_step
        })
    };
    write_parquet(
        path,
        vec![
            Column::new(
                "kappa".into(),
                roc.iter().map(|r| r.0).collect::<Vec<f64>>(),
            ),
            Column::new(
                "scenario".into(),
                roc.iter().map(|r| r.1.clone()).collect::<Vec<String>>(),
            ),
            Column::new("method".into(), vec![method.to_string(); roc.len()]),
            Column::new(
                "in_sample_false_alarms_per_link_step".into(),
                roc.iter().map(|r| in_sample(r.0)).collect::<Vec<f64>>(),
            ),
            Column::new(
                "false_alarms_per_link_step".into(),
                roc.iter().map(|r| r.2.fa_link).collect::<Vec<f64>>(),
            ),
            Column::new(
                "false_alarms_per_agent_step".into(),
                roc.iter().map(|r| r.2.fa_agent).collect::<Vec<f64>>(),
            ),
            Column::new(
                "pairs".into(),
                roc.iter().map(|r| r.2.pairs as u32).collect::<Vec<u32>>(),
            ),
            Column::new(
                "detected".into(),
                roc.iter()
                    .map(|r| r.2.detected as u32)
                    .collect::<Vec<u32>>(),
            ),
            Column::new(
                "delay_mean".into(),
                roc.iter().map(|r| r.2.delay_mean).collect::<Vec<f64>>(),
            ),
            Column::new(
                "delay_max".into(),
                roc.iter().map(|r| r.2.delay_max).collect::<Vec<f64>>(),
            ),
        ],
    )
}

/// Attack scenarios of a κ sweep in order of first appearance, and the attack-free
/// false-alarm rate per agent-step at each κ.
fn sweep_axes(roc: &[(f64, String, AlarmsOrDelays)]) -> (Vec<String>, impl Fn(f64) -> f64 + '_) {
    let mut labels: Vec<String> = Vec::new();
    for r in roc {
        if r.1 != ATTACK_FREE && !labels.contains(&r.1) {
            labels.push(r.1.clone());
        }
    }
    let free = move |k: f64| {
        roc.iter()
            .find(|r| r.0 == k && r.1 == ATTACK_FREE)
            .map_or(f64::NAN, |r| r.2.fa_agent)
    };
    (labels, free)
}

/// ROC: detection rate (detected / attacked-neighbour pairs) against the attack-free
/// false-alarm rate, one point per κ labelled with it, one panel per attack scenario.
fn plot_roc(
    stem: &Path,
    roc: &[(f64, String, AlarmsOrDelays)],
    method: &str,
) -> anyhow::Result<()> {
    if roc.is_empty() {
        return Ok(());
    }
    let (labels, free) = sweep_axes(roc);
    let panels: Vec<Panel> = labels
        .iter()
        .map(|l| {
            let pts: Vec<&(f64, String, AlarmsOrDelays)> =
                roc.iter().filter(|r| &r.1 == l && r.2.pairs > 0).collect();
            Panel {
                title: l.clone(),
                curves: vec![Curve {
                    point_labels: pts.iter().map(|r| format!("κ={}", r.0)).collect(),
                    ..Curve::new(
                        "",
                        pts.iter()
                            .map(|r| (free(r.0), r.2.detected as f64 / r.2.pairs as f64))
                            .collect(),
                    )
                }],
                note: "no attacked links".into(),
            }
        })
        .collect();
    plot::panel_chart(
        stem,
        &PanelChart {
            title: &format!("Detection ROC over κ ({method})"),
            subtitle: "one point per threshold δ = r̄ + κσ; false alarms from the attack-free run",
            x_label: "false-alarm rate (alarms per agent-step, attack-free)",
            y_label: "detection rate",
            columns: 2,
            shared_y: true,
            panels: &panels,
            y_bounds: Bounds::FRACTION,
            ..PanelChart::default()
        },
    )
}

/// Mean detection delay against κ, one panel per attack scenario with its own y range, so
/// scenarios detected at the onset step (delay 0) stay visible.
fn plot_delays(
    stem: &Path,
    roc: &[(f64, String, AlarmsOrDelays)],
    method: &str,
) -> anyhow::Result<()> {
    if roc.is_empty() {
        return Ok(());
    }
    let (labels, _) = sweep_axes(roc);
    let panels: Vec<Panel> = labels
        .iter()
        .map(|l| {
            let rows = || roc.iter().filter(|r| &r.1 == l);
            // A κ without a detection has no delay: its gap in the curve is named.
            let missed: Vec<String> = rows()
                .filter(|r| r.2.detected == 0)
                .map(|r| r.0.to_string())
                .collect();
            let title = if missed.is_empty() || missed.len() == rows().count() {
                l.clone()
            } else {
                format!("{l} (not detected at κ = {})", missed.join(", "))
            };
            Panel {
                title,
                curves: vec![Curve::new(
                    "",
                    rows()
                        .filter(|r| r.2.detected > 0)
                        .map(|r| (r.0, r.2.delay_mean))
                        .collect(),
                )],
                note: "not detected at any κ".into(),
            }
        })
        .collect();
    plot::panel_chart(
        stem,
        &PanelChart {
            title: &format!("Detection delay over κ ({method})"),
            subtitle: "mean steps from attack onset to the flag, over detected pairs (0 = at onset)",
            x_label: "κ (threshold δ = r̄ + κσ)",
            y_label: "delay (steps)",
            columns: 2,
            shared_y: false,
            panels: &panels,
            y_bounds: Bounds::NON_NEGATIVE,
            ..PanelChart::default()
        },
    )
}

/// A value of detection.md, `—` when undefined (NaN) or not finite.
fn fmt_v(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.3e}")
    } else {
        "—".into()
    }
}
fn fmt_r(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.5}")
    } else {
        "—".into()
    }
}
fn fmt_d(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.2}")
    } else {
        "—".into()
    }
}

/// The range of the link thresholds `d` at `kappa`, or that there are none (a graph
/// without links).
fn link_thresholds_line(d: &[f64], kappa: f64) -> String {
    let lo = d.iter().copied().reduce(f64::min);
    let hi = d.iter().copied().reduce(f64::max);
    match (lo, hi) {
        (Some(lo), Some(hi)) => format!(
            "Link thresholds δ_ij at κ = {kappa}: {} to {}.",
            fmt_r(lo),
            fmt_r(hi)
        ),
        _ => "No link thresholds: the graph has no links.".to_string(),
    }
}

/// `detection.md`: the setup and calibration, a table per scenario, and the κ sweep.
fn render_markdown(
    exp: &Experiment,
    info: &sosh_config::spec::DetectionInfo,
    spec: &DetectionSpec,
    rows: &[Row],
    roc: &[(f64, String, AlarmsOrDelays)],
    roc_method: &str,
    cal: Option<&sosh_detect::Calibration>,
) -> String {
    let mut s = String::new();
    write_setup(&mut s, exp, info, spec);
    write_scenarios(&mut s, rows);
    if !roc.is_empty() {
        write_kappa_sweep(&mut s, roc, roc_method, cal, spec);
    }
    s
}

/// The title, the run's setup line and the calibration section of `detection.md`.
fn write_setup(
    s: &mut String,
    exp: &Experiment,
    info: &sosh_config::spec::DetectionInfo,
    spec: &DetectionSpec,
) {
    let c = &exp.config;
    let _ = writeln!(s, "# Detection results: {}\n", c.name);
    let _ = writeln!(
        s,
        "{} trials per scenario, {} steps, seed {}; predictor `{}`, κ = {}, flag rule `{}`, warm-up {}, reconnect {}; thresholds: {}.\n",
        c.trials,
        c.steps,
        c.seed,
        spec.predictor,
        spec.kappa,
        spec.flag_rule,
        info.setup.warm_up,
        spec.reconnect
            .map_or("never (latching)".into(), |m| format!(
                "after {m} agreeing steps"
            )),
        info.source
    );
    let _ = writeln!(s, "## Calibration\n");
    if let Some(r) = info.in_sample {
        let _ = writeln!(
            s,
            "In-sample false alarms of the calibration at κ = {}: {} per link-step ({} link-steps), {} per agent-step (any link), {} per agent-step for the paper's agent-sum test r_i > δ_i.\n",
            spec.kappa,
            fmt_r(r.per_link_step),
            r.link_steps,
            fmt_r(r.per_agent_step),
            fmt_r(r.agent_sum_per_agent_step)
        );
    }
    if let Some(th) = info.setup.thresholds.as_deref() {
        let d: Vec<f64> = th
            .links
            .iter()
            .map(|l| l.stats.threshold(spec.kappa, spec.floor))
            .collect();
        let _ = writeln!(s, "{}\n", link_thresholds_line(&d, spec.kappa));
    }
}

/// The scenarios section of `detection.md`: per scenario (in order of first appearance) a
/// table of its methods.
fn write_scenarios(s: &mut String, rows: &[Row]) {
    let mut labels: Vec<&str> = Vec::new();
    for r in rows {
        if !labels.contains(&r.scenario.as_str()) {
            labels.push(&r.scenario);
        }
    }
    let _ = writeln!(s, "## Scenarios\n");
    let _ = writeln!(
        s,
        "Detected: normal neighbours of an attacked agent that flagged it at or after onset, out of all such pairs; delay = steps from onset to the flag (0 = at the onset step). False alarms: alarms on broadcasts that were not spoofed at that step, per tested agent-step (any link) and per tested link-step; \"pre-onset\" counts only steps before the onset. Oracles are marked †.\n"
    );
    for l in labels {
        let _ = writeln!(s, "### {l}\n");
        let _ = writeln!(
            s,
            "| method | V100 | Vinf | AUC | detected | within 1 step | delay mean | delay max | FA/agent-step pre-onset | FA/agent-step | FA/link-step | diverged |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|");
        for r in rows.iter().filter(|r| r.scenario == l) {
            write_scenario_row(s, r);
        }
        let _ = writeln!(s);
    }
}

/// One method's row of a scenario table; detection cells are `—` for a method that does
/// not detect.
fn write_scenario_row(s: &mut String, r: &Row) {
    let name = if r.oracle {
        format!("{} †", r.method)
    } else {
        r.method.clone()
    };
    let det = |x: String| if r.detecting { x } else { "—".into() };
    let _ = writeln!(
        s,
        "| {name} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
        fmt_v(r.v100),
        fmt_v(r.vinf),
        fmt_d(r.auc),
        det(format!("{}/{}", r.detected, r.pairs)),
        det(format!("{}/{}", r.within_one, r.pairs)),
        det(fmt_d(r.delay_mean)),
        det(fmt_d(r.delay_max)),
        det(fmt_r(r.fa_pre_onset)),
        det(fmt_r(r.fa_agent)),
        det(fmt_r(r.fa_link)),
        r.diverged
    );
}

/// The κ sweep section of `detection.md` (for a non-empty `roc`): per κ the attack-free
/// false alarms beside the calibration's in-sample rate, and per attack scenario the
/// detected pairs and mean delay.
fn write_kappa_sweep(
    s: &mut String,
    roc: &[(f64, String, AlarmsOrDelays)],
    roc_method: &str,
    cal: Option<&sosh_detect::Calibration>,
    spec: &DetectionSpec,
) {
    let _ = writeln!(s, "## κ sweep ({roc_method})\n");
    let _ = writeln!(
        s,
        "Attack-free false alarms (in-sample calibration rate beside the observed one) and, per attack scenario, detected pairs and mean delay.\n"
    );
    let (scen, _) = sweep_axes(roc);
    let _ = write!(
        s,
        "| κ | in-sample FA/link-step | FA/link-step | FA/agent-step |"
    );
    for l in &scen {
        let _ = write!(s, " {l} |");
    }
    let _ = writeln!(s);
    let _ = writeln!(s, "|{}", "---|".repeat(4 + scen.len()));
    let mut kappas: Vec<f64> = roc.iter().map(|r| r.0).collect();
    kappas.dedup();
    for k in kappas {
        let free = roc.iter().find(|r| r.0 == k && r.1 == ATTACK_FREE);
        let ins = cal.map_or(f64::NAN, |c| {
            c.false_alarm_rates(k, spec.floor).per_link_step
        });
        let _ = write!(
            s,
            "| {k} | {} | {} | {} |",
            fmt_r(ins),
            free.map_or("—".into(), |r| fmt_r(r.2.fa_link)),
            free.map_or("—".into(), |r| fmt_r(r.2.fa_agent))
        );
        for l in &scen {
            let p = roc.iter().find(|r| r.0 == k && r.1 == *l);
            let _ = write!(
                s,
                " {} |",
                p.map_or("—".into(), |r| format!(
                    "{}/{}, {}",
                    r.2.detected,
                    r.2.pairs,
                    fmt_d(r.2.delay_mean)
                ))
            );
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(s);
}

fn summary_lines(rows: &[Row]) -> String {
    let mut s = String::new();
    for r in rows.iter().filter(|r| r.detecting) {
        let _ = writeln!(
            s,
            "{:<18} {:<20} Vinf={}  detected={}/{}  within1={}/{}  delay_mean={}  FA/link-step={}",
            r.scenario,
            r.method,
            fmt_v(r.vinf),
            r.detected,
            r.pairs,
            r.within_one,
            r.pairs,
            fmt_d(r.delay_mean),
            fmt_r(r.fa_link)
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_links_print_no_threshold_range_and_non_finite_values_print_a_dash() {
        let none = link_thresholds_line(&[], 3.0);
        assert_eq!(none, "No link thresholds: the graph has no links.");
        assert_eq!(
            link_thresholds_line(&[0.5, 0.25, 2.0], 3.0),
            "Link thresholds δ_ij at κ = 3: 0.25000 to 2.00000."
        );
        for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert_eq!(
                (fmt_v(v), fmt_r(v), fmt_d(v)),
                ("—".into(), "—".into(), "—".into())
            );
        }
        assert_eq!(fmt_d(1.5), "1.50");
    }
}
