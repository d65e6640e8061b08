//! Claims that cannot drift from the data: every number and comparison of docs/sweeps.md,
//! docs/reproduction.md and docs/detection.md outside a generated block, checked against the
//! committed results, and every generated block checked against the file it is copied from.

use std::path::{Path, PathBuf};

use polars::prelude::{DataFrame, DataType};
use sosh_report::export::read_parquet;

/// The checkout checked: this one, or `SOSH_CLAIMS_ROOT` (a copy with a changed value, to see
/// which claims fail).
fn root() -> PathBuf {
    match std::env::var_os("SOSH_CLAIMS_ROOT") {
        Some(r) => PathBuf::from(r),
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join("../.."),
    }
}

fn read(rel: &str) -> String {
    std::fs::read_to_string(root().join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

fn parquet(rel: &str) -> DataFrame {
    read_parquet(&root().join(rel)).unwrap_or_else(|e| panic!("{rel}: {e:#}"))
}

fn f64s(df: &DataFrame, col: &str) -> Vec<Option<f64>> {
    let c = df
        .column(col)
        .unwrap_or_else(|e| panic!("{col}: {e}"))
        .cast(&DataType::Float64)
        .unwrap();
    c.f64().unwrap().iter().collect()
}

fn strs(df: &DataFrame, col: &str) -> Vec<String> {
    let c = df
        .column(col)
        .unwrap_or_else(|e| panic!("{col}: {e}"))
        .cast(&DataType::String)
        .unwrap();
    c.str()
        .unwrap()
        .iter()
        .map(|s| s.unwrap_or_default().to_string())
        .collect()
}

/// One row of a sweep's summary.parquet.
#[derive(Debug, Clone)]
struct Row {
    x: f64,
    group: String,
    method: String,
    oracle: bool,
    metric: String,
    value: f64,
    low: f64,
    high: f64,
    n: f64,
}

/// A committed sweep's summary.parquet, by first-axis value `x` and second-axis `group`.
struct Sweep {
    name: &'static str,
    rows: Vec<Row>,
}

impl Sweep {
    fn load(name: &'static str, x: &str, group: &str) -> Sweep {
        let df = parquet(&format!("results/{name}/summary.parquet"));
        let xs = f64s(&df, x);
        let groups = strs(&df, group);
        let methods = strs(&df, "method");
        let oracle = strs(&df, "oracle");
        let metrics = strs(&df, "metric");
        let nan = |v: Vec<Option<f64>>| -> Vec<f64> {
            v.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect()
        };
        let (value, low, high, n) = (
            nan(f64s(&df, "value")),
            nan(f64s(&df, "low")),
            nan(f64s(&df, "high")),
            nan(f64s(&df, "n")),
        );
        // Parquet holds no infinity: a T1 without a value but with trials is "never".
        let never = |i: usize| metrics[i] == "T1" && value[i].is_nan() && n[i] > 0.0;
        let rows = (0..df.height())
            .map(|i| Row {
                x: xs[i].unwrap(),
                group: groups[i].clone(),
                method: methods[i].clone(),
                oracle: oracle[i] == "true",
                metric: metrics[i].clone(),
                value: if never(i) { f64::INFINITY } else { value[i] },
                low: low[i],
                high: high[i],
                n: n[i],
            })
            .collect();
        Sweep { name, rows }
    }

    fn gamma_m() -> Sweep {
        Sweep::load("sweep_gamma_m", "method.3.gamma", "method.3.m")
    }

    fn kappa() -> Sweep {
        Sweep::load("sweep_kappa", "detection.kappa", "axis1_label")
    }

    fn attack_n() -> Sweep {
        Sweep::load("sweep_attack_n", "attack.vector.0", "axis1_label")
    }

    fn row(&self, metric: &str, group: &str, method: &str, x: f64) -> &Row {
        self.rows
            .iter()
            .find(|r| r.metric == metric && r.group == group && r.method == method && close(r.x, x))
            .unwrap_or_else(|| panic!("{}: no {metric} of {method} at {group}, {x}", self.name))
    }

    fn v(&self, metric: &str, group: &str, method: &str, x: f64) -> f64 {
        self.row(metric, group, method, x).value
    }

    fn rows_of<'a>(&'a self, metric: &'a str) -> impl Iterator<Item = &'a Row> + 'a {
        self.rows.iter().filter(move |r| r.metric == metric)
    }

    fn xs(&self) -> Vec<f64> {
        let mut v: Vec<f64> = self.rows.iter().map(|r| r.x).collect();
        v.sort_by(f64::total_cmp);
        v.dedup();
        v
    }

    fn groups(&self) -> Vec<String> {
        let mut v: Vec<String> = Vec::new();
        for r in &self.rows {
            if !v.contains(&r.group) {
                v.push(r.group.clone());
            }
        }
        v
    }

    fn methods(&self) -> Vec<String> {
        let mut v: Vec<String> = Vec::new();
        for r in &self.rows {
            if !v.contains(&r.method) {
                v.push(r.method.clone());
            }
        }
        v
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0)
}

/// Equal values, NaN equal to NaN (the same trials give the same bits).
fn same(a: f64, b: f64) -> bool {
    a == b || (a.is_nan() && b.is_nan())
}

/// Whether `method` is among the best of `metric` at one point by summary.md's rule: the
/// non-oracle with the lowest finite value, and every non-oracle whose interval overlaps its
/// interval.
fn ties_with_best(s: &Sweep, metric: &str, group: &str, x: f64, method: &str) -> bool {
    let rows: Vec<&Row> = s
        .rows_of(metric)
        .filter(|r| r.group == group && close(r.x, x) && !r.oracle && r.value.is_finite())
        .collect();
    let best = rows
        .iter()
        .min_by(|a, b| a.value.total_cmp(&b.value))
        .expect("a finite value");
    rows.iter().any(|r| {
        r.method == method
            && (r.method == best.method
                || best.high >= r.low
                || best.high.is_nan()
                || r.low.is_nan())
    })
}

fn toml_file(rel: &str) -> toml::Table {
    read(rel).parse().unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// The value at a dotted path (`detection.kappa`, `method.3.gamma`).
fn at<'a>(t: &'a toml::Table, path: &str) -> &'a toml::Value {
    let mut parts = path.split('.');
    let first = parts.next().unwrap();
    let mut v = t
        .get(first)
        .unwrap_or_else(|| panic!("no {first} in {path}"));
    for p in parts {
        v = match v {
            toml::Value::Table(t) => t.get(p),
            toml::Value::Array(a) => p.parse::<usize>().ok().and_then(|i| a.get(i)),
            _ => None,
        }
        .unwrap_or_else(|| panic!("no {path}"));
    }
    v
}

