//! Untrusted inputs: tampered shard folders, thresholds files and paper tables fail with exit
//! code 2 and one line naming the file and the field, never a panic and never an output
//! folder; no command writes a non-finite value. A seeded fuzz of `shard.json` and of
//! thresholds files runs `merge` and the calibration step in-process.

use std::fs;
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use polars::prelude::{Column, DataFrame, DataType, ParquetWriter};
use sosh_report::export::read_parquet;

/// Two points × 2 trials × 2 methods (one detecting), 12 steps: shards in a fraction of a
/// second.
const BASE: &str = r#"
name = "t"
seed = 11
trials = 2
steps = 12
dt = 0.1
[graph]
kind = "complete"
n = 4
[formation]
kind = "polygon"
[initial]
low = -0.5
high = 1.5
[attack]
agents = [2]
kind = "bias"
vector = [3.0, 3.0]
[metrics]
v_at = 8
steady_window = [8, 11]
auc_end = 8
bootstrap = 10
[detection]
calibration_trials = 2
warm_up = 2
[[method]]
kind = "none"
[[method]]
kind = "sosh"
hallucination = "nominal"
"#;

const SWEEP: &str = r#"
base = "base.toml"
[[axis]]
path = "attack.vector.0"
values = [0.5, 3.0]
"#;

fn sosh(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sosh"))
        .args(args)
        .output()
        .expect("sosh runs")
}

fn ok(args: &[&str]) -> Output {
    let o = sosh(args);
    assert!(
        o.status.success(),
        "{args:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A scratch folder with the sweep and its base.
fn scratch(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sosh-untrusted-{tag}-{}", std::process::id()));
    fs::remove_dir_all(&dir).ok();
    fs::create_dir_all(&dir).unwrap();
    fs::write(dir.join("base.toml"), BASE).unwrap();
    fs::write(dir.join("sweep.toml"), SWEEP).unwrap();
    dir
}

/// The one stderr line of a usage error (exit code 2), which names `file` and `field`.
fn usage_error(o: &Output, file: &str, field: &str) -> String {
    let err = String::from_utf8_lossy(&o.stderr).trim_end().to_string();
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("error:")).collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(
        lines[0].contains(&format!("{file}: {field}")),
        "expected {file}: {field} in {err}"
    );
    lines[0].to_string()
}

/// Shards 0/2 and 1/2 of the sweep in `dir`.
fn shards(dir: &Path) -> [PathBuf; 2] {
    let sweep = dir.join("sweep.toml");
    [0, 1].map(|i| {
        let out = dir.join(format!("shard{i}"));
        ok(&[
            "sweep",
            s(&sweep),
            "--shard",
            &format!("{i}/2"),
            "--out",
            s(&out),
            "--quiet",
        ]);
        out
    })
}

/// A copy of the shard folder `from` as `to`, with `edit` applied to its `shard.json`.
fn with_manifest(from: &Path, to: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    copy_dir(from, to);
    let p = to.join("shard.json");
    let mut v: serde_json::Value = serde_json::from_str(&fs::read_to_string(&p).unwrap()).unwrap();
    edit(&mut v);
    fs::write(&p, serde_json::to_string_pretty(&v).unwrap()).unwrap();
}

fn copy_dir(from: &Path, to: &Path) {
    fs::remove_dir_all(to).ok();
    fs::create_dir_all(to).unwrap();
    for e in fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        fs::copy(e.path(), to.join(e.file_name())).unwrap();
    }
}

/// Writes `df` as parquet as it is (NaN stays NaN: not through sosh's writer).
fn write_raw(path: &Path, mut df: DataFrame) {
    ParquetWriter::new(fs::File::create(path).unwrap())
        .finish(&mut df)
        .unwrap();
}

