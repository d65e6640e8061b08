//! W-MSR (weighted mean-subsequence-reduced) consensus with `F` trimmed values per side.

use crate::error::MitigationError;
use crate::kernel::Kernel;
use crate::method::Mitigation;
use crate::norm::norm;
use crate::rule::{AgentContext, AgentRule, LocalRule};
use crate::trimming::WmsrVariant;
use crate::view::AgentView;

/// W-MSR with parameter `F` (the number of malicious neighbours tolerated).
#[derive(Debug, Clone)]
pub struct Wmsr {
    f: usize,
    variant: WmsrVariant,
    // Scratch reused across steps so the hot loop does not allocate.
    ranked: Vec<(f64, usize)>,
    keep: Vec<bool>,
    e: Vec<f64>,
}

impl Wmsr {
    /// W-MSR dropping up to `f ≥ 1` values per side.
    pub fn new(f: usize, variant: WmsrVariant) -> Result<Self, MitigationError> {
        if f == 0 {
            return Err(MitigationError::out_of_range("f", ">= 1", 0.0));
        }
        Ok(Self {
            f,
            variant,
            ranked: Vec::new(),
            keep: Vec::new(),
            e: Vec::new(),
        })
    }

    /// The trimming parameter `F`.
    pub fn f(&self) -> usize {
        self.f
    }

    /// The variant.
    pub fn variant(&self) -> WmsrVariant {
        self.variant
    }

    /// Marks in `self.keep` the neighbour slots kept in coordinate `c`.
    fn keep_coordinate(&mut self, view: &AgentView<'_>, c: usize) {
        let deg = view.degree();
        let own = view.own[c];
        self.ranked.clear();
        // Links left out this step (nothing arrived, `absent` rule) are neither ranked nor kept.
        for s in (0..deg).filter(|&s| view.in_use(s)) {
            let v = view.received_from(s)[c] + view.desired_to(s)[c];
            self.ranked.push((v, s));
        }
        // Ties broken by slot so the result never depends on sort internals.
        self.ranked
            .sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        self.keep.clear();
        self.keep.extend((0..deg).map(|s| view.in_use(s)));
        let ranked = self.ranked.len();
        match self.variant {
            WmsrVariant::Standard => {
                let below = self.ranked.iter().take_while(|(v, _)| *v < own).count();
                let above = self
                    .ranked
                    .iter()
                    .rev()
                    .take_while(|(v, _)| *v > own)
                    .count();
                for &(_, s) in &self.ranked[..below.min(self.f)] {
                    self.keep[s] = false;
                }
                for &(_, s) in &self.ranked[ranked - above.min(self.f)..] {
                    self.keep[s] = false;
                }
            }
            WmsrVariant::Trimmed => self.drop_extremes(),
            WmsrVariant::Distance | WmsrVariant::Residual => {
                unreachable!("distance and residual trimming are per neighbour")
            }
        }
    }

    /// Drops the first and last `F` entries of `self.ranked` (all when `deg ≤ 2F`).
    fn drop_extremes(&mut self) {
        let deg = self.ranked.len();
        if deg <= 2 * self.f {
            self.keep.iter_mut().for_each(|k| *k = false);
            return;
        }
        for &(_, s) in self.ranked[..self.f]
            .iter()
            .chain(&self.ranked[deg - self.f..])
        {
            self.keep[s] = false;
        }
    }
}

impl LocalRule for Wmsr {
    fn control(&mut self, view: &AgentView<'_>, u: &mut [f64]) {
        let d = view.dim();
        if matches!(self.variant, WmsrVariant::Distance | WmsrVariant::Residual) {
            let mut e = std::mem::take(&mut self.e);
            e.resize(d, 0.0);
            self.ranked.clear();
            for s in (0..view.degree()).filter(|&s| view.in_use(s)) {
                let rank = if self.variant == WmsrVariant::Distance {
                    let y = view.received_from(s);
                    view.own
                        .iter()
                        .zip(y)
                        .map(|(a, b)| (a - b) * (a - b))
                        .sum::<f64>()
                        .sqrt()
                } else {
                    view.link_error_into(s, &mut e);
                    norm(&e)
                };
                self.ranked.push((rank, s));
            }
            self.ranked
                .sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            self.keep.clear();
            self.keep.extend((0..view.degree()).map(|s| view.in_use(s)));
            self.drop_extremes();
            for s in 0..view.degree() {
                if self.keep[s] {
                    view.link_error_into(s, &mut e);
                    for c in 0..d {
                        u[c] += e[c];
                    }
                }
            }
            self.e = e;
            return;
        }
        for c in 0..d {
            self.keep_coordinate(view, c);
            for s in 0..view.degree() {
                if self.keep[s] {
                    u[c] += view.own[c] - view.received_from(s)[c] - view.desired_to(s)[c];
                }
            }
        }
    }
}