fn num(v: &toml::Value) -> f64 {
    match v {
        toml::Value::Integer(i) => *i as f64,
        toml::Value::Float(x) => *x,
        other => panic!("not a number: {other}"),
    }
}

fn nums(v: &toml::Value) -> Vec<f64> {
    v.as_array().expect("an array").iter().map(num).collect()
}

/// A committed sweep's plan, from the `sweep.toml` and `base.toml` beside its results.
fn plan(name: &str) -> sosh_config::sweep::Plan {
    let file = sosh_config::sweep::SweepFile::parse(&read(&format!("results/{name}/sweep.toml")))
        .expect("sweep.toml");
    sosh_config::sweep::Plan::new(&file, &toml_file(&format!("results/{name}/base.toml")))
        .expect("plan")
}

fn axis_values(plan: &sosh_config::sweep::Plan, axis: usize) -> Vec<f64> {
    plan.axes[axis].values.iter().map(|v| num(&v[0])).collect()
}

fn assert_close_all(got: &[f64], want: &[f64], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: {got:?}");
    for (g, w) in got.iter().zip(want) {
        assert!(close(*g, *w), "{what}: {got:?} against {want:?}");
    }
}

// ---------------------------------------------------------------------------------------------
// Generated blocks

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

// ---------------------------------------------------------------------------------------------
// docs/sweeps.md

#[test]
fn sweeps_throughput_sizes_are_the_bench_sweep_config() {
    let file = sosh_config::sweep::SweepFile::parse(&read("configs/bench_sweep.toml")).unwrap();
    assert_eq!(file.base, "paper.toml");
    let base = toml_file("configs/paper.toml");
    let plan = sosh_config::sweep::Plan::new(&file, &base).unwrap();
    // 10⁴ points: bias magnitude × Δt, 100 values each.
    assert_eq!(plan.points.len(), 10_000);
    assert_eq!(plan.axes.len(), 2);
    assert_eq!(plan.axes[0].paths, ["attack.vector.0", "attack.vector.1"]);
    assert_eq!(plan.axes[1].paths, ["dt"]);
    assert!(plan.axes.iter().all(|a| a.values.len() == 100));
    // 30 trials of the paper's setup with its seven methods, 200 steps: 2.1 million trials.
    let trials = num(at(&base, "trials")) as usize;
    let methods = at(&base, "method").as_array().unwrap().len();
    assert_eq!((trials, methods, num(at(&base, "steps"))), (30, 7, 200.0));
    assert_eq!(plan.points.len() * trials * methods, 2_100_000);
    assert!(
        plan.configs
            .iter()
            .all(|c| c.trials == 30 && c.steps == 200)
    );
    // 200 bootstrap resamples; the paper config has 2000.
    assert_eq!(num(&file.set["metrics.bootstrap"]), 200.0);
    assert_eq!(num(at(&base, "metrics.bootstrap")), 2000.0);
}

#[test]
fn sweeps_ci_and_folder_claims_hold() {
    let ci = read(".ci/run");
    // CI compares the parquet files and summary.md of the committed sweeps, and shards and
    // merges configs/sweep_kappa.toml.
    assert!(ci.contains("for f in summary.parquet trials.parquet summary.md"));
    assert!(ci.contains("sweep configs/sweep_kappa.toml --shard"));
    assert!(ci.contains("merge --quiet --out \"$scratch/kappa_merged\""));
    // The Slurm script is a job array of 8 tasks.
    assert!(read("scripts/slurm_sweep.sh").contains("#SBATCH --array=0-7"));
    for name in ["sweep_gamma_m", "sweep_kappa", "sweep_attack_n"] {
        // run.json records how long the run took.
        let run: serde_json::Value =
            serde_json::from_str(&read(&format!("results/{name}/run.json"))).unwrap();
        assert!(
            run["timings_s"]["simulate"].as_f64().unwrap() > 0.0,
            "{name}"
        );
        // The committed base is configs/sweep_base.toml as read.
        assert_eq!(
            read(&format!("results/{name}/base.toml")),
            read("configs/sweep_base.toml"),
            "{name}"
        );
    }
}

#[test]
fn committed_sweeps_use_the_base_they_are_said_to() {
    let base = toml_file("configs/sweep_base.toml");
    let detect = toml_file("configs/detect.toml");
    // The paper's pentagon (K5, Δt = 0.05) with the noise of configs/detect.toml.
    assert_eq!(at(&base, "graph.kind").as_str(), Some("complete"));
    assert_eq!(num(at(&base, "graph.n")), 5.0);
    assert_eq!(at(&base, "formation.kind").as_str(), Some("polygon"));
    assert_eq!(num(at(&base, "dt")), 0.05);
    assert_eq!(at(&base, "noise"), at(&detect, "noise"));
    // Agent 2 spoofed with a [3, 3] bias from k = 50; 30 trials.
    assert_eq!(nums(at(&base, "attack.agents")), [2.0]);
    assert_eq!(at(&base, "attack.kind").as_str(), Some("bias"));
    assert_eq!(nums(at(&base, "attack.vector")), [3.0, 3.0]);
    assert_eq!(num(at(&base, "attack.start")), 50.0);
    assert_eq!(num(at(&base, "trials")), 30.0);
    // Seven methods: none, W-MSR, Huber, the oracle SOSH, the pipeline with nominal and
    // bounded second-order hallucination, and the pipeline hallucinating f(x_j).
    let methods = at(&base, "method").as_array().unwrap();
    let kinds: Vec<(&str, &str)> = methods
        .iter()
        .map(|m| {
            (
                m["kind"].as_str().unwrap(),
                m.get("hallucination")
                    .and_then(|h| h.as_str())
                    .unwrap_or(""),
            )
        })
        .collect();
    assert_eq!(
        kinds,
        [
            ("none", ""),
            ("wmsr", ""),
            ("huber", ""),
            ("sosh_oracle", ""),
            ("sosh", "nominal"),
            ("sosh", "taylor2"),
            ("sosh", "oracle"),
        ]
    );
    assert_eq!(
        (num(&methods[5]["window"]), num(&methods[5]["horizon"])),
        (10.0, 10.0)
    );
    for s in [Sweep::gamma_m(), Sweep::kappa(), Sweep::attack_n()] {
        assert_eq!(
            s.methods(),
            [
                "none",
                "wmsr_standard",
                "huber",
                "sosh_oracle",
                "sosh_nominal",
                "sosh_taylor2_w10_h10",
                "sosh_detect_oracle"
            ],
            "{}",
            s.name
        );
        for r in &s.rows {
            assert_eq!(
                r.oracle,
                r.method == "sosh_oracle" || r.method == "sosh_detect_oracle",
                "{}: {}",
                s.name,
                r.method
            );
        }
    }
}

