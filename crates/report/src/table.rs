//! The Markdown report: our Table I beside the paper's, with Monte Carlo spread and verdicts.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context;
use sosh_config::files::parse_paper_table as parse_paper_table_named;
use sosh_config::spec::MethodSpec;
use sosh_config::spec::Metric;
use sosh_study::Experiment;
use sosh_study::MethodSummary;

/// The paper's Table I by row name (`none`, `sosh`, `wmsr`, `huber`), read from `path` (at
/// most [`sosh_config::MAX_INPUT_BYTES`], see [`sosh_config::read_input`]). Errors are
/// [`sosh_config::ConfigError`]s on one line naming the file and the key, e.g.
/// `table1.toml: sosh.AUC: must be finite, got inf`.
pub fn load_paper_table(path: &Path) -> anyhow::Result<BTreeMap<String, [f64; 4]>> {
    let text = sosh_config::read_input(path)?;
    Ok(parse_paper_table_named(&text, &path.display().to_string())?)
}

/// Parses a reference table in the format of `configs/table1.toml` (see [`PAPER_TABLE`]);
/// errors as [`load_paper_table`]'s, naming `paper table`.
pub fn parse_paper_table(text: &str) -> anyhow::Result<BTreeMap<String, [f64; 4]>> {
    Ok(parse_paper_table_named(text, "paper table")?)
}

/// The paper's Table I (`configs/table1.toml`), compiled in so that the comparison works
/// outside the checkout.
pub const PAPER_TABLE: &str = include_str!("../../../configs/table1.toml");

/// Which paper row a method of ours is compared with: `none`, the oracle SOSH, W-MSR (any
/// variant) and Huber have one; the SOSH pipeline and custom methods do not.
pub fn paper_row_for(method: &MethodSpec) -> Option<&'static str> {
    match method {
        MethodSpec::None => Some("none"),
        MethodSpec::SoshOracle { .. } => Some("sosh"),
        MethodSpec::Huber { .. } => Some("huber"),
        MethodSpec::Wmsr { .. } => Some("wmsr"),
        MethodSpec::Sosh { .. } | MethodSpec::Custom { .. } => None,
    }
}

/// Verdict of one cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// The paper's value lies within the spread of a 30-trial run.
    Consistent,
    /// It does not.
    Inconsistent,
}

/// Whether `paper` is consistent with our estimate `est` and bootstrap interval `(lo, hi)`.
///
/// The bootstrap interval is the spread of one Monte Carlo run; the paper's number is itself
/// one such run, so the difference of two runs has √2 times that spread. Printed values carry
/// seven significant digits, hence the relative slack of 5e-7.
pub fn verdict(paper: f64, est: f64, (lo, hi): (f64, f64)) -> Verdict {
    if paper.is_infinite() || est.is_infinite() || hi.is_infinite() {
        // T_1% "never": consistent only if both never, or ours sometimes never.
        return if paper.is_infinite() == est.is_infinite()
            || (paper.is_infinite() && hi.is_infinite())
            || (est.is_infinite() && paper >= lo)
        {
            Verdict::Consistent
        } else {
            Verdict::Inconsistent
        };
    }
    let slack = 5e-7 * paper.abs().max(est.abs());
    let low = est - std::f64::consts::SQRT_2 * (est - lo) - slack;
    let high = est + std::f64::consts::SQRT_2 * (hi - est) + slack;
    if (low..=high).contains(&paper) {
        Verdict::Consistent
    } else {
        Verdict::Inconsistent
    }
}

/// Formats a metric value: scientific for V, fixed for AUC, integer or "never" for T.
pub fn fmt_value(metric: Metric, v: f64) -> String {
    match metric {
        Metric::T1 if v.is_infinite() => "never".into(),
        Metric::T1 => format!("{}", v.round() as i64),
        Metric::Auc => format!("{v:.6}"),
        _ => sci(v),
    }
}

/// Like [`fmt_value`], but a mean of steps keeps one decimal (it is not a step).
fn fmt_spread(metric: Metric, v: f64) -> String {
    if metric == Metric::T1 && v.is_finite() {
        format!("{v:.1}")
    } else {
        fmt_value(metric, v)
    }
}