#[test]
fn merge_refuses_shard_indices_and_counts_out_of_range() {
    let dir = scratch("counts");
    let [a, b] = shards(&dir);
    let out = dir.join("merged");
    let t = dir.join("t0");
    for (edit, field, says) in [
        (
            serde_json::json!({"shard": 2}),
            "shard",
            "must be < count = 2, got 2",
        ),
        (
            serde_json::json!({"shard": 7}),
            "shard",
            "must be < count = 2, got 7",
        ),
        (
            serde_json::json!({"count": 0}),
            "count",
            "must be >= 1, got 0",
        ),
        (serde_json::json!({"shard": -1}), "shard", "invalid value"),
        (serde_json::json!({"count": 1e300}), "count", "invalid type"),
        (serde_json::json!({"count": "NaN"}), "count", "invalid type"),
        (
            serde_json::json!({"units": [[0, 0, 1]]}),
            "units[0]",
            "expected [0, 0, 2]",
        ),
        (
            serde_json::json!({"units": [[9, 0, 2]]}),
            "units[0]",
            "got [9, 0, 2]",
        ),
        (
            serde_json::json!({"extra": 1}),
            "",
            "unknown field \"extra\"",
        ),
    ] {
        with_manifest(&a, &t, |v| {
            for (k, x) in edit.as_object().unwrap() {
                v[k] = x.clone();
            }
        });
        // The tampered shard first, then second: the error names it either way.
        for args in [[s(&t), s(&b)], [s(&b), s(&t)]] {
            let mut cmd = vec!["merge", "--quiet", "--out", s(&out)];
            cmd.extend(args);
            let e = usage_error(&sosh(&cmd), &format!("{}/shard.json", s(&t)), field);
            assert!(e.contains(says), "{edit}: {e}");
            assert!(!out.exists());
        }
    }
    // A count of 2^64 − 1: beside the other shard, whichever comes second differs; alone,
    // one line and nothing allocated by it.
    with_manifest(&a, &t, |v| v["count"] = u64::MAX.into());
    let e = usage_error(
        &sosh(&["merge", "--quiet", "--out", s(&out), s(&b), s(&t)]),
        &format!("{}/shard.json", s(&t)),
        "count",
    );
    assert!(e.contains("differs from"), "{e}");
    with_manifest(&a, &t, |v| v["count"] = u64::MAX.into());
    let e = usage_error(
        &sosh(&["merge", "--quiet", "--out", s(&out), s(&t)]),
        &format!("{}/shard.json", s(&t)),
        "count",
    );
    assert!(
        e.contains("missing shards 1-18446744073709551614 of 18446744073709551615"),
        "{e}"
    );
    // A missing field, and text that is not JSON.
    with_manifest(&a, &t, |v| {
        v.as_object_mut().unwrap().remove("units");
    });
    let e = usage_error(
        &sosh(&["merge", "--quiet", "--out", s(&out), s(&t), s(&b)]),
        &format!("{}/shard.json", s(&t)),
        "",
    );
    assert!(e.contains("missing field \"units\""), "{e}");
    fs::write(t.join("shard.json"), "{\"format\": ").unwrap();
    usage_error(
        &sosh(&["merge", "--quiet", "--out", s(&out), s(&t), s(&b)]),
        &format!("{}/shard.json", s(&t)),
        "",
    );
    // A shard given twice, or missing.
    let e = usage_error(
        &sosh(&["merge", "--quiet", "--out", s(&out), s(&a), s(&a)]),
        "",
        "",
    );
    assert!(e.contains("given twice"), "{e}");
    let e = usage_error(
        &sosh(&["merge", "--quiet", "--out", s(&out), s(&b)]),
        &format!("{}/shard.json", s(&b)),
        "count",
    );
    assert!(e.contains("missing shards 0 of 2"), "{e}");
    assert!(!out.exists());
    ok(&["merge", "--quiet", "--out", s(&out), s(&a), s(&b)]);
    fs::remove_dir_all(&dir).ok();
}

