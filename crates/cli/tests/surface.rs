//! The user surface shared by every command: the binary names itself `sosh`, `--quiet` prints
//! nothing but errors, `--json` prints one JSON document, a sweep file's paths are relative to
//! it, `--force` is asked for only over files git tracks, and a stability sweep too large to
//! analyse is refused with its key and estimate.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BASE: &str = r#"
name = "t"
seed = 11
trials = 3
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
[[method]]
kind = "none"
[[method]]
kind = "huber"
c = 1.0
"#;

const SWEEP: &str = r#"
base = "base.toml"
[[axis]]
path = "dt"
values = [0.05, 0.1]
"#;

fn sosh_in(cwd: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sosh"))
        .current_dir(cwd)
        .args(args)
        .output()
        .expect("sosh runs")
}

fn sosh(args: &[&str]) -> Output {
    sosh_in(&std::env::temp_dir(), args)
}

fn ok(o: Output, what: &str) -> Output {
    assert!(
        o.status.success(),
        "{what} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

fn scratch(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sosh-surface-{tag}-{}", std::process::id()));
    fs::remove_dir_all(&dir).ok();
    fs::create_dir_all(&dir).unwrap();
    fs::write(dir.join("base.toml"), BASE).unwrap();
    fs::write(dir.join("sweep.toml"), SWEEP).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The one JSON document on stdout (the whole of stdout parses as one value).
fn json_doc(o: &Output) -> serde_json::Value {
    let text = String::from_utf8_lossy(&o.stdout);
    serde_json::from_str(&text)
        .unwrap_or_else(|e| panic!("stdout is not one JSON document ({e}):\n{text}"))
}

fn paper() -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    root.join("configs/paper.toml").display().to_string()
}

#[test]
fn help_usage_errors_and_run_json_name_the_binary_sosh() {
    let o = ok(sosh(&["run", "--help"]), "run --help");
    let help = String::from_utf8_lossy(&o.stdout);
    assert!(help.contains("Usage: sosh run"), "{help}");
    for sub in ["", "sweep", "merge", "calibrate", "stability", "reproduce"] {
        let args: Vec<&str> = [sub, "--help"]
            .into_iter()
            .filter(|a| !a.is_empty())
            .collect();
        let o = ok(sosh(&args), "--help");
        let help = String::from_utf8_lossy(&o.stdout);
        assert!(!help.contains("xtask"), "{sub} --help: {help}");
        assert!(
            help.contains("--quiet") && help.contains("--json"),
            "{sub}: {help}"
        );
    }
    let o = sosh(&["run"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("Usage: sosh run"), "{err}");

    let dir = scratch("name");
    let out = dir.join("out");
    ok(
        sosh(&[
            "run",
            s(&dir.join("base.toml")),
            "--out",
            s(&out),
            "--quiet",
        ]),
        "run",
    );
    let run: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    let command: Vec<&str> = run["command"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a.as_str().unwrap())
        .collect();
    assert_eq!(command[..2], ["sosh", "run"]);
    assert_eq!(command.last(), Some(&"--quiet"));
    fs::remove_dir_all(&dir).ok();
}

#[test]
fn quiet_prints_nothing_but_errors() {
    let dir = scratch("quiet");
    let base = dir.join("base.toml");
    let sweep = dir.join("sweep.toml");
    // Each command with its output folder (if any), run once as is and once with --quiet.
    let cases: Vec<(Vec<String>, Option<&str>)> = vec![
        (vec!["run".into(), s(&base).into()], Some("r")),
        (vec!["sweep".into(), s(&sweep).into()], Some("w")),
        (
            vec!["sweep".into(), s(&sweep).into(), "--dry-run".into()],
            None,
        ),
        (vec!["stability".into(), paper()], None),
        (vec!["completions".into(), "bash".into()], None),
    ];
    for (args, out) in &cases {
        let with = |extra: &[&str], tag: &str| {
            let mut a: Vec<String> = args.clone();
            if let Some(o) = out {
                a.push("--out".into());
                a.push(s(&dir.join(format!("{o}{tag}"))).into());
            }
            a.extend(extra.iter().map(|e| e.to_string()));
            a
        };
        let loud = with(&[], "");
        let loud_refs: Vec<&str> = loud.iter().map(String::as_str).collect();
        let o = ok(sosh(&loud_refs), &loud.join(" "));
        assert!(!o.stdout.is_empty(), "{loud:?} prints nothing");
        let quiet = with(&["--quiet"], "-q");
        let quiet_refs: Vec<&str> = quiet.iter().map(String::as_str).collect();
        let q = ok(sosh(&quiet_refs), &quiet.join(" "));
        assert!(
            q.stdout.is_empty(),
            "{quiet:?}: {}",
            String::from_utf8_lossy(&q.stdout)
        );
        assert!(
            q.stderr.is_empty(),
            "{quiet:?}: {}",
            String::from_utf8_lossy(&q.stderr)
        );
    }
    // Errors still reach stderr, as one line.
    let o = sosh(&["run", s(&dir.join("missing.toml")), "--quiet"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.starts_with("error: "), "{err}");
    fs::remove_dir_all(&dir).ok();
}

#[test]
fn json_prints_one_document_describing_what_was_written() {
    let dir = scratch("json");
    let base = dir.join("base.toml");
    let sweep = dir.join("sweep.toml");

    let out = dir.join("run");
    let v = json_doc(&ok(
        sosh(&["run", s(&base), "--out", s(&out), "--json"]),
        "run --json",
    ));
    assert_eq!(v["command"], "run");
    assert_eq!(v["out"], s(&out));
    assert_eq!(v["trials"], 3);
    assert_eq!(v["methods"].as_array().unwrap().len(), 2);
    let files = v["files"].as_array().unwrap();
    assert!(
        files
            .iter()
            .any(|f| f.as_str().unwrap().ends_with("trials.parquet"))
    );
    for f in files {
        assert!(Path::new(f.as_str().unwrap()).is_file(), "{f}");
    }

    let out = dir.join("sweep");
    let v = json_doc(&ok(
        sosh(&["sweep", s(&sweep), "--out", s(&out), "--json"]),
        "sweep --json",
    ));
    assert_eq!(
        (v["command"].as_str(), v["kind"].as_str()),
        (Some("sweep"), Some("experiment"))
    );
    assert_eq!(v["points"].as_array().unwrap().len(), 2);

    let v = json_doc(&ok(
        sosh(&["sweep", s(&sweep), "--dry-run", "--json"]),
        "dry run",
    ));
    assert_eq!(v["kind"], "plan");
    assert_eq!(v["points"].as_array().unwrap().len(), 2);
    assert_eq!(v["runs"], 2 * 2 * 3);

    let shard = dir.join("shard0");
    let v = json_doc(&ok(
        sosh(&[
            "sweep",
            s(&sweep),
            "--shard",
            "0/1",
            "--out",
            s(&shard),
            "--json",
        ]),
        "shard",
    ));
    assert_eq!(
        (v["kind"].as_str(), v["units"].as_u64()),
        (Some("shard"), Some(2 * 3))
    );
    let merged = dir.join("merged");
    let v = json_doc(&ok(
        sosh(&["merge", "--out", s(&merged), s(&shard), "--json"]),
        "merge",
    ));
    assert_eq!(v["command"], "merge");
    assert_eq!(v["out"], s(&merged));

    let v = json_doc(&ok(sosh(&["stability", &paper(), "--json"]), "stability"));
    assert!(
        v["gamma_cert"].is_object() || v["gamma_cert"].is_number(),
        "{v}"
    );

    let v = json_doc(&ok(sosh(&["completions", "bash", "--json"]), "completions"));
    assert!(v["script"].as_str().unwrap().contains("_sosh"));
    fs::remove_dir_all(&dir).ok();
}

/// `output`, like `base`, is relative to the sweep file, whatever the working directory; the
/// folder's recorded sweep.toml drops it (it would point elsewhere from there).
#[test]
fn sweep_file_paths_are_relative_to_the_file() {
    let dir = scratch("rel");
    let sub = dir.join("configs");
    fs::create_dir_all(&sub).unwrap();
    fs::write(sub.join("base.toml"), BASE).unwrap();
    fs::write(
        sub.join("sw.toml"),
        format!("output = \"../results/sw\"\n{SWEEP}"),
    )
    .unwrap();
    let elsewhere = dir.join("elsewhere");
    fs::create_dir_all(&elsewhere).unwrap();
    ok(
        sosh_in(&elsewhere, &["sweep", s(&sub.join("sw.toml")), "--quiet"]),
        "sweep",
    );
    let out = dir.join("results").join("sw");
    assert!(out.join("summary.parquet").is_file());
    assert!(!elsewhere.join("results").exists());
    let recorded = fs::read_to_string(out.join("sweep.toml")).unwrap();
    assert!(!recorded.contains("output"), "{recorded}");
    // From the checkout's root, the committed sweeps' `output` names their results folder.
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    for e in fs::read_dir(root.join("configs")).unwrap() {
        let path = e.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if let Some(stem) = name
            .strip_prefix("sweep_")
            .and_then(|n| n.strip_suffix(".toml"))
        {
            if stem == "base" {
                continue;
            }
            let file =
                sosh_config::sweep::SweepFile::parse(&fs::read_to_string(&path).unwrap()).unwrap();
            assert_eq!(
                file.output_path(Path::new("configs").join(&name).as_path()),
                Some(PathBuf::from(format!("results/sweep_{stem}"))),
                "{name}"
            );
        }
    }
    fs::remove_dir_all(&dir).ok();
}

/// Writing a run's default output folder asks for `--force` only when git tracks files there;
/// outside a checkout the folder's own rule applies (files sosh did not write are kept).
#[test]
fn force_is_asked_for_committed_results_only() {
    let dir = scratch("force");
    let cwd = dir.join("work");
    let results = cwd.join("results").join("t");
    fs::create_dir_all(&results).unwrap();
    fs::write(results.join("notes.txt"), "mine").unwrap();
    let o = sosh_in(&cwd, &["run", s(&dir.join("base.toml"))]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("committed"), "{err}");
    assert!(
        err.contains("notes.txt") && err.contains("did not write"),
        "{err}"
    );
    // With --force the run is written beside the user's file, which is kept.
    ok(
        sosh_in(
            &cwd,
            &["run", s(&dir.join("base.toml")), "--force", "--quiet"],
        ),
        "run --force",
    );
    assert_eq!(
        fs::read_to_string(results.join("notes.txt")).unwrap(),
        "mine"
    );
    assert!(results.join("summary.parquet").is_file());
    fs::remove_dir_all(&dir).ok();
}

/// A stability sweep whose graph axis reaches a complete graph of 300 agents is refused
/// before anything is computed: exit 2, the key and the memory estimate, no panic, no folder.
#[test]
fn stability_sweep_too_large_to_analyse_exits_2_naming_the_key() {
    let dir = scratch("big");
    let sweep = dir.join("big.toml");
    fs::write(
        &sweep,
        "base = \"base.toml\"\n[theory]\ngamma = 0.3\nm = 0.5\nsteps = 50\n[[axis]]\npath = \"graph\"\nvalues = [{ kind = \"complete\", n = 5 }, { kind = \"complete\", n = 300 }]\n",
    )
    .unwrap();
    let out = dir.join("out");
    let o = sosh(&["sweep", s(&sweep), "--out", s(&out)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        !err.contains("panicked") && !err.contains("AllocError"),
        "{err}"
    );
    let line = err.lines().find(|l| l.starts_with("error:")).unwrap();
    assert!(
        line.contains("point 1") && line.contains("graph.n"),
        "{line}"
    );
    assert!(
        line.contains("estimated") && line.contains("memory"),
        "{line}"
    );
    assert!(line.contains("--max-memory-gb"), "{line}");
    assert!(!out.exists());
    fs::remove_dir_all(&dir).ok();
}

fn parquet(path: &Path) -> polars::prelude::DataFrame {
    use polars::prelude::{ParquetReader, SerReader};
    ParquetReader::new(fs::File::open(path).unwrap())
        .finish()
        .unwrap()
}

/// A run's tables and a sweep's name and type their shared columns alike; a stability
/// sweep's swept values are typed columns named by their paths.
#[test]
fn runs_and_sweeps_share_one_table_schema() {
    use polars::prelude::DataType;
    let dir = scratch("schema");
    let (run, sweep) = (dir.join("run"), dir.join("sweep"));
    ok(
        sosh(&[
            "run",
            s(&dir.join("base.toml")),
            "--out",
            s(&run),
            "--quiet",
        ]),
        "run",
    );
    ok(
        sosh(&[
            "sweep",
            s(&dir.join("sweep.toml")),
            "--out",
            s(&sweep),
            "--quiet",
        ]),
        "sweep",
    );
    for (file, shared) in [
        (
            "trials.parquet",
            &[
                "method",
                "trial",
                "diverged",
                "diverged_at",
                "V100",
                "Vinf",
                "AUC",
                "T1",
            ][..],
        ),
        (
            "summary.parquet",
            &[
                "method", "oracle", "metric", "trials", "diverged", "value", "low", "high", "mean",
                "ci_low", "ci_high", "median", "q1", "q3",
            ][..],
        ),
    ] {
        let (a, b) = (parquet(&run.join(file)), parquet(&sweep.join(file)));
        for c in shared {
            let (ta, tb) = (a.column(c).unwrap().dtype(), b.column(c).unwrap().dtype());
            assert_eq!(ta, tb, "{file}: {c} is {ta} in a run, {tb} in a sweep");
        }
        // The shared columns come in the same order.
        let order = |df: &polars::prelude::DataFrame| -> Vec<String> {
            df.get_column_names()
                .into_iter()
                .map(|n| n.to_string())
                .filter(|n| shared.contains(&n.as_str()))
                .collect()
        };
        assert_eq!(order(&a), order(&b), "{file}");
    }
    let t1 = parquet(&run.join("trials.parquet"));
    assert_eq!(t1.column("T1").unwrap().dtype(), &DataType::UInt32);
    for old in ["on_mean", "mc_low", "mc_high"] {
        assert!(
            parquet(&run.join("summary.parquet")).column(old).is_err(),
            "{old}"
        );
    }
    // The run's trial-mean Vinf is the sweep's at the same point (Δt = 0.1 is point 1).
    let value = |df: &polars::prelude::DataFrame, point: Option<u32>| -> f64 {
        let (m, q) = (
            df.column("method").unwrap().str().unwrap(),
            df.column("metric").unwrap().str().unwrap(),
        );
        let v = df.column("value").unwrap().f64().unwrap();
        let p = df.column("point").ok().map(|c| c.u32().unwrap().clone());
        (0..df.height())
            .find(|&i| {
                m.get(i) == Some("none")
                    && q.get(i) == Some("Vinf")
                    && point.is_none_or(|pt| p.as_ref().unwrap().get(i) == Some(pt))
            })
            .and_then(|i| v.get(i))
            .unwrap()
    };
    let (from_run, from_sweep) = (
        value(&parquet(&run.join("summary.parquet")), None),
        value(&parquet(&sweep.join("summary.parquet")), Some(1)),
    );
    assert_eq!(from_run.to_bits(), from_sweep.to_bits());

    // A stability sweep: typed swept columns.
    let theory = dir.join("theory.toml");
    fs::write(
        &theory,
        "base = \"base.toml\"\n[theory]\ngamma = 0.3\nm = 0.5\nsteps = 50\n[[axis]]\npaths = [\"graph\", \"attack.agents\"]\nlabels = [\"complete\", \"cycle\"]\nvalues = [[{ kind = \"complete\", n = 5 }, [2]], [{ kind = \"cycle\", n = 5 }, [1]]]\n[[axis]]\npath = \"theory.gamma\"\nvalues = [0.1, 0.4]\n",
    )
    .unwrap();
    let st = dir.join("theory-out");
    ok(
        sosh(&["sweep", s(&theory), "--out", s(&st), "--quiet"]),
        "stability sweep",
    );
    let df = parquet(&st.join("sweep.parquet"));
    assert_eq!(df.height(), 4);
    for (c, t) in [
        ("graph.kind", DataType::String),
        ("graph.n", DataType::Int64),
        ("attack.agents.0", DataType::Int64),
        ("axis0_label", DataType::String),
        ("theory.gamma", DataType::Float64),
    ] {
        assert_eq!(df.column(c).unwrap().dtype(), &t, "{c}");
    }
    let kind: Vec<Option<&str>> = df
        .column("graph.kind")
        .unwrap()
        .str()
        .unwrap()
        .iter()
        .collect();
    assert_eq!(
        kind,
        [
            Some("complete"),
            Some("complete"),
            Some("cycle"),
            Some("cycle")
        ]
    );
    let agent: Vec<Option<i64>> = df
        .column("attack.agents.0")
        .unwrap()
        .i64()
        .unwrap()
        .iter()
        .collect();
    assert_eq!(agent, [Some(2), Some(2), Some(1), Some(1)]);
    let g: Vec<Option<f64>> = df
        .column("theory.gamma")
        .unwrap()
        .f64()
        .unwrap()
        .iter()
        .collect();
    let g_row: Vec<Option<f64>> = df.column("gamma").unwrap().f64().unwrap().iter().collect();
    assert_eq!(g, [Some(0.1), Some(0.4), Some(0.1), Some(0.4)]);
    assert_eq!(g, g_row, "the swept γ is the γ analysed");
    assert!(
        df.get_column_names()
            .iter()
            .all(|n| !n.starts_with("sweep."))
    );
    fs::remove_dir_all(&dir).ok();
}