/// `1.440000e+00`, the paper's notation (Rust's `{:e}` would print `1.44e0`).
fn sci(v: f64) -> String {
    let s = format!("{v:.6e}");
    match s.split_once('e') {
        Some((mantissa, exp)) => {
            let e: i32 = exp.parse().unwrap_or(0);
            let sign = if e < 0 { '-' } else { '+' };
            format!("{mantissa}e{sign}{:02}", e.abs())
        }
        None => s,
    }
}

/// Renders `table.md`.
pub fn render_table(
    exp: &Experiment,
    summaries: &[MethodSummary],
    paper: Option<&BTreeMap<String, [f64; 4]>>,
) -> anyhow::Result<String> {
    let mut s = String::new();
    write_intro(&mut s, exp)?;
    if let Some(paper) = paper {
        write_paper_comparison(&mut s, exp, summaries, paper)?;
    }
    write_trial_means(&mut s, exp.config.divergence_bound, summaries)?;
    write_spread(&mut s, summaries)?;
    Ok(s)
}

/// The title of `table.md` and how it was made: the config, its size and the metrics'
/// definitions.
fn write_intro(s: &mut String, exp: &Experiment) -> std::fmt::Result {
    let c = &exp.config;
    let m = &exp.metrics;
    writeln!(s, "# {}: results\n", c.name)?;
    writeln!(
        s,
        "Generated by sosh {} from the config `{}` (seed {}, {} trials, {} steps, Δt = {}). \
         Metrics on the trial-mean curve V̄[k]: V100 = V̄[{}], Vinf = mean of V̄[k] for k = {}..={}, \
         AUC = Σ_{{k=0}}^{{{}}} V̄[k]Δt, T1 = min{{k : V̄[k] ≤ {}·V̄[0]}}.\n",
        env!("CARGO_PKG_VERSION"),
        c.name,
        c.seed,
        c.trials,
        c.steps,
        c.dt,
        m.v_at,
        m.window.0,
        m.window.1,
        m.auc_end,
        m.settle_fraction
    )
}

/// The section setting our Table I beside the paper's, a verdict per cell.
fn write_paper_comparison(
    s: &mut String,
    exp: &Experiment,
    summaries: &[MethodSummary],
    paper: &BTreeMap<String, [f64; 4]>,
) -> std::fmt::Result {
    writeln!(
        s,
        "The MC interval is the 95% bootstrap interval of each trial-mean metric ({} resamples of the trials). \
         A paper value is *consistent* when it lies within √2 times that interval around our value \
         (both tables are one Monte Carlo run each).\n",
        exp.metrics.bootstrap
    )?;
    writeln!(s, "## Table I: ours beside the paper's\n")?;
    writeln!(
        s,
        "| method | metric | ours | MC 95% interval | survivors | paper | verdict |"
    )?;
    writeln!(s, "|---|---|---|---|---|---|---|")?;
    for (i, sm) in summaries.iter().enumerate() {
        let row = exp
            .config
            .method
            .get(i)
            .and_then(paper_row_for)
            .and_then(|r| paper.get(r));
        write_comparison_rows(s, sm, row)?;
    }
    footnote(s, summaries)?;
    writeln!(s)
}

/// The comparison rows of one method, one per metric beside the paper's `row` (if it has
/// one), or a single row when every trial diverged.
fn write_comparison_rows(
    s: &mut String,
    sm: &MethodSummary,
    row: Option<&[f64; 4]>,
) -> std::fmt::Result {
    let label = method_label(sm);
    let (Some(on), Some(boot)) = (&sm.on_mean, &sm.bootstrap) else {
        return writeln!(
            s,
            "| {label} | all | no data: all {} trials diverged | | {} | | |",
            sm.trials,
            sm.survivors_label()
        );
    };
    for (q, name) in Metric::CURVE.into_iter().enumerate() {
        let est = on.values()[q];
        let (lo, hi) = boot[q];
        let (pv, vd) = match row {
            Some(vals) => {
                let v = verdict(vals[q], est, (lo, hi));
                (fmt_value(name, vals[q]), format!("{v:?}").to_lowercase())
            }
            None => ("—".into(), "—".into()),
        };
        writeln!(
            s,
            "| {label} | {name} | {}{} | [{}, {}] | {} | {pv} | {vd} |",
            fmt_value(name, est),
            mark(sm),
            fmt_value(name, lo),
            fmt_value(name, hi),
            sm.survivors_label()
        )?;
    }
    Ok(())
}

