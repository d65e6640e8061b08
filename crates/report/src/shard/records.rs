//! Reading the parquet files of a shard folder: `records.parquet` row by row against the
//! shard's slice, then `curves.parquet` record by record, each value checked and every
//! error naming the file and the field.

use std::path::Path;

use anyhow::Result;
use polars::prelude::DataFrame;
use sosh_study::Experiment;
use sosh_study::{DetectionCounts, TrialRecord};

use super::bad;
use crate::export::read_parquet;

/// A parquet file of a shard, read with [`read_parquet`]; a file that cannot be opened or read
/// is bad input (exit code 2), named by its path.
fn read_df(path: &Path) -> Result<DataFrame> {
    read_parquet(path).map_err(|e| match e.downcast::<std::io::Error>() {
        Ok(io) => sosh_config::ConfigError::read(path, io).into(),
        Err(e) => {
            // The chain is `reading <path>: <polars error>`; the file is named by the key.
            let reason = e.chain().nth(1).map_or(e.to_string(), ToString::to_string);
            bad(
                path,
                "",
                format!("not a readable parquet file: {}", reason.replace('\n', " ")),
            )
        }
    })
}

/// A column of `df` (read from `path`) as `u32` without nulls.
fn u32_column(df: &DataFrame, path: &Path, name: &str) -> Result<Vec<u32>> {
    let c = df
        .column(name)
        .map_err(|_| bad(path, name, "missing column"))?;
    let ca = c.u32().map_err(|_| {
        bad(
            path,
            name,
            format!("expected u32 values, got {}", c.dtype()),
        )
    })?;
    ca.iter()
        .enumerate()
        .map(|(i, v)| v.ok_or_else(|| bad(path, format!("{name}[{i}]"), "null")))
        .collect()
}

/// A column of `df` (read from `path`) as optional `u64`.
fn u64_column(df: &DataFrame, path: &Path, name: &str) -> Result<Vec<Option<u64>>> {
    let c = df
        .column(name)
        .map_err(|_| bad(path, name, "missing column"))?;
    let ca = c.u64().map_err(|_| {
        bad(
            path,
            name,
            format!("expected u64 values, got {}", c.dtype()),
        )
    })?;
    Ok(ca.iter().collect())
}

/// The detection counts of `records.parquet`, in column order.
const COUNTS: [&str; 5] = [
    "pairs",
    "detected",
    "delay_sum",
    "agent_steps",
    "false_alarm_steps",
];

/// The records of the shard folder `dir`, whose slice is `units` (checked to be the split of
/// the sweep): one row of `records.parquet` per (point, method, trial) of the slice in
/// point, method, trial order, counts consistent with each other and the horizon, and in
/// `curves.parquet` `steps + 1` finite values of `V` per trial that did not diverge (a
/// diverged trial has none), record by record.
pub(super) fn read_shard_records(
    dir: &Path,
    exps: &[Experiment],
    units: &[[usize; 3]],
) -> Result<Vec<TrialRecord>> {
    let mut records = read_records(dir, exps, units)?;
    read_curves(dir, exps, &mut records)?;
    Ok(records)
}

/// The columns of `records.parquet`, each of the type it is written with.
struct RecordColumns {
    point: Vec<u32>,
    method: Vec<u32>,
    trial: Vec<u32>,
    diverged_at: Vec<Option<u64>>,
    /// One column per name of [`COUNTS`].
    counts: Vec<Vec<Option<u64>>>,
}

impl RecordColumns {
    /// The columns of `df`, read from `path`, in the order their errors are reported.
    fn read(df: &DataFrame, path: &Path) -> Result<Self> {
        Ok(Self {
            point: u32_column(df, path, "point")?,
            method: u32_column(df, path, "method")?,
            trial: u32_column(df, path, "trial")?,
            diverged_at: u64_column(df, path, "diverged_at")?,
            counts: COUNTS
                .iter()
                .map(|n| u64_column(df, path, n))
                .collect::<Result<_>>()?,
        })
    }
}

/// The records of `records.parquet` in `dir` without their curves: the row count first,
/// then row by row its key, divergence step and detection counts.
fn read_records(dir: &Path, exps: &[Experiment], units: &[[usize; 3]]) -> Result<Vec<TrialRecord>> {
    let keys = units.iter().flat_map(|&[p, a, b]| {
        (0..exps[p].methods.len()).flat_map(move |m| (a..b).map(move |t| (p, m, t)))
    });
    let expected: u128 = units
        .iter()
        .map(|&[p, a, b]| exps[p].methods.len() as u128 * (b - a) as u128)
        .sum();
    let rp = dir.join("records.parquet");
    let df = read_df(&rp)?;
    if df.height() as u128 != expected {
        return Err(bad(
            &rp,
            "rows",
            format!(
                "expected {expected} (one per method and trial of the shard's units), got {}",
                df.height()
            ),
        ));
    }
    let cols = RecordColumns::read(&df, &rp)?;
    let mut records = Vec::with_capacity(df.height());
    for (i, key) in keys.enumerate() {
        records.push(record_row(&rp, &cols, i, key, exps[key.0].config.steps)?);
    }
    Ok(records)
}

