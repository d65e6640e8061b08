//! The SOSH oracle's substitute for an attacked neighbour, in deviation coordinates.

use crate::hallucinate::hallucinate_oracle;

/// The SOSH oracle's substitute for an attacked neighbour, in deviation coordinates:
/// `f(x_j) − p_j` with `x_j = z_j + p_j` its *true* state (eq. fsecond). Only the simulator's
/// oracle path calls it, with the ground truth.
#[inline]
pub fn hallucinate_oracle_deviation<const D: usize>(
    gamma: f64,
    m: f64,
    z_true: &[f64; D],
    p: &[f64; D],
) -> [f64; D] {
    let mut x = [0.0; D];
    for c in 0..D {
        x[c] = z_true[c] + p[c];
    }
    let mut y = [0.0; D];
    hallucinate_oracle(gamma, m, &x, &mut y);
    for c in 0..D {
        y[c] -= p[c];
    }
    y
}
