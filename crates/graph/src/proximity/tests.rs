//! Unit tests of `proximity`.

use super::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_positions(n: usize, dim: usize, side: f64, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n * dim).map(|_| rng.random::<f64>() * side).collect()
}

fn symmetric(g: &ProximityLinks) -> bool {
    (0..g.n_nodes()).all(|i| {
        g.neighbors(i)
            .iter()
            .all(|&j| g.has_link(j as usize, i) && j as usize != i)
    })
}

#[test]
fn grid_equals_brute_force_in_one_to_three_dimensions() {
    let mut grid = ProximityGrid::new();
    for dim in 1..=3 {
        for (seed, side) in [(1, 1.0), (2, 10.0), (3, 0.05)] {
            let x = random_positions(300, dim, side, seed + 10 * dim as u64);
            let rule = Proximity::new(0.1 * side.max(1.0), 0.0).unwrap();
            let mut out = ProximityLinks::default();
            grid.rebuild(&rule, &x, dim, None, &mut out).unwrap();
            let want = proximity_brute_force(&rule, &x, dim, None);
            assert_eq!(out, want, "dim {dim}, side {side}");
            assert!(symmetric(&out));
            assert!(out.n_links() > 0);
        }
    }
}

#[test]
fn hysteresis_keeps_links_until_the_outer_radius() {
    // Two agents moving apart: linked at 0.9, still at 1.1 (< 1.2), broken at 1.3, and
    // not relinked at 1.1 on the way back (it was not linked before).
    let rule = Proximity::new(1.0, 0.2).unwrap();
    let mut grid = ProximityGrid::new();
    let mut prev: Option<ProximityLinks> = None;
    let mut seen = Vec::new();
    for d in [0.9, 1.1, 1.3, 1.1, 1.0] {
        let mut out = ProximityLinks::default();
        grid.rebuild(&rule, &[0.0, 0.0, d, 0.0], 2, prev.as_ref(), &mut out)
            .unwrap();
        seen.push(out.has_link(0, 1));
        prev = Some(out);
    }
    assert_eq!(seen, [true, true, false, false, true]);
}

#[test]
fn hysteresis_over_random_walks_equals_brute_force() {
    let rule = Proximity::new(0.08, 0.5).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut x = random_positions(400, 2, 1.0, 8);
    let mut grid = ProximityGrid::new();
    let (mut fast, mut slow): (Option<ProximityLinks>, Option<ProximityLinks>) = (None, None);
    for _ in 0..20 {
        let mut out = ProximityLinks::default();
        grid.rebuild(&rule, &x, 2, fast.as_ref(), &mut out).unwrap();
        let want = proximity_brute_force(&rule, &x, 2, slow.as_ref());
        assert_eq!(out, want);
        assert!(symmetric(&out));
        fast = Some(out);
        slow = Some(want);
        for v in x.iter_mut() {
            *v += 0.02 * (rng.random::<f64>() - 0.5);
        }
    }
}

#[test]
fn non_finite_positions_are_isolated_and_far_ones_are_fine() {
    let rule = Proximity::new(1.0, 0.0).unwrap();
    let x = [
        0.0,
        0.0,
        f64::NAN,
        0.0,
        0.5,
        0.0,
        1e300,
        1e300,
        1e300,
        1e300,
    ];
    let mut out = ProximityLinks::default();
    ProximityGrid::new()
        .rebuild(&rule, &x, 2, None, &mut out)
        .unwrap();
    assert_eq!(out.neighbors(0), &[2]);
    assert!(out.neighbors(1).is_empty());
    assert_eq!(out.neighbors(3), &[4]);
    assert_eq!(out, proximity_brute_force(&rule, &x, 2, None));
}

#[test]
fn thinly_spread_agents_use_larger_cells_and_stay_exact() {
    // Two tight clusters a million radii apart, plus agents at the extremes of f64:
    // cells of side r would number ~10¹², so the grid falls back to larger, clamped cells.
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut x = Vec::new();
    for centre in [0.0, 1e4] {
        for _ in 0..200 {
            x.push(centre + rng.random::<f64>() * 0.1);
            x.push(centre - rng.random::<f64>() * 0.1);
        }
    }
    x.extend([f64::MAX, f64::MAX, -f64::MAX, 0.0, f64::MAX, f64::MAX]);
    let rule = Proximity::new(0.01, 0.2).unwrap();
    let mut out = ProximityLinks::default();
    let mut grid = ProximityGrid::new();
    grid.rebuild(&rule, &x, 2, None, &mut out).unwrap();
    assert_eq!(out, proximity_brute_force(&rule, &x, 2, None));
    assert!(out.has_link(400, 402) && out.n_links() > 400);
    let prev = out.clone();
    grid.rebuild(&rule, &x, 2, Some(&prev), &mut out).unwrap();
    assert_eq!(out, proximity_brute_force(&rule, &x, 2, Some(&prev)));
}

#[test]
fn bad_parameters_name_themselves() {
    let e = Proximity::new(0.0, 0.0).unwrap_err().to_string();
    assert_eq!(e, "invalid parameter radius: must be finite and > 0, got 0");
    let e = Proximity::new(1.0, -0.5).unwrap_err().to_string();
    assert!(e.starts_with("invalid parameter hysteresis"), "{e}");
    let rule = Proximity::new(1.0, 0.0).unwrap();
    let mut out = ProximityLinks::default();
    let e = ProximityGrid::new()
        .rebuild(&rule, &[0.0; 8], 4, None, &mut out)
        .unwrap_err();
    assert!(e.to_string().starts_with("invalid parameter dim"), "{e}");
}

