//! The paper's hallucination function `f(x) = γx + Δ(x)` (eq. fsecond), shared by the SOSH
//! oracle, the pipeline's oracle hallucination and their kernels.

use crate::norm::norm;

/// The paper's hallucination function `f(x) = γx + Δ(x)` (eq. fsecond) with
/// `Δ(x) = (M/2)‖x‖² x/‖x‖`, which meets the bound `‖Δ(x)‖ ≤ (M/2)‖x‖²` (eq. DeltaBound)
/// with equality; `Δ(0) = 0`.
pub fn hallucinate_oracle(gamma: f64, m: f64, x: &[f64], out: &mut [f64]) {
    let r = norm(x);
    let scale = gamma + 0.5 * m * r;
    for (o, xi) in out.iter_mut().zip(x) {
        *o = scale * xi;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hallucination_matches_closed_form() {
        let mut out = [0.0; 2];
        hallucinate_oracle(0.3, 0.5, &[3.0, 4.0], &mut out);
        // ‖x‖ = 5: scale = 0.3 + 0.25·5 = 1.55
        assert!((out[0] - 4.65).abs() < 1e-12 && (out[1] - 6.2).abs() < 1e-12);
        hallucinate_oracle(0.3, 0.5, &[0.0, 0.0], &mut out);
        assert_eq!(out, [0.0, 0.0]);
    }

    #[test]
    fn delta_meets_the_paper_bound_with_equality() {
        let x = [0.7, -1.1];
        let (g, m) = (0.3, 0.5);
        let mut f = [0.0; 2];
        hallucinate_oracle(g, m, &x, &mut f);
        let delta = [f[0] - g * x[0], f[1] - g * x[1]];
        let r = norm(&x);
        assert!((norm(&delta) - 0.5 * m * r * r).abs() < 1e-12);
    }
}