#[test]
fn sweeps_gamma_m_claims_hold() {
    let plan = plan("sweep_gamma_m");
    let base = toml_file("results/sweep_gamma_m/base.toml");
    // γ from 0.2 to 2.0 (10 values) and M ∈ {0, 0.5, 1, 5}, set together on the two oracles.
    assert_eq!(plan.axes[0].paths, ["method.3.gamma", "method.6.gamma"]);
    assert_eq!(plan.axes[1].paths, ["method.3.m", "method.6.m"]);
    assert_eq!(at(&base, "method.3.kind").as_str(), Some("sosh_oracle"));
    assert_eq!(
        at(&base, "method.6.name").as_str(),
        Some("sosh_detect_oracle")
    );
    let gammas: Vec<f64> = (1..=10).map(|i| 0.2 * i as f64).collect();
    assert_close_all(&axis_values(&plan, 0), &gammas, "γ");
    assert_close_all(&axis_values(&plan, 1), &[0.0, 0.5, 1.0, 5.0], "M");
    let s = Sweep::gamma_m();
    assert_eq!(plan.points.len(), 40);
    // The other methods' values are the same at all 40 points.
    for method in [
        "none",
        "wmsr_standard",
        "huber",
        "sosh_nominal",
        "sosh_taylor2_w10_h10",
    ] {
        let rows: Vec<&Row> = s.rows.iter().filter(|r| r.method == method).collect();
        assert!(rows.len() >= 40 * 5, "{method}");
        for r in &rows {
            let first = rows.iter().find(|q| q.metric == r.metric).unwrap();
            assert!(
                same(r.value, first.value) && same(r.low, first.low) && same(r.high, first.high),
                "{method} {}: {r:?}",
                r.metric
            );
        }
    }
    let oracles = ["sosh_oracle", "sosh_detect_oracle"];
    let ms = ["0.0", "0.5", "1.0", "5.0"];
    // The diverged fraction of both oracle methods never falls as γ or M grows.
    for o in oracles {
        for (mi, m) in ms.iter().enumerate() {
            for (gi, &g) in gammas.iter().enumerate() {
                let d = s.v("diverged", m, o, g);
                if gi > 0 {
                    assert!(d >= s.v("diverged", m, o, gammas[gi - 1]), "{o} {m} {g}");
                }
                if mi > 0 {
                    assert!(d >= s.v("diverged", ms[mi - 1], o, g), "{o} {m} {g}");
                }
            }
        }
    }
    // With the paper's M = 0.5, sosh_oracle has no diverged trial at γ = 0.2 and 0.4, on
    // either side of the paper's γ = 0.3.
    let paper = toml_file("configs/paper.toml");
    assert_eq!(at(&paper, "method.1.kind").as_str(), Some("sosh_oracle"));
    assert_eq!(num(at(&paper, "method.1.gamma")), 0.3);
    assert_eq!(num(at(&paper, "method.1.m")), 0.5);
    assert_eq!(s.v("diverged", "0.5", "sosh_oracle", 0.2), 0.0);
    assert_eq!(s.v("diverged", "0.5", "sosh_oracle", 0.4), 0.0);
    // With M = 0 both oracle methods have their smallest V∞ at γ = 1; only there are they
    // below every non-oracle method; everywhere else sosh_nominal is below both (or they
    // have no value).
    let non_oracle_min = |m: &str, g: f64| {
        s.rows_of("Vinf")
            .filter(|r| r.group == m && close(r.x, g) && !r.oracle)
            .map(|r| r.value)
            .fold(f64::INFINITY, f64::min)
    };
    for o in oracles {
        let at_m0: Vec<f64> = gammas.iter().map(|&g| s.v("Vinf", "0.0", o, g)).collect();
        let argmin = (0..10)
            .min_by(|&a, &b| at_m0[a].total_cmp(&at_m0[b]))
            .unwrap();
        assert!(
            close(gammas[argmin], 1.0),
            "{o}: smallest V∞ at γ = {}",
            gammas[argmin]
        );
        for m in ms {
            for &g in &gammas {
                let v = s.v("Vinf", m, o, g);
                let special = m == "0.0" && close(g, 1.0);
                assert_eq!(v < non_oracle_min(m, g), special, "{o} at M = {m}, γ = {g}");
                if !special {
                    assert!(
                        v.is_nan() || s.v("Vinf", m, "sosh_nominal", g) < v,
                        "{o} at M = {m}, γ = {g}"
                    );
                }
            }
        }
    }
}

