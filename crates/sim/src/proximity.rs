//! `[network.proximity]`: links that exist only while two agents are within a radius of each
//! other, from their true positions at every step (sosh-graph's tracker, candidate lists over
//! its cell grid), as `Absent` marks over the experiment's graph, which holds every pair that
//! may ever be linked.

use sosh_graph::{Formation, Proximity, ProximityGrid, ProximityLinks, ProximityTracker};
use sosh_mitigate::Arrival;

/// The warning when the desired formation itself is not connected at the radius: agents
/// in formation could not all hear each other.
pub(crate) fn formation_warning(rule: &Proximity, formation: &Formation) -> Option<String> {
    let (n, dim) = (formation.n_agents(), formation.dim());
    let positions = formation.positions();
    let mut links = ProximityLinks::default();
    ProximityGrid::new()
        .rebuild(rule, positions, dim, None, &mut links)
        .ok()?;
    let mut seen = vec![false; n];
    let mut stack = vec![0];
    seen[0] = n > 0;
    while let Some(i) = stack.pop() {
        for &j in links.neighbors(i) {
            if !std::mem::replace(&mut seen[j as usize], true) {
                stack.push(j as usize);
            }
        }
    }
    let apart = seen.iter().filter(|s| !**s).count();
    (apart > 0).then(|| {
        format!(
            "network.proximity.radius: at r = {} the desired formation is not connected ({apart} of {n} agents cannot reach agent 0), so the agents cannot hold it",
            rule.radius()
        )
    })
}

/// One trial's proximity graph, followed step after step (the graphs of a rebuild every
/// step, from the previous step's graph).
#[derive(Debug)]
pub(crate) struct ProximityTopology {
    tracker: ProximityTracker,
    now: ProximityLinks,
}

impl ProximityTopology {
    /// # Panics
    /// If `dim` is outside `1..=3` (`ProximitySpec::check` rules it out).
    pub(crate) fn new(rule: Proximity, dim: usize) -> Self {
        Self {
            tracker: ProximityTracker::new(rule, dim).expect("a checked dimension"),
            now: ProximityLinks::default(),
        }
    }

    /// The graph of the true `positions` of this step (from the previous step's, for
    /// hysteresis); marks `Absent` every link of the CSR (`offsets`, `targets`) that is not
    /// in it.
    pub(crate) fn apply(
        &mut self,
        positions: &[f64],
        offsets: &[usize],
        targets: &[usize],
        arrivals: &mut [Arrival],
    ) {
        self.tracker
            .step(positions, &mut self.now)
            .expect("positions of the checked dimension");
        for i in 0..offsets.len() - 1 {
            // Both lists ascending: one merge pass.
            let near = self.now.neighbors(i);
            let mut at = 0;
            for l in offsets[i]..offsets[i + 1] {
                let j = targets[l] as u32;
                while at < near.len() && near[at] < j {
                    at += 1;
                }
                if at == near.len() || near[at] != j {
                    arrivals[l] = Arrival::Absent;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sosh_graph::Graph;

    #[test]
    fn marks_exactly_the_pairs_beyond_the_radius() {
        // Four agents on a line at 0, 1, 2.5, 10 on K4 with r = 1.5: links 0–1 and 1–2.
        let g = Graph::complete(4).unwrap();
        let (offsets, targets) = g.csr();
        let mut arrivals = vec![Arrival::Fresh; targets.len()];
        let mut top = ProximityTopology::new(Proximity::new(1.5, 0.0).unwrap(), 1);
        top.apply(&[0.0, 1.0, 2.5, 10.0], offsets, targets, &mut arrivals);
        for i in 0..4 {
            for l in offsets[i]..offsets[i + 1] {
                let j = targets[l];
                let near = i.abs_diff(j) == 1 && i.max(j) <= 2;
                assert_eq!(arrivals[l] != Arrival::Absent, near, "{i} {j}");
            }
        }
    }

    #[test]
    fn a_formation_too_wide_for_the_radius_warns() {
        let f = Formation::from_positions(vec![vec![0.0, 0.0], vec![1.0, 0.0], vec![5.0, 0.0]])
            .unwrap();
        let near = formation_warning(&Proximity::new(4.5, 0.0).unwrap(), &f);
        assert_eq!(near, None);
        let far = formation_warning(&Proximity::new(1.5, 0.0).unwrap(), &f).unwrap();
        assert!(
            far.contains("(1 of 3 agents cannot reach agent 0)"),
            "{far}"
        );
    }
}
