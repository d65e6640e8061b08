//! Unit tests of `ProximityTracker`: the same graphs as the chain of rebuilds and as the
//! definition, over random walks that keep lists, that break them, and that fall back.

use super::*;
use crate::proximity_brute_force;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_positions(n: usize, dim: usize, side: f64, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n * dim).map(|_| rng.random::<f64>() * side).collect()
}

/// The reference of one step: the rebuild from the previous graph, when the number of agents
/// is the previous step's (and the definition when the swarm is small enough for it).
struct Chain {
    rule: Proximity,
    dim: usize,
    grid: ProximityGrid,
    fast: Option<ProximityLinks>,
    slow: Option<ProximityLinks>,
}

impl Chain {
    fn new(rule: Proximity, dim: usize) -> Self {
        Self {
            rule,
            dim,
            grid: ProximityGrid::new(),
            fast: None,
            slow: None,
        }
    }

    fn reset(&mut self) {
        (self.fast, self.slow) = (None, None);
    }

    /// Checks `got`, the tracker's graph of `x`, against the chain's.
    fn check(&mut self, x: &[f64], got: &ProximityLinks, what: &str) {
        let n = x.len() / self.dim;
        let same = |g: &Option<ProximityLinks>| g.as_ref().filter(|g| g.n_nodes() == n).cloned();
        let (fast, slow) = (same(&self.fast), same(&self.slow));
        let mut want = ProximityLinks::default();
        self.grid
            .rebuild(&self.rule, x, self.dim, fast.as_ref(), &mut want)
            .unwrap();
        assert_eq!(got, &want, "{what}: against the rebuild");
        if n <= 600 {
            let brute = proximity_brute_force(&self.rule, x, self.dim, slow.as_ref());
            assert_eq!(got, &brute, "{what}: against the definition");
            self.slow = Some(brute);
        }
        self.fast = Some(want);
    }
}

/// Follows `steps` steps of a random walk from `x` (every coordinate moved by uniform
/// `±delta` a step) with a tracker of the given skin, checking every graph; returns the
/// tracker.
fn walk(
    rule: Proximity,
    dim: usize,
    mut x: Vec<f64>,
    delta: f64,
    steps: usize,
    skin: f64,
    seed: u64,
) -> ProximityTracker {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut tracker = ProximityTracker::new(rule, dim)
        .unwrap()
        .with_skin(skin)
        .unwrap();
    let mut chain = Chain::new(rule, dim);
    let mut out = ProximityLinks::default();
    let mut links = 0;
    for step in 0..steps {
        tracker.step(&x, &mut out).unwrap();
        chain.check(&x, &out, &format!("dim {dim}, step {step}, delta {delta}"));
        links += out.n_links();
        for v in x.iter_mut() {
            *v += delta * (2.0 * rng.random::<f64>() - 1.0);
        }
    }
    assert!(links > 0, "dim {dim}: a walk with links");
    tracker
}

/// Sides of a cube holding `n` agents at a mean degree of about 10 within radius 1.
fn side_for(n: usize, dim: usize) -> f64 {
    match dim {
        1 => n as f64 / 5.0,
        2 => (n as f64 * std::f64::consts::PI / 10.0).sqrt(),
        _ => (n as f64 * 4.0 * std::f64::consts::PI / 30.0).cbrt(),
    }
}

#[test]
fn small_moves_keep_lists_and_equal_the_chain_in_one_to_three_dimensions() {
    for dim in 1..=3 {
        for h in [0.0, 0.3] {
            let rule = Proximity::new(1.0, h).unwrap();
            let x = random_positions(500, dim, side_for(500, dim), 10 + dim as u64);
            let steps = 60;
            let tracker = walk(rule, dim, x, 0.01, steps, 0.2, 20 + dim as u64);
            assert!(
                tracker.rebuilds() < steps / 4,
                "dim {dim}: {}",
                tracker.rebuilds()
            );
            assert!(tracker.rebuilds() > 1, "dim {dim}: the lists did expire");
            assert_eq!(tracker.plain_steps(), 0);
        }
    }
}

#[test]
fn large_jumps_rebuild_and_fall_back_to_the_same_graphs() {
    for dim in 1..=3 {
        for h in [0.0, 0.5] {
            let rule = Proximity::new(1.0, h).unwrap();
            let x = random_positions(400, dim, side_for(400, dim), 30 + dim as u64);
            let steps = 30;
            let tracker = walk(rule, dim, x, 0.7, steps, 0.2, 40 + dim as u64);
            // Every list fails at its next step: lists at steps 0, 2, 5, 10, 19, the rest
            // plain rebuilds in runs of 1, 2, 4, 8, 16.
            assert_eq!(tracker.rebuilds(), 5, "dim {dim}");
            assert_eq!(tracker.plain_steps(), steps - 5);
        }
    }
}

