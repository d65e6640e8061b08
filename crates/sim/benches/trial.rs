//! Criterion benchmarks of one trial: the paper's setup and larger ring lattices.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use sosh_sim::{ExperimentConfig, run_trial};

fn config(graph: &str, n: usize, method: &str, steps: usize) -> sosh_sim::Experiment {
    let text = format!(
        r#"
name = "bench"
seed = 1
trials = 1
steps = {steps}
dt = 0.05
[graph]
{graph}
[formation]
kind = "polygon"
radius = {radius}
[initial]
low = -0.5
high = 1.5
[attack]
agents = [2]
kind = "bias"
vector = [3.0, 3.0]
[metrics]
v_at = {v}
steady_window = [{v}, {v}]
auc_end = {v}
[[method]]
{method}
"#,
        radius = n as f64 / 6.0,
        v = steps / 2,
    );
    ExperimentConfig::from_toml_str(&text)
        .unwrap()
        .validate()
        .unwrap()
}

fn bench_trials(c: &mut Criterion) {
    let methods = [
        ("none", "kind = \"none\""),
        ("wmsr_standard", "kind = \"wmsr\"\nf = 1"),
        ("huber", "kind = \"huber\"\nc = 1.0"),
        (
            "sosh_oracle",
            "kind = \"sosh_oracle\"\ngamma = 0.3\nm = 0.5",
        ),
    ];
    let mut group = c.benchmark_group("trial");
    for (name, spec) in methods {
        let exp = config("kind = \"complete\"\nn = 5", 5, spec, 200);
        group.bench_function(
            BenchmarkId::new(format!("complete/n=5/steps=200/{name}"), 5),
            |b| b.iter(|| run_trial(&exp, 0, 0)),
        );
    }
    for n in [1_000usize, 10_000] {
        let exp = config(
            &format!("kind = \"circulant\"\nn = {n}\nk = 2"),
            n,
            methods[1].1,
            20,
        );
        group.bench_function(
            BenchmarkId::new("circulant/k=2/steps=20/wmsr_standard", n),
            |b| b.iter(|| run_trial(&exp, 0, 0)),
        );
    }
    group.finish();
}

criterion_group!(benches, bench_trials);
criterion_main!(benches);