#[test]
fn merge_refuses_truncated_or_non_finite_curves() {
    let dir = scratch("curves");
    let [a, b] = shards(&dir);
    let out = dir.join("merged");
    let t = dir.join("t0");
    let curves = read_parquet(&a.join("curves.parquet")).unwrap();
    let file = format!("{}/curves.parquet", s(&t));
    let merge = || sosh(&["merge", "--quiet", "--out", s(&out), s(&t), s(&b)]);
    // Fewer rows than the horizon asks for.
    copy_dir(&a, &t);
    write_raw(
        &t.join("curves.parquet"),
        curves.slice(0, curves.height() - 3),
    );
    let e = usage_error(&merge(), &file, "rows");
    assert!(e.contains("steps + 1 values of V"), "{e}");
    // A curve value that is NaN, infinite, negative or null.
    let v: Vec<f64> = curves
        .column("V")
        .unwrap()
        .f64()
        .unwrap()
        .iter()
        .map(|x| x.unwrap())
        .collect();
    for bad in [Some(f64::NAN), Some(f64::INFINITY), Some(-1.0), None] {
        let mut w: Vec<Option<f64>> = v.iter().copied().map(Some).collect();
        w[5] = bad;
        let mut df = curves.clone();
        df.with_column(Column::new("V".into(), w)).unwrap();
        copy_dir(&a, &t);
        write_raw(&t.join("curves.parquet"), df);
        let e = usage_error(&merge(), &file, "V[5]");
        assert!(e.contains("must be finite and >= 0"), "{e}");
    }
    // Rows of another trial, and a column of the wrong type.
    let mut trial: Vec<u32> = curves
        .column("trial")
        .unwrap()
        .u32()
        .unwrap()
        .iter()
        .map(|x| x.unwrap())
        .collect();
    trial[0] = 9;
    let mut df = curves.clone();
    df.with_column(Column::new("trial".into(), trial)).unwrap();
    copy_dir(&a, &t);
    write_raw(&t.join("curves.parquet"), df);
    usage_error(&merge(), &file, "trial[0]");
    let mut df = curves.clone();
    df.with_column(Column::new("V".into(), vec!["x"; curves.height()]))
        .unwrap();
    copy_dir(&a, &t);
    write_raw(&t.join("curves.parquet"), df);
    usage_error(&merge(), &file, "V");
    fs::write(t.join("curves.parquet"), b"PAR1 not parquet").unwrap();
    usage_error(&merge(), &file, "");
    assert!(!out.exists());
    fs::remove_dir_all(&dir).ok();
}

#[test]
fn merge_refuses_inconsistent_detection_counts() {
    let dir = scratch("records");
    let [a, b] = shards(&dir);
    let out = dir.join("merged");
    let t = dir.join("t0");
    let records = read_parquet(&a.join("records.parquet")).unwrap();
    let file = format!("{}/records.parquet", s(&t));
    let merge = || sosh(&["merge", "--quiet", "--out", s(&out), s(&t), s(&b)]);
    let col = |n: &str| -> Vec<Option<u64>> {
        records.column(n).unwrap().u64().unwrap().iter().collect()
    };
    let pairs = col("pairs");
    let row = pairs
        .iter()
        .position(Option::is_some)
        .expect("a detecting row");
    let p = pairs[row].unwrap();
    let rewrite = |name: &str, values: Vec<Option<u64>>| {
        let mut df = records.clone();
        df.with_column(Column::new(name.into(), values)).unwrap();
        copy_dir(&a, &t);
        write_raw(&t.join("records.parquet"), df);
    };
    let mut detected = col("detected");
    detected[row] = Some(p + 1);
    rewrite("detected", detected);
    let e = usage_error(&merge(), &file, &format!("detected[{row}]"));
    assert!(e.contains(&format!("must be <= pairs = {p}")), "{e}");
    let mut fa = col("false_alarm_steps");
    fa[row] = Some(col("agent_steps")[row].unwrap() + 1);
    rewrite("false_alarm_steps", fa);
    usage_error(&merge(), &file, &format!("false_alarm_steps[{row}]"));
    let mut delay = col("delay_sum");
    delay[row] = Some(u64::MAX);
    rewrite("delay_sum", delay);
    usage_error(&merge(), &file, &format!("delay_sum[{row}]"));
    let mut detected = col("detected");
    detected[row] = None;
    rewrite("detected", detected);
    usage_error(&merge(), &file, &format!("detected[{row}]"));
    let mut diverged = col("diverged_at");
    diverged[0] = Some(13);
    rewrite("diverged_at", diverged);
    usage_error(&merge(), &file, "diverged_at[0]");
    // A duplicate (point, method, trial), and a record of a point out of range.
    let trial: Vec<u32> = records
        .column("trial")
        .unwrap()
        .u32()
        .unwrap()
        .iter()
        .map(|x| x.unwrap())
        .collect();
    let mut dup = trial.clone();
    dup[1] = dup[0];
    let mut df = records.clone();
    df.with_column(Column::new("trial".into(), dup)).unwrap();
    copy_dir(&a, &t);
    write_raw(&t.join("records.parquet"), df);
    usage_error(&merge(), &file, "trial[1]");
    let mut df = records.clone();
    df.with_column(Column::new("point".into(), vec![7u32; records.height()]))
        .unwrap();
    copy_dir(&a, &t);
    write_raw(&t.join("records.parquet"), df);
    usage_error(&merge(), &file, "point[0]");
    copy_dir(&a, &t);
    write_raw(&t.join("records.parquet"), records.slice(0, 1));
    usage_error(&merge(), &file, "rows");
    assert!(!out.exists());
    fs::remove_dir_all(&dir).ok();
}

