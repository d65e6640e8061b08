//! No command writes a non-finite value: every float of every parquet file is finite or null.

use std::fs;
use std::path::Path;

use polars::prelude::DataType;
use sosh_report::export::read_parquet;

use crate::common::*;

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
