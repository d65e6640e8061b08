//! The paper's Lyapunov certificate γ_cert = √(α/λ_max(Q_e)) and a corrected version that keeps
//! the cross term the derivation drops.

use faer::{Mat, MatRef};

use crate::StabilityError;
use crate::lyapunov::solve_discrete_lyapunov;
use crate::spectral::{spectral_radius, symmetric_eigenvalues};

/// The certificate of one error-dynamics matrix Γ_e.
#[derive(Debug, Clone)]
pub struct Certificate {
    /// ρ(Γ_e), the nominal spectral radius in these coordinates.
    pub rho_nominal: f64,
    /// The α of Γ_eᵀ Q_e Γ_e − Q_e = −α I.
    pub alpha: f64,
    /// λ_max(Q_e).
    pub lambda_max_q: f64,
    /// λ_min(Q_e).
    pub lambda_min_q: f64,
    /// The paper's bound γ_cert = √(α/λ_max(Q_e)) (eq. stability_condition). Since Q_e is linear
    /// in α the ratio, hence γ_cert, does not depend on α. Always ≤ 1 because Q_e ⪰ α I.
    pub gamma_cert: f64,
    /// A rigorous bound for the linear error model e⁺ = (Γ_e − γP̃)e with any ‖P̃‖ ≤ 1, keeping the
    /// cross term: γ < (1 − √(1 − α/λ_max(Q_e))) / √κ(Q_e), κ = λ_max/λ_min (see docs/theory.md).
    pub gamma_cert_cross_term: f64,
    /// Relative Lyapunov residual ‖Γ_eᵀQΓ_e − Q + αI‖_F / ‖αI‖_F.
    pub residual: f64,
    /// The solution Q_e.
    pub q: Mat<f64>,
}

/// Solves Γ_eᵀ Q Γ_e − Q = −αI and derives γ_cert.
///
/// Preconditions: Γ_e square and Schur ([`StabilityError::NotSchur`] otherwise), α > 0 and finite.
pub fn certify(gamma_e: MatRef<'_, f64>, alpha: f64) -> Result<Certificate, StabilityError> {
    if !(alpha > 0.0 && alpha.is_finite()) {
        return Err(StabilityError::InvalidParameter {
            name: "alpha",
            reason: format!("must be > 0, got {alpha}"),
        });
    }
    let n = gamma_e.nrows();
    let rho_nominal = spectral_radius(gamma_e)?;
    let c = Mat::from_fn(n, n, |i, j| if i == j { alpha } else { 0.0 });
    let sol = solve_discrete_lyapunov(gamma_e, c.as_ref())?;
    let eig = symmetric_eigenvalues(sol.q.as_ref())?;
    let (lambda_min_q, lambda_max_q) = (eig[0], eig[eig.len() - 1]);
    let ratio = (alpha / lambda_max_q).min(1.0);
    let gamma_cert = ratio.sqrt();
    let kappa = lambda_max_q / lambda_min_q;
    let gamma_cert_cross_term = (1.0 - (1.0 - ratio).sqrt()) / kappa.sqrt();
    Ok(Certificate {
        rho_nominal,
        alpha,
        lambda_max_q,
        lambda_min_q,
        gamma_cert,
        gamma_cert_cross_term,
        residual: sol.residual,
        q: sol.q,
    })
}

/// The paper's bound and the cross-term bound on the gain of an injection of norm
/// `injection_norm` into the Schur matrix `base`: each certificate of `base` divided by the
/// norm, as the loops' reports state them (`None` for both when there is no injection).
pub(crate) fn injection_bounds(
    base: MatRef<'_, f64>,
    injection_norm: f64,
    alpha: f64,
) -> Result<(Option<f64>, Option<f64>), StabilityError> {
    if injection_norm <= 0.0 {
        return Ok((None, None));
    }
    let c = certify(base, alpha)?;
    Ok((
        Some(c.gamma_cert / injection_norm),
        Some(c.gamma_cert_cross_term / injection_norm),
    ))
}