#[test]
fn sweeps_kappa_claims_hold() {
    let plan = plan("sweep_kappa");
    // κ from 1.5 to 6 (10 values) against six attack kinds, each from k = 50 but the frozen
    // value (k = 20), as in the scenarios of configs/detect.toml.
    assert_eq!(plan.axes[0].paths, ["detection.kappa"]);
    let kappas: Vec<f64> = (0..10).map(|i| 1.5 + 0.5 * i as f64).collect();
    assert_close_all(&axis_values(&plan, 0), &kappas, "κ");
    assert_eq!(plan.axes[1].paths, ["attack"]);
    let labels = ["bias", "ramp", "noise", "replay", "frozen", "two_faced"];
    assert_eq!(
        plan.axes[1].labels.as_deref(),
        Some(&labels.map(String::from)[..])
    );
    let detect = toml_file("configs/detect.toml");
    let mut detect_attacks = vec![at(&detect, "attack").clone()];
    for sc in at(&detect, "detection.scenario").as_array().unwrap() {
        if let Some(a) = sc.get("attack") {
            detect_attacks.push(a.clone());
        }
    }
    for (label, v) in labels.iter().zip(&plan.axes[1].values) {
        let a = &v[0];
        assert_eq!(a["kind"].as_str(), Some(*label));
        let start = if *label == "frozen" { 20.0 } else { 50.0 };
        assert_eq!(num(&a["start"]), start, "{label}");
        assert!(
            detect_attacks.contains(a),
            "{label}: not an attack of configs/detect.toml"
        );
    }
    // detect.toml's own kappa_sweep list stays.
    assert!(at(&detect, "detection.kappa_sweep").as_array().is_some());
    let s = Sweep::kappa();
    let detecting = ["sosh_nominal", "sosh_taylor2_w10_h10", "sosh_detect_oracle"];
    // Only the detecting methods read κ: every value of the others is the same at every κ.
    for g in labels {
        for method in ["none", "wmsr_standard", "huber", "sosh_oracle"] {
            for r in s.rows.iter().filter(|r| r.group == g && r.method == method) {
                let first = s.row(&r.metric, g, method, 1.5);
                assert!(same(r.value, first.value), "{g} {method} {}", r.metric);
            }
        }
    }
    // For the detecting methods, bias and two-faced give identical rows, with delay 0.
    for method in detecting {
        for r in s
            .rows
            .iter()
            .filter(|r| r.group == "bias" && r.method == method)
        {
            let t = s.row(&r.metric, "two_faced", method, r.x);
            assert!(
                same(r.value, t.value) && same(r.low, t.low) && same(r.high, t.high),
                "{method} {} at κ = {}",
                r.metric,
                r.x
            );
        }
        for &k in &kappas {
            assert_eq!(s.v("delay", "bias", method, k), 0.0, "{method} {k}");
            assert_eq!(s.v("detected", "bias", method, k), 1.0, "{method} {k}");
        }
    }
    // Bounded second-order hallucination needs κ ≥ 2.5 against every attack but the ramp:
    // below, false alarms above 0.09 per agent-step and V∞ above 0.2; from 2.5 on V∞ < 0.002.
    let t2 = "sosh_taylor2_w10_h10";
    for g in labels.iter().filter(|&&g| g != "ramp") {
        for &k in &kappas {
            let (v, fa) = (s.v("Vinf", g, t2, k), s.v("false_alarms", g, t2, k));
            if k < 2.5 {
                assert!(
                    v > 0.2 && fa > 0.09,
                    "{g} κ = {k}: V∞ {v}, false alarms {fa}"
                );
            } else {
                assert!(v < 0.002, "{g} κ = {k}: V∞ {v}");
            }
        }
    }
    // Under the ramp its V∞ exceeds that of no mitigation at every κ.
    for &k in &kappas {
        assert!(
            s.v("Vinf", "ramp", t2, k) > s.v("Vinf", "ramp", "none", k),
            "{k}"
        );
    }
    // The frozen value: detected by the two non-oracle pipelines at κ = 2, no longer from 2.5
    // on; no mitigation ties with the best at every κ, within 10% of the lowest V∞ of all.
    for method in ["sosh_nominal", t2] {
        assert!(s.v("detected", "frozen", method, 2.0) > 0.0, "{method}");
        for &k in kappas.iter().filter(|&&k| k >= 2.5) {
            assert_eq!(s.v("detected", "frozen", method, k), 0.0, "{method} {k}");
        }
    }
    for &k in &kappas {
        assert!(ties_with_best(&s, "Vinf", "frozen", k, "none"), "{k}");
        let lowest = s
            .rows_of("Vinf")
            .filter(|r| r.group == "frozen" && close(r.x, k))
            .map(|r| r.value)
            .fold(f64::INFINITY, f64::min);
        assert!(s.v("Vinf", "frozen", "none", k) <= 1.1 * lowest, "{k}");
    }
}

#[test]
fn sweeps_attack_n_claims_hold() {
    let plan = plan("sweep_attack_n");
    let sweep = toml_file("results/sweep_attack_n/sweep.toml");
    // Bias 0.01 to 100 per coordinate, five values a factor 10 apart.
    assert_eq!(plan.axes[0].paths, ["attack.vector.0", "attack.vector.1"]);
    let biases = [0.01, 0.1, 1.0, 10.0, 100.0];
    assert_close_all(&axis_values(&plan, 0), &biases, "bias");
    // Ring lattices (k = 2) and random geometric graphs of 5, 20, 100 and 500 agents.
    let graphs = &plan.axes[1].values;
    let ns: Vec<f64> = graphs.iter().map(|g| num(&g[0]["n"])).collect();
    assert_eq!(ns, [5.0, 20.0, 100.0, 500.0, 5.0, 20.0, 100.0, 500.0]);
    for (i, g) in graphs.iter().enumerate() {
        let kind = if i < 4 {
            "circulant"
        } else {
            "random_geometric"
        };
        assert_eq!(g[0]["kind"].as_str(), Some(kind));
        if i < 4 {
            assert_eq!(num(&g[0]["k"]), 2.0);
        }
    }
    // 6 trials and 150 steps, V∞ over k = 125..149.
    assert_eq!(num(at(&sweep, "set.trials")), 6.0);
    assert_eq!(num(at(&sweep, "set.steps")), 150.0);
    assert_eq!(nums(&sweep["set"]["metrics.steady_window"]), [125.0, 149.0]);
    assert!(plan.configs.iter().all(|c| c.trials == 6 && c.steps == 150));
    // On five agents both families are the complete graph K5, and give identical rows.
    let ring5 = sosh_graph::Graph::circulant(5, 2).unwrap();
    let g = &graphs[4][0];
    let rgg5 =
        sosh_graph::Graph::random_geometric(5, num(&g["radius"]), num(&g["seed"]) as u64).unwrap();
    assert_eq!((ring5.n_edges(), rgg5.n_edges()), (10, 10));
    let s = Sweep::attack_n();
    for r in s.rows.iter().filter(|r| r.group == "ring N=5") {
        let q = s.row(&r.metric, "rgg N=5", &r.method, r.x);
        assert!(
            same(r.value, q.value) && same(r.low, q.low),
            "{} {}",
            r.method,
            r.metric
        );
    }
    // Without mitigation V∞ grows a hundredfold (within 10%) from b = 10 to b = 100 on every
    // graph; at b = 0.01 no mitigation ties with the best method on every graph.
    for g in s.groups() {
        let ratio = s.v("Vinf", &g, "none", 100.0) / s.v("Vinf", &g, "none", 10.0);
        assert!((90.0..=110.0).contains(&ratio), "{g}: {ratio}");
        assert!(ties_with_best(&s, "Vinf", &g, 0.01, "none"), "{g}");
    }
    // The algebraic connectivity of a ring lattice falls as 1/N²: 24 times lower at N = 100
    // than at N = 20.
    let l2 = |n| {
        sosh_graph::Graph::circulant(n, 2)
            .unwrap()
            .algebraic_connectivity()
            .unwrap()
    };
    let ratio = l2(20) / l2(100);
    assert_eq!(ratio.round(), 24.0, "{ratio}");
    assert!((ratio / 25.0 - 1.0).abs() < 0.05, "{ratio}");
    // Every method's V∞ stays above 3000 (N = 100) and 1e5 (N = 500) at every bias.
    for (g, floor) in [("ring N=100", 3000.0), ("ring N=500", 1e5)] {
        let rows: Vec<&Row> = s.rows_of("Vinf").filter(|r| r.group == g).collect();
        assert_eq!(rows.len(), 5 * 7);
        assert!(rows.iter().all(|r| r.value > floor), "{g}");
    }
    // No trial diverged (the generated diverged section says so).
    assert!(s.rows_of("diverged").all(|r| r.value == 0.0));
    assert!(s.rows_of("Vinf").all(|r| r.n == 6.0));
}