/// The section of trial-mean metrics, one row per method; `bound` is the config's
/// `divergence_bound`.
fn write_trial_means(s: &mut String, bound: f64, summaries: &[MethodSummary]) -> std::fmt::Result {
    writeln!(s, "## Trial-mean metrics\n")?;
    writeln!(
        s,
        "Each metric is taken over the surviving trials; — marks no data. A trial diverges (and \
         is stopped and left out) when a coordinate of an agent's state leaves ±{} \
         (`divergence_bound`) or stops being finite; V itself is not bounded, so a large V∞ \
         can come with every trial surviving.\n",
        shown_bound(bound)
    )?;
    writeln!(s, "| method | V100 | Vinf | AUC | T1 | survivors |")?;
    writeln!(s, "|---|---|---|---|---|---|")?;
    for sm in summaries {
        let cells = match &sm.on_mean {
            Some(on) => Metric::CURVE
                .into_iter()
                .zip(on.values())
                .map(|(q, v)| format!("{}{}", fmt_value(q, v), mark(sm)))
                .collect::<Vec<_>>()
                .join(" | "),
            None => "— | — | — | —".into(),
        };
        writeln!(
            s,
            "| {} | {cells} | {} |",
            method_label(sm),
            sm.survivors_label()
        )?;
    }
    footnote(s, summaries)
}

/// The section of per-trial spread: per method and metric the median, IQR, mean and its
/// confidence interval.
fn write_spread(s: &mut String, summaries: &[MethodSummary]) -> std::fmt::Result {
    writeln!(s, "\n## Per-trial spread\n")?;
    writeln!(
        s,
        "Each metric computed on every trial's own curve: median [IQR] and mean with its 95% confidence interval (Student t, clipped at 0: none of these metrics is negative)."
    )?;
    writeln!(s)?;
    writeln!(
        s,
        "| method | metric | median | IQR | mean | 95% CI of mean |"
    )?;
    writeln!(s, "|---|---|---|---|---|---|")?;
    for sm in summaries {
        let Some(sp) = &sm.spread else { continue };
        for (name, p) in Metric::CURVE.into_iter().zip(sp) {
            writeln!(
                s,
                "| {} | {name} | {} | [{}, {}] | {} | [{}, {}] |",
                method_label(sm),
                fmt_value(name, p.median),
                fmt_value(name, p.q1),
                fmt_value(name, p.q3),
                fmt_spread(name, p.mean),
                fmt_spread(name, p.ci_low),
                fmt_spread(name, p.ci_high)
            )?;
        }
    }
    Ok(())
}