/// Row `i` of `records.parquet` (at `path`), which must hold the record of `(point, method,
/// trial)` for a horizon of `steps`; its curve is left empty.
fn record_row(
    path: &Path,
    cols: &RecordColumns,
    i: usize,
    (p, m, t): (usize, usize, usize),
    steps: usize,
) -> Result<TrialRecord> {
    for (name, want, got) in [
        ("point", p, cols.point[i]),
        ("method", m, cols.method[i]),
        ("trial", t, cols.trial[i]),
    ] {
        if want as u64 != u64::from(got) {
            return Err(bad(
                path,
                format!("{name}[{i}]"),
                format!(
                    "expected {want}, got {got} (rows list the shard's units by point, method, trial)"
                ),
            ));
        }
    }
    let diverged_at = match cols.diverged_at[i] {
        Some(s) if s > steps as u64 => {
            return Err(bad(
                path,
                format!("diverged_at[{i}]"),
                format!("must be <= steps = {steps}, got {s}"),
            ));
        }
        s => s.map(|s| s as usize),
    };
    let c: Vec<Option<u64>> = cols.counts.iter().map(|col| col[i]).collect();
    Ok(TrialRecord {
        point: p,
        method: m,
        trial: t,
        diverged_at,
        detection: detection_counts(path, i, steps, &c)?,
        curve: Vec::new(),
    })
}

/// The detection counts `c` (in [`COUNTS`] order) of row `i` of `records.parquet` (at
/// `path`): all set and consistent with each other and the horizon `steps`, or all null (no
/// detection study).
fn detection_counts(
    path: &Path,
    i: usize,
    steps: usize,
    c: &[Option<u64>],
) -> Result<Option<DetectionCounts>> {
    match *c {
        [
            Some(pairs),
            Some(detected),
            Some(delay_sum),
            Some(agent_steps),
            Some(false_alarm_steps),
        ] => {
            let check = |ok: bool, name: &str, reason: String| {
                if ok {
                    Ok(())
                } else {
                    Err(bad(path, format!("{name}[{i}]"), reason))
                }
            };
            check(
                detected <= pairs,
                "detected",
                format!("must be <= pairs = {pairs}, got {detected}"),
            )?;
            let most = u128::from(detected) * steps as u128;
            check(
                u128::from(delay_sum) <= most,
                "delay_sum",
                format!(
                    "must be <= detected × steps = {most} (a delay is at most the horizon), got {delay_sum}"
                ),
            )?;
            check(
                false_alarm_steps <= agent_steps,
                "false_alarm_steps",
                format!("must be <= agent_steps = {agent_steps}, got {false_alarm_steps}"),
            )?;
            Ok(Some(DetectionCounts {
                pairs,
                detected,
                delay_sum,
                agent_steps,
                false_alarm_steps,
            }))
        }
        [None, None, None, None, None] => Ok(None),
        _ => {
            let k = c.iter().position(Option::is_none).unwrap_or(0);
            Err(bad(
                path,
                format!("{}[{i}]", COUNTS[k]),
                "null while other detection counts of the row are set",
            ))
        }
    }
}

/// Fills the curves of `records` from `curves.parquet` in `dir`, where they are stored
/// record by record in record order, `steps + 1` values each for a trial that did not
/// diverge.
fn read_curves(dir: &Path, exps: &[Experiment], records: &mut [TrialRecord]) -> Result<()> {
    let cp = dir.join("curves.parquet");
    let cf = read_df(&cp)?;
    let expected: u128 = records
        .iter()
        .filter(|r| r.diverged_at.is_none())
        .map(|r| exps[r.point].config.steps as u128 + 1)
        .sum();
    if cf.height() as u128 != expected {
        return Err(bad(
            &cp,
            "rows",
            format!(
                "expected {expected} (steps + 1 values of V per trial that did not diverge), got {}",
                cf.height()
            ),
        ));
    }
    let (cpt, cm, ct) = (
        u32_column(&cf, &cp, "point")?,
        u32_column(&cf, &cp, "method")?,
        u32_column(&cf, &cp, "trial")?,
    );
    let v = cf
        .column("V")
        .map_err(|_| bad(&cp, "V", "missing column"))?;
    let cv = v
        .f64()
        .map_err(|_| bad(&cp, "V", format!("expected f64 values, got {}", v.dtype())))?;
    let mut k = 0usize;
    for r in records.iter_mut().filter(|r| r.diverged_at.is_none()) {
        let len = exps[r.point].config.steps + 1;
        r.curve.reserve_exact(len);
        for _ in 0..len {
            for (name, want, got) in [
                ("point", r.point, cpt[k]),
                ("method", r.method, cm[k]),
                ("trial", r.trial, ct[k]),
            ] {
                if want as u64 != u64::from(got) {
                    return Err(bad(
                        &cp,
                        format!("{name}[{k}]"),
                        format!(
                            "expected {want}, got {got} (curves follow records.parquet, steps + 1 rows per trial that did not diverge)"
                        ),
                    ));
                }
            }
            match cv.get(k) {
                Some(x) if x.is_finite() && x >= 0.0 => r.curve.push(x),
                x => {
                    return Err(bad(
                        &cp,
                        format!("V[{k}]"),
                        format!(
                            "must be finite and >= 0 (a trial that did not diverge), got {}",
                            x.map_or("null".to_string(), |x| x.to_string())
                        ),
                    ));
                }
            }
            k += 1;
        }
    }
    Ok(())
}
