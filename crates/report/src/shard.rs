//! The shard format of an experiment sweep: a shard folder holds `shard.json` (the sweep and
//! base texts, the slice), `records.parquet` (per trial: divergence and detection counts) and
//! `curves.parquet` (the curves of the trials that did not diverge), which is everything the
//! summaries are computed from, so a merge recomputes them exactly. Reading checks every
//! field against the others and against the split recomputed from the shards' own texts;
//! errors name the file and the field.

use std::fs;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use polars::prelude::Column;
use sosh_study::Experiment;
use sosh_study::Source;
use sosh_study::{DetectionCounts, Shard, TrialRecord};

use crate::export::{Staging, UsageError, write_parquet};

mod records;

pub use sosh_config::files::{SHARD_FORMAT as MANIFEST_FORMAT, ShardManifest as Manifest};

/// The manifest of shard `shard` of `src`, whose slices are `slices`.
pub fn manifest(
    src: &Source,
    shard: Shard,
    slices: &[(usize, std::ops::Range<usize>)],
) -> Manifest {
    Manifest {
        format: MANIFEST_FORMAT.into(),
        name: src.name.clone(),
        shard: shard.index,
        count: shard.count,
        sweep: src.sweep_text.clone(),
        base: src.base_text.clone(),
        units: slices.iter().map(|(p, r)| [*p, r.start, r.end]).collect(),
        output: None,
    }
}

/// Writes `shard.json`, `records.parquet` and `curves.parquet` of a shard into `staging`.
pub fn write_shard(staging: &Staging, manifest: &Manifest, records: &[TrialRecord]) -> Result<()> {
    fs::write(staging.path("shard.json"), manifest.to_json()).context("writing shard.json")?;
    let u32s = |f: &dyn Fn(&TrialRecord) -> usize| {
        records.iter().map(|r| f(r) as u32).collect::<Vec<u32>>()
    };
    let det = |f: fn(&DetectionCounts) -> u64| {
        records
            .iter()
            .map(|r| r.detection.as_ref().map(f))
            .collect::<Vec<Option<u64>>>()
    };
    write_parquet(
        &staging.path("records.parquet"),
        vec![
            Column::new("point".into(), u32s(&|r| r.point)),
            Column::new("method".into(), u32s(&|r| r.method)),
            Column::new("trial".into(), u32s(&|r| r.trial)),
            Column::new(
                "diverged_at".into(),
                records
                    .iter()
                    .map(|r| r.diverged_at.map(|d| d as u64))
                    .collect::<Vec<_>>(),
            ),
            Column::new("pairs".into(), det(|d| d.pairs)),
            Column::new("detected".into(), det(|d| d.detected)),
            Column::new("delay_sum".into(), det(|d| d.delay_sum)),
            Column::new("agent_steps".into(), det(|d| d.agent_steps)),
            Column::new("false_alarm_steps".into(), det(|d| d.false_alarm_steps)),
        ],
    )?;
    let len: usize = records.iter().map(|r| r.curve.len()).sum();
    let (mut p, mut m, mut t, mut v) = (
        Vec::with_capacity(len),
        Vec::with_capacity(len),
        Vec::with_capacity(len),
        Vec::with_capacity(len),
    );
    for r in records {
        for x in &r.curve {
            p.push(r.point as u32);
            m.push(r.method as u32);
            t.push(r.trial as u32);
            v.push(*x);
        }
    }
    write_parquet(
        &staging.path("curves.parquet"),
        vec![
            Column::new("point".into(), p),
            Column::new("method".into(), m),
            Column::new("trial".into(), t),
            Column::new("V".into(), v),
        ],
    )
}

/// An error about `field` of the shard file at `path`: `path: field: reason`, exit code 2
/// like any other bad input.
fn bad(path: &Path, field: impl std::fmt::Display, reason: impl Into<String>) -> anyhow::Error {
    let field = field.to_string();
    let key = if field.is_empty() {
        path.display().to_string()
    } else {
        format!("{}: {field}", path.display())
    };
    sosh_config::ConfigError::new(key, reason).into()
}

/// Reads `shard.json` of the shard folder `dir` (bounded, see [`sosh_config::read_input`]) and
/// checks the fields that do not need the sweep ([`Manifest::parse`]).
pub fn read_manifest(dir: &Path) -> Result<Manifest> {
    let p = dir.join("shard.json");
    let text = sosh_config::read_input(&p)?;
    Ok(Manifest::parse(&text, &p.display().to_string())?)
}

