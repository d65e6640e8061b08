//! Properties of `ProximityGrid::rebuild` against `proximity_brute_force`, the O(N²)
//! definition, over consecutive rebuilds with hysteresis: agents on cell borders and at
//! distances of exactly `r` and `r(1 + h)`, one to three dimensions, every agent in one cell,
//! non-finite positions coming and going, thin spreads that clamp cells, and one grid reused
//! across sizes and dimensions.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sosh_graph::{Proximity, ProximityGrid, ProximityLinks, proximity_brute_force};

/// Rebuilds `steps` times from the positions `states` yields, the grid with its own previous
/// graph and the definition with its own, and asserts that they agree at every step and that
/// the graph is symmetric with ascending rows and no self-links. Returns the links seen.
fn agree_over_steps(
    grid: &mut ProximityGrid,
    rule: &Proximity,
    dim: usize,
    steps: usize,
    mut states: impl FnMut(usize) -> Vec<f64>,
) -> usize {
    let (mut fast, mut slow): (Option<ProximityLinks>, Option<ProximityLinks>) = (None, None);
    let mut seen = 0;
    for step in 0..steps {
        let x = states(step);
        let mut out = ProximityLinks::default();
        grid.rebuild(rule, &x, dim, fast.as_ref(), &mut out)
            .unwrap();
        let want = proximity_brute_force(rule, &x, dim, slow.as_ref());
        assert_eq!(out, want, "step {step}, dim {dim}, rule {rule:?}");
        for i in 0..out.n_nodes() {
            let row = out.neighbors(i);
            assert!(row.windows(2).all(|w| w[0] < w[1]), "row {i} not ascending");
            for &j in row {
                assert!(j as usize != i && out.has_link(j as usize, i));
            }
        }
        seen += out.n_links();
        fast = Some(out);
        slow = Some(want);
    }
    seen
}

#[test]
fn agents_on_cell_borders_and_at_exactly_the_radii() {
    // Binary-exact radii and lattice steps: r = 0.5, r(1 + h) = 0.75, so lattice points sit
    // on cell borders (the cells have side r(1 + h) over a small power of two) and pairs lie
    // at exactly r and r(1 + h), where `<=` links them.
    let rule = Proximity::new(0.5, 0.5).unwrap();
    assert_eq!(rule.outer_radius(), 0.75);
    let mut grid = ProximityGrid::new();
    for dim in 1..=3 {
        let side = [40usize, 8, 4][dim - 1];
        let total = side.pow(dim as u32);
        let lattice = |spacing: f64| -> Vec<f64> {
            let mut x = Vec::with_capacity(total * dim);
            for k in 0..total {
                let mut rest = k;
                for _ in 0..dim {
                    x.push((rest % side) as f64 * spacing);
                    rest /= side;
                }
            }
            x
        };
        // Spacings r, then r(1 + h) (kept by hysteresis), then beyond it, then back to r(1 + h)
        // (not relinked), and a spacing of the cells' own side.
        let spacings = [0.5, 0.75, 0.8125, 0.75, 0.5, 0.375, 0.1875];
        let seen = agree_over_steps(&mut grid, &rule, dim, spacings.len(), |s| {
            lattice(spacings[s])
        });
        assert!(seen > 0);
    }
}

#[test]
fn random_walks_with_hysteresis_in_one_to_three_dimensions() {
    let mut grid = ProximityGrid::new();
    for dim in 1..=3 {
        for (seed, h) in [(1u64, 0.0), (2, 0.3), (3, 2.0)] {
            let n = 250;
            let rule = Proximity::new(0.12, h).unwrap();
            let mut rng = ChaCha8Rng::seed_from_u64(100 * dim as u64 + seed);
            let mut x: Vec<f64> = (0..n * dim).map(|_| rng.random::<f64>()).collect();
            let seen = agree_over_steps(&mut grid, &rule, dim, 12, |_| {
                let now = x.clone();
                for v in x.iter_mut() {
                    *v += 0.05 * (rng.random::<f64>() - 0.5);
                }
                now
            });
            assert!(seen > 0, "dim {dim}, h {h}");
        }
    }
}

#[test]
fn every_agent_in_one_cell() {
    // All agents within a tenth of the radius: one cell, everyone linked to everyone.
    let rule = Proximity::new(1.0, 0.2).unwrap();
    let mut grid = ProximityGrid::new();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for dim in 1..=3 {
        let n = 60;
        let x: Vec<f64> = (0..n * dim)
            .map(|_| 5.0 + 0.1 * rng.random::<f64>())
            .collect();
        let seen = agree_over_steps(&mut grid, &rule, dim, 2, |_| x.clone());
        assert_eq!(seen, 2 * n * (n - 1), "dim {dim}");
    }
}

