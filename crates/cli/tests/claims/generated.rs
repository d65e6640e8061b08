//! Generated blocks: each equals the file it is generated from, and the committed findings,
//! Table I and detection blocks quote the committed tables.

use crate::data::*;

const DOCS: [&str; 3] = [
    "docs/sweeps.md",
    "docs/reproduction.md",
    "docs/detection.md",
];

/// A number as findings.md and the generated tables print it (`7.03e-5`, `1600`, `–`).
fn parse_cell(cell: &str) -> f64 {
    match cell.split_whitespace().next().unwrap_or("") {
        "–" | "—" => f64::NAN,
        "never" => f64::INFINITY,
        c => c.parse().unwrap_or_else(|_| panic!("not a number: {cell}")),
    }
}

/// `printed` is `value` rounded to the digits it shows (at most a half unit of its last
/// digit, taken as 5e-3 relative for three significant digits).
fn rounds_to(printed: f64, value: f64, rel: f64) -> bool {
    same(printed, value) || (printed - value).abs() <= rel * value.abs().max(1e-300)
}

#[test]
fn generated_blocks_equal_the_files_they_are_generated_from() {
    let mut findings = 0;
    for doc in DOCS {
        let text = read(doc);
        let blocks = sosh_report::table::doc_blocks(&text);
        assert_eq!(
            blocks.len(),
            text.matches("<!-- begin generated: ").count(),
            "{doc}: a begin marker without its end marker"
        );
        for (name, content) in blocks {
            let expected = match name.as_str() {
                "table1" => sosh_report::table::docs_excerpt(&read("results/paper/table.md")),
                "detection" => sosh_report::detection::demote(&read("results/detect/detection.md")),
                other => {
                    let (folder, section) = other
                        .split_once("/findings.md#")
                        .unwrap_or_else(|| panic!("{doc}: unknown generated block {other}"));
                    findings += 1;
                    let file = format!("{folder}/findings.md");
                    sosh_report::table::markdown_section(&read(&file), section)
                        .unwrap_or_else(|| panic!("{doc}: {file} has no section {section}"))
                        .to_string()
                }
            };
            assert!(
                content == expected,
                "{doc}: generated block {name} differs from the committed file it is copied \
                 from; re-run the command that writes it"
            );
        }
    }
    // Two blocks for γ × M, four for κ, two for bias × network.
    assert_eq!(findings, 8, "docs/sweeps.md: findings blocks");
}

/// Every value of the committed findings.md tables (ends of the first axis, smallest and
/// largest value) is the committed summary.parquet's, so a changed summary value fails here
/// even where the page quotes it through a generated block.
#[test]
fn committed_findings_quote_the_committed_summaries() {
    for s in [Sweep::gamma_m(), Sweep::kappa(), Sweep::attack_n()] {
        let md = read(&format!("results/{}/findings.md", s.name));
        let xs = s.xs();
        let mut checked = 0;
        for metric in [
            "V100",
            "Vinf",
            "AUC",
            "T1",
            "diverged",
            "detected",
            "delay",
            "false_alarms",
        ] {
            let Some(section) = sosh_report::table::markdown_section(&md, metric) else {
                continue;
            };
            for line in section.lines().filter(|l| l.starts_with("| ")) {
                let cells: Vec<&str> = line.trim_matches('|').split(" | ").collect();
                if cells.len() != 8 || cells[1] == "method" {
                    continue;
                }
                let (group, method) = (cells[0].trim(), cells[1].trim_end_matches('†'));
                let values: Vec<f64> = xs.iter().map(|&x| s.v(metric, group, method, x)).collect();
                let present: Vec<f64> = values.iter().copied().filter(|v| !v.is_nan()).collect();
                let min = present.iter().copied().fold(f64::NAN, f64::min);
                let max = present.iter().copied().fold(f64::NAN, f64::max);
                for (cell, want) in [
                    (cells[2], values[0]),
                    (cells[3], values[values.len() - 1]),
                    (cells[4], min),
                    (cells[5], max),
                ] {
                    assert!(
                        rounds_to(parse_cell(cell), want, 5e-3),
                        "results/{}/findings.md: {metric} of {method} at {group}: {cell} against {want}",
                        s.name
                    );
                }
                checked += 1;
            }
        }
        assert!(checked > 20, "{}: {checked} rows", s.name);
    }
}

/// The Table I block's cells are the committed results/paper/summary.parquet's.
#[test]
fn table1_block_quotes_the_committed_summary() {
    let df = parquet("results/paper/summary.parquet");
    let (method, metric) = (strs(&df, "method"), strs(&df, "metric"));
    let (on, lo, hi, paper) = (
        f64s(&df, "value"),
        f64s(&df, "low"),
        f64s(&df, "high"),
        f64s(&df, "paper"),
    );
    let consistent = strs(&df, "consistent");
    let table = read("results/paper/table.md");
    let mut checked = 0;
    for line in table.lines() {
        let cells: Vec<&str> = line.trim_matches('|').split(" | ").map(str::trim).collect();
        if cells.len() != 7 || cells[1] == "metric" || cells[1].starts_with("---") {
            continue;
        }
        let m = cells[0].trim_end_matches(" (oracle)");
        let i = (0..df.height())
            .find(|&i| method[i] == m && metric[i] == cells[1])
            .unwrap_or_else(|| panic!("{line}"));
        let (l, h) = cells[3]
            .trim_matches(|c| c == '[' || c == ']')
            .split_once(", ")
            .unwrap();
        let inf = |v: Option<f64>| v.unwrap_or(f64::INFINITY);
        for (cell, want) in [
            (cells[2], inf(on[i])),
            (l, inf(lo[i])),
            (h, inf(hi[i])),
            (cells[5], inf(paper[i])),
        ] {
            assert!(
                rounds_to(parse_cell(cell), want, 1e-6),
                "{line}: {cell} against {want}"
            );
        }
        assert_eq!(cells[6] == "consistent", consistent[i] == "true", "{line}");
        checked += 1;
    }
    assert_eq!(checked, 28);
}

/// The scenario tables of the detection block are the committed detection.parquet's.
#[test]
fn detection_block_quotes_the_committed_detection_table() {
    let d = Detection::load();
    let md = read("results/detect/detection.md");
    let mut scenario = String::new();
    let mut in_table = false;
    let mut checked = 0;
    for line in md.lines() {
        if let Some(s) = line.strip_prefix("### ") {
            scenario = s.to_string();
        }
        // The scenario tables, not the κ sweep's.
        if line.starts_with("| method | V100 | Vinf | AUC |") {
            in_table = true;
            continue;
        }
        if !line.starts_with('|') {
            in_table = false;
        }
        let cells: Vec<&str> = line.trim_matches('|').split(" | ").map(str::trim).collect();
        if !in_table || cells[0].starts_with("---") {
            continue;
        }
        let method = cells[0].trim_end_matches(" †");
        // V100 and Vinf with four significant digits, AUC with two decimals.
        for (cell, col) in [(cells[1], "V100"), (cells[2], "Vinf"), (cells[3], "AUC")] {
            let (got, want) = (parse_cell(cell), d.get(&scenario, method, col));
            let ok = match col {
                "AUC" => (got - want).abs() <= 0.005 + 1e-9 * want.abs(),
                _ => rounds_to(got, want, 5e-4),
            };
            assert!(ok, "{scenario} {method} {col}: {cell} against {want}");
        }
        checked += 1;
    }
    assert_eq!(checked, 9 * 12);
}