/// The part of `table.md` quoted in the docs: from the first `## ` heading up to the
/// per-trial spread, headings demoted one level.
pub fn docs_excerpt(table: &str) -> String {
    let start = table.find("\n## ").map_or(0, |i| i + 1);
    let end = table.find("## Per-trial spread").unwrap_or(table.len());
    table[start..end]
        .lines()
        .map(|l| {
            if l.starts_with("## ") {
                format!("#{l}")
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
        .trim_end()
        .to_string()
}

/// Replaces the text between `<!-- begin generated: NAME -->` and `<!-- end generated: NAME -->`
/// in `doc` with `content`. Returns false (and writes nothing) if the markers are absent.
pub fn sync_doc_block(doc: &Path, name: &str, content: &str) -> anyhow::Result<bool> {
    let Ok(text) = std::fs::read_to_string(doc) else {
        return Ok(false);
    };
    let begin = format!("<!-- begin generated: {name} -->");
    let end = format!("<!-- end generated: {name} -->");
    let (Some(b), Some(e)) = (text.find(&begin), text.find(&end)) else {
        return Ok(false);
    };
    if e < b {
        return Ok(false);
    }
    let new = format!("{}{begin}\n{content}\n{}", &text[..b], &text[e..]);
    if new != text {
        std::fs::write(doc, new).with_context(|| format!("writing {}", doc.display()))?;
    }
    Ok(true)
}

/// The generated blocks of a document, in order: `(NAME, content)` for every
/// `<!-- begin generated: NAME -->` … `<!-- end generated: NAME -->` pair, the content as
/// [`sync_doc_block`] wrote it (without the line breaks after the begin marker and before the
/// end marker). A begin marker without its end marker yields nothing.
pub fn doc_blocks(text: &str) -> Vec<(String, String)> {
    const BEGIN: &str = "<!-- begin generated: ";
    let mut blocks = Vec::new();
    let mut rest = text;
    while let Some(b) = rest.find(BEGIN) {
        let after = &rest[b + BEGIN.len()..];
        let Some(close) = after.find(" -->") else {
            break;
        };
        let name = &after[..close];
        let body = &after[close + " -->".len()..];
        let end = format!("<!-- end generated: {name} -->");
        let Some(e) = body.find(&end) else {
            rest = body;
            continue;
        };
        let content = &body[..e];
        let content = content.strip_prefix('\n').unwrap_or(content);
        let content = content.strip_suffix('\n').unwrap_or(content);
        blocks.push((name.to_string(), content.to_string()));
        rest = &body[e + end.len()..];
    }
    blocks
}

/// The body of the `## HEADING` section of a Markdown text: the lines after its heading up to
/// the next `## ` heading or the end, without blank lines at either end; `None` without it.
pub fn markdown_section<'a>(text: &'a str, heading: &str) -> Option<&'a str> {
    let head = format!("## {heading}\n");
    let start = if text.starts_with(&head) {
        head.len()
    } else {
        text.find(&format!("\n{head}"))? + 1 + head.len()
    };
    let body = &text[start..];
    let end = body.find("\n## ").map_or(body.len(), |i| i + 1);
    Some(body[..end].trim_matches('\n'))
}

/// ` *` after a metric taken over fewer survivors than `metrics.min_survivors`.
fn mark(sm: &MethodSummary) -> &'static str {
    if sm.enough_survivors() { "" } else { " *" }
}

fn footnote(s: &mut String, summaries: &[MethodSummary]) -> std::fmt::Result {
    if let Some(sm) = summaries.iter().find(|sm| !sm.enough_survivors()) {
        writeln!(
            s,
            "\n\\* from fewer than {} surviving trials (metrics.min_survivors); read with care.",
            sm.min_survivors
        )?;
    }
    Ok(())
}

fn method_label(sm: &MethodSummary) -> String {
    if sm.oracle {
        format!("{} (oracle)", sm.name)
    } else {
        sm.name.clone()
    }
}