/// `BASE` reading its thresholds from `th.toml` beside it, written by `sosh calibrate`.
fn calibrated(dir: &Path) -> (PathBuf, String) {
    let base = dir.join("base.toml");
    let th = dir.join("th.toml");
    ok(&["calibrate", s(&base), "--out", s(&th)]);
    let cfg = dir.join("cfg.toml");
    fs::write(
        &cfg,
        BASE.replace("warm_up = 2", "warm_up = 2\nthresholds = \"th.toml\""),
    )
    .unwrap();
    (cfg, fs::read_to_string(&th).unwrap())
}

/// `text` with the `n`th line (from 0) starting with `key = ` set to `key = value`.
fn set_nth(text: &str, key: &str, n: usize, value: &str) -> String {
    let prefix = format!("{key} = ");
    let mut seen = 0;
    let lines: Vec<String> = text
        .lines()
        .map(|l| {
            if l.starts_with(&prefix) {
                seen += 1;
                if seen == n + 1 {
                    return format!("{prefix}{value}");
                }
            }
            l.to_string()
        })
        .collect();
    assert!(seen > n, "no {key} #{n}");
    lines.join("\n") + "\n"
}

#[test]
fn thresholds_files_with_non_finite_or_negative_values_are_refused() {
    let dir = scratch("thresholds");
    let (cfg, text) = calibrated(&dir);
    let out = dir.join("out");
    let th = dir.join("th.toml");
    let run = || sosh(&["run", s(&cfg), "--out", s(&out), "--no-trajectories"]);
    for (key, n, value, field) in [
        ("mean", 0, "nan", "link[0].mean"),
        ("std", 0, "-1.0", "link[0].std"),
        ("floor", 0, "nan", "floor"),
        ("mean", 3, "inf", "link[3].mean"),
        ("delta", 0, "-inf", "link[0].delta"),
        ("kappa", 0, "-3.0", "kappa"),
        ("count", 0, "-1", "link[0].count"),
        ("per_link_step", 0, "2.0", "in_sample.per_link_step"),
    ] {
        fs::write(&th, set_nth(&text, key, n, value)).unwrap();
        let e = usage_error(&run(), s(&th), field);
        assert!(e.contains("must be") || e.contains("invalid"), "{e}");
        assert!(!out.exists());
    }
    // A link of another graph, and a file cut short.
    fs::write(&th, set_nth(&text, "neighbor", 0, "3")).unwrap();
    let o = run();
    assert_eq!(o.status.code(), Some(2));
    fs::write(&th, &text[..text.len() / 2]).unwrap();
    assert_eq!(run().status.code(), Some(2));
    assert!(!out.exists());
    fs::write(&th, &text).unwrap();
    ok(&["run", s(&cfg), "--out", s(&out), "--no-trajectories"]);
    fs::remove_dir_all(&dir).ok();
}

#[test]
fn paper_tables_with_non_finite_values_are_refused_on_one_line() {
    let dir = scratch("paper");
    let out = dir.join("out");
    let table = dir.join("table.toml");
    let text = sosh_report::table::PAPER_TABLE;
    let run = || {
        sosh(&[
            "run",
            s(&dir.join("base.toml")),
            "--out",
            s(&out),
            "--paper-table",
            s(&table),
            "--no-trajectories",
        ])
    };
    fs::write(&table, text.replace("AUC  = 2.344917", "AUC  = inf")).unwrap();
    let e = usage_error(&run(), s(&table), "sosh.AUC");
    assert!(e.ends_with("must be finite, got inf"), "{e}");
    fs::write(&table, text.replace("V100 = 1.250000e-01", "V100 = -nan")).unwrap();
    usage_error(&run(), s(&table), "huber.V100");
    fs::write(&table, text.replace("T1   = 20", "T1   = \"never\"")).unwrap();
    usage_error(&run(), s(&table), "wmsr.T1");
    fs::write(&table, text.replace("T1   = 20", "T1   = 20 20")).unwrap();
    let e = usage_error(&run(), s(&table), "line ");
    assert!(e.contains("column"), "{e}");
    assert!(!out.exists());
    fs::remove_dir_all(&dir).ok();
}

