//! Fixtures of the untrusted-input tests: a small sweep and its base, its shards, a
//! calibrated base, and running `sosh` with its usage error read back.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use polars::prelude::{DataFrame, ParquetWriter};

/// Two points × 2 trials × 2 methods (one detecting), 12 steps: shards in a fraction of a
/// second.
pub(crate) const BASE: &str = r#"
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

pub(crate) const SWEEP: &str = r#"
base = "base.toml"
[[axis]]
path = "attack.vector.0"
values = [0.5, 3.0]
"#;

pub(crate) fn sosh(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sosh"))
        .args(args)
        .output()
        .expect("sosh runs")
}

pub(crate) fn ok(args: &[&str]) -> Output {
    let o = sosh(args);
    assert!(
        o.status.success(),
        "{args:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

pub(crate) fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A scratch folder with the sweep and its base.
pub(crate) fn scratch(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sosh-untrusted-{tag}-{}", std::process::id()));
    fs::remove_dir_all(&dir).ok();
    fs::create_dir_all(&dir).unwrap();
    fs::write(dir.join("base.toml"), BASE).unwrap();
    fs::write(dir.join("sweep.toml"), SWEEP).unwrap();
    dir
}

/// The one stderr line of a usage error (exit code 2), which names `file` and `field`.
pub(crate) fn usage_error(o: &Output, file: &str, field: &str) -> String {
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
pub(crate) fn shards(dir: &Path) -> [PathBuf; 2] {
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
pub(crate) fn with_manifest(from: &Path, to: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    copy_dir(from, to);
    let p = to.join("shard.json");
    let mut v: serde_json::Value = serde_json::from_str(&fs::read_to_string(&p).unwrap()).unwrap();
    edit(&mut v);
    fs::write(&p, serde_json::to_string_pretty(&v).unwrap()).unwrap();
}

pub(crate) fn copy_dir(from: &Path, to: &Path) {
    fs::remove_dir_all(to).ok();
    fs::create_dir_all(to).unwrap();
    for e in fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        fs::copy(e.path(), to.join(e.file_name())).unwrap();
    }
}

/// Writes `df` as parquet as it is (NaN stays NaN: not through sosh's writer).
pub(crate) fn write_raw(path: &Path, mut df: DataFrame) {
    ParquetWriter::new(fs::File::create(path).unwrap())
        .finish(&mut df)
        .unwrap();
}

/// `BASE` reading its thresholds from `th.toml` beside it, written by `sosh calibrate`.
pub(crate) fn calibrated(dir: &Path) -> (PathBuf, String) {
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
