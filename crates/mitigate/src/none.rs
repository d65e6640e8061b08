//! No mitigation: every broadcast is used as received.

use crate::kernel::Kernel;
use crate::method::Mitigation;
use crate::rule::{AgentContext, AgentRule, LocalRule};
use crate::view::AgentView;

/// Accepts every broadcast: `u_i = Σ_j (x_i − y_j − d_ij)`.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoMitigation;

impl LocalRule for NoMitigation {
    fn control(&mut self, view: &AgentView<'_>, u: &mut [f64]) {
        let d = view.dim();
        for s in (0..view.degree()).filter(|&s| view.in_use(s)) {
            let y = &view.received[s * d..(s + 1) * d];
            let dij = &view.desired[s * d..(s + 1) * d];
            for c in 0..d {
                u[c] += view.own[c] - y[c] - dij[c];
            }
        }
    }
}

impl Mitigation for NoMitigation {
    fn name(&self) -> String {
        "none".into()
    }
    fn is_oracle(&self) -> bool {
        false
    }
    fn agent_rule(&self, _ctx: &AgentContext<'_>) -> AgentRule {
        AgentRule::Local(Box::new(NoMitigation))
    }
    fn kernel(&self) -> Option<Kernel> {
        Some(Kernel::None)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sums_link_errors() {
        let view = AgentView {
            agent: 0,
            k: 0,
            own: &[1.0, 2.0],
            neighbors: &[1, 2],
            received: &[0.0, 0.0, 4.0, 1.0],
            desired: &[1.0, 0.0, 0.0, 1.0],
            arrivals: &[],
        };
        let mut u = [0.0; 2];
        NoMitigation.control(&view, &mut u);
        // (1−0−1, 2−0−0) + (1−4−0, 2−1−1) = (0, 2) + (−3, 0)
        assert_eq!(u, [-3.0, 2.0]);
    }
}