/// Every float of every parquet file in `dir` is finite or null; returns the nulls.
fn nulls_of_finite_floats(dir: &Path) -> usize {
    let mut nulls = 0;
    for e in fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "parquet") {
            let df = read_parquet(&p).unwrap();
            for c in df.columns() {
                if c.dtype() == &DataType::Float64 {
                    for v in c.f64().unwrap().iter() {
                        match v {
                            Some(x) => {
                                assert!(x.is_finite(), "{}: {} has {x}", p.display(), c.name())
                            }
                            None => nulls += 1,
                        }
                    }
                }
            }
        }
    }
    nulls
}

#[test]
fn no_non_finite_value_is_written() {
    let dir = scratch("finite");
    // Huge initial states: V[0] overflows to inf before the run diverges.
    let cfg = dir.join("huge.toml");
    fs::write(
        &cfg,
        BASE.replace("low = -0.5", "low = -1e300")
            .replace("high = 1.5", "high = 1e300")
            .replace(
                "[graph]",
                "[trajectories]\nstride = 1\ntrials = [0]\n[graph]",
            ),
    )
    .unwrap();
    let out = dir.join("huge");
    ok(&["run", s(&cfg), "--out", s(&out)]);
    assert!(out.join("trajectories.parquet").exists());
    assert!(nulls_of_finite_floats(&out) > 0);
    let v: Vec<Option<f64>> = read_parquet(&out.join("curves.parquet"))
        .unwrap()
        .column("V")
        .unwrap()
        .f64()
        .unwrap()
        .iter()
        .collect();
    assert!(v.contains(&None), "{v:?}");
    // A stability sweep from a huge ‖z[0]‖, whose ‖z‖² overflows: its decay rate is null,
    // diverged_sim says why.
    let theory = dir.join("theory.toml");
    fs::write(
        &theory,
        "base = \"base.toml\"\n[theory]\ngamma = 0.1\nm = 0.5\nsteps = 50\n[[axis]]\npath = \"theory.initial_norm\"\nvalues = [0.01, 1e200]\n",
    )
    .unwrap();
    let out = dir.join("theory");
    ok(&["sweep", s(&theory), "--out", s(&out), "--quiet"]);
    nulls_of_finite_floats(&out);
    let df = read_parquet(&out.join("sweep.parquet")).unwrap();
    let rate: Vec<Option<f64>> = df
        .column("decay_rate_sim")
        .unwrap()
        .f64()
        .unwrap()
        .iter()
        .collect();
    let diverged: Vec<Option<bool>> = df
        .column("diverged_sim")
        .unwrap()
        .bool()
        .unwrap()
        .iter()
        .collect();
    assert!(rate[0].is_some() && rate[1].is_none(), "{rate:?}");
    assert_eq!(diverged, [Some(false), Some(true)]);
    // A graph without links: detection.md has no threshold range to print.
    let cfg = dir.join("nolinks.toml");
    fs::write(
        &cfg,
        BASE.replace(
            "kind = \"complete\"\nn = 4",
            "kind = \"edges\"\nn = 2\nedges = []",
        )
        .replace("agents = [2]", "agents = [1]"),
    )
    .unwrap();
    let out = dir.join("nolinks");
    ok(&["run", s(&cfg), "--out", s(&out)]);
    let md = fs::read_to_string(out.join("detection.md")).unwrap();
    let words = md.split(|c: char| !c.is_alphanumeric() && c != '-');
    assert!(
        !words
            .into_iter()
            .any(|w| ["inf", "-inf", "NaN"].contains(&w)),
        "{md}"
    );
    assert!(
        md.contains("No link thresholds: the graph has no links."),
        "{md}"
    );
    nulls_of_finite_floats(&out);
    fs::remove_dir_all(&dir).ok();
}

// ---------------------------------------------------------------------------------------------
// Fuzz

