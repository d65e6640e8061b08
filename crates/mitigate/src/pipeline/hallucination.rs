//! [`Hallucination`]: how the pipeline hallucinates a disconnected neighbour's state.

use sosh_detect::TaylorFit;

/// How a disconnected neighbour's state is hallucinated.
#[derive(Debug, Clone, PartialEq)]
pub enum Hallucination {
    /// Taylor extrapolation (order 2: the introduction's velocity + acceleration prediction;
    /// order 1: its "first-order" alternative) of the polynomial fitted to `j`'s last `W`
    /// held values, evaluated `k − k_last` steps ahead; with fewer than `W` values held at
    /// the flag, the newest value is held.
    ///
    /// With a `horizon` H the polynomial is followed for at most H steps past the last trusted
    /// value and then held: a fit over W noisy samples says nothing about motion far beyond
    /// them, and an order-2 polynomial drifts quadratically in time. Without one (the literal
    /// reading) it is extrapolated for as long as `j` stays disconnected.
    Taylor {
        /// The polynomial fit.
        fit: TaylorFit,
        /// Steps the polynomial is followed before its value is held.
        horizon: Option<usize>,
    },
    /// Rollout of `j`'s nominal update from the values `i` holds (see
    /// [`sosh_detect::nominal_predict`]).
    Nominal,
    /// The paper's `f(x_j) = γx_j + Δ(x_j)` (eq. fsecond, `‖Δ‖ = (M/2)‖x‖²`, eq. DeltaBound)
    /// on `j`'s *true* state: an oracle.
    Oracle {
        /// Gain γ.
        gamma: f64,
        /// Curvature bound M.
        m: f64,
    },
}

impl Hallucination {
    /// Name used in configs and tables: `taylor2`, `taylor1`, `nominal`, `oracle`.
    pub fn name(&self) -> String {
        match self {
            Hallucination::Taylor { fit, horizon: None } => format!("taylor{}", fit.order()),
            Hallucination::Taylor {
                fit,
                horizon: Some(h),
            } => format!("taylor{}_h{h}", fit.order()),
            Hallucination::Nominal => "nominal".into(),
            Hallucination::Oracle { .. } => "oracle".into(),
        }
    }
}