#[test]
fn a_walk_slowing_down_returns_from_the_fallback_to_lists() {
    let rule = Proximity::new(1.0, 0.2).unwrap();
    let mut x = random_positions(500, 2, side_for(500, 2), 50);
    let mut rng = ChaCha8Rng::seed_from_u64(51);
    let mut tracker = ProximityTracker::new(rule, 2).unwrap();
    let mut chain = Chain::new(rule, 2);
    let mut out = ProximityLinks::default();
    let mut plain_when_fast = 0;
    for step in 0..80 {
        tracker.step(&x, &mut out).unwrap();
        chain.check(&x, &out, &format!("step {step}"));
        if step == 20 {
            plain_when_fast = tracker.plain_steps();
        }
        let delta = if step < 20 { 0.5 } else { 0.005 };
        for v in x.iter_mut() {
            *v += delta * (2.0 * rng.random::<f64>() - 1.0);
        }
    }
    assert!(plain_when_fast > 10, "{plain_when_fast}");
    // Once slow, the backoff ends (at most 16 more plain steps) and lists serve the rest.
    assert!(tracker.plain_steps() <= plain_when_fast + 16);
    assert!(tracker.rebuilds() < 15, "{}", tracker.rebuilds());
}

#[test]
fn skins_from_none_to_wide_give_the_same_graphs() {
    let rule = Proximity::new(0.08, 0.5).unwrap();
    for skin in [0.0, 0.05, 0.2, 1.0] {
        let x = random_positions(400, 2, 1.0, 60);
        let tracker = walk(rule, 2, x, 0.002, 25, skin, 61);
        if skin > 0.1 {
            assert!(
                tracker.rebuilds() < 10,
                "skin {skin}: {}",
                tracker.rebuilds()
            );
        }
    }
}

#[test]
fn duplicate_positions_link_each_other_while_they_move_together() {
    let mut x = vec![0.5; 2 * 40];
    x.extend(std::iter::repeat_n(0.55, 2 * 30));
    x.extend(random_positions(50, 2, 1.0, 70));
    let rule = Proximity::new(0.1, 0.2).unwrap();
    let mut tracker = ProximityTracker::new(rule, 2).unwrap();
    let mut chain = Chain::new(rule, 2);
    let mut out = ProximityLinks::default();
    for step in 0..12 {
        tracker.step(&x, &mut out).unwrap();
        chain.check(&x, &out, &format!("step {step}"));
        assert!(out.has_link(0, 39) && out.has_link(0, 40));
        // The duplicates move as one, the others apart.
        for v in &mut x[..140] {
            *v += 0.001;
        }
        for (k, v) in x[140..].iter_mut().enumerate() {
            *v += 0.002 * if k % 3 == 0 { 1.0 } else { -1.0 };
        }
    }
    assert!(tracker.rebuilds() < 6, "{}", tracker.rebuilds());
}

#[test]
fn agents_that_diverge_and_come_back_equal_the_chain() {
    let rule = Proximity::new(1.0, 0.3).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(80);
    let mut x = random_positions(300, 2, side_for(300, 2), 81);
    let mut tracker = ProximityTracker::new(rule, 2).unwrap();
    let mut chain = Chain::new(rule, 2);
    let mut out = ProximityLinks::default();
    let saved = x.clone();
    for step in 0..30 {
        // Agents 3 and 7 diverge over steps 5 to 9 (NaN, then ±∞), and come back where
        // they were; agent 11 has one infinite coordinate at step 20.
        let mut now = x.clone();
        if (5..10).contains(&step) {
            now[6] = f64::NAN;
            now[14] = if step % 2 == 0 {
                f64::INFINITY
            } else {
                f64::NEG_INFINITY
            };
        }
        if step == 20 {
            now[23] = f64::INFINITY;
        }
        tracker.step(&now, &mut out).unwrap();
        chain.check(&now, &out, &format!("step {step}"));
        if (5..10).contains(&step) {
            assert!(out.neighbors(3).is_empty() && out.neighbors(7).is_empty());
        }
        for v in x.iter_mut() {
            *v += 0.01 * (2.0 * rng.random::<f64>() - 1.0);
        }
    }
    assert_ne!(x, saved);
}