#[test]
fn non_finite_positions_come_and_go_and_stay_isolated() {
    let rule = Proximity::new(0.1, 0.5).unwrap();
    let mut grid = ProximityGrid::new();
    let bad = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
    for dim in 1..=3 {
        let n = 200;
        let mut rng = ChaCha8Rng::seed_from_u64(20 + dim as u64);
        let base: Vec<f64> = (0..n * dim).map(|_| rng.random::<f64>()).collect();
        agree_over_steps(&mut grid, &rule, dim, 8, |step| {
            let mut x = base.clone();
            // A different tenth of the agents diverges at each step, on one coordinate.
            for i in (step % 10..n).step_by(10) {
                x[i * dim + (i % dim)] = bad[(i + step) % 3];
            }
            x
        });
    }
    // An agent alone next to a NaN one has no neighbours; the NaN one neither.
    let mut out = ProximityLinks::default();
    grid.rebuild(&rule, &[0.0, f64::NAN], 1, None, &mut out)
        .unwrap();
    assert_eq!(out.n_links(), 0);
}

#[test]
fn thin_spreads_clamp_cells_and_stay_exact() {
    // Clusters far apart and outliers at the ends of f64, moving: the grid falls back to
    // larger cells over the central agents and clamps the rest into its border cells.
    let rule = Proximity::new(0.01, 0.5).unwrap();
    let mut grid = ProximityGrid::new();
    for dim in 1..=3 {
        let mut rng = ChaCha8Rng::seed_from_u64(30 + dim as u64);
        let mut x = Vec::new();
        for centre in [-1e6, 0.0, 3e5, 1e9] {
            for _ in 0..60 {
                for _ in 0..dim {
                    x.push(centre + 0.05 * rng.random::<f64>());
                }
            }
        }
        for far in [f64::MAX, -f64::MAX, f64::MAX, 1e300, -1e300] {
            for a in 0..dim {
                x.push(if a == 0 { far } else { 0.0 });
            }
        }
        let seen = agree_over_steps(&mut grid, &rule, dim, 6, |_| {
            let now = x.clone();
            for v in x.iter_mut().filter(|v| v.abs() < 1e10) {
                *v += 0.004 * (rng.random::<f64>() - 0.5);
            }
            now
        });
        assert!(seen > 0);
    }
}

#[test]
fn hysteresis_follows_any_previous_graph() {
    // The previous graph need not be this grid's last output: here it is the disk graph of a
    // larger radius, so every pair within r(1 + h) that it holds stays linked.
    let rule = Proximity::new(0.05, 1.0).unwrap();
    let wide = Proximity::new(0.09, 0.0).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(40);
    for dim in 1..=3 {
        let x: Vec<f64> = (0..300 * dim).map(|_| rng.random::<f64>()).collect();
        let before = proximity_brute_force(&wide, &x, dim, None);
        let mut out = ProximityLinks::default();
        ProximityGrid::new()
            .rebuild(&rule, &x, dim, Some(&before), &mut out)
            .unwrap();
        assert_eq!(out, proximity_brute_force(&rule, &x, dim, Some(&before)));
        // Linked beyond r: the ring between r and r(1 + h) kept what the wide graph had.
        let plain = proximity_brute_force(&rule, &x, dim, None);
        assert!(out.n_links() > plain.n_links(), "dim {dim}");
        assert_eq!(
            out, before,
            "dim {dim}: r(1 + h) = 0.1 covers the wide graph's 0.09"
        );
    }
}

#[test]
fn one_grid_serves_changing_sizes_and_dimensions() {
    // Stale buffers of a larger or differently shaped graph never leak into the next one.
    let rule = Proximity::new(0.2, 0.1).unwrap();
    let mut grid = ProximityGrid::new();
    let mut rng = ChaCha8Rng::seed_from_u64(50);
    for (n, dim) in [
        (400, 2),
        (3, 3),
        (0, 1),
        (1, 2),
        (250, 1),
        (120, 3),
        (50, 2),
    ] {
        let x: Vec<f64> = (0..n * dim).map(|_| 2.0 * rng.random::<f64>()).collect();
        let mut out = ProximityLinks::default();
        grid.rebuild(&rule, &x, dim, None, &mut out).unwrap();
        assert_eq!(out, proximity_brute_force(&rule, &x, dim, None), "n {n}");
        assert_eq!(out.n_nodes(), n);
    }
}