// ---------------------------------------------------------------------------------------------
// docs/reproduction.md

/// results/paper/summary.parquet by (method, metric).
struct Paper {
    df: DataFrame,
    method: Vec<String>,
    metric: Vec<String>,
}

impl Paper {
    fn load() -> Paper {
        let df = parquet("results/paper/summary.parquet");
        Paper {
            method: strs(&df, "method"),
            metric: strs(&df, "metric"),
            df,
        }
    }

    fn index(&self, method: &str, metric: &str) -> usize {
        (0..self.df.height())
            .find(|&i| self.method[i] == method && self.metric[i] == metric)
            .unwrap_or_else(|| panic!("no {metric} of {method}"))
    }

    /// Column `col` (`value`, `paper`, ...) of a cell; a value never reached (T1) is +∞.
    fn get(&self, method: &str, metric: &str, col: &str) -> f64 {
        f64s(&self.df, col)[self.index(method, metric)].unwrap_or(f64::INFINITY)
    }

    fn consistent(&self, method: &str, metric: &str) -> bool {
        strs(&self.df, "consistent")[self.index(method, metric)] == "true"
    }

    fn methods(&self) -> Vec<String> {
        let mut v: Vec<String> = Vec::new();
        for m in &self.method {
            if !v.contains(m) {
                v.push(m.clone());
            }
        }
        v
    }
}

#[test]
fn reproduction_experiment_as_read_is_the_committed_config() {
    let c = toml_file("results/paper/config.toml");
    // Five agents, complete graph, polygon formation, Δt = 0.05.
    assert_eq!(at(&c, "graph.kind").as_str(), Some("complete"));
    assert_eq!(num(at(&c, "graph.n")), 5.0);
    assert_eq!(at(&c, "formation.kind").as_str(), Some("polygon"));
    assert_eq!(num(at(&c, "dt")), 0.05);
    // Node 2 spoofed with [3, 3] from k = 0 (always).
    assert_eq!(nums(at(&c, "attack.agents")), [2.0]);
    assert_eq!(at(&c, "attack.kind").as_str(), Some("bias"));
    assert_eq!(nums(at(&c, "attack.vector")), [3.0, 3.0]);
    assert_eq!(num(at(&c, "attack.start")), 0.0);
    // 30 trials from U([−0.5, 1.5]²), 200 steps.
    assert_eq!(num(at(&c, "trials")), 30.0);
    assert_eq!(
        (num(at(&c, "initial.low")), num(at(&c, "initial.high"))),
        (-0.5, 1.5)
    );
    assert_eq!(num(at(&c, "steps")), 200.0);
    // V100 = V[100], V∞ over k = 150..199 (50 values, inside 200 steps), AUC up to k = 100,
    // T1% at 0.01 V[0].
    assert_eq!(num(at(&c, "metrics.v_at")), 100.0);
    let w = nums(at(&c, "metrics.steady_window"));
    assert_eq!(w, [150.0, 199.0]);
    assert_eq!(w[1] - w[0] + 1.0, 50.0);
    assert!(w[1] < num(at(&c, "steps")));
    assert_eq!(num(at(&c, "metrics.auc_end")), 100.0);
    assert_eq!(num(at(&c, "metrics.settle_fraction")), 0.01);
    // 10 formation pairs among five agents.
    assert_eq!(5 * 4 / 2, 10);
    // SOSH with γ = 0.3, M = 0.5; four W-MSR readings with F = 1; Huber with c = 1.
    let methods = at(&c, "method").as_array().unwrap();
    let of = |kind: &'static str| {
        methods
            .iter()
            .filter(move |m| m["kind"].as_str() == Some(kind))
    };
    let sosh: Vec<_> = of("sosh_oracle").collect();
    assert_eq!(sosh.len(), 1);
    assert_eq!((num(&sosh[0]["gamma"]), num(&sosh[0]["m"])), (0.3, 0.5));
    let variants: Vec<&str> = of("wmsr").map(|m| m["variant"].as_str().unwrap()).collect();
    assert_eq!(variants, ["standard", "trimmed", "distance", "residual"]);
    assert!(of("wmsr").all(|m| num(&m["f"]) == 1.0));
    assert!(of("huber").all(|m| num(&m["c"]) == 1.0));
    // The test the page names exists; the closed forms' test file exists.
    assert!(read("crates/cli/src/reproduce.rs").contains("fn committed_paper_results_are_current"));
    assert!(
        root()
            .join("crates/sim/tests/paper_closed_forms.rs")
            .exists()
    );
    for f in [
        "curves.parquet",
        "trials.parquet",
        "summary.parquet",
        "table.md",
        "auc_violin.png",
        "error_curves.png",
    ] {
        assert!(root().join("results/paper").join(f).exists(), "{f}");
    }
}

