//! Criterion benchmark of the pipeline kernel with each residual detector: link-steps per
//! second on a 10⁵-agent ring (degree 10), 50 steps, one trial, against the paper's κσ test.
//!
//! `cargo bench -p sosh-sim --bench detectors` prints one id per detector,
//! `pipeline/ring/n=100000/steps=50/<detector>`; the throughput is in link-steps.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use sosh_config::workload_toml;
use sosh_sim::Validate;
use sosh_sim::{Experiment, ExperimentConfig, Parallelism, run_trial_with};

const DETECTORS: [(&str, &str); 6] = [
    ("paper_kappa_sigma", ""),
    (
        "kappa_sigma",
        "detector = { kind = \"kappa_sigma\", kappa = 3.0 }",
    ),
    (
        "cusum",
        "detector = { kind = \"cusum\", drift = 0.5, h = 5.0 }",
    ),
    (
        "chi_square",
        "detector = { kind = \"chi_square\", window = 5, threshold = 30.0 }",
    ),
    (
        "ewma",
        "detector = { kind = \"ewma\", lambda = 0.2, l = 3.0 }",
    ),
    (
        "adaptive",
        "detector = { kind = \"adaptive\", forgetting = 0.02, warm_up = 20, kappa = 3.0 }",
    ),
];

fn experiment(detector: &str, n: usize, steps: usize) -> Experiment {
    let methods = format!(
        "[detection]\npredictor = \"nominal\"\ncalibration_trials = 1\nwarm_up = 1\nreconnect = 3\n\
         [[method]]\nkind = \"sosh\"\nhallucination = \"nominal\"\n{detector}\n"
    );
    let graph = format!("kind = \"circulant\"\nn = {n}\nk = 5");
    ExperimentConfig::from_toml_str(&workload_toml(&graph, steps, 1, &methods))
        .unwrap()
        .validate()
        .and_then(Experiment::calibrate)
        .unwrap()
}

fn bench(c: &mut Criterion) {
    let (n, steps) = (100_000, 50);
    let mut group = c.benchmark_group(format!("pipeline/ring/n={n}/steps={steps}"));
    group.sample_size(10);
    group.throughput(Throughput::Elements((steps * n * 10) as u64));
    for (name, detector) in DETECTORS {
        let exp = experiment(detector, n, steps);
        group.bench_function(name, |b| {
            b.iter(|| run_trial_with(&exp, 0, 0, Parallelism::Serial))
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
