//! A small sweep end to end through sosh-study: a sharded run's records summarise to exactly
//! the unsharded summaries, rows come in table order, and the best method and findings follow
//! the rows.

use sosh_study::Shard;
use sosh_study::{
    Findings, Metric, Source, Threshold, best_of, run_records, run_summaries, summarize_all,
};

const BASE: &str = r#"
name = "study"
seed = 11
trials = 4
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
[[axis]]
path = "attack.vector"
labels = ["small", "large"]
values = [[0.5, 0.5], [3.0, 3.0]]
"#;

#[test]
fn shards_summarise_to_the_unsharded_run() {
    let src = Source::from_texts("study", SWEEP, BASE).unwrap();
    let exps = src.validate(&|| {}).unwrap();
    assert_eq!(exps.len(), 6);
    let whole = run_summaries(&exps, &src.slices(&exps, Shard::ALL), &|| {}).unwrap();
    let mut by_point = vec![Vec::new(); exps.len()];
    for index in 0..3 {
        let shard = Shard { index, count: 3 };
        for r in run_records(&exps, &src.slices(&exps, shard), &|| {}) {
            let p = r.point;
            by_point[p].push(r);
        }
    }
    let merged = summarize_all(&exps, &by_point).unwrap();
    // NaN (undefined intervals) is not equal to itself: compared as text, which prints every
    // value exactly.
    assert!(
        format!("{whole:?}") == format!("{merged:?}"),
        "merged shards differ from the unsharded run"
    );
    // Per point: every method's curve metrics and diverged fraction, in table order.
    for rows in &whole.rows {
        let metrics: Vec<Metric> = rows.iter().map(|r| r.metric).collect();
        let per_method = [&Metric::CURVE[..], &[Metric::Diverged]].concat();
        assert_eq!(metrics, [per_method.clone(), per_method].concat());
    }
    assert_eq!(whole.trials.len(), 6 * 2 * 4);
}

#[test]
fn incomplete_records_are_an_error_naming_the_point() {
    let src = Source::from_texts("study", SWEEP, BASE).unwrap();
    let exps = src.validate(&|| {}).unwrap();
    let mut by_point = vec![Vec::new(); exps.len()];
    for r in run_records(&exps, &src.slices(&exps, Shard::ALL), &|| {}) {
        let p = r.point;
        by_point[p].push(r);
    }
    by_point[4].pop();
    let err = summarize_all(&exps, &by_point).unwrap_err();
    assert_eq!(err.key, "point 4");
}

#[test]
fn best_methods_and_findings_follow_the_rows() {
    let src = Source::from_texts("study", SWEEP, BASE).unwrap();
    let exps = src.validate(&|| {}).unwrap();
    let results = run_summaries(&exps, &src.slices(&exps, Shard::ALL), &|| {}).unwrap();
    let findings = Findings::new(&src, &exps, &results.rows, 100);
    // Groups are the values of the second axis, each along the first.
    assert_eq!(findings.groups.len(), 2);
    assert_eq!(findings.groups[0].label, ["small"]);
    assert_eq!(findings.groups[0].xs, ["0.05", "0.1", "0.2"]);
    let listed: Vec<Metric> = findings.metrics.iter().map(|m| m.metric).collect();
    assert_eq!(listed, [&Metric::CURVE[..], &[Metric::Diverged]].concat());
    for mf in findings.metrics.iter().filter(|m| m.metric.is_curve()) {
        for (g, gf) in findings.groups.iter().zip(&mf.groups) {
            assert_eq!(gf.methods.len(), 2);
            let runs = gf.best.as_ref().unwrap();
            // The runs cover the axis once, in order, and name best_of's set at each point.
            assert_eq!(runs.first().unwrap().first, 0);
            assert_eq!(runs.last().unwrap().last, g.points.len() - 1);
            for run in runs {
                for k in run.first..=run.last {
                    let p = g.points[k];
                    let set = best_of(&exps[p], &results.rows[p], mf.metric).map(|b| {
                        b.set()
                            .into_iter()
                            .map(|m| exps[p].methods[m].name())
                            .collect::<Vec<_>>()
                    });
                    assert_eq!(set, run.methods);
                }
            }
            for m in &gf.methods {
                let (_, lo) = m.min.unwrap();
                let (_, hi) = m.max.unwrap();
                assert!(m.values.iter().all(|v| (lo..=hi).contains(v)));
                assert!(
                    !m.thresholds
                        .iter()
                        .any(|t| matches!(t, Threshold::NoValue { .. }))
                );
            }
        }
    }
}