/// SplitMix64: a small seeded generator, enough to pick mutations reproducibly.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// A replacement value for a JSON leaf: edge numbers, non-numbers and wrong types.
fn json_junk(rng: &mut Rng, old: &serde_json::Value) -> Option<serde_json::Value> {
    use serde_json::json;
    if let Some(text) = old.as_str().filter(|t| t.contains(" = "))
        && rng.below(2) == 0
    {
        return Some(json!(toml_text_junk(rng, text)));
    }
    let near = old
        .as_u64()
        .map(|x| [x.wrapping_add(1), x.saturating_sub(1)]);
    Some(match rng.below(16) {
        0 => json!(0),
        1 => json!(-1),
        2 => json!(u64::MAX),
        3 => serde_json::from_str("18446744073709551616").unwrap(),
        4 => json!(1e300),
        5 => json!("NaN"),
        6 => json!("inf"),
        7 => serde_json::Value::Null,
        8 => json!(true),
        9 => json!([]),
        10 => json!({}),
        11 => json!("x"),
        12 => json!(0.5),
        13 => return None,
        _ => json!(near.map_or(1, |n| n[rng.below(2)])),
    })
}

/// A TOML text (a shard's sweep or base) with the value of one `key = value` line replaced.
fn toml_text_junk(rng: &mut Rng, text: &str) -> String {
    const VALUES: [&str; 10] = [
        "0",
        "-1",
        "1",
        "18446744073709551615",
        "4294967296",
        "1e308",
        "nan",
        "inf",
        "\"x\"",
        "[]",
    ];
    let lines: Vec<&str> = text.lines().collect();
    let candidates: Vec<usize> = (0..lines.len())
        .filter(|&i| lines[i].contains(" = "))
        .collect();
    let i = candidates[rng.below(candidates.len())];
    let key = lines[i].split(" = ").next().unwrap_or_default();
    let value = VALUES[rng.below(VALUES.len())];
    let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    out[i] = format!("{key} = {value}");
    out.join("\n") + "\n"
}

/// Applies one random change to the JSON value `v`: a leaf replaced or deleted, an array
/// shortened or grown.
fn mutate_json(rng: &mut Rng, v: &mut serde_json::Value) {
    match v {
        serde_json::Value::Object(map) if !map.is_empty() => {
            let keys: Vec<String> = map.keys().cloned().collect();
            let k = &keys[rng.below(keys.len())];
            if rng.below(3) == 0 || !matches!(map[k], serde_json::Value::Array(_)) {
                match json_junk(rng, &map[k]) {
                    Some(x) => {
                        map.insert(k.clone(), x);
                    }
                    None => {
                        map.remove(k);
                    }
                }
            } else {
                mutate_json(rng, map.get_mut(k).unwrap());
            }
        }
        serde_json::Value::Array(items) if !items.is_empty() => match rng.below(4) {
            0 => {
                items.pop();
            }
            1 => {
                let x = items[rng.below(items.len())].clone();
                items.push(x);
            }
            _ => {
                let i = rng.below(items.len());
                if items[i].is_array() && rng.below(2) == 0 {
                    mutate_json(rng, &mut items[i]);
                } else if let Some(x) = json_junk(rng, &items[i]) {
                    items[i] = x;
                } else {
                    items.remove(i);
                }
            }
        },
        other => {
            if let Some(x) = json_junk(rng, other) {
                *other = x;
            }
        }
    }
}

/// Runs a `sosh` command line in this process; `Err` if it panicked.
fn in_process(args: &[&str]) -> std::thread::Result<anyhow::Result<()>> {
    use clap::{Args, FromArgMatches, Subcommand};
    let cmd = sosh_cli::GlobalArgs::augment_args(sosh_cli::Command::augment_subcommands(
        clap::Command::new("sosh"),
    ));
    let matches = cmd.try_get_matches_from(args).expect("arguments parse");
    let command = sosh_cli::Command::from_arg_matches(&matches).expect("a command");
    // `--quiet` and the limits, as the command line takes them.
    sosh_cli::GlobalArgs::from_arg_matches(&matches)
        .expect("global flags")
        .install()
        .expect("limits");
    std::panic::catch_unwind(AssertUnwindSafe(|| command.run()))
}

/// Counts of a fuzz run.
#[derive(Debug, Default)]
struct Tally {
    unchanged: usize,
    succeeded: usize,
    refused: usize,
}

