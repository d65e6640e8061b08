//! The discrete Lyapunov equation AᵀQA − Q = −C, solved by the doubling (squared Smith)
//! iteration and checked by its residual.
//!
//! The solution of a Schur stable A is the series Q = Σ_{j≥0} (Aᵀ)ʲ C Aʲ. Doubling sums it
//! in blocks of 2ᵏ terms: Q₀ = C, A₀ = A, Q_{k+1} = Q_k + A_kᵀ Q_k A_k, A_{k+1} = A_k², so after
//! k steps Q_k holds the first 2ᵏ terms. It converges quadratically once ‖A_k‖ < 1 and needs
//! about log₂(1/(1 − ρ(A))) + a few steps.

use faer::{Mat, MatRef};

use crate::StabilityError;
use crate::spectral::spectral_radius;

/// Upper bound on doubling steps: 2⁶⁴ series terms are far more than any ρ(A) < 1 − 1e-15 needs.
const MAX_DOUBLINGS: usize = 64;

/// A solved Lyapunov equation.
#[derive(Debug, Clone)]
pub struct LyapunovSolution {
    /// The symmetric solution Q of AᵀQA − Q = −C.
    pub q: Mat<f64>,
    /// Relative residual ‖AᵀQA − Q + C‖_F / ‖C‖_F.
    pub residual: f64,
    /// Doubling steps taken.
    pub iterations: usize,
}

/// Relative residual ‖AᵀQA − Q + C‖_F / ‖C‖_F of a candidate solution Q (absolute if C = 0).
///
/// # Panics
/// If the shapes of `a`, `q`, `c` differ or are not square.
pub fn lyapunov_residual(a: MatRef<'_, f64>, q: MatRef<'_, f64>, c: MatRef<'_, f64>) -> f64 {
    let r = a.transpose() * q * a - q + c;
    let scale = c.norm_l2();
    if scale > 0.0 {
        r.norm_l2() / scale
    } else {
        r.norm_l2()
    }
}

/// Solves AᵀQA − Q = −C for Q by doubling.
///
/// Preconditions: A square and Schur stable (ρ(A) < 1, checked: [`StabilityError::NotSchur`]
/// otherwise), C of the same size. For symmetric C the result is symmetrised; for C ≻ 0 it is
/// positive definite.
pub fn solve_discrete_lyapunov(
    a: MatRef<'_, f64>,
    c: MatRef<'_, f64>,
) -> Result<LyapunovSolution, StabilityError> {
    let n = check_shapes(a, c)?;
    let rho = spectral_radius(a)?;
    if rho.is_nan() || rho >= 1.0 {
        return Err(StabilityError::NotSchur { rho });
    }
    if n == 0 {
        return Ok(LyapunovSolution {
            q: Mat::zeros(0, 0),
            residual: 0.0,
            iterations: 0,
        });
    }
    let mut q = c.to_owned();
    let mut ak = a.to_owned();
    let mut iterations = 0;
    loop {
        let increment = ak.transpose() * &q * &ak;
        q += &increment;
        iterations += 1;
        // The remaining tail is Σ over later blocks, each smaller than this increment by the
        // contraction of A_k; stop when the increment no longer changes Q in double precision.
        if increment.norm_l2() <= f64::EPSILON * q.norm_l2() {
            break;
        }
        if iterations >= MAX_DOUBLINGS {
            return Err(StabilityError::NoConvergence {
                what: "Lyapunov doubling",
                iterations,
            });
        }
        ak = &ak * &ak;
    }
    let q = Mat::from_fn(n, n, |i, j| 0.5 * (q[(i, j)] + q[(j, i)]));
    let residual = lyapunov_residual(a, q.as_ref(), c);
    Ok(LyapunovSolution {
        q,
        residual,
        iterations,
    })
}

/// Reference solver through the Kronecker form (I − Aᵀ ⊗ Aᵀ) vec Q = vec C, solved by LU.
/// Costs O(n⁶): meant for checking [`solve_discrete_lyapunov`] on small matrices (n ≲ 15).
pub fn solve_discrete_lyapunov_kronecker(
    a: MatRef<'_, f64>,
    c: MatRef<'_, f64>,
) -> Result<Mat<f64>, StabilityError> {
    use faer::prelude::Solve;
    let n = check_shapes(a, c)?;
    let rho = spectral_radius(a)?;
    if rho.is_nan() || rho >= 1.0 {
        return Err(StabilityError::NotSchur { rho });
    }
    // vec is column-major: vec(AᵀQA)[i + n j] = Σ_{k,l} A[k,i] A[l,j] Q[k,l].
    let big = Mat::from_fn(n * n, n * n, |r, s| {
        let (i, j) = (r % n, r / n);
        let (k, l) = (s % n, s / n);
        let id = if r == s { 1.0 } else { 0.0 };
        id - a[(k, i)] * a[(l, j)]
    });
    let rhs = Mat::from_fn(n * n, 1, |r, _| c[(r % n, r / n)]);
    let x = big.partial_piv_lu().solve(&rhs);
    Ok(Mat::from_fn(n, n, |i, j| x[(i + n * j, 0)]))
}

fn check_shapes(a: MatRef<'_, f64>, c: MatRef<'_, f64>) -> Result<usize, StabilityError> {
    if a.nrows() != a.ncols() {
        return Err(StabilityError::NotSquare {
            what: "Lyapunov A",
            nrows: a.nrows(),
            ncols: a.ncols(),
        });
    }
    if c.nrows() != c.ncols() {
        return Err(StabilityError::NotSquare {
            what: "Lyapunov C",
            nrows: c.nrows(),
            ncols: c.ncols(),
        });
    }
    if a.nrows() != c.nrows() {
        return Err(StabilityError::DimensionMismatch {
            what: "Lyapunov A and C",
            left: a.nrows(),
            right: c.nrows(),
        });
    }
    Ok(a.nrows())
}
