//! Criterion benchmarks per kernel: one step and whole trials, on the paper's graph and on
//! ring lattices and random geometric graphs of 10², 10⁴ and 10⁵ agents (degree about 10).
//!
//! Ids encode the parameters: `step/<graph>/<method>/n=<n>` times one step (a trial of a
//! single update; its setup is a few O(n) allocations), `trial/<graph>/<method>/n=<n>/
//! steps=<s>` a whole trial, and `rules/<graph>/n=<n>/steps=<s>/<method>` the same trials
//! through the per-agent rules (the path before kernels, and a user's own method's).
//! `cargo bench -p sosh-sim --bench trial -- step/` runs one group.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use sosh_config::workload_toml;
use sosh_sim::Validate;
use sosh_sim::{Experiment, ExperimentConfig, Parallelism, run_trial_rules, run_trial_with};

const METHODS: [(&str, &str); 5] = [
    ("none", "[[method]]\nkind = \"none\""),
    ("huber", "[[method]]\nkind = \"huber\"\nc = 1.0"),
    ("wmsr_standard", "[[method]]\nkind = \"wmsr\"\nf = 1"),
    (
        "sosh_oracle",
        "[[method]]\nkind = \"sosh_oracle\"\ngamma = 0.3\nm = 0.5",
    ),
    (
        "sosh_nominal",
        "[detection]\npredictor = \"nominal\"\nthresholds = \"inline\"\ncalibration_trials = 1\n\
         warm_up = 1\n[[method]]\nkind = \"sosh\"\nhallucination = \"nominal\"",
    ),
];

fn experiment(graph: &str, method: &str, steps: usize) -> Experiment {
    ExperimentConfig::from_toml_str(&workload_toml(graph, steps, 1, method))
        .unwrap()
        .validate()
        .and_then(sosh_sim::Experiment::calibrate)
        .unwrap()
}

fn graphs(n: usize) -> [(&'static str, String); 2] {
    let radius = (10.0 / (std::f64::consts::PI * n as f64)).sqrt();
    [
        ("ring", format!("kind = \"circulant\"\nn = {n}\nk = 5")),
        (
            "rgg",
            format!("kind = \"random_geometric\"\nn = {n}\nradius = {radius}\nseed = 7"),
        ),
    ]
}

fn bench(c: &mut Criterion) {
    let mut paper = c.benchmark_group("trial/complete/n=5/steps=200");
    for (name, spec) in METHODS {
        let exp = experiment("kind = \"complete\"\nn = 5", spec, 200);
        paper.throughput(Throughput::Elements(200 * 20));
        paper.bench_function(name, |b| {
            b.iter(|| run_trial_with(&exp, 0, 0, Parallelism::Serial))
        });
    }
    paper.finish();

    // The same trials through the per-agent rules: the path every method took before it had
    // a kernel, and the one a user's own method takes.
    let mut rules = c.benchmark_group("rules");
    for (name, spec) in METHODS {
        let exp = experiment("kind = \"complete\"\nn = 5", spec, 200);
        rules.bench_function(format!("complete/n=5/steps=200/{name}"), |b| {
            b.iter(|| run_trial_rules(&exp, 0, 0))
        });
        let exp = experiment(&graphs(10_000)[0].1, spec, 20);
        rules.bench_function(format!("ring/n=10000/steps=20/{name}"), |b| {
            b.iter(|| run_trial_rules(&exp, 0, 0))
        });
    }
    rules.finish();

    for n in [100usize, 10_000, 100_000] {
        for (gname, g) in graphs(n) {
            // One step: a trial of a single update (the state setup is O(n), a tenth of a step).
            let steps = if n >= 100_000 { 10 } else { 100 };
            for (group, len) in [("step", 1usize), ("trial", steps)] {
                let mut grp = c.benchmark_group(format!("{group}/{gname}"));
                for (name, spec) in METHODS {
                    let exp = experiment(&g, spec, len);
                    let links = exp.graph.csr().1.len() as u64;
                    grp.throughput(Throughput::Elements(links * len as u64));
                    let id = if len == 1 {
                        format!("n={n}")
                    } else {
                        format!("n={n}/steps={len}")
                    };
                    grp.bench_with_input(BenchmarkId::new(name, id), &exp, |b, e| {
                        b.iter(|| run_trial_with(e, 0, 0, Parallelism::Serial))
                    });
                }
                grp.finish();
            }
        }
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench
}
criterion_main!(benches);
