//! `cargo xtask sweep` / `merge` end to end: sharded-and-merged outputs equal the unsharded
//! ones byte for byte (uneven splits, more shards than points, GNU parallel), swept values
//! are typed columns, and bad input fails with one line and no output.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use polars::prelude::{DataType, ParquetReader, SerReader};

const BASE: &str = r#"
name = "t"
seed = 11
trials = 4
steps = 30
dt = 0.1
[graph]
kind = "complete"
n = 5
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
v_at = 20
steady_window = [20, 29]
auc_end = 20
bootstrap = 20
[detection]
calibration_trials = 4
warm_up = 2
[[method]]
kind = "none"
[[method]]
kind = "huber"
c = 1.0
[[method]]
kind = "sosh"
hallucination = "nominal"
"#;

// 3 biases × 2 graphs = 6 points × 4 trials = 24 units.
const SWEEP: &str = r#"
base = "base.toml"
[[axis]]
paths = ["attack.vector.0", "attack.vector.1"]
logspace = { start = 0.3, stop = 30.0, num = 3 }
[[axis]]
path = "graph"
values = [{ kind = "complete", n = 5 }, { kind = "cycle", n = 5 }]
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

/// A scratch folder with the sweep and its base.
fn scratch(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sosh-sweep-{tag}-{}", std::process::id()));
    fs::remove_dir_all(&dir).ok();
    fs::create_dir_all(&dir).unwrap();
    fs::write(dir.join("base.toml"), BASE).unwrap();
    fs::write(dir.join("sweep.toml"), SWEEP).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Every file of `a` exists in `b` with the same bytes, and no other; `run.json` (timings,
/// command line) and `sosh-manifest.json` (which holds run.json's checksum) only have to
/// exist.
fn assert_same_files(a: &Path, b: &Path) {
    let names = |d: &Path| {
        let mut v: Vec<String> = fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    };
    assert_eq!(names(a), names(b));
    assert!(names(a).contains(&"run.json".to_string()));
    assert!(names(a).contains(&"sosh-manifest.json".to_string()));
    for n in names(a)
        .into_iter()
        .filter(|n| n != "run.json" && n != "sosh-manifest.json")
    {
        assert!(
            fs::read(a.join(&n)).unwrap() == fs::read(b.join(&n)).unwrap(),
            "{n} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
}

fn shard_and_merge(dir: &Path, n: usize) -> PathBuf {
    let sweep = dir.join("sweep.toml");
    let mut shards = Vec::new();
    for i in 0..n {
        let out = dir.join(format!("n{n}-shard{i}"));
        ok(&[
            "sweep",
            s(&sweep),
            "--shard",
            &format!("{i}/{n}"),
            "--out",
            s(&out),
            "--quiet",
        ]);
        shards.push(out);
    }
    let merged = dir.join(format!("n{n}-merged"));
    let mut args = vec!["merge", "--quiet", "--out", s(&merged)];
    // Shards may be given in any order.
    args.extend(shards.iter().rev().map(|p| s(p)));
    ok(&args);
    merged
}

#[test]
fn sharded_and_merged_equals_unsharded() {
    let dir = scratch("merge");
    let whole = dir.join("whole");
    ok(&[
        "sweep",
        s(&dir.join("sweep.toml")),
        "--out",
        s(&whole),
        "--quiet",
    ]);
    // 24 units in 5 shards (uneven), in 40 (more shards than points and than units).
    for n in [5, 40] {
        let merged = shard_and_merge(&dir, n);
        assert_same_files(&whole, &merged);
    }
    fs::remove_dir_all(&dir).ok();
}

#[test]
fn swept_values_are_typed_columns_and_points_get_their_values() {
    let dir = scratch("typed");
    let out = dir.join("out");
    ok(&[
        "sweep",
        s(&dir.join("sweep.toml")),
        "--out",
        s(&out),
        "--quiet",
    ]);
    let df = ParquetReader::new(fs::File::open(out.join("summary.parquet")).unwrap())
        .finish()
        .unwrap();
    assert_eq!(
        df.column("attack.vector.0").unwrap().dtype(),
        &DataType::Float64
    );
    assert_eq!(df.column("graph.kind").unwrap().dtype(), &DataType::String);
    assert_eq!(df.column("graph.n").unwrap().dtype(), &DataType::Int64);
    // Without mitigation the complete graph settles at V = ½ (N−1) ‖b/N‖² = 0.16 b² per
    // coordinate bias b: each point ran with its own bias.
    let b = df.column("attack.vector.0").unwrap().f64().unwrap();
    let kind = df.column("graph.kind").unwrap().str().unwrap();
    let method = df.column("method").unwrap().str().unwrap();
    let metric = df.column("metric").unwrap().str().unwrap();
    let value = df.column("value").unwrap().f64().unwrap();
    let mut checked = Vec::new();
    for i in 0..df.height() {
        if kind.get(i) == Some("complete")
            && method.get(i) == Some("none")
            && metric.get(i) == Some("Vinf")
        {
            let (b, v) = (b.get(i).unwrap(), value.get(i).unwrap());
            assert!((v - 0.16 * b * b).abs() < 1e-3 * v, "b = {b}: Vinf = {v}");
            checked.push(b);
        }
    }
    assert_eq!(checked, [0.3, 3.0, 30.0]);
    // Detection metrics exist for the pipeline only.
    let det: Vec<&str> = (0..df.height())
        .filter(|&i| metric.get(i) == Some("false_alarms"))
        .map(|i| method.get(i).unwrap())
        .collect();
    assert!(
        !det.is_empty() && det.iter().all(|m| *m == "sosh_nominal"),
        "{det:?}"
    );
    let trials = ParquetReader::new(fs::File::open(out.join("trials.parquet")).unwrap())
        .finish()
        .unwrap();
    assert_eq!(trials.height(), 6 * 3 * 4);
    let md = fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(
        md.contains("## Vinf") && md.contains("sosh_nominal"),
        "{md}"
    );
    assert!(out.join("Vinf.svg").exists() && out.join("Vinf.png").exists());
    fs::remove_dir_all(&dir).ok();
}

#[test]
fn dry_run_prints_the_plan_and_writes_nothing() {
    let dir = scratch("dry");
    let out = dir.join("out");
    let o = ok(&[
        "sweep",
        s(&dir.join("sweep.toml")),
        "--dry-run",
        "--out",
        s(&out),
        "--shard",
        "1/4",
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    for want in [
        "6 points",
        "edge-updates",
        "peak memory",
        "shard 1/4",
        "points 0-1 (2)",
        "points 0, 2, 4 (3)",
    ] {
        assert!(text.contains(want), "{want:?} missing in:\n{text}");
    }
    assert!(!out.exists());
    fs::remove_dir_all(&dir).ok();
}

fn one_line_error(o: &Output) -> String {
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr).trim_end().to_string();
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("error:")).collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(!err.contains("panicked"), "{err}");
    lines[0].to_string()
}

#[test]
fn bad_input_fails_with_one_line_and_no_output() {
    let dir = scratch("bad");
    let sweep = dir.join("sweep.toml");
    let out = dir.join("out");
    let e = one_line_error(&sosh(&[
        "sweep",
        s(&sweep),
        "--shard",
        "4/4",
        "--out",
        s(&out),
    ]));
    assert!(e.starts_with("error: --shard: expected I/N"), "{e}");
    fs::write(&sweep, SWEEP.replace("kind = \"cycle\"", "kind = \"ring\"")).unwrap();
    let e = one_line_error(&sosh(&["sweep", s(&sweep), "--out", s(&out), "--quiet"]));
    assert!(e.contains("point 1: graph.kind: unknown variant"), "{e}");
    fs::write(&sweep, SWEEP.replace("num = 3", "num = 0")).unwrap();
    let e = one_line_error(&sosh(&["sweep", s(&sweep), "--out", s(&out), "--quiet"]));
    assert!(e.contains("axis[0].logspace"), "{e}");
    assert!(!out.exists());
    // A merge needs every shard exactly once.
    fs::write(&sweep, SWEEP).unwrap();
    let a = dir.join("a");
    ok(&[
        "sweep",
        s(&sweep),
        "--shard",
        "0/2",
        "--out",
        s(&a),
        "--quiet",
    ]);
    let e = one_line_error(&sosh(&["merge", "--out", s(&out), s(&a)]));
    assert!(e.contains("missing shards 1 of 2"), "{e}");
    let e = one_line_error(&sosh(&["merge", "--out", s(&out), s(&a), s(&a)]));
    assert!(e.contains("given twice"), "{e}");
    assert!(!out.exists());
    fs::remove_dir_all(&dir).ok();
}

/// A sweep folder records the sweep (`sweep.toml`, pointing at `base.toml` beside it) and
/// `run.json`; its parquet files carry the same texts; running the recorded sweep again gives
/// the same files. For experiment and stability sweeps alike.
#[test]
fn sweep_folders_record_their_provenance_and_rerun_identically() {
    let dir = scratch("prov");
    let theory = dir.join("theory.toml");
    fs::write(
        &theory,
        "base = \"base.toml\"\n[theory]\ngamma = 0.3\nm = 0.5\nsteps = 50\n[[axis]]\npath = \"theory.gamma\"\nvalues = [0.1, 0.2, 0.4]\n",
    )
    .unwrap();
    for (file, table, name) in [
        ("sweep.toml", "summary.parquet", "sweep"),
        ("theory.toml", "sweep.parquet", "theory"),
    ] {
        let out = dir.join(format!("{name}-out"));
        ok(&["sweep", s(&dir.join(file)), "--out", s(&out), "--quiet"]);
        assert_eq!(fs::read_to_string(out.join("base.toml")).unwrap(), BASE);
        let recorded = fs::read_to_string(out.join("sweep.toml")).unwrap();
        assert!(
            recorded.contains("base = \"base.toml\"")
                && recorded.contains(&format!("name = \"{name}\"")),
            "{recorded}"
        );
        let run: serde_json::Value =
            serde_json::from_str(&fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
        assert_eq!(run["version"], env!("CARGO_PKG_VERSION"));
        assert_eq!(run["config_path"], s(&dir.join(file)));
        assert!(
            run["command"]
                .as_array()
                .unwrap()
                .iter()
                .any(|a| a == "sweep")
        );
        assert!(run["timings_s"]["validate"].as_f64().unwrap() >= 0.0);
        let meta = sosh_report::export::parquet_metadata(&out.join(table)).unwrap();
        let get = |k: &str| {
            meta.iter()
                .find(|(key, _)| key == k)
                .map(|(_, v)| v.as_str())
        };
        assert_eq!(get("sosh.sweep"), Some(recorded.as_str()));
        assert_eq!(get("sosh.base"), Some(BASE));
        assert_eq!(get("sosh.version"), Some(env!("CARGO_PKG_VERSION")));
        // Nothing volatile in the parquet files.
        assert!(meta.iter().all(|(_, v)| !v.contains("timings")));
        let again = dir.join(format!("{name}-again"));
        ok(&[
            "sweep",
            s(&out.join("sweep.toml")),
            "--out",
            s(&again),
            "--quiet",
        ]);
        assert_same_files(&out, &again);
    }
    let run: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(dir.join("sweep-out").join("run.json")).unwrap())
            .unwrap();
    assert_eq!(
        (run["seed"].as_u64(), run["trials"].as_u64()),
        (Some(11), Some(4))
    );
    fs::remove_dir_all(&dir).ok();
}

/// An invalid sweep file or sweep point is a config error: exit code 2, one line naming the
/// key path (of the sweep file, or the point and the config key), nothing written.
#[test]
fn sweep_config_errors_exit_2_naming_the_key() {
    let dir = scratch("exit2");
    let sweep = dir.join("sweep.toml");
    let out = dir.join("out");
    let exit2 = |text: &str| {
        fs::write(&sweep, text).unwrap();
        let o = sosh(&["sweep", s(&sweep), "--out", s(&out), "--quiet"]);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(!out.exists());
        one_line_error(&o)
    };
    let e = exit2(&format!("{SWEEP}bogus = 1\n"));
    assert!(e.contains("axis[1].bogus: unknown field"), "{e}");
    let e = exit2(&SWEEP.replace("path = \"graph\"", "path = \"graph\"\npath = \"x\""));
    assert!(e.contains("line 8, column 1: duplicate key"), "{e}");
    let e = exit2(&SWEEP.replace("n = 5 }]", "n = 5, bogus = 2 }]"));
    assert!(e.contains("point 1: graph: unknown field \"bogus\""), "{e}");
    let e = exit2(&SWEEP.replace("base.toml", "missing.toml"));
    assert!(e.contains("base: reading"), "{e}");
    // Labels and values that name figure files are checked before anything runs.
    let e = exit2(&SWEEP.replace(
        "path = \"graph\"",
        &format!(
            "path = \"graph\"\nlabels = [\"{}\", \"c\"]",
            "k".repeat(101)
        ),
    ));
    assert!(
        e.contains("axis[1].labels[0]: is 101 characters long"),
        "{e}"
    );
    let agents = vec!["2"; 80].join(", ");
    let e = exit2(&format!(
        "{SWEEP}[[axis]]\npath = \"attack.agents\"\nvalues = [[{agents}]]\n"
    ));
    assert!(
        e.contains("axis[2].values[0]: gives figure file names of"),
        "{e}"
    );
    let e = exit2(&format!(
        "{SWEEP}[[axis]]\npath = \"name\"\nvalues = [\"a.b\", \"a_b\"]\n"
    ));
    assert!(
        e.contains("axis[2].values[1]: two figures would share"),
        "{e}"
    );
    // A stability sweep: a bad [theory] value, and a bad point.
    let theory = "base = \"base.toml\"\n[theory]\ngamma = 0.3\nm = 0.5\nsteps = 50\n";
    let e = exit2(&format!(
        "{theory}initial_norm = \"x\"\n[[axis]]\npath = \"theory.gamma\"\nvalues = [0.1, 0.2]\n"
    ));
    assert!(
        e.contains("point 0: theory.initial_norm: invalid type"),
        "{e}"
    );
    let e = exit2(&format!(
        "{theory}[[axis]]\npath = \"theory.dt_fraction\"\nvalues = [0.5, -1.0]\n"
    ));
    assert!(
        e.contains("point 1: theory.dt_fraction: must be finite and > 0"),
        "{e}"
    );
    let e = exit2(&format!(
        "{theory}[[axis]]\npath = \"graph.n\"\nvalues = [5, 1000000]\n"
    ));
    assert!(
        e.contains("point 1: graph.n: 1000000 needs an estimated"),
        "{e}"
    );
    let e = exit2(&format!(
        "{theory}[[axis]]\npath = \"theory.gamma\"\nlabels = [\"g/1\", \"g_1\"]\nvalues = [0.1, 0.2]\n"
    ));
    assert!(
        e.contains("point 1 (g_1): cases \"g/1\" and \"g_1\" would share"),
        "{e}"
    );
    fs::remove_dir_all(&dir).ok();
}

/// Three shards run by GNU parallel merge into the unsharded outputs. Needs `parallel` on
/// PATH (Debian package `parallel`, installed by .ci/run).
#[test]
fn gnu_parallel_shards_merge_to_the_unsharded_run() {
    let found = Command::new("parallel")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !found {
        eprintln!("skipping: GNU parallel is not on PATH (apt-get install parallel)");
        return;
    }
    let dir = scratch("parallel");
    let sweep = dir.join("sweep.toml");
    let whole = dir.join("whole");
    ok(&["sweep", s(&sweep), "--out", s(&whole), "--quiet"]);
    let bin = env!("CARGO_BIN_EXE_sosh");
    let shard = dir.join("shard");
    let status = Command::new("parallel")
        .args(["--will-cite", "--halt", "now,fail=1"])
        .arg(format!(
            "{bin} sweep {} --shard {{}}/3 --out {}{{}} --quiet",
            s(&sweep),
            s(&shard)
        ))
        .args([":::", "0", "1", "2"])
        .status()
        .expect("parallel runs");
    assert!(status.success());
    let merged = dir.join("merged");
    let (s0, s1, s2) = (dir.join("shard0"), dir.join("shard1"), dir.join("shard2"));
    ok(&[
        "merge",
        "--quiet",
        "--out",
        s(&merged),
        s(&s0),
        s(&s1),
        s(&s2),
    ]);
    assert_same_files(&whole, &merged);
    fs::remove_dir_all(&dir).ok();
}