#[test]
fn reproduction_closed_forms_match_the_committed_results() {
    let c = toml_file("results/paper/config.toml");
    let p = Paper::load();
    let n = num(at(&c, "graph.n"));
    let b = nums(at(&c, "attack.vector"));
    let b2: f64 = b.iter().map(|x| x * x).sum();
    // No mitigation: V = ½ (N−1) ‖b/N‖² = ½ · 4 · 18/25 = 1.44, the paper's 1.44.
    let v_none = 0.5 * (n - 1.0) * b2 / (n * n);
    assert_eq!((b2, n), (18.0, 5.0));
    assert!(close(v_none, 1.44));
    // Huber: a = c/(N−1) = 1/4, V = ½ (N−1) a² = 0.125, the paper's 0.125.
    let huber = at(&c, "method")
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["kind"].as_str() == Some("huber"))
        .unwrap();
    let a = num(&huber["c"]) / (n - 1.0);
    assert_eq!(a, 0.25);
    let v_huber = 0.5 * (n - 1.0) * a * a;
    assert!(close(v_huber, 0.125));
    for (method, v) in [("none", v_none), ("huber", v_huber)] {
        for metric in ["V100", "Vinf"] {
            // Exact cells: ours and the paper's are the closed form.
            assert!(
                (p.get(method, metric, "value") - v).abs() < 1e-6,
                "{method} {metric}"
            );
            assert_eq!(p.get(method, metric, "paper"), v, "{method} {metric}");
        }
    }
    // T1% is never reached without mitigation, in ours and in the paper's table.
    let status = strs(&p.df, "status")[p.index("none", "T1")].clone();
    assert_eq!(status, "never_reached");
    assert!(p.get("none", "T1", "paper").is_infinite());
    // The formation drifts rigidly at Δt (N−1) b/N per step without mitigation.
    let dt = num(at(&c, "dt"));
    let df = parquet("results/paper/trajectories.parquet");
    let (method, trial, k) = (strs(&df, "method"), f64s(&df, "trial"), f64s(&df, "k"));
    let (agent, x, y) = (f64s(&df, "agent"), f64s(&df, "x"), f64s(&df, "y"));
    // One row per (step, agent, neighbour): the first row of each agent.
    let centroid = |step: f64| {
        let mut rows: Vec<usize> = Vec::new();
        for i in 0..df.height() {
            if method[i] == "none"
                && trial[i] == Some(0.0)
                && k[i] == Some(step)
                && !rows.iter().any(|&j| agent[j] == agent[i])
            {
                rows.push(i);
            }
        }
        assert_eq!(rows.len(), 5);
        let mean = |c: &[Option<f64>]| rows.iter().map(|&i| c[i].unwrap()).sum::<f64>() / 5.0;
        [mean(&x), mean(&y)]
    };
    let (c0, c1) = (centroid(198.0), centroid(199.0));
    for d in 0..2 {
        let drift = dt * (n - 1.0) * b[d] / n;
        assert!(
            (c1[d] - c0[d] - drift).abs() < 1e-6 * drift,
            "{d}: {}",
            c1[d] - c0[d]
        );
    }
}

#[test]
fn reproduction_verdicts_are_the_committed_ones() {
    let p = Paper::load();
    let metrics = ["V100", "Vinf", "AUC", "T1"];
    let consistent =
        |m: &str| -> Vec<bool> { metrics.iter().map(|q| p.consistent(m, q)).collect() };
    // No mitigation, the SOSH oracle and Huber reproduce in every cell; W-MSR only as the
    // distance-trimmed variant, in all four cells.
    for m in ["none", "sosh_oracle", "huber", "wmsr_distance"] {
        assert_eq!(consistent(m), [true; 4], "{m}");
    }
    // The standard algorithm converges orders of magnitude faster than printed.
    assert_eq!(consistent("wmsr_standard"), [false; 4]);
    for q in ["V100", "Vinf"] {
        let ratio = p.get("wmsr_standard", q, "paper") / p.get("wmsr_standard", q, "value");
        assert!(ratio > 100.0, "{q}: {ratio}");
    }
    // wmsr_trimmed and wmsr_residual match the AUC, wmsr_trimmed also T1%, not the tail.
    assert_eq!(consistent("wmsr_trimmed"), [false, false, true, true]);
    assert_eq!(consistent("wmsr_residual"), [false, false, true, false]);
    // SOSH has the smallest AUC and the fastest T1%, in ours and in the paper's table.
    for col in ["value", "paper"] {
        for q in ["AUC", "T1"] {
            let sosh = p.get("sosh_oracle", q, col);
            for m in p.methods().iter().filter(|m| *m != "sosh_oracle") {
                assert!(sosh < p.get(m, q, col), "{col} {q}: {m}");
            }
        }
    }
    // Its V∞ is about eight orders of magnitude above W-MSR's (distance) in both tables, and
    // fourteen above the standard W-MSR's in ours.
    let decades = |a: f64, b: f64| (a / b).log10().round();
    for col in ["value", "paper"] {
        let d = decades(
            p.get("sosh_oracle", "Vinf", col),
            p.get("wmsr_distance", "Vinf", col),
        );
        assert_eq!(d, 8.0, "{col}");
    }
    assert_eq!(
        decades(
            p.get("sosh_oracle", "Vinf", "value"),
            p.get("wmsr_standard", "Vinf", "value")
        ),
        14.0
    );
    // The verdict rule: within √2 times the interval around ours, plus 5e-7 relative.
    use sosh_report::table::{Verdict, verdict};
    let w = std::f64::consts::SQRT_2 * 0.1;
    assert_eq!(
        verdict(1.0 + 0.999 * w, 1.0, (0.9, 1.1)),
        Verdict::Consistent
    );
    assert_eq!(
        verdict(1.0 + 1.001 * w, 1.0, (0.9, 1.1)),
        Verdict::Inconsistent
    );
    assert_eq!(
        verdict(1.44 * (1.0 + 4e-7), 1.44, (1.44, 1.44)),
        Verdict::Consistent
    );
    assert_eq!(
        verdict(1.44 * (1.0 + 6e-7), 1.44, (1.44, 1.44)),
        Verdict::Inconsistent
    );
}

// ---------------------------------------------------------------------------------------------
// docs/detection.md

/// results/detect/detection.parquet by (scenario, method).
struct Detection {
    df: DataFrame,
    scenario: Vec<String>,
    method: Vec<String>,
}

impl Detection {
    fn load() -> Detection {
        let df = parquet("results/detect/detection.parquet");
        Detection {
            scenario: strs(&df, "scenario"),
            method: strs(&df, "method"),
            df,
        }
    }

    fn get(&self, scenario: &str, method: &str, col: &str) -> f64 {
        let i = (0..self.df.height())
            .find(|&i| self.scenario[i] == scenario && self.method[i] == method)
            .unwrap_or_else(|| panic!("no {scenario} {method}"));
        f64s(&self.df, col)[i].unwrap_or(f64::NAN)
    }

    fn scenarios(&self) -> Vec<String> {
        let mut v: Vec<String> = Vec::new();
        for s in &self.scenario {
            if !v.contains(s) {
                v.push(s.clone());
            }
        }
        v
    }
}

/// results/detect/roc.parquet: the κ sweep of sosh_nominal, per scenario.
struct Roc {
    kappa: Vec<f64>,
    scenario: Vec<String>,
    cols: DataFrame,
}

impl Roc {
    fn load() -> Roc {
        let cols = parquet("results/detect/roc.parquet");
        Roc {
            kappa: f64s(&cols, "kappa")
                .into_iter()
                .map(Option::unwrap)
                .collect(),
            scenario: strs(&cols, "scenario"),
            cols,
        }
    }

