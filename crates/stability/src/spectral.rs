//! Spectral radius of general (nonsymmetric) matrices and symmetric extreme eigenvalues.

use faer::{Mat, MatRef};

use crate::StabilityError;

fn check_square(what: &'static str, a: MatRef<'_, f64>) -> Result<(), StabilityError> {
    if a.nrows() != a.ncols() {
        return Err(StabilityError::NotSquare {
            what,
            nrows: a.nrows(),
            ncols: a.ncols(),
        });
    }
    Ok(())
}

/// Spectral radius ρ(A) = max |λ_i(A)| of a real square matrix, via faer's general eigenvalue
/// solver (complex eigenvalues included). ρ of the empty matrix is 0.
pub fn spectral_radius(a: MatRef<'_, f64>) -> Result<f64, StabilityError> {
    check_square("spectral_radius", a)?;
    if a.nrows() == 0 {
        return Ok(0.0);
    }
    let eig = a.eigenvalues().map_err(|e| {
        StabilityError::Eigen(format!(
            "eigenvalues of a {n}x{n} matrix (its spectral radius): the eigensolver failed ({e:?})",
            n = a.nrows()
        ))
    })?;
    Ok(eig.iter().map(|z| z.re.hypot(z.im)).fold(0.0, f64::max))
}

/// Whether A is Schur stable, ρ(A) < 1 − `margin` (use a small margin such as 1e-12 to keep
/// numerically marginal modes, e.g. consensus eigenvalues 1 ± ε, out).
pub fn is_schur(a: MatRef<'_, f64>, margin: f64) -> Result<bool, StabilityError> {
    Ok(spectral_radius(a)? < 1.0 - margin)
}

/// Eigenvalues of a symmetric matrix, ascending. Only the lower triangle is read.
///
/// sosh-graph's solver, with a non-square input reported as [`StabilityError::NotSquare`]
/// instead of its panic.
pub fn symmetric_eigenvalues(a: MatRef<'_, f64>) -> Result<Vec<f64>, StabilityError> {
    check_square("symmetric_eigenvalues", a)?;
    sosh_graph::symmetric_eigenvalues(a, "a symmetric matrix")
        .map_err(|e| StabilityError::Eigen(e.to_string()))
}

/// The spectral norm ‖B‖₂ = √λ_max(BᵀB) of a real matrix (0 for an empty one).
pub(crate) fn spectral_norm(b: MatRef<'_, f64>) -> Result<f64, StabilityError> {
    let btb = b.transpose() * b;
    Ok(symmetric_eigenvalues(btb.as_ref())?
        .last()
        .copied()
        .unwrap_or(0.0)
        .max(0.0)
        .sqrt())
}

/// (A + Aᵀ)/2, used to remove rounding asymmetry before a symmetric eigen solve.
pub fn symmetrize(a: MatRef<'_, f64>) -> Mat<f64> {
    Mat::from_fn(a.nrows(), a.ncols(), |i, j| 0.5 * (a[(i, j)] + a[(j, i)]))
}