#[test]
fn a_changing_number_of_agents_and_reset_start_afresh() {
    let rule = Proximity::new(1.0, 0.5).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(90);
    let all = random_positions(300, 3, side_for(300, 3), 91);
    let mut tracker = ProximityTracker::new(rule, 3).unwrap();
    let mut chain = Chain::new(rule, 3);
    let mut out = ProximityLinks::default();
    let mut x = all.clone();
    for step in 0..24 {
        let n = [300, 300, 300, 250, 250, 300, 0, 1, 300][step % 9];
        let now = &x[..3 * n];
        if step == 12 {
            // A new trial from the same positions: no previous graph.
            tracker.reset();
            chain.reset();
        }
        tracker.step(now, &mut out).unwrap();
        chain.check(now, &out, &format!("step {step}, {n} agents"));
        assert_eq!(out.n_nodes(), n);
        for v in x.iter_mut() {
            *v += 0.01 * (2.0 * rng.random::<f64>() - 1.0);
        }
    }
}

#[test]
fn reset_forgets_the_previous_graph() {
    // Two agents at 1.1 with r = 1, h = 0.2: linked only when they were before.
    let rule = Proximity::new(1.0, 0.2).unwrap();
    let mut tracker = ProximityTracker::new(rule, 1).unwrap();
    let mut out = ProximityLinks::default();
    tracker.step(&[0.0, 0.9], &mut out).unwrap();
    tracker.step(&[0.0, 1.1], &mut out).unwrap();
    assert!(out.has_link(0, 1));
    tracker.reset();
    tracker.step(&[0.0, 1.1], &mut out).unwrap();
    assert!(!out.has_link(0, 1));
    tracker.step(&[0.0, 1.0], &mut out).unwrap();
    tracker.step(&[0.0, 1.19], &mut out).unwrap();
    assert!(out.has_link(0, 1));
    tracker.step(&[0.0, 1.21], &mut out).unwrap();
    assert!(!out.has_link(0, 1));
}

#[test]
fn the_walks_of_the_rebuild_tests_equal_the_chain() {
    // Wide rings and dense rows (longer than the rebuild's 16 lanes).
    for (n, r, seed) in [(400, 0.1, 100), (300, 0.3, 101)] {
        let rule = Proximity::new(r, 0.5).unwrap();
        walk(
            rule,
            2,
            random_positions(n, 2, 1.0, seed),
            0.004,
            20,
            0.2,
            seed,
        );
    }
    // A larger swarm against the rebuild alone.
    let rule = Proximity::new(1.0, 0.1).unwrap();
    let n = 5000;
    let tracker = walk(
        rule,
        2,
        random_positions(n, 2, side_for(n, 2), 102),
        0.01,
        50,
        0.2,
        103,
    );
    assert!(tracker.rebuilds() < 10, "{}", tracker.rebuilds());
}

#[test]
fn radii_at_the_ends_of_the_range_rebuild_every_step() {
    // Squares that would underflow or overflow: plain rebuilds, still the chain's graphs.
    for (r, scale) in [(1e-150, 1e-150), (1e154, 1e154)] {
        let rule = Proximity::new(r, 0.1).unwrap();
        let x: Vec<f64> = random_positions(200, 2, 10.0, 110)
            .into_iter()
            .map(|v| v * scale)
            .collect();
        let tracker = walk(rule, 2, x, 0.001 * scale, 5, 0.2, 111);
        assert_eq!((tracker.rebuilds(), tracker.plain_steps()), (0, 5));
    }
}

#[test]
fn bad_parameters_name_themselves() {
    let rule = Proximity::new(1.0, 0.0).unwrap();
    for dim in [0, 4] {
        let e = ProximityTracker::new(rule, dim).unwrap_err().to_string();
        assert!(e.starts_with("invalid parameter dim"), "{e}");
    }
    let t = ProximityTracker::new(rule, 2).unwrap();
    for skin in [-0.1, f64::NAN, f64::INFINITY] {
        let e = t.clone().with_skin(skin).unwrap_err().to_string();
        assert!(e.starts_with("invalid parameter skin"), "{e}");
    }
    let mut t = t;
    let mut out = ProximityLinks::default();
    let e = t.step(&[0.0; 5], &mut out).unwrap_err().to_string();
    assert!(e.starts_with("invalid parameter dim"), "{e}");
}