    /// `(κ, value of col)` of a scenario, in κ order.
    fn series(&self, scenario: &str, col: &str) -> Vec<(f64, f64)> {
        let v = f64s(&self.cols, col);
        let mut s: Vec<(f64, f64)> = (0..self.kappa.len())
            .filter(|&i| self.scenario[i] == scenario)
            .map(|i| (self.kappa[i], v[i].unwrap_or(f64::NAN)))
            .collect();
        s.sort_by(|a, b| a.0.total_cmp(&b.0));
        assert!(!s.is_empty(), "{scenario}");
        s
    }
}

/// `8.270e-5`, as detection.md prints V values.
fn e3(v: f64) -> String {
    format!("{v:.3e}")
}

#[test]
fn detection_calibration_claims_match_the_committed_thresholds() {
    let t = toml_file("results/thresholds/detect.toml");
    let detect = toml_file("configs/detect.toml");
    let doc = read("docs/detection.md");
    // What `cargo xtask calibrate` printed, from the committed thresholds file.
    let links = at(&t, "link").as_array().unwrap();
    let deltas: Vec<f64> = links.iter().map(|l| num(&l["delta"])).collect();
    let (lo, hi) = (
        deltas.iter().copied().fold(f64::INFINITY, f64::min),
        deltas.iter().copied().fold(0.0, f64::max),
    );
    let kappa = num(at(&t, "kappa"));
    let printed = format!(
        "calibrated {} links of {} ({} predictor, warm-up {}, {} attack-free trials)\n\
         link thresholds at kappa = {kappa}: delta in [{lo:.6}, {hi:.6}]\n\
         in-sample false alarms at kappa = {kappa}: {:.6} per link-step ({} link-steps), {:.6} per agent-step (any link), {:.6} per agent-step (r_i > delta_i)\n\
         wrote results/thresholds/detect.toml\n",
        links.len(),
        at(&t, "experiment").as_str().unwrap(),
        at(&t, "predictor").as_str().unwrap(),
        num(at(&t, "warm_up")),
        num(at(&t, "trials")),
        num(at(&t, "in_sample.per_link_step")),
        num(at(&t, "in_sample.link_steps")),
        num(at(&t, "in_sample.per_agent_step")),
        num(at(&t, "in_sample.agent_sum_per_agent_step")),
    );
    assert!(
        doc.contains(&printed),
        "docs/detection.md: the calibrate output should read\n{printed}"
    );
    // The floor (1e-9); reconnection after 3 agreeing steps.
    assert_eq!(num(at(&t, "floor")), 1e-9);
    assert_eq!(num(at(&detect, "detection.reconnect")), 3.0);
    // The paper's SOSH row replaces agent 2's broadcast from k = 0.
    assert_eq!(
        num(at(&toml_file("configs/paper.toml"), "attack.start")),
        0.0
    );

    // At κ = 3 the observed attack-free rate (0.00540, also in the attack_free table) agrees
    // with the in-sample rate (0.00551); below κ = 3 it is lower, above higher, by more than
    // two binomial standard errors at κ = 2, 2.5, 3.5, 4 and 4.5, not at 5 and 6.
    let roc = Roc::load();
    let observed = roc.series("attack_free", "false_alarms_per_link_step");
    let in_sample = roc.series("attack_free", "in_sample_false_alarms_per_link_step");
    let eval_link_steps = num(at(&detect, "trials"))
        * links.len() as f64
        * (num(at(&detect, "steps")) - num(at(&detect, "detection.warm_up")));
    let cal_link_steps = num(at(&t, "in_sample.link_steps"));
    let mut beyond = Vec::new();
    for ((k, o), (_, i)) in observed.iter().zip(&in_sample) {
        let se = (o / eval_link_steps + i / cal_link_steps).sqrt();
        if (o - i).abs() > 2.0 * se {
            beyond.push(*k);
        }
        if *k < 3.0 {
            assert!(o < i, "{k}");
        } else if *k > 3.0 {
            assert!(o > i, "{k}");
        }
        if *k == 3.0 {
            assert_eq!(
                (format!("{o:.5}"), format!("{i:.5}")),
                ("0.00540".into(), "0.00551".into())
            );
        }
        if *k == 2.0 {
            assert_eq!(
                (format!("{o:.5}"), format!("{i:.5}")),
                ("0.03308".into(), "0.03721".into())
            );
        }
        if *k == 4.5 {
            assert_eq!(
                (format!("{o:.5}"), format!("{i:.5}")),
                ("0.00021".into(), "0.00013".into())
            );
        }
    }
    assert_eq!(beyond, [2.0, 2.5, 3.5, 4.0, 4.5]);
    let d = Detection::load();
    assert_eq!(
        format!(
            "{:.5}",
            d.get("attack_free", "sosh_nominal", "false_alarms_per_link_step")
        ),
        "0.00540"
    );
    // About half a percent of link-steps and two percent of agent-steps exceed r̄ + 3σ, far
    // more than a Gaussian's one-sided 3σ tail (0.00135).
    let per_link = num(at(&t, "in_sample.per_link_step"));
    let per_agent = num(at(&t, "in_sample.per_agent_step"));
    assert!((0.004..0.006).contains(&per_link) && (0.015..0.025).contains(&per_agent));
    assert!(per_link > 2.0 * 0.00135);
}