/// Rebuilds over `steps` random-walk steps from `x`, the grid with its own previous graph and
/// the definition with its own, asserting that they agree; returns the longest row seen.
fn agree_over_walk(
    rule: &Proximity,
    mut x: Vec<f64>,
    dim: usize,
    steps: usize,
    seed: u64,
) -> usize {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut grid = ProximityGrid::new();
    let (mut fast, mut slow): (Option<ProximityLinks>, Option<ProximityLinks>) = (None, None);
    let mut longest = 0;
    for step in 0..steps {
        let mut out = ProximityLinks::default();
        grid.rebuild(rule, &x, dim, fast.as_ref(), &mut out)
            .unwrap();
        let want = proximity_brute_force(rule, &x, dim, slow.as_ref());
        assert_eq!(out, want, "step {step}, dim {dim}");
        assert!(symmetric(&out));
        longest = (0..out.n_nodes())
            .map(|i| out.neighbors(i).len())
            .fold(longest, usize::max);
        fast = Some(out);
        slow = Some(want);
        let jump = rule.outer_radius();
        for v in x.iter_mut() {
            *v += jump * (rng.random::<f64>() - 0.5);
        }
    }
    longest
}

#[test]
fn dense_rows_longer_than_the_lanes_equal_brute_force() {
    // Degrees from about 10 to about 60, with a wide ring: rows that fit the 16 lanes of a
    // batch, and rows sorted apart, with and without the previous graph.
    for (n, r, seed) in [(400, 0.1, 21), (400, 0.2, 22), (300, 0.3, 23)] {
        let rule = Proximity::new(r, 0.5).unwrap();
        let longest = agree_over_walk(&rule, random_positions(n, 2, 1.0, seed), 2, 6, seed);
        assert!(longest > 16, "longest row {longest}");
    }
}

#[test]
fn duplicate_positions_link_each_other() {
    // 40 agents on one point and 30 on another within `r`: every pair linked, rows of 69.
    let mut x = vec![0.5; 2 * 40];
    x.extend(std::iter::repeat_n(0.55, 2 * 30));
    x.extend(random_positions(50, 2, 1.0, 31));
    let rule = Proximity::new(0.1, 0.2).unwrap();
    let longest = agree_over_walk(&rule, x.clone(), 2, 1, 32);
    assert!(longest >= 69);
    let mut out = ProximityLinks::default();
    ProximityGrid::new()
        .rebuild(&rule, &x, 2, None, &mut out)
        .unwrap();
    assert_eq!(out.neighbors(0).len(), out.neighbors(39).len());
    assert!(out.has_link(0, 39) && out.has_link(0, 40) && !out.has_link(0, 0));
}

#[test]
fn thin_spreads_with_hysteresis_in_one_and_three_dimensions() {
    // Clusters far apart on every axis, and a few agents near ±f64::MAX: larger, clamped
    // cells, whose border cells hold the outliers.
    for dim in [1, 3] {
        let mut rng = ChaCha8Rng::seed_from_u64(40 + dim as u64);
        let mut x = Vec::new();
        for centre in [0.0, 1e5, -3e6] {
            for _ in 0..150 * dim {
                x.push(centre + rng.random::<f64>() * 0.2);
            }
        }
        x.extend(std::iter::repeat_n(f64::MAX, dim));
        x.extend(std::iter::repeat_n(-f64::MAX, dim));
        x.extend(std::iter::repeat_n(f64::MAX, dim));
        let rule = Proximity::new(0.02, 0.3).unwrap();
        agree_over_walk(&rule, x, dim, 4, 50 + dim as u64);
    }
}

#[test]
fn many_agents_over_many_cells_equal_brute_force() {
    // The benchmark's density at a size the definition can check: rows of every length
    // near the mean degree of 10, many batches and cells, 1 to 3 dimensions.
    for dim in 1..=3 {
        let n = 2000;
        let side = match dim {
            1 => n as f64 / 5.0,
            2 => (n as f64 * std::f64::consts::PI / 10.0).sqrt(),
            _ => (n as f64 * 4.0 * std::f64::consts::PI / 30.0).cbrt(),
        };
        let rule = Proximity::new(1.0, 0.1).unwrap();
        agree_over_walk(
            &rule,
            random_positions(n, dim, side, 60 + dim as u64),
            dim,
            3,
            70,
        );
    }
}

#[test]
fn empty_single_and_all_non_finite_graphs_have_no_links() {
    let rule = Proximity::new(1.0, 0.5).unwrap();
    let mut grid = ProximityGrid::new();
    for x in [
        vec![],
        vec![0.3, 0.4],
        vec![f64::NAN, 1.0, f64::INFINITY, 0.0],
    ] {
        let mut out = ProximityLinks::default();
        grid.rebuild(&rule, &x, 2, None, &mut out).unwrap();
        assert_eq!(out, proximity_brute_force(&rule, &x, 2, None));
        assert_eq!((out.n_nodes(), out.n_links()), (x.len() / 2, 0));
        let prev = out.clone();
        grid.rebuild(&rule, &x, 2, Some(&prev), &mut out).unwrap();
        assert_eq!(out, prev);
    }
}
