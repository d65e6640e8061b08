//! `findings.md` of a sweep, rendered from [`sosh_study::Findings`]: values to three
//! significant digits, spans of first-axis values, the thresholds as sentences.

use sosh_study::{Findings, MetricFindings, Source, Threshold, Trend, value_text};

/// Largest number of value combinations of the axes after the first listed in findings.md.
pub const FINDINGS_GROUPS: usize = 100;

/// A value to three significant digits: fixed for 1e-3 <= |v| < 1e4, else scientific
/// (`7.03e-5`), trailing zeros dropped; NaN is `–` and +∞ (T1 not reached) `never`.
pub fn sig3(v: f64) -> String {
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
pub fn spans(xs: &[String], on: &[bool]) -> String {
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

/// `from X on`, or `at every value` when it holds from the first.
fn from_text(xs: &[String], i: usize) -> String {
    if i == 0 {
        "at every value".into()
    } else {
        format!("from {} on", xs[i])
    }
}

/// A threshold as findings.md states it (`xs` the group's first-axis values).
fn threshold_text(t: &Threshold, xs: &[String]) -> String {
    match t {
        Threshold::FirstDiverged { at, value } => {
            format!("first diverged trials at {} ({})", xs[*at], sig3(*value))
        }
        Threshold::AllDiverge { from } => format!("all trials diverge {}", from_text(xs, *from)),
        Threshold::BelowOne { at, value } => {
            format!("below 1 first at {} ({})", xs[*at], sig3(*value))
        }
        Threshold::NothingDetected { from } => {
            format!("nothing detected {}", from_text(xs, *from))
        }
        Threshold::NoFalseAlarms { from } => format!("0 {}", from_text(xs, *from)),
        Threshold::AllTrialsDiverged { at } => {
            format!("all trials diverged at {}", spans(xs, at))
        }
        Threshold::NoValue { at } => format!("no value at {}", spans(xs, at)),
    }
}

/// The `## <metric>` section of findings.md (without its heading).
fn findings_section(src: &Source, findings: &Findings, mf: &MetricFindings) -> String {
    let plan = &src.plan;
    let x_name = plan.axes[0].paths.join(" + ");
    let metric = mf.metric;
    let label = metric.label();
    let mut s = label[..1].to_uppercase() + &label[1..];
    s.push_str(if metric.higher_is_better() {
        ", higher is better.\n\n"
    } else {
        ", lower is better.\n\n"
    });
    if mf.none_diverged {
        s.push_str("No trial diverged at any point.");
        return s;
    }
    let other_axes: Vec<String> = plan.axes[1..].iter().map(|a| a.paths.join(" + ")).collect();
    let mut header = other_axes.clone();
    let (first, last) = findings
        .groups
        .first()
        .map_or((String::new(), String::new()), |g| {
            (g.xs[0].clone(), g.xs[g.xs.len() - 1].clone())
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
    let mut best_lines = Vec::new();
    for (g, gf) in findings.groups.iter().zip(&mf.groups) {
        let xs = &g.xs;
        for m in &gf.methods {
            let constant = m.trend == Some(Trend::Constant);
            let extreme = |e: Option<(usize, f64)>| match e {
                None => "–".to_string(),
                Some((_, v)) if constant => sig3(v),
                Some((i, v)) => format!("{} ({})", sig3(v), xs[i]),
            };
            let thresholds: Vec<String> =
                m.thresholds.iter().map(|t| threshold_text(t, xs)).collect();
            let mut line: Vec<String> = g.label.clone();
            line.extend([
                format!("{}{}", m.name, if m.oracle { "†" } else { "" }),
                sig3(m.values[0]),
                sig3(m.values[m.values.len() - 1]),
                extreme(m.min),
                extreme(m.max),
                m.trend.map_or("–", Trend::text).into(),
                thresholds.join("; "),
            ]);
            s.push_str(&format!("| {} |\n", line.join(" | ")));
        }
        if let Some(runs) = &gf.best {
            let runs: Vec<String> = runs
                .iter()
                .map(|r| {
                    let at: Vec<bool> = (0..xs.len())
                        .map(|k| (r.first..=r.last).contains(&k))
                        .collect();
                    let who = match &r.methods {
                        None => "no non-oracle value (all diverged)".to_string(),
                        Some(set) if set.len() == 1 => set[0].clone(),
                        Some(set) => format!("tie of {}", set.join(", ")),
                    };
                    format!("{}: {who}", spans(xs, &at))
                })
                .collect();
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
    if mf.omitted {
        s.push_str(&format!(
            "\nRows not listed: no diverged trial at any value of `{x_name}`.\n"
        ));
    }
    if findings.groups.len() > mf.groups.len() {
        s.push_str(&format!(
            "\n({} more values of `{}` in summary.parquet.)\n",
            findings.groups.len() - mf.groups.len(),
            other_axes.join("`, `")
        ));
    }
    if !best_lines.is_empty() {
        s.push_str(&format!(
            "\nBest along `{x_name}` (the non-oracle method with the lowest value; methods whose interval overlaps it tie):\n\n{}\n",
            best_lines.join("\n")
        ));
    }
    s.trim_end().to_string()
}

/// Renders findings.md: per metric of the sweep, where each method starts and ends along the
/// first axis, its range, trend and thresholds, and the best method per point by
/// summary.md's rule ([`best_of`](sosh_study::best_of)), all from `findings`.
pub fn render_findings(src: &Source, findings: &Findings) -> String {
    let plan = &src.plan;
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
    for mf in &findings.metrics {
        let body = findings_section(src, findings, mf);
        s.push_str(&format!("\n## {}\n\n{body}\n", mf.metric));
    }
    s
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
    fn spans_and_thresholds_as_text() {
        let xs: Vec<String> = ["1", "2", "3", "4", "5"].map(String::from).into();
        assert_eq!(spans(&xs, &[true, true, false, true, false]), "1–2, 4");
        assert_eq!(spans(&xs, &[true; 5]), "every value");
        assert_eq!(spans(&xs, &[false, false, false, false, true]), "5");
        assert_eq!(from_text(&xs, 0), "at every value");
        assert_eq!(from_text(&xs, 3), "from 4 on");
        let text = |t: Threshold| threshold_text(&t, &xs);
        assert_eq!(
            text(Threshold::FirstDiverged { at: 1, value: 0.1 }),
            "first diverged trials at 2 (0.1)"
        );
        assert_eq!(
            text(Threshold::AllDiverge { from: 2 }),
            "all trials diverge from 3 on"
        );
        assert_eq!(
            text(Threshold::BelowOne { at: 1, value: 0.5 }),
            "below 1 first at 2 (0.5)"
        );
        assert_eq!(
            text(Threshold::NothingDetected { from: 0 }),
            "nothing detected at every value"
        );
        assert_eq!(text(Threshold::NoFalseAlarms { from: 4 }), "0 from 5 on");
        assert_eq!(
            text(Threshold::AllTrialsDiverged {
                at: vec![false, true, true, false, false]
            }),
            "all trials diverged at 2–3"
        );
        assert_eq!(
            text(Threshold::NoValue {
                at: vec![false, false, false, false, true]
            }),
            "no value at 5"
        );
    }
}
