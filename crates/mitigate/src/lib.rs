//! Mitigation rules: what an agent does with the broadcasts it receives.
//!
//! Every agent `i` of the formation computes, at each step `k`, a consensus input
//! `u_i = Σ_{j∈N_i} w_ij (x_i − ỹ_j − d_ij)` and the simulator applies
//! `x_i[k+1] = x_i[k] − Δt u_i` (paper, Simulation Setup). A mitigation decides which
//! `ỹ_j` to use and with which weight:
//!
//! - [`AgentView`] is everything agent `i` has: its own state, its neighbours' broadcasts as
//!   received, and the desired displacements. A [`LocalRule`] sees only that.
//! - [`Truth`] is what no agent has: every true state and who is attacked. Only an
//!   [`OracleRule`] gets it, so an oracle is visible in the type, never by accident.
//! - [`Mitigation`] is a method (a factory): it makes one [`AgentRule`] per agent and trial,
//!   so rules may keep per-agent history; or one [`StepRule`] per trial that computes every
//!   agent's input at once from a [`StepView`] (the agents' views side by side).
//!
//! Methods here: [`NoMitigation`], [`Wmsr`] (four trimming variants), [`Huber`], the
//! paper's experimental SOSH, [`SoshOracle`], and the full decentralized pipeline
//! [`SoshPipeline`] (residual detection from `sosh-detect` → disconnect → [`Hallucination`] →
//! control), whose rules are local unless the hallucination model is the oracle.
//!
//! ```
//! use sosh_mitigate::{AgentView, Huber, LocalRule};
//!
//! // Agent 0 sees one neighbour broadcasting 3 units away from where it should be.
//! let view = AgentView {
//!     agent: 0,
//!     k: 0,
//!     own: &[0.0, 0.0],
//!     neighbors: &[1],
//!     received: &[3.0, 4.0],
//!     desired: &[0.0, 0.0],
//!     arrivals: &[],
//! };
//! let mut u = [0.0; 2];
//! Huber::new(1.0).unwrap().control(&view, &mut u);
//! // ‖e‖ = 5 > c = 1, so the residual is scaled to unit length: u = e/‖e‖.
//! assert!((u[0] + 0.6).abs() < 1e-15 && (u[1] + 0.8).abs() < 1e-15);
//! ```

mod detection;
mod error;
mod hallucinate;
mod huber;
pub mod kernel;
mod method;
mod none;
mod norm;
mod pipeline;
mod rule;
mod sosh_oracle;
pub mod step;
mod trimming;
mod view;
mod wmsr;

pub use detection::DetectionSetup;
pub use error::MitigationError;
pub use hallucinate::hallucinate_oracle;
pub use huber::Huber;
pub use kernel::Kernel;
pub use method::Mitigation;
pub use none::NoMitigation;
pub use pipeline::{Hallucination, SoshPipeline};
pub use rule::{AgentContext, AgentRule, LinkStatus, LocalRule, OracleRule};
pub use sosh_oracle::SoshOracle;
pub use step::{LocalStepRule, OracleStepRule, StepContext, StepRule, StepView};
pub use trimming::WmsrVariant;
pub use view::{AgentView, Arrival, Truth};
pub use wmsr::Wmsr;
