//! `sosh merge` on tampered shard folders: indices and counts out of range, truncated or
//! non-finite curves, inconsistent detection counts, and an output over its own shards.

use std::fs;

use polars::prelude::Column;
use sosh_report::export::read_parquet;

use crate::common::*;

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