#[test]
fn fuzzed_shard_manifests_merge_or_fail_with_a_usage_error() {
    let dir = scratch("fuzz-shards");
    let originals = shards(&dir);
    let texts: Vec<serde_json::Value> = originals
        .iter()
        .map(|d| serde_json::from_str(&fs::read_to_string(d.join("shard.json")).unwrap()).unwrap())
        .collect();
    let work: Vec<PathBuf> = (0..2).map(|i| dir.join(format!("w{i}"))).collect();
    for (o, w) in originals.iter().zip(&work) {
        copy_dir(o, w);
    }
    let mut rng = Rng(0x5eed_0001);
    let mut tally = Tally::default();
    for case in 0..2000 {
        let mut mutated = texts.clone();
        // One to three changes, to one shard or (as a consistent tampering) to both.
        let both = rng.below(4) == 0;
        let target = rng.below(2);
        for _ in 0..1 + rng.below(3) {
            if both {
                // The same change to both: one seed for the two.
                let seed = rng.next();
                for m in &mut mutated {
                    mutate_json(&mut Rng(seed), m);
                }
            } else {
                mutate_json(&mut rng, &mut mutated[target]);
            }
        }
        if mutated == texts {
            tally.unchanged += 1;
            continue;
        }
        for (m, w) in mutated.iter().zip(&work) {
            let mut text = serde_json::to_string_pretty(m).unwrap();
            if rng.below(20) == 0 {
                // Cut short at a character boundary.
                let mut at = rng.below(text.len());
                while !text.is_char_boundary(at) {
                    at -= 1;
                }
                text.truncate(at);
            }
            fs::write(w.join("shard.json"), text).unwrap();
        }
        let out = dir.join(format!("m{case}"));
        let mut args = vec!["sosh", "merge", "--quiet", "--out", s(&out)];
        let order = if rng.below(2) == 0 { [0, 1] } else { [1, 0] };
        args.extend(order.map(|i| s(&work[i])));
        match in_process(&args) {
            Err(_) => panic!("case {case} panicked: {mutated:?}"),
            Ok(Ok(())) => {
                tally.succeeded += 1;
                fs::remove_dir_all(&out).ok();
            }
            Ok(Err(e)) => {
                let line = sosh_cli::error_line(&e);
                assert!(
                    sosh_cli::is_usage_error(&e),
                    "case {case}: not a usage error: {line}"
                );
                assert!(!line.contains('\n'), "case {case}: {line}");
                assert!(!out.exists(), "case {case}: {line}");
                tally.refused += 1;
            }
        }
    }
    eprintln!("shard.json fuzz: {tally:?}");
    assert!(tally.refused > 1000, "{tally:?}");
    fs::remove_dir_all(&dir).ok();
}

/// A replacement for a TOML leaf.
fn toml_junk(rng: &mut Rng, old: &toml::Value) -> Option<toml::Value> {
    use toml::Value as V;
    Some(match rng.below(14) {
        0 => V::Integer(0),
        1 => V::Integer(-1),
        2 => V::Integer(i64::MAX),
        3 => V::Float(f64::NAN),
        4 => V::Float(f64::INFINITY),
        5 => V::Float(f64::NEG_INFINITY),
        6 => V::Float(1e308),
        7 => V::Float(-0.5),
        8 => V::String("nan".into()),
        9 => V::Boolean(true),
        10 => V::Array(Vec::new()),
        11 => return None,
        12 => match old {
            V::Integer(i) => V::Integer(i.saturating_add(1)),
            V::Float(f) => V::Float(f * 2.0),
            other => other.clone(),
        },
        _ => V::Float(0.0),
    })
}

fn mutate_toml(rng: &mut Rng, v: &mut toml::Value) {
    match v {
        toml::Value::Table(t) if !t.is_empty() => {
            let keys: Vec<String> = t.keys().cloned().collect();
            let k = &keys[rng.below(keys.len())];
            let nested = matches!(t[k], toml::Value::Array(_) | toml::Value::Table(_));
            if nested && rng.below(4) != 0 {
                mutate_toml(rng, t.get_mut(k).unwrap());
            } else {
                match toml_junk(rng, &t[k]) {
                    Some(x) => {
                        t.insert(k.clone(), x);
                    }
                    None => {
                        t.remove(k);
                    }
                }
            }
        }
        toml::Value::Array(items) if !items.is_empty() => match rng.below(5) {
            0 => {
                items.remove(rng.below(items.len()));
            }
            1 => {
                let x = items[rng.below(items.len())].clone();
                items.push(x);
            }
            2 => {
                let (i, j) = (rng.below(items.len()), rng.below(items.len()));
                items.swap(i, j);
            }
            _ => {
                let i = rng.below(items.len());
                mutate_toml(rng, &mut items[i]);
            }
        },
        other => {
            if let Some(x) = toml_junk(rng, other) {
                *other = x;
            }
        }
    }
}

