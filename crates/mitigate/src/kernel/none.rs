//! [`NoneKernel`]: no mitigation, `u_i = Σ_j (z_i − ζ_j)`.

use super::select::sel;
use super::traits::{KernelScratch, LocalKernel, Received, ReceivedLanes};

/// `u_i = Σ_j (z_i − ζ_j)`.
#[derive(Debug, Clone, Copy)]
pub struct NoneKernel;

impl LocalKernel for NoneKernel {
    #[inline]
    fn control<const D: usize, R: Received<D>>(
        &self,
        z: &[f64; D],
        _p: &[f64; D],
        received: &R,
        _scratch: &mut KernelScratch,
    ) -> [f64; D] {
        // deg·z_i − Σ_j ζ_j: one add per coordinate and link.
        let deg = received.degree();
        let mut sum = [0.0; D];
        for s in 0..deg {
            let y = received.get(s);
            for c in 0..D {
                sum[c] += y[c];
            }
        }
        std::array::from_fn(|c| deg as f64 * z[c] - sum[c])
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
        // One running sum per lane: `L` independent chains of additions instead of one.
        // Padding adds `+0.0`, which leaves a sum started at `+0.0` unchanged.
        let deg = received.degrees();
        let mut sum = [[0.0; D]; L];
        for s in 0..received.slots() {
            let y = received.get(s);
            for l in 0..L {
                let ok = !R::PADDED || s < deg[l];
                for c in 0..D {
                    sum[l][c] += sel(ok, y[l][c], 0.0);
                }
            }
        }
        std::array::from_fn(|l| std::array::from_fn(|c| deg[l] as f64 * z[l][c] - sum[l][c]))
    }
}
