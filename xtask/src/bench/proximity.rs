//! The proximity table: graphs of 10⁵ moving agents per step, rebuilt from scratch and
//! followed by sosh-graph's tracker, against the floor of 10⁷ agent-steps per second.

use rand::SeedableRng;
use rand::distr::{Distribution, Uniform};
use rand_chacha::ChaCha8Rng;
use sosh_graph::{Proximity, ProximityGrid, ProximityLinks, ProximityTracker};

use super::*;

/// Agent-steps per second per core that a proximity network at 10⁵ agents should reach.
const FLOOR: f64 = 1e7;

/// 10⁵ agents uniform on a square sized for a mean degree of 10 at `r = 1` (`h = 0.1`, 2-D),
/// then `steps` positions of a walk moving every coordinate by a uniform `±delta` a step.
fn swarm_walk(n: usize, steps: usize, delta: f64) -> Vec<Vec<f64>> {
    let side = (n as f64 * std::f64::consts::PI / 10.0).sqrt();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let place = Uniform::new(0.0, side).expect("a side > 0");
    let mut x: Vec<f64> = place.sample_iter(&mut rng).take(2 * n).collect();
    let moves = Uniform::new_inclusive(-delta, delta).expect("delta >= 0");
    let mut walk = Vec::with_capacity(steps);
    for _ in 0..steps {
        walk.push(x.clone());
        for (v, m) in x.iter_mut().zip(moves.sample_iter(&mut rng)) {
            *v += m;
        }
    }
    walk
}

/// Proximity graphs at 10⁵ agents: a rebuild every step (from the previous graph) and the
/// tracker over slow and fast walks, each the median of `reps` runs of the whole walk from
/// a fresh start.
pub(super) fn proximity_rows(quick: bool) -> Result<()> {
    // 100 steps: a list at δ = 0.01 r lasts about 25, so a run holds several and its rate
    // is near that of a long trial rather than of where one list's expiry falls.
    let (n, steps, reps) = (
        100_000,
        if quick { 25 } else { 100 },
        if quick { 1 } else { 3 },
    );
    header(&format!(
        "Proximity graphs: {n} agents, 2-D, mean degree 10, r = 1, h = 0.1, {steps} steps of a walk, 1 thread (floor {FLOOR:.0e} agent-steps/s)"
    ));
    sosh_cli::say!(
        "| graph per step | ms per step (median of {reps}) | agent-steps/s | of the floor | candidate lists | plain rebuilds |\n|---|---|---|---|---|---|"
    );
    let rule = Proximity::new(1.0, 0.1)?;
    let print = |what: &str, secs: f64, lists: String, plain: String| {
        let rate = (n * steps) as f64 / secs;
        sosh_cli::say!(
            "| {what} | {:.2} | {rate:.3e} | {:.2} | {lists} | {plain} |",
            1e3 * secs / steps as f64,
            rate / FLOOR
        );
    };
    let walk = swarm_walk(n, steps, 0.01);
    let mut grid = ProximityGrid::new();
    let (mut out, mut last) = (ProximityLinks::default(), ProximityLinks::default());
    let secs = median_time(reps, || {
        for (k, x) in walk.iter().enumerate() {
            let previous = (k > 0).then_some(&last);
            grid.rebuild(&rule, x, 2, previous, &mut out)
                .expect("2-D positions");
            std::mem::swap(&mut out, &mut last);
        }
    });
    print("full rebuild", secs, "—".into(), "—".into());
    for (name, delta) in [("tracked, δ = 0.01 r", 0.01), ("tracked, δ = 0.05 r", 0.05)] {
        let walk = if delta == 0.01 {
            walk.clone()
        } else {
            swarm_walk(n, steps, delta)
        };
        let mut tracker = ProximityTracker::new(rule, 2)?;
        let (mut lists, mut plain) = (0, 0);
        let secs = median_time(reps, || {
            tracker.reset();
            let (l0, p0) = (tracker.rebuilds(), tracker.plain_steps());
            for x in &walk {
                tracker.step(x, &mut out).expect("2-D positions");
            }
            (lists, plain) = (tracker.rebuilds() - l0, tracker.plain_steps() - p0);
        });
        print(name, secs, lists.to_string(), plain.to_string());
    }
    Ok(())
}
