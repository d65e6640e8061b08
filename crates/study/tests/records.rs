//! The sweep engine against the runner: per-point summaries from trial records split over
//! shards equal those of a run, and shared calibrations equal each point's own.

use sosh_config::sweep::{Plan, SweepFile};
use sosh_sim::Validate;
use sosh_sim::{Experiment, ExperimentConfig, Metric, run_all};
use sosh_study::summarize;
use sosh_study::{
    MetricRow, Shard, TrialRecord, run_trials, split_work, summarize_point, trial_work,
};

const BASE: &str = r#"
name = "t"
seed = 3
trials = 5
steps = 40
dt = 0.05
[graph]
kind = "complete"
n = 5
[formation]
kind = "polygon"
[initial]
low = -0.5
high = 1.5
[noise]
broadcast = { kind = "gaussian", scale = 0.01 }
[attack]
agents = [2]
kind = "bias"
vector = [3.0, 3.0]
start = 10
[metrics]
v_at = 30
steady_window = [30, 39]
auc_end = 30
bootstrap = 50
[detection]
calibration_trials = 6
warm_up = 3
[[method]]
kind = "none"
[[method]]
kind = "sosh"
hallucination = "nominal"
[[method]]
kind = "huber"
c = 1.0
"#;

const SWEEP: &str = r#"
base = "base.toml"
[[axis]]
path = "detection.kappa"
values = [2.0, 4.0]
[[axis]]
path = "graph.n"
values = [5, 6]
"#;

fn plan() -> Plan {
    let base = sosh_sim::config::parse_table(BASE).unwrap();
    Plan::new(&SweepFile::parse(SWEEP).unwrap(), &base).unwrap()
}

#[test]
fn summaries_from_sharded_records_equal_the_run() {
    let plan = plan();
    let exps = sosh_study::validate_plan(&plan, &|| {}).unwrap();
    let work: Vec<u64> = exps.iter().map(trial_work).collect();
    // 4 points × 5 trials in 3 shards: points are split between shards.
    let mut records: Vec<Vec<TrialRecord>> = vec![Vec::new(); exps.len()];
    for i in 0..3 {
        for (p, trials) in split_work(&work, &plan.trials(), Shard { index: i, count: 3 }) {
            records[p].extend(
                run_trials(&exps[p], trials, &|| {})
                    .into_iter()
                    .map(|o| TrialRecord::of(p, o)),
            );
        }
    }
    for (p, exp) in exps.iter().enumerate() {
        // Records arrive in shard order; the summary must not depend on it.
        records[p].reverse();
        let rows = summarize_point(exp, &records[p]).unwrap();
        let run = summarize(exp, &run_all(exp, &|| {}));
        for (m, sm) in run.iter().enumerate() {
            let mine: Vec<&MetricRow> = rows.iter().filter(|r| r.method == m).collect();
            let on_mean = sm.on_mean.unwrap().values();
            for (q, metric) in Metric::CURVE.into_iter().enumerate() {
                let r = mine.iter().find(|r| r.metric == metric).unwrap();
                assert_eq!(
                    r.value.to_bits(),
                    on_mean[q].to_bits(),
                    "point {p} method {m} metric {q}"
                );
                assert_eq!(r.low.to_bits(), sm.bootstrap.unwrap()[q].0.to_bits());
                assert_eq!(r.spread, Some(sm.spread.unwrap()[q]));
            }
            // Every interval stays where its metric's values can be.
            for r in &mine {
                let (low, high) = r.metric.feasible();
                for end in [r.low, r.high].into_iter().filter(|v| !v.is_nan()) {
                    assert!((low..=high).contains(&end), "{:?} {end}", r.metric);
                }
            }
            // Detection metrics for the pipeline only.
            assert_eq!(
                mine.iter().any(|r| Metric::DETECTION.contains(&r.metric)),
                exp.methods[m].name() == "sosh_nominal"
            );
        }
    }
    // An incomplete point is an error, not a summary.
    let e = summarize_point(&exps[0], &records[0][1..]).unwrap_err();
    assert!(e.message().contains("trial records"), "{e}");
}

#[test]
fn shared_calibration_equals_each_points_own() {
    let plan = plan();
    let exps = sosh_study::validate_plan(&plan, &|| {}).unwrap();
    for (c, e) in plan.configs.iter().zip(&exps) {
        let own = c
            .clone()
            .validate()
            .and_then(Experiment::calibrate)
            .unwrap();
        let th = |x: &sosh_sim::Experiment| {
            x.detection
                .as_ref()
                .unwrap()
                .setup
                .thresholds
                .clone()
                .unwrap()
        };
        assert_eq!(*th(&own), *th(e));
    }
    // κ does not enter the key; the graph does.
    let key = |i: usize| sosh_config::sweep::calibration_key(&plan.configs[i]);
    assert_eq!(key(0), key(2));
    assert_ne!(key(0), key(1));
    let cfg = ExperimentConfig::from_toml_str(
        &BASE.replace("[detection]", "[detection]\nthresholds = \"x.toml\""),
    )
    .unwrap();
    assert_eq!(sosh_config::sweep::calibration_key(&cfg), None);
}