/// `missing shards 1, 3-5 of 6` for the sorted distinct `given` indices (all `< count`),
/// from the gaps between them, so a huge `count` costs nothing.
fn missing_shards(given: &[usize], count: usize) -> String {
    let mut parts = Vec::new();
    let mut runs = 0usize;
    let mut next = 0usize;
    let ends = given.iter().copied().chain(std::iter::once(count));
    for g in ends {
        if g > next {
            runs += 1;
            if parts.len() < 6 {
                parts.push(if g - 1 == next {
                    next.to_string()
                } else {
                    format!("{next}-{}", g - 1)
                });
            }
        }
        next = g.saturating_add(1);
    }
    if runs > parts.len() {
        parts.push(format!("… ({runs} runs)"));
    }
    format!("missing shards {} of {count}", parts.join(", "))
}

/// The shards of one sweep, read and checked: the recomputed plan, its experiments, and the
/// records of every (point, method, trial), by point.
pub struct Shards {
    /// The sweep, from the shards' texts.
    pub src: Source,
    /// Its points' experiments.
    pub exps: Vec<Experiment>,
    /// The records of every point.
    pub by_point: Vec<Vec<TrialRecord>>,
}

/// Reads every shard folder and checks each field against the others and against the plan
/// and split recomputed from the shards' own texts, before anything is allocated by a
/// number read from a file: errors name the file and the field (exit code 2). `open` builds
/// the sweep and its experiments from the first manifest (errors are given the path of its
/// `shard.json` as context).
pub fn read_shards(
    dirs: &[PathBuf],
    open: impl FnOnce(&Manifest) -> Result<(Source, Vec<Experiment>)>,
) -> Result<Shards> {
    let manifests: Vec<Manifest> = dirs
        .iter()
        .map(|d| read_manifest(d))
        .collect::<Result<_>>()?;
    let (Some(first), Some(first_dir)) = (manifests.first(), dirs.first()) else {
        return Err(UsageError("merge: no shard folders given".into()).into());
    };
    let first_path = first_dir.join("shard.json");
    for (m, d) in manifests.iter().zip(dirs) {
        let differs = [
            ("sweep", m.sweep != first.sweep),
            ("base", m.base != first.base),
            ("count", m.count != first.count),
        ];
        if let Some((field, _)) = differs.iter().find(|(_, d)| *d) {
            let value = |m: &Manifest| match *field {
                "count" => m.count.to_string(),
                _ => "its text".to_string(),
            };
            return Err(bad(
                &d.join("shard.json"),
                field,
                format!(
                    "differs from {} ({} against {}): a shard of another sweep or split",
                    first_path.display(),
                    value(m),
                    value(first)
                ),
            ));
        }
    }
    let mut given: Vec<(usize, &PathBuf)> = manifests.iter().map(|m| m.shard).zip(dirs).collect();
    given.sort_by_key(|g| g.0);
    if let Some(w) = given.windows(2).find(|w| w[0].0 == w[1].0) {
        return Err(UsageError(format!(
            "shard {}/{} given twice: {} and {}",
            w[0].0,
            first.count,
            w[0].1.display(),
            w[1].1.display()
        ))
        .into());
    }
    // Distinct indices below `count`: all are there exactly when there are `count` of them.
    if first.count != given.len() {
        let indices: Vec<usize> = given.iter().map(|g| g.0).collect();
        return Err(bad(
            &first_path,
            "count",
            format!(
                "{} shards, {} given: {}",
                first.count,
                given.len(),
                missing_shards(&indices, first.count)
            ),
        ));
    }
    let (src, exps) = open(first).with_context(|| first_path.display().to_string())?;
    let mut by_point: Vec<Vec<TrialRecord>> = vec![Vec::new(); exps.len()];
    for (m, d) in manifests.iter().zip(dirs) {
        let expected: Vec<[usize; 3]> = src
            .slices(
                &exps,
                Shard {
                    index: m.shard,
                    count: m.count,
                },
            )
            .iter()
            .map(|(p, r)| [*p, r.start, r.end])
            .collect();
        if let Some(i) =
            (0..expected.len().max(m.units.len())).find(|&i| expected.get(i) != m.units.get(i))
        {
            let show = |u: Option<&[usize; 3]>| {
                u.map_or("nothing".to_string(), |[p, a, b]| {
                    format!("[{p}, {a}, {b}]")
                })
            };
            return Err(bad(
                &d.join("shard.json"),
                format!("units[{i}]"),
                format!(
                    "expected {} (the split of this sweep into {} shards), got {}",
                    show(expected.get(i)),
                    m.count,
                    show(m.units.get(i))
                ),
            ));
        }
        for r in records::read_shard_records(d, &exps, &expected)? {
            let p = r.point;
            by_point[p].push(r);
        }
    }
    Ok(Shards {
        src,
        exps,
        by_point,
    })
}
