//! Per-method kernels: the built-in local rules written over fixed-size deviation coordinates,
//! monomorphised for the simulator's hot loop.
//!
//! In deviation coordinates `z_i = x_i − p_i` the link error of paper eq.
//! formationerror_individual is `e_ij = x_i − y_j − d_ij = z_i − ζ_j` with `ζ_j = y_j − p_j`
//! the received broadcast minus `j`'s desired position, so no `d_ij` has to be stored per
//! link. A kernel sees exactly what a [`LocalRule`](crate::LocalRule) sees (its own state, the
//! received values of its neighbours and the public formation), only laid out for speed; the
//! per-agent trait stays the way to write a new method, and every kernel is checked against
//! the trait implementation of the same method in the simulator's tests.

mod huber;
mod none;
mod oracle;
mod select;
#[cfg(test)]
mod tests;
mod traits;
mod wmsr;

pub use huber::HuberKernel;
pub use none::NoneKernel;
pub use oracle::hallucinate_oracle_deviation;
pub use traits::{KernelScratch, LocalKernel, Received, ReceivedLanes};
pub use wmsr::WmsrKernel;

use std::sync::Arc;

use crate::detection::DetectionSetup;
use crate::trimming::WmsrVariant;

/// The fast kernel of a built-in method, returned by
/// [`Mitigation::kernel`](crate::Mitigation::kernel).
#[derive(Debug, Clone, PartialEq)]
pub enum Kernel {
    /// No mitigation: `u_i = Σ_j (z_i − ζ_j)`.
    None,
    /// Huber weights `min(1, c/‖e_ij‖)`.
    Huber {
        /// Threshold `c`.
        c: f64,
    },
    /// W-MSR trimming `f` values per side.
    Wmsr {
        /// Values trimmed per side.
        f: usize,
        /// Trimming variant.
        variant: WmsrVariant,
    },
    /// The paper's SOSH oracle: attacked neighbours replaced by `f(x_j) = γx_j + Δ(x_j)` on
    /// their true state (eq. fsecond), the others used as received. An oracle.
    SoshOracle {
        /// Gain γ.
        gamma: f64,
        /// Curvature bound M.
        m: f64,
    },
    /// The SOSH pipeline with the nominal predictor and a nominal or oracle hallucination
    /// (other predictors and the Taylor hallucinations run as per-agent rules).
    Pipeline {
        /// Detection settings (predictor, thresholds, κ, flag rule, reconnection).
        detection: Arc<DetectionSetup>,
        /// `None`: nominal rollout; `Some((γ, M))`: the oracle `f(x_j)` on true states.
        oracle: Option<(f64, f64)>,
    },
}
