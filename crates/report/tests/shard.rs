//! Shard folders round trip: what `write_shard` writes, `read_shards` reads back record for
//! record, and summarising the records read gives the unsharded run's rows.

use std::path::PathBuf;

use sosh_report::export::Staging;
use sosh_report::shard::{self, Manifest, Shards, read_shards, write_shard};
use sosh_study::Shard;
use sosh_study::{Source, run_records, run_summaries, summarize_all};

const BASE: &str = r#"
name = "shards"
seed = 5
trials = 3
steps = 200
dt = 0.05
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
values = [0.05, 0.1, 0.2]
"#;

#[test]
fn shards_written_are_read_back_and_merge_to_the_unsharded_rows() {
    let dir = std::env::temp_dir().join(format!("sosh-report-shards-{}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    std::fs::create_dir_all(&dir).unwrap();
    let src = Source::from_texts("shards", SWEEP, BASE).unwrap();
    let exps = src.validate(&|| {}).unwrap();
    let mut dirs: Vec<PathBuf> = Vec::new();
    let mut written = Vec::new();
    for index in 0..2 {
        let shard = Shard { index, count: 2 };
        let slices = src.slices(&exps, shard);
        let records = run_records(&exps, &slices, &|| {});
        let out = dir.join(format!("shard{index}"));
        let staging = Staging::create(&out, false).unwrap();
        write_shard(&staging, &shard::manifest(&src, shard, &slices), &records).unwrap();
        staging.commit().unwrap();
        dirs.push(out);
        written.extend(records);
    }
    let Shards {
        src: read_src,
        exps: read_exps,
        by_point,
    } = read_shards(&dirs, |m: &Manifest| {
        let src = Source::from_texts(&m.name, &m.sweep, &m.base)?;
        let exps = src.validate(&|| {})?;
        Ok((src, exps))
    })
    .unwrap();
    assert_eq!(read_src.name, "shards");
    assert_eq!(read_exps.len(), 3);
    let read: Vec<_> = by_point.iter().flatten().cloned().collect();
    assert_eq!(read.len(), written.len());
    for r in &written {
        assert!(read.contains(r), "record {r:?} not read back");
    }
    let merged = summarize_all(&read_exps, &by_point).unwrap();
    let whole = run_summaries(&exps, &src.slices(&exps, Shard::ALL), &|| {}).unwrap();
    assert!(format!("{merged:?}") == format!("{whole:?}"));
    // A shard missing is refused, naming the count.
    let err = read_shards(&dirs[..1], |m: &Manifest| {
        let src = Source::from_texts(&m.name, &m.sweep, &m.base)?;
        let exps = src.validate(&|| {})?;
        Ok((src, exps))
    })
    .err()
    .unwrap();
    assert!(
        format!("{err:#}").contains("missing shards 1 of 2"),
        "{err:#}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
