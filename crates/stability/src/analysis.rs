//! One-call analysis of a configured network: nominal Schur test, certificates per coordinate
//! choice, and the linearised boundary γ* of the attacked dynamics.

use faer::Mat;

use crate::StabilityError;
use crate::attack::{AttackedSystem, SearchOptions, first_instability};
use crate::certificate::{Certificate, certify};
use crate::network::{Coordinates, Network};
use crate::spectral::spectral_radius;

/// The certificate in one coordinate choice, or why there is none.
#[derive(Debug, Clone)]
pub struct CoordinateReport {
    /// The coordinate choice.
    pub coordinates: Coordinates,
    /// Error dimension (rows of Γ_e).
    pub error_dim: usize,
    /// ρ(Γ_e).
    pub rho_nominal: f64,
    /// The certificate; `Err(NotSchur)` for full-edge coordinates on a graph with cycles.
    pub certificate: Result<Certificate, StabilityError>,
}

/// Everything `cargo xtask stability` prints.
#[derive(Debug, Clone)]
pub struct Analysis {
    /// λ_max(L).
    pub lambda_max_l: f64,
    /// 2/λ_max(L).
    pub step_size_limit: f64,
    /// Step size Δt.
    pub dt: f64,
    /// Attacked agents.
    pub attacked: Vec<usize>,
    /// ρ(Γ) on the full state (= 1, the consensus mode).
    pub rho_full_state: f64,
    /// Per-coordinate certificates, in [`Coordinates::ALL`] order.
    pub coordinates: Vec<CoordinateReport>,
    /// γ* of the true linearisation Γ − γP on the full state z.
    pub gamma_star: Option<f64>,
    /// γ* of the paper's error model e⁺ = (Γ_e − γP̃)e in disagreement coordinates with
    /// P̃ = Uᵀ P U (the dynamics the derivation analyses, which ignore the mean of z).
    pub gamma_star_error_model: Option<f64>,
}

impl Analysis {
    /// Report for one coordinate choice.
    pub fn coordinate(&self, c: Coordinates) -> &CoordinateReport {
        self.coordinates
            .iter()
            .find(|r| r.coordinates == c)
            .expect("all coordinates are analysed")
    }
}

/// Analyses `network` at step size `dt` with `attacked` agents and Lyapunov scale `alpha`.
pub fn analyse(
    network: &Network,
    dt: f64,
    attacked: &[usize],
    alpha: f64,
    search: SearchOptions,
) -> Result<Analysis, StabilityError> {
    if !(dt > 0.0 && dt.is_finite()) {
        return Err(StabilityError::InvalidParameter {
            name: "dt",
            reason: format!("must be > 0, got {dt}"),
        });
    }
    let components = network.components();
    if components != 1 {
        return Err(StabilityError::Disconnected { components });
    }
    let system = AttackedSystem::new(network, dt, attacked)?;
    let mut coordinates = Vec::new();
    for c in Coordinates::ALL {
        let ed = network.error_dynamics(dt, c)?;
        let rho_nominal = spectral_radius(ed.gamma_e.as_ref())?;
        coordinates.push(CoordinateReport {
            coordinates: c,
            error_dim: ed.gamma_e.nrows(),
            rho_nominal,
            certificate: certify(ed.gamma_e.as_ref(), alpha),
        });
    }
    let gamma_star = system.gamma_star(search)?;
    let gamma_star_error_model = if system.attacked().is_empty() {
        None
    } else {
        let u = network.disagreement_basis();
        let ge = u.transpose() * system.nominal() * &u;
        let pt: Mat<f64> = u.transpose() * system.selector() * &u;
        first_instability(
            |g| spectral_radius((&ge - faer::Scale(g) * &pt).as_ref()),
            search,
        )?
    };
    Ok(Analysis {
        lambda_max_l: network.lambda_max()?,
        step_size_limit: network.step_size_limit()?,
        dt,
        attacked: system.attacked().to_vec(),
        rho_full_state: spectral_radius(system.nominal().as_ref())?,
        coordinates,
        gamma_star,
        gamma_star_error_model,
    })
}
