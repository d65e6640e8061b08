//! Criterion benchmark of the proximity-graph rebuild: 10⁵ agents uniform on a square sized
//! for about 10 neighbours each, 2-D, with hysteresis, reported as agent-steps per second.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sosh_graph::{Proximity, ProximityGrid, ProximityLinks};

fn rebuild(c: &mut Criterion) {
    let n = 100_000;
    // Mean degree ≈ n·π r² / side² = 10 with r = 1.
    let side = (n as f64 * std::f64::consts::PI / 10.0).sqrt();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let x: Vec<f64> = (0..2 * n).map(|_| rng.random::<f64>() * side).collect();
    let rule = Proximity::new(1.0, 0.1).unwrap();
    let mut grid = ProximityGrid::new();
    let mut prev = ProximityLinks::default();
    grid.rebuild(&rule, &x, 2, None, &mut prev).unwrap();
    let mut out = ProximityLinks::default();
    let mut g = c.benchmark_group("proximity");
    g.throughput(Throughput::Elements(n as u64));
    g.sample_size(20);
    g.bench_function("rebuild_1e5_2d", |b| {
        b.iter(|| {
            grid.rebuild(&rule, &x, 2, Some(&prev), &mut out).unwrap();
            std::hint::black_box(out.n_links())
        })
    });
    g.finish();
}

criterion_group!(benches, rebuild);
criterion_main!(benches);
