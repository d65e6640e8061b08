//! Residuals: per link `r_ij = ‖y_j − x̂_j‖` and per agent `r_i = Σ_j r_ij` (eq. residual).

/// Link residual `r_ij[k] = ‖y_j[k] − x̂_j[k]‖` (Euclidean), the summand of eq. residual.
pub fn link_residual(y: &[f64], predicted: &[f64]) -> f64 {
    y.iter()
        .zip(predicted)
        .map(|(a, b)| (a - b) * (a - b))
        .sum::<f64>()
        .sqrt()
}

/// Agent residual `r_i[k] = Σ_{j∈N_i} r_ij[k]` (eq. residual) over the links that were tested
/// (`None` = no prediction available, e.g. during warm-up).
pub fn agent_residual(links: &[Option<f64>]) -> f64 {
    links.iter().flatten().sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn residuals_are_norms_and_their_sum() {
        assert_eq!(link_residual(&[3.0, 4.0], &[0.0, 0.0]), 5.0);
        assert_eq!(link_residual(&[1.0, 1.0], &[1.0, 1.0]), 0.0);
        assert_eq!(agent_residual(&[Some(5.0), None, Some(1.5)]), 6.5);
    }
}
