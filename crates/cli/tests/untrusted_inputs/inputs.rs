//! Thresholds files, paper tables and configs as inputs: non-finite or negative values are
//! refused on one line, and a config is read once and bounded.

use std::fs;
use std::process::Command;

use crate::common::*;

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
