//! Huber-weighted consensus: residuals longer than `c` count with length `c`.

use crate::error::MitigationError;
use crate::kernel::Kernel;
use crate::method::Mitigation;
use crate::norm::norm;
use crate::rule::{AgentContext, AgentRule, LocalRule};
use crate::view::AgentView;

/// Huber weights `w_ij = min(1, c/‖e_ij‖)` on every link error `e_ij = x_i − y_j − d_ij`.
///
/// An outlier's pull is bounded by `c` but never removed, which is why the paper's Huber row
/// settles at a non-zero error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Huber {
    c: f64,
}

impl Huber {
    /// Huber consensus with threshold `c > 0`.
    pub fn new(c: f64) -> Result<Self, MitigationError> {
        if !(c.is_finite() && c > 0.0) {
            return Err(MitigationError::out_of_range("c", "finite and > 0", c));
        }
        Ok(Self { c })
    }

    /// The threshold `c`.
    pub fn c(&self) -> f64 {
        self.c
    }

    /// Weight for a residual of length `norm`.
    pub fn weight(&self, norm: f64) -> f64 {
        if norm > self.c { self.c / norm } else { 1.0 }
    }
}

impl LocalRule for Huber {
    fn control(&mut self, view: &AgentView<'_>, u: &mut [f64]) {
        let d = view.dim();
        let mut e = [0.0f64; 8];
        let mut heap;
        let e: &mut [f64] = if d <= e.len() {
            &mut e[..d]
        } else {
            heap = vec![0.0; d];
            &mut heap
        };
        for s in (0..view.degree()).filter(|&s| view.in_use(s)) {
            view.link_error_into(s, e);
            let w = self.weight(norm(e));
            for c in 0..d {
                u[c] += w * e[c];
            }
        }
    }
}

impl Mitigation for Huber {
    fn name(&self) -> String {
        "huber".into()
    }
    fn is_oracle(&self) -> bool {
        false
    }
    fn agent_rule(&self, _ctx: &AgentContext<'_>) -> AgentRule {
        AgentRule::Local(Box::new(*self))
    }
    fn kernel(&self) -> Option<Kernel> {
        Some(Kernel::Huber { c: self.c })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_are_one_inside_and_c_over_norm_outside() {
        let h = Huber::new(1.0).unwrap();
        assert_eq!(h.weight(0.0), 1.0);
        assert_eq!(h.weight(1.0), 1.0);
        assert_eq!(h.weight(4.0), 0.25);
    }

    #[test]
    fn small_residuals_pass_large_ones_are_clipped_to_length_c() {
        let view = AgentView {
            agent: 0,
            k: 0,
            own: &[0.0, 0.0],
            neighbors: &[1, 2],
            received: &[0.5, 0.0, -6.0, -8.0],
            desired: &[0.0, 0.0, 0.0, 0.0],
            arrivals: &[],
        };
        let mut u = [0.0; 2];
        Huber::new(2.0).unwrap().control(&view, &mut u);
        // (−0.5, 0) unclipped + (6, 8)·2/10
        assert!((u[0] - (-0.5 + 1.2)).abs() < 1e-15);
        assert!((u[1] - 1.6).abs() < 1e-15);
    }

    #[test]
    fn rejects_non_positive_threshold() {
        assert!(Huber::new(0.0).is_err());
        assert!(Huber::new(f64::NAN).is_err());
    }
}
