//! The paper's experimental SOSH: the attacked agent's broadcast replaced by `f(x_j)`.

use crate::error::MitigationError;
use crate::hallucinate::hallucinate_oracle;
use crate::kernel::Kernel;
use crate::method::Mitigation;
use crate::rule::{AgentContext, AgentRule, OracleRule};
use crate::view::{AgentView, Truth};

/// SOSH as run in the paper's experiment (Simulation Setup, Mitigations 2): every
/// neighbour of an attacked agent `j` (attacked or not) uses `ỹ_j = γ x_j + Δ(x_j)`
/// computed from `j`'s *true* state, at every step while `j`'s attack is active (from the
/// first step in the paper's setup). It reads the ground truth (who is attacked and
/// where they really are), so it is an [`OracleRule`].
///
/// It is not translation-equivariant: `f` pulls the attacked agent towards the origin, so
/// the formation settles with that agent at `0` rather than wherever it started.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoshOracle {
    gamma: f64,
    m: f64,
}

impl SoshOracle {
    /// SOSH oracle with gain `γ > 0` and curvature bound `M ≥ 0`.
    pub fn new(gamma: f64, m: f64) -> Result<Self, MitigationError> {
        if !(gamma.is_finite() && gamma > 0.0) {
            return Err(MitigationError::out_of_range(
                "gamma",
                "finite and > 0",
                gamma,
            ));
        }
        if !(m.is_finite() && m >= 0.0) {
            return Err(MitigationError::out_of_range("m", "finite and >= 0", m));
        }
        Ok(Self { gamma, m })
    }

    /// The gain γ.
    pub fn gamma(&self) -> f64 {
        self.gamma
    }

    /// The bound M.
    pub fn m(&self) -> f64 {
        self.m
    }
}

/// One agent's SOSH-oracle rule, with scratch reused across steps.
#[derive(Debug, Clone)]
struct SoshOracleRule {
    method: SoshOracle,
    /// On a directed network, per neighbour slot whether the agent receives from it at all
    /// (empty: every slot does); a slot without its arc is never replaced.
    hears: Vec<bool>,
    y: Vec<f64>,
    e: Vec<f64>,
    used: Vec<f64>,
}

impl OracleRule for SoshOracleRule {
    fn used(&self) -> &[f64] {
        &self.used
    }

    fn control(&mut self, view: &AgentView<'_>, truth: &Truth<'_>, u: &mut [f64]) {
        let d = view.dim();
        self.y.resize(d, 0.0);
        self.e.resize(d, 0.0);
        self.used.clear();
        for (s, &j) in view.neighbors.iter().enumerate() {
            if truth.attacked[j] && self.hears.get(s).is_none_or(|&h| h) {
                let SoshOracle { gamma, m } = self.method;
                hallucinate_oracle(gamma, m, truth.state(j, d), &mut self.y);
                view.link_error_with(s, &self.y, &mut self.e);
                self.used.extend_from_slice(&self.y);
            } else if view.in_use(s) {
                view.link_error_into(s, &mut self.e);
                self.used.extend_from_slice(view.received_from(s));
            } else {
                // An absent link adds nothing; `used` keeps what arrived last.
                self.used.extend_from_slice(view.received_from(s));
                continue;
            }
            for c in 0..d {
                u[c] += self.e[c];
            }
        }
    }
}

impl Mitigation for SoshOracle {
    fn name(&self) -> String {
        "sosh_oracle".into()
    }
    fn is_oracle(&self) -> bool {
        true
    }
    fn agent_rule(&self, ctx: &AgentContext<'_>) -> AgentRule {
        let i = ctx.agent;
        let hears = match ctx.digraph {
            None => Vec::new(),
            Some(d) => ctx
                .graph
                .neighbors(i)
                .iter()
                .map(|&j| d.has_arc(j, i))
                .collect(),
        };
        AgentRule::Oracle(Box::new(SoshOracleRule {
            method: *self,
            hears,
            y: Vec::new(),
            e: Vec::new(),
            used: Vec::new(),
        }))
    }
    fn kernel(&self) -> Option<Kernel> {
        Some(Kernel::SoshOracle {
            gamma: self.gamma,
            m: self.m,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ctx() -> AgentContext<'static> {
        use std::sync::OnceLock;
        static G: OnceLock<(sosh_graph::Graph, sosh_graph::Formation)> = OnceLock::new();
        let (g, f) = G.get_or_init(|| {
            (
                sosh_graph::Graph::complete(3).unwrap(),
                sosh_graph::Formation::regular_polygon(3, 1.0).unwrap(),
            )
        });
        AgentContext {
            agent: 0,
            graph: g,
            digraph: None,
            formation: f,
            dt: 0.05,
        }
    }

    #[test]
    fn only_attacked_neighbours_are_replaced() {
        let view = AgentView {
            agent: 0,
            k: 0,
            own: &[0.0, 0.0],
            neighbors: &[1, 2],
            received: &[1.0, 1.0, 100.0, 100.0],
            desired: &[0.0; 4],
            arrivals: &[],
        };
        let states = [0.0, 0.0, 1.0, 1.0, 2.0, 0.0];
        let truth = Truth {
            states: &states,
            attacked: &[false, false, true],
        };
        let mut u = [0.0; 2];
        let AgentRule::Oracle(mut rule) = SoshOracle::new(0.5, 0.0).unwrap().agent_rule(&ctx())
        else {
            panic!("the SOSH oracle must be an oracle rule")
        };
        rule.control(&view, &truth, &mut u);
        // neighbour 1 as received: −(1, 1); neighbour 2 hallucinated 0.5·(2, 0): −(1, 0)
        assert_eq!(u, [-2.0, -1.0]);
    }
}
