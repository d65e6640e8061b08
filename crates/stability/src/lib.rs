//! Lyapunov stability certificate of the attacked formation dynamics, and the linearised
//! boundary it is compared against.
//!
//! The paper claims local exponential stability of the attacked formation whenever
//! γ² < α/λ_max(Q_e), where Γ_eᵀ Q_e Γ_e − Q_e = −αI. This crate makes each object concrete:
//!
//! * [`Network`]: a [`sosh_graph::Graph`] with a state dimension n (the Laplacian, L ⊗ Iₙ,
//!   connectivity and spectra are sosh-graph's); the nominal closed loop
//!   Γ = I − Δt (L ⊗ Iₙ) of the simulated update (the
//!   paper's G + K is −Δt L ⊗ Iₙ), the attack selector P, and three error coordinates
//!   ([`Coordinates`]): an orthonormal disagreement basis, spanning-tree edges, and all edges
//!   (the paper's stacking, not Schur on graphs with cycles).
//! * [`solve_discrete_lyapunov`]: the doubling iteration with a residual check.
//! * [`certify`]: α, λ_max(Q_e), γ_cert = √(α/λ_max(Q_e)) and a bound that keeps the dropped
//!   cross term.
//! * [`AttackedSystem`]: z[k+1] = Γz − P(γz + Δ(z)), its linearisation Γ − γP, the boundary γ*
//!   where ρ(Γ − γP) reaches 1, and simulation of the decay of V = ‖z‖².
//! * [`OracleLoop`]: the closed loop the simulator runs under the SOSH oracle, in its absolute
//!   state: X⁺ = X − Δt[(D ⊗ I)X − (A ⊗ I)Y(X) − (L ⊗ I)p] with neighbours using f(x_a). Its
//!   linearisation J(γ) = Γ + (γ − 1)B, its boundary (γ = 1 among others), a Lyapunov
//!   certificate of it and the paper's bound in its terms. The theory model above is not the
//!   simulated system; both are reported side by side.
//! * [`PipelineLoop`]: the closed loop the simulator runs under the SOSH pipeline with the
//!   nominal hallucination once its flags have settled, linear in the true states and the
//!   receivers' beliefs about flagged neighbours: its map M, the quotient R that the formation
//!   error sees, ρ(R), a Lyapunov certificate of R and the paper's bound on the belief errors'
//!   injection. It has no γ.
//! * [`analyse`]: all of the above for one configuration.
//!
//! ```
//! use sosh_stability::{analyse, Coordinates, Network, SearchOptions};
//!
//! // The paper's setup: complete graph on 5 agents in the plane, Δt = 0.05, agent 2 attacked.
//! let edges: Vec<(usize, usize)> =
//!     (0..5).flat_map(|i| (i + 1..5).map(move |j| (i, j))).collect();
//! let net = Network::from_edges(5, &edges, 2).unwrap();
//! let a = analyse(&net, 0.05, &[2], 1.0, SearchOptions::default()).unwrap();
//! let cert = a.coordinate(Coordinates::Disagreement).certificate.as_ref().unwrap();
//! // On 1^⊥ the complete graph gives Γ_e = (1 − NΔt) I, so γ_cert = √(1 − (1 − NΔt)²).
//! assert!((cert.gamma_cert - (1.0f64 - 0.75 * 0.75).sqrt()).abs() < 1e-12);
//! assert!(cert.residual < 1e-10);
//! // The true linearisation stays stable well beyond the certificate.
//! assert!(a.gamma_star.unwrap() > cert.gamma_cert);
//! ```

mod analysis;
mod attack;
mod certificate;
mod error;
mod lyapunov;
mod network;
mod oracle_loop;
mod pipeline_loop;
mod spectral;

pub use analysis::{Analysis, CoordinateReport, analyse};
pub use attack::{AttackedSystem, SearchOptions, Simulation, SimulationOptions, first_instability};
pub use certificate::{Certificate, certify};
pub use error::StabilityError;
pub use faer::{Mat, MatRef};
pub use lyapunov::{
    LyapunovSolution, lyapunov_residual, solve_discrete_lyapunov, solve_discrete_lyapunov_kronecker,
};
pub use network::{Coordinates, ErrorDynamics, Network};
pub use oracle_loop::{LoopReport, OracleLoop};
pub use pipeline_loop::{PipelineLoop, PipelineReport};
pub use spectral::{is_schur, spectral_radius, symmetric_eigenvalues, symmetrize};