#[test]
fn fuzzed_thresholds_files_load_or_fail_with_a_config_error() {
    let dir = scratch("fuzz-thresholds");
    let (cfg, text) = calibrated(&dir);
    let th = dir.join("th.toml");
    let original: toml::Value = toml::from_str(&text).unwrap();
    let config = sosh_sim::ExperimentConfig::load(&cfg).unwrap();
    let mut rng = Rng(0x5eed_0002);
    let mut tally = Tally::default();
    for case in 0..2000 {
        let mut v = original.clone();
        for _ in 0..1 + rng.below(3) {
            mutate_toml(&mut rng, &mut v);
        }
        if v == original {
            tally.unchanged += 1;
            continue;
        }
        let mut text = match toml::to_string(&v) {
            Ok(t) => t,
            // Some shapes have no TOML text (a table after a value in an array).
            Err(_) => {
                tally.unchanged += 1;
                continue;
            }
        };
        if rng.below(20) == 0 {
            let mut at = rng.below(text.len());
            while !text.is_char_boundary(at) {
                at -= 1;
            }
            text.truncate(at);
        }
        fs::write(&th, &text).unwrap();
        let config = config.clone();
        let r = std::panic::catch_unwind(AssertUnwindSafe(|| {
            config.validate().and_then(sosh_sim::Experiment::calibrate)
        }));
        match r {
            Err(_) => panic!("case {case} panicked:\n{text}"),
            Ok(Ok(exp)) => {
                let th = exp
                    .detection
                    .as_ref()
                    .and_then(|d| d.setup.thresholds.clone())
                    .expect("thresholds");
                assert!(
                    th.links
                        .iter()
                        .map(|l| l.stats)
                        .chain(th.agents.iter().copied())
                        .all(|s| s.mean.is_finite() && s.std.is_finite() && s.std >= 0.0),
                    "case {case}:\n{text}"
                );
                tally.succeeded += 1;
            }
            Ok(Err(e)) => {
                assert!(!e.to_string().contains('\n'), "case {case}: {e}");
                tally.refused += 1;
            }
        }
    }
    eprintln!("thresholds fuzz: {tally:?}");
    assert!(tally.refused > 1000, "{tally:?}");
    fs::remove_dir_all(&dir).ok();
}

/// `merge --out` may not name one of its shards, nor a folder holding them (even with
/// `--force`): the shards stay as they were.
#[test]
fn merge_never_writes_over_its_own_shards() {
    let dir = scratch("merge-into-shard");
    let [a, b] = shards(&dir);
    let before = fs::read(a.join("records.parquet")).unwrap();
    for (out, force) in [(&a, false), (&a, true), (&dir, true)] {
        let mut args = vec!["merge", "--quiet", "--out", s(out), s(&a), s(&b)];
        if force {
            args.push("--force");
        }
        let o = sosh(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains("an input of this run"), "{err}");
    }
    assert_eq!(fs::read(a.join("records.parquet")).unwrap(), before);
    assert!(b.join("shard.json").is_file() && dir.join("sweep.toml").is_file());
    fs::remove_dir_all(&dir).ok();
}

/// A config is read once: a process substitution works; an endless stream stops at the
/// input size limit with exit 2 and one line.
#[test]
fn configs_are_read_once_and_bounded() {
    let dir = scratch("read-once");
    let out = dir.join("out");
    let o = Command::new("bash")
        .arg("-c")
        .arg(format!(
            "exec \"{}\" run <(cat \"{}\") --out \"{}\" --trials 2 --no-trajectories",
            env!("CARGO_BIN_EXE_sosh"),
            s(&dir.join("base.toml")),
            s(&out)
        ))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("summary.parquet").is_file());
    let o = sosh(&["run", "/dev/zero", "--out", s(&dir.join("zero"))]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("16 MiB"), "{err}");
    assert!(!dir.join("zero").exists());
    fs::remove_dir_all(&dir).ok();
}
