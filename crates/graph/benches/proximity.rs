//! Criterion benchmarks of proximity graphs: 10⁵ agents uniform on a square sized for about
//! 10 neighbours each, 2-D, with hysteresis, rebuilt from scratch and tracked over a random
//! walk, reported as agent-steps per second.

use criterion::{Criterion, SamplingMode, Throughput, criterion_group, criterion_main};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sosh_graph::{Proximity, ProximityGrid, ProximityLinks, ProximityTracker};

const N: usize = 100_000;

/// Steps of the walk the tracker follows in one iteration.
const STEPS: usize = 50;

/// The benchmark's swarm and rule.
fn swarm() -> (Vec<f64>, Proximity) {
    // Mean degree ≈ n·π r² / side² = 10 with r = 1.
    let side = (N as f64 * std::f64::consts::PI / 10.0).sqrt();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let x: Vec<f64> = (0..2 * N).map(|_| rng.random::<f64>() * side).collect();
    (x, Proximity::new(1.0, 0.1).unwrap())
}

fn rebuild(c: &mut Criterion) {
    let (x, rule) = swarm();
    let mut grid = ProximityGrid::new();
    let mut prev = ProximityLinks::default();
    grid.rebuild(&rule, &x, 2, None, &mut prev).unwrap();
    let mut out = ProximityLinks::default();
    let mut g = c.benchmark_group("proximity");
    g.throughput(Throughput::Elements(N as u64));
    g.sample_size(20);
    g.bench_function("rebuild_1e5_2d", |b| {
        b.iter(|| {
            grid.rebuild(&rule, &x, 2, Some(&prev), &mut out).unwrap();
            std::hint::black_box(out.n_links())
        })
    });
    g.finish();
}

/// `STEPS` positions of a random walk from the swarm: every coordinate moved by uniform
/// `±delta` a step.
fn walk(x: &[f64], delta: f64, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut now = x.to_vec();
    (0..STEPS)
        .map(|_| {
            let here = now.clone();
            for v in now.iter_mut() {
                *v += delta * (2.0 * rng.random::<f64>() - 1.0);
            }
            here
        })
        .collect()
}

fn track(c: &mut Criterion) {
    let (x, rule) = swarm();
    let mut g = c.benchmark_group("proximity");
    g.throughput(Throughput::Elements((N * STEPS) as u64));
    g.sample_size(10);
    g.sampling_mode(SamplingMode::Flat);
    let mut out = ProximityLinks::default();
    // Moves of a hundredth of the radius a step, and five times that, where lists last a
    // few steps only.
    for (name, delta) in [("0.01r", 0.01), ("0.05r", 0.05)] {
        let steps = walk(&x, delta * rule.radius(), 2);
        let mut tracker = ProximityTracker::new(rule, 2).unwrap();
        let before = tracker.rebuilds();
        for p in &steps {
            tracker.step(p, &mut out).unwrap();
        }
        eprintln!(
            "track_1e5_2d_moving/{name}: {} candidate lists, {} plain rebuilds per {STEPS} steps",
            tracker.rebuilds() - before,
            tracker.plain_steps()
        );
        g.bench_function(format!("track_1e5_2d_moving/{name}"), |b| {
            b.iter(|| {
                tracker.reset();
                for p in &steps {
                    tracker.step(p, &mut out).unwrap();
                }
                std::hint::black_box(out.n_links())
            })
        });
    }
    g.finish();
}

criterion_group!(benches, rebuild, track);
criterion_main!(benches);
