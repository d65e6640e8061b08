//! [`HuberKernel`]: Huber weights `min(1, c/‖e‖)` on every link error.

use super::select::sel;
use super::traits::{KernelScratch, LocalKernel, Received, ReceivedLanes};

/// Huber weights `w = min(1, c/‖e‖)`, as [`crate::Huber`].
#[derive(Debug, Clone, Copy)]
pub struct HuberKernel {
    /// Threshold `c > 0`.
    pub c: f64,
}

impl LocalKernel for HuberKernel {
    #[inline]
    fn control<const D: usize, R: Received<D>>(
        &self,
        z: &[f64; D],
        _p: &[f64; D],
        received: &R,
        _scratch: &mut KernelScratch,
    ) -> [f64; D] {
        let mut u = [0.0; D];
        for s in 0..received.degree() {
            let y = received.get(s);
            let mut e = [0.0; D];
            let mut sq = 0.0;
            for c in 0..D {
                e[c] = z[c] - y[c];
                sq += e[c] * e[c];
            }
            // Inside the threshold the weight is 1 and no square root is needed.
            let w = if sq > self.c * self.c {
                self.c / sq.sqrt()
            } else {
                1.0
            };
            for c in 0..D {
                u[c] += w * e[c];
            }
        }
        u
    }

    fn has_lanes(&self) -> bool {
        true
    }

    fn reads_positions(&self) -> bool {
        false
    }

    #[inline(always)]
    fn control_lanes<const D: usize, const L: usize, R: ReceivedLanes<D, L>>(
        &self,
        z: &[[f64; D]; L],
        _p: &[[f64; D]; L],
        received: &R,
    ) -> [[f64; D]; L] {
        let deg = received.degrees();
        let c2 = self.c * self.c;
        let mut u = [[0.0; D]; L];
        for s in 0..received.slots() {
            let y = received.get(s);
            let mut e = [[0.0; D]; L];
            let mut sq = [0.0; L];
            for l in 0..L {
                // Padding: a zero link error, weight 1, adds `+0.0`.
                let ok = !R::PADDED || s < deg[l];
                for c in 0..D {
                    e[l][c] = sel(ok, z[l][c] - y[l][c], 0.0);
                    sq[l] += e[l][c] * e[l][c];
                }
            }
            // `w · e` with `w = 1` is `e`, so the weights are computed only when a lane is
            // beyond the threshold (rare once the formation has settled).
            let far = sq.map(|q| q > c2);
            let w = if far.iter().any(|&f| f) {
                std::array::from_fn(|l| sel(far[l], self.c / sq[l].sqrt(), 1.0))
            } else {
                [1.0; L]
            };
            for l in 0..L {
                for c in 0..D {
                    u[l][c] += w[l] * e[l][c];
                }
            }
        }
        u
    }
}