#[test]
fn detection_verdicts_match_the_committed_results() {
    let roc = Roc::load();
    let d = Detection::load();
    let t = toml_file("results/thresholds/detect.toml");
    let detect = toml_file("configs/detect.toml");
    // Every neighbour flags the bias (k = 50 and k = 20), the two-faced bias and a random
    // attacker at the onset step itself, at every κ of the sweep.
    for s in ["bias_k50", "bias_k20", "two_faced_k50", "bias_random1_k50"] {
        let pairs = roc.series(s, "pairs");
        let detected = roc.series(s, "detected");
        let delay = roc.series(s, "delay_max");
        assert_eq!(pairs.len(), 8, "{s}");
        for i in 0..pairs.len() {
            assert!(pairs[i].1 > 0.0 && detected[i].1 == pairs[i].1, "{s}");
            assert_eq!(delay[i].1, 0.0, "{s} at κ = {}", delay[i].0);
        }
    }
    let start = |label: &str| {
        let sc = at(&detect, "detection.scenario").as_array().unwrap();
        let s = sc
            .iter()
            .find(|s| s["label"].as_str() == Some(label))
            .unwrap();
        num(&s["attack"]["start"])
    };
    assert_eq!(
        (num(at(&detect, "attack.start")), start("bias_k20")),
        (50.0, 20.0)
    );
    assert_eq!(start("frozen_k20"), 20.0);
    // The ramp is detected later as κ grows.
    let ramp = roc.series("ramp_k50", "delay_mean");
    assert!(ramp.windows(2).all(|w| w[1].1 > w[0].1), "{ramp:?}");
    // The frozen value is mostly never detected (at most 10% of pairs) and does little harm
    // (V∞ without mitigation within 10% of the attack-free one); replay is detected in most
    // pairs at every κ.
    let frac = |s: &str| -> Vec<f64> {
        roc.series(s, "detected")
            .iter()
            .zip(roc.series(s, "pairs"))
            .map(|(d, p)| d.1 / p.1)
            .collect()
    };
    assert!(frac("frozen_k20").iter().all(|&f| f <= 0.1));
    assert!(frac("replay_k50").iter().all(|&f| f > 0.5));
    let free = d.get("attack_free", "none", "Vinf");
    assert_eq!(e3(free), "5.757e-5");
    assert!(d.get("frozen_k20", "none", "Vinf") <= 1.1 * free);
    // The delay-0 "detections" of the ramp (8/400) and of the frozen value (4/400) at κ = 3.
    let ev = parquet("results/detect/detection_events.parquet");
    let (sc, me) = (strs(&ev, "scenario"), strs(&ev, "method"));
    let (onset, at_k) = (f64s(&ev, "onset"), f64s(&ev, "detected_at"));
    for (s, count) in [("ramp_k50", 8), ("frozen_k20", 4)] {
        let rows: Vec<usize> = (0..ev.height())
            .filter(|&i| sc[i] == s && me[i] == "sosh_nominal")
            .collect();
        assert_eq!(rows.len(), 400, "{s}");
        let zero = rows
            .iter()
            .filter(|&&i| at_k[i].is_some() && at_k[i] == onset[i])
            .count();
        assert_eq!(zero, count, "{s}");
        assert_eq!(
            d.get(s, "sosh_nominal", "within_one_step"),
            count as f64,
            "{s}"
        );
    }
    // The ramp's first-step offset 0.002·√2 ≈ 0.003 is far below every δ (0.041 and more).
    let sc_ramp = at(&detect, "detection.scenario")
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["label"].as_str() == Some("ramp_k50"))
        .unwrap();
    let v = nums(&sc_ramp["attack"]["vector"]);
    assert_eq!(v, [0.002, 0.002]);
    let offset = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    assert_eq!(format!("{offset:.3}"), "0.003");
    let min_delta = at(&t, "link")
        .as_array()
        .unwrap()
        .iter()
        .map(|l| num(&l["delta"]))
        .fold(f64::INFINITY, f64::min);
    assert!(min_delta >= 0.041 && offset < min_delta / 10.0);

    // Second order never beats first order with the same window and horizon.
    for s in d.scenarios() {
        for (second, first) in [
            ("sosh_taylor2", "sosh_taylor1"),
            ("sosh_taylor2_w10_h10", "sosh_taylor1_w10_h10"),
            ("sosh_taylor2_fd", "sosh_taylor1_fd"),
        ] {
            assert!(
                d.get(&s, second, "Vinf") >= d.get(&s, first, "Vinf"),
                "{s}: {second}"
            );
        }
    }
    let v = |s: &str, m: &str| d.get(s, m, "Vinf");
    let v100 = |s: &str, m: &str| d.get(s, m, "V100");
    let none_bias = v("bias_k50", "none");
    // Literal reading: after the k = 50 bias first order stays near the noise floor (within
    // a factor 1.5 of the attack-free V∞ without mitigation), second order drifts.
    assert_eq!(e3(v("bias_k50", "sosh_taylor1")), "8.270e-5");
    assert!(v("bias_k50", "sosh_taylor1") < 1.5 * free);
    assert_eq!(e3(v100("bias_k50", "sosh_taylor2")), "4.044e-3");
    assert_eq!(e3(v("bias_k50", "sosh_taylor2")), "7.855e-2");
    assert!(v("bias_k50", "sosh_taylor2") > v100("bias_k50", "sosh_taylor2"));
    // Mid-transient (k = 20) both fail: worse than no mitigation.
    assert_eq!(e3(v("bias_k20", "sosh_taylor2")), "3.223e4");
    assert_eq!(e3(v("bias_k20", "sosh_taylor1")), "1.058e2");
    for m in ["sosh_taylor2", "sosh_taylor1"] {
        assert!(v("bias_k20", m) > v("bias_k20", "none"), "{m}");
    }
    // Minimal windows: both fail after the k = 50 bias; second order also attack-free.
    assert_eq!(e3(v("bias_k50", "sosh_taylor2_fd")), "1.588e7");
    for m in ["sosh_taylor2_fd", "sosh_taylor1_fd"] {
        assert!(v("bias_k50", m) > none_bias, "{m}");
    }
    assert!(v("attack_free", "sosh_taylor2_fd") > 1e3 * free);
    // Bounded: at the noise floor after the k = 50 bias (within 20% of the attack-free V∞
    // without mitigation), beside the nominal rollout and below the paper's oracle row.
    let b = "sosh_taylor2_w10_h10";
    assert_eq!(e3(v("bias_k50", b)), "6.344e-5");
    assert!(v("bias_k50", b) < 1.2 * free);
    assert_eq!(e3(v("bias_k50", "sosh_nominal")), "6.065e-5");
    assert_eq!(e3(v("bias_k50", "sosh_oracle")), "2.505e-4");
    assert!(v("bias_k50", b) < v("bias_k50", "sosh_oracle"));
    assert_eq!(e3(v("bias_k20", b)), "2.469e-3");
    assert_eq!(e3(v("bias_k20", "sosh_taylor1_w10_h10")), "7.175e-5");
    // Under the ramp, detected after about 25 steps, it ends at V∞ = 4.580, worse than no
    // mitigation.
    let delay = d.get("ramp_k50", b, "delay_mean");
    assert!((22.5..27.5).contains(&delay), "{delay}");
    assert_eq!(format!("{:.3}", v("ramp_k50", b)), "4.580");
    assert!(v("ramp_k50", b) > v("ramp_k50", "none"));
    // The nominal rollout is at the noise floor in every scenario (within 20% of the
    // attack-free V∞ without mitigation) and below the oracle f(x) run with detection.
    for s in d.scenarios() {
        assert!(v(&s, "sosh_nominal") < 1.2 * free, "{s}");
        assert!(v(&s, "sosh_nominal") < v(&s, "sosh_detect_oracle"), "{s}");
    }
    // The translation test the page names shifts by [7, −3] and bounds the others by 1e-9.
    let sim_test = read("crates/sim/tests/detection.rs");
    assert!(sim_test.contains("[7.0, -3.0]") && sim_test.contains("worst < 1e-9"));
}