/// `divergence_bound` as a table shows it (`1e6`, `2.5e3`, `0.5`).
fn shown_bound(b: f64) -> String {
    if b != 0.0 && (b.abs() >= 1e4 || b.abs() < 1e-3) {
        format!("{b:e}")
    } else {
        format!("{b}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verdict_widens_the_interval_by_root_two() {
        // est 1, interval [0.9, 1.1]: √2 widening admits 1.14 but not 1.15
        assert_eq!(verdict(1.14, 1.0, (0.9, 1.1)), Verdict::Consistent);
        assert_eq!(verdict(1.15, 1.0, (0.9, 1.1)), Verdict::Inconsistent);
        assert_eq!(verdict(0.86, 1.0, (0.9, 1.1)), Verdict::Consistent);
        assert_eq!(verdict(0.85, 1.0, (0.9, 1.1)), Verdict::Inconsistent);
        // exact cells: a degenerate interval still admits the printed rounding
        assert_eq!(
            verdict(1.44, 1.4400000001, (1.44, 1.44)),
            Verdict::Consistent
        );
        assert_eq!(verdict(1.45, 1.44, (1.44, 1.44)), Verdict::Inconsistent);
    }

    #[test]
    fn formats_like_the_paper() {
        assert_eq!(fmt_value(Metric::V100, 1.44), "1.440000e+00");
        assert_eq!(fmt_value(Metric::Vinf, 8.27492e-6), "8.274920e-06");
        assert_eq!(fmt_value(Metric::Auc, 8.8705071), "8.870507");
        assert_eq!(fmt_value(Metric::T1, f64::INFINITY), "never");
        assert_eq!(fmt_value(Metric::T1, 8.0), "8");
    }

    #[test]
    fn doc_blocks_read_back_what_sync_doc_block_wrote() {
        let dir = std::env::temp_dir().join(format!("sosh-doc-blocks-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let doc = dir.join("doc.md");
        let text = "intro\n<!-- begin generated: a/b.md#Vinf -->\nold\n<!-- end generated: a/b.md#Vinf -->\n\
                    middle\n<!-- begin generated: t -->\n<!-- end generated: t -->\n\
                    <!-- begin generated: dangling -->\nend\n";
        std::fs::write(&doc, text).unwrap();
        assert!(sync_doc_block(&doc, "a/b.md#Vinf", "| x |\n\n- y").unwrap());
        assert!(sync_doc_block(&doc, "t", "T").unwrap());
        assert!(!sync_doc_block(&doc, "absent", "z").unwrap());
        let blocks = doc_blocks(&std::fs::read_to_string(&doc).unwrap());
        assert_eq!(
            blocks,
            [
                ("a/b.md#Vinf".to_string(), "| x |\n\n- y".to_string()),
                ("t".to_string(), "T".to_string())
            ]
        );
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn markdown_sections_end_at_the_next_second_level_heading() {
        let md = "# Title\n\nintro\n\n## Vinf\n\nbody\n### sub\n\nmore\n\n## diverged\n\nlast\n";
        assert_eq!(markdown_section(md, "Vinf"), Some("body\n### sub\n\nmore"));
        assert_eq!(markdown_section(md, "diverged"), Some("last"));
        assert_eq!(markdown_section("## V\nx\n", "V"), Some("x"));
        assert_eq!(markdown_section(md, "V"), None);
        assert_eq!(markdown_section(md, "AUC"), None);
    }

    #[test]
    fn never_matches_only_never() {
        let inf = f64::INFINITY;
        assert_eq!(verdict(inf, inf, (inf, inf)), Verdict::Consistent);
        assert_eq!(verdict(inf, 12.0, (10.0, 14.0)), Verdict::Inconsistent);
        assert_eq!(verdict(20.0, inf, (inf, inf)), Verdict::Inconsistent);
    }

    #[test]
    fn paper_table_values_are_finite_and_errors_are_one_line_naming_the_key() {
        let row = "[sosh]\nV100 = 1.0\nVinf = 2.0\nAUC = 3.0\nT1 = 8\n";
        assert_eq!(
            parse_paper_table(row).unwrap()["sosh"],
            [1.0, 2.0, 3.0, 8.0]
        );
        for (text, key, says) in [
            (
                row.replace("3.0", "inf"),
                "paper table: sosh.AUC",
                "must be finite, got inf",
            ),
            (
                row.replace("1.0", "nan"),
                "paper table: sosh.V100",
                "must be finite, got NaN",
            ),
            (
                row.replace("2.0", "-inf"),
                "paper table: sosh.Vinf",
                "got -inf",
            ),
            (
                row.replace("8", "-3"),
                "paper table: sosh.T1",
                "integer >= 0",
            ),
            (
                row.replace("8", "\"never\""),
                "paper table: sosh.T1",
                "\"none\"",
            ),
            (
                row.replace("AUC", "auc"),
                "paper table: sosh",
                "unknown field \"auc\"",
            ),
            (
                row.replace("AUC = 3.0\n", ""),
                "paper table: sosh",
                "missing field \"AUC\"",
            ),
            (
                row.replace("= 3.0", "= 3.0.1"),
                "paper table",
                "line 4, column 10",
            ),
        ] {
            let e = parse_paper_table(&text).unwrap_err();
            let c = e
                .downcast_ref::<sosh_config::ConfigError>()
                .expect("a config error");
            assert_eq!(c.key, key, "{e}");
            assert!(c.to_string().contains(says), "{e}");
            assert!(!e.to_string().contains('\n'), "{e}");
        }
    }

    #[test]
    fn paper_table_parses() {
        let t = load_paper_table(Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../configs/table1.toml"
        )))
        .unwrap();
        assert_eq!(t["none"][3], f64::INFINITY);
        assert_eq!(t["sosh"][3], 8.0);
        assert_eq!(t["huber"][0], 0.125);
    }
}