impl Mitigation for Wmsr {
    fn name(&self) -> String {
        format!("wmsr_{}", self.variant.as_str())
    }
    fn is_oracle(&self) -> bool {
        false
    }
    fn agent_rule(&self, _ctx: &AgentContext<'_>) -> AgentRule {
        AgentRule::Local(Box::new(self.clone()))
    }
    fn kernel(&self) -> Option<Kernel> {
        Some(Kernel::Wmsr {
            f: self.f,
            variant: self.variant,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 1-D view with zero desired displacements, so neighbour values are the broadcasts.
    fn control_1d(variant: WmsrVariant, f: usize, own: f64, values: &[f64]) -> f64 {
        let neighbors: Vec<usize> = (1..=values.len()).collect();
        let desired = vec![0.0; values.len()];
        let view = AgentView {
            agent: 0,
            k: 0,
            own: &[own],
            neighbors: &neighbors,
            received: values,
            desired: &desired,
            arrivals: &[],
        };
        let mut u = [0.0];
        Wmsr::new(f, variant).unwrap().control(&view, &mut u);
        u[0]
    }

    #[test]
    fn standard_drops_largest_above_and_smallest_below() {
        // own 0; values 5, 1, −1, −7: drop 5 and −7, keep 1 and −1 → u = (0−1)+(0+1) = 0
        assert_eq!(
            control_1d(WmsrVariant::Standard, 1, 0.0, &[5.0, 1.0, -1.0, -7.0]),
            0.0
        );
        // own 0; values 2, 3, −1: drop 3 and −1, keep 2 → u = −2
        assert_eq!(
            control_1d(WmsrVariant::Standard, 1, 0.0, &[2.0, 3.0, -1.0]),
            -2.0
        );
    }

    #[test]
    fn standard_keeps_ties_with_own_value() {
        // own 1; values 1, 1, 4: nothing below, drop 4, keep both ties → u = 0
        assert_eq!(
            control_1d(WmsrVariant::Standard, 1, 1.0, &[1.0, 1.0, 4.0]),
            0.0
        );
        // F = 2: ties are never among the dropped even when fewer than F lie above
        assert_eq!(
            control_1d(WmsrVariant::Standard, 2, 1.0, &[1.0, 4.0, 0.0]),
            0.0
        );
    }

    #[test]
    fn standard_drops_all_when_fewer_than_f_on_a_side() {
        // F = 2, own 0; above: 1 (only one → dropped), below: −1, −2, −3 → drop −3, −2, keep −1
        assert_eq!(
            control_1d(WmsrVariant::Standard, 2, 0.0, &[1.0, -1.0, -2.0, -3.0]),
            1.0
        );
    }

    #[test]
    fn trimmed_drops_extremes_regardless_of_own_value() {
        // own 10 (above all); values 1, 2, 3, 4 → keep 2, 3 → u = 8 + 7
        assert_eq!(
            control_1d(WmsrVariant::Trimmed, 1, 10.0, &[1.0, 2.0, 3.0, 4.0]),
            15.0
        );
        // the standard variant would drop only below-side 1 → keep 2, 3, 4
        assert_eq!(
            control_1d(WmsrVariant::Standard, 1, 10.0, &[1.0, 2.0, 3.0, 4.0]),
            21.0
        );
        // two neighbours with F = 1: nothing survives
        assert_eq!(control_1d(WmsrVariant::Trimmed, 1, 0.0, &[1.0, 2.0]), 0.0);
    }

    #[test]
    fn distance_drops_nearest_and_farthest_neighbour() {
        let view = AgentView {
            agent: 0,
            k: 0,
            own: &[0.0, 0.0],
            neighbors: &[1, 2, 3, 4],
            received: &[0.1, 0.0, 1.0, 0.0, 0.0, -2.0, 9.0, 9.0],
            desired: &[0.0; 8],
            arrivals: &[],
        };
        let mut u = [0.0; 2];
        Wmsr::new(1, WmsrVariant::Distance)
            .unwrap()
            .control(&view, &mut u);
        // keep (1, 0) and (0, −2): u = (−1, 0) + (0, 2)
        assert_eq!(u, [-1.0, 2.0]);
    }

    #[test]
    fn distance_ranks_raw_positions_residual_ranks_link_errors() {
        // Received on a line at 1, 2, 3, 4; desired displacements make the link errors
        // e = −y − d = 0, −2, −3, −0.5.
        let view = AgentView {
            agent: 0,
            k: 0,
            own: &[0.0],
            neighbors: &[1, 2, 3, 4],
            received: &[1.0, 2.0, 3.0, 4.0],
            desired: &[-1.0, 0.0, 0.0, -3.5],
            arrivals: &[],
        };
        let run = |variant| {
            let mut u = [0.0];
            Wmsr::new(1, variant).unwrap().control(&view, &mut u);
            u[0]
        };
        // distance: drop 1 (nearest) and 4 (farthest), keep e = −2, −3
        assert_eq!(run(WmsrVariant::Distance), -5.0);
        // residual: drop ‖e‖ = 0 and 3, keep e = −2, −0.5
        assert_eq!(run(WmsrVariant::Residual), -2.5);
    }

    #[test]
    fn coordinates_are_trimmed_independently() {
        let view = AgentView {
            agent: 0,
            k: 0,
            own: &[0.0, 0.0],
            neighbors: &[1, 2, 3],
            received: &[5.0, -1.0, 1.0, 5.0, -1.0, 1.0],
            desired: &[0.0; 6],
            arrivals: &[],
        };
        let mut u = [0.0; 2];
        Wmsr::new(1, WmsrVariant::Standard)
            .unwrap()
            .control(&view, &mut u);
        // x: drop 5 and −1, keep 1 → −1; y: drop 5 and −1, keep 1 → −1
        assert_eq!(u, [-1.0, -1.0]);
    }

    #[test]
    fn rejects_f_zero() {
        assert!(Wmsr::new(0, WmsrVariant::Standard).is_err());
    }
}
