//! Density estimates of a Monte Carlo sample: the sample standard deviation, Silverman's
//! bandwidth and a Gaussian kernel density estimate, as the violin figures draw them.

use crate::stats::quantile;

/// Sample standard deviation (n − 1 denominator); 0 for fewer than two values.
pub fn std_dev(values: &[f64]) -> f64 {
    let n = values.len();
    if n < 2 {
        return 0.0;
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    let ss: f64 = values.iter().map(|v| (v - mean).powi(2)).sum();
    (ss / (n - 1) as f64).sqrt()
}

/// Silverman's rule of thumb, h = 0.9 · min(σ, IQR / 1.34) · n^(−1/5), for ascending finite
/// `sorted`. Falls back to σ when the IQR is zero but the data are not all equal (heavy
/// ties), so a few outliers above a tied bulk still get a density; returns 0 for empty,
/// single-valued or constant data, where no bandwidth makes sense.
pub fn silverman_bandwidth(sorted: &[f64]) -> f64 {
    if sorted.len() < 2 {
        return 0.0;
    }
    let sigma = std_dev(sorted);
    let iqr = quantile(sorted, 0.75) - quantile(sorted, 0.25);
    let spread = if iqr > 0.0 {
        sigma.min(iqr / 1.34)
    } else {
        sigma
    };
    if !(spread > 0.0 && spread.is_finite()) {
        return 0.0;
    }
    0.9 * spread * (sorted.len() as f64).powf(-0.2)
}

/// Gaussian kernel density estimate of `samples` with bandwidth `h > 0`, at `y`:
/// (1 / (n h √(2π))) Σ exp(−((y − sᵢ)/h)² / 2).
pub fn gaussian_kde(samples: &[f64], h: f64, y: f64) -> f64 {
    let norm = 1.0 / (samples.len() as f64 * h * (2.0 * std::f64::consts::PI).sqrt());
    norm * samples
        .iter()
        .map(|&s| (-0.5 * ((y - s) / h).powi(2)).exp())
        .sum::<f64>()
}

/// `(y, density)` of [`gaussian_kde`] at `steps` evenly spaced points from `lo` to `hi`
/// inclusive (at least two, so both ends are always evaluated).
pub fn gaussian_kde_grid(
    samples: &[f64],
    h: f64,
    lo: f64,
    hi: f64,
    steps: usize,
) -> Vec<(f64, f64)> {
    let steps = steps.max(2);
    (0..steps)
        .map(|k| {
            let y = lo + (hi - lo) * k as f64 / (steps - 1) as f64;
            (y, gaussian_kde(samples, h, y))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use std::f64::consts::PI;

    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn std_dev_of_a_known_sample() {
        // Σ(v − 5)² = 32 over 8 values: the n − 1 denominator gives √(32/7), not √4 = 2.
        let sd = std_dev(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
        assert!(close(sd, (32.0f64 / 7.0).sqrt(), 1e-12));
        assert_eq!(std_dev(&[3.0]), 0.0);
        assert_eq!(std_dev(&[]), 0.0);
    }

    #[test]
    fn silverman_on_known_sample() {
        // σ = √2.5 ≈ 1.5811, IQR = 2 → IQR/1.34 ≈ 1.4925 is the smaller spread.
        let h = silverman_bandwidth(&[1.0, 2.0, 3.0, 4.0, 5.0]);
        let expected = 0.9 * (2.0 / 1.34) * 5f64.powf(-0.2);
        assert!(close(h, expected, 1e-12));
        assert!(close(h, 0.973_57, 1e-4));
        // {0, 0, 1, 1}: σ = √(1/3) ≈ 0.577 and IQR = 1 → IQR/1.34 ≈ 0.746, so σ is used.
        let h = silverman_bandwidth(&[0.0, 0.0, 1.0, 1.0]);
        assert!(close(
            h,
            0.9 * (1.0f64 / 3.0).sqrt() * 4f64.powf(-0.2),
            1e-12
        ));
    }

    #[test]
    fn silverman_degenerate_cases_are_zero_or_fallback() {
        assert_eq!(silverman_bandwidth(&[]), 0.0);
        assert_eq!(silverman_bandwidth(&[3.0]), 0.0);
        assert_eq!(silverman_bandwidth(&[2.0; 7]), 0.0);
        // Zero IQR but not constant: σ is used instead of collapsing to zero.
        let tied = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 10.0];
        let sigma = std_dev(&tied);
        assert!(close(
            silverman_bandwidth(&tied),
            0.9 * sigma * 8f64.powf(-0.2),
            1e-12
        ));
    }

    #[test]
    fn kde_of_one_sample_is_the_normal_density() {
        let h = 0.5;
        let peak = 1.0 / (h * (2.0 * PI).sqrt());
        assert!(close(gaussian_kde(&[1.0], h, 1.0), peak, 1e-15));
        assert!(close(
            gaussian_kde(&[1.0], h, 1.0 + h),
            peak * (-0.5f64).exp(),
            1e-15
        ));
        // Two samples 2 apart (4 bandwidths): the mean of two normal densities, so at one
        // sample it is (peak + peak·e⁻⁸)/2, and it is symmetric about the midpoint.
        let two = [0.0, 2.0];
        assert!(close(
            gaussian_kde(&two, h, 0.0),
            0.5 * peak * (1.0 + (-8.0f64).exp()),
            1e-15
        ));
        assert!(close(
            gaussian_kde(&two, h, 0.7),
            gaussian_kde(&two, h, 1.3),
            1e-15
        ));
    }

    #[test]
    fn kde_grid_integrates_to_one_and_hits_both_ends() {
        let samples = [0.3, 1.2, 1.9, 2.0, 2.4, 3.7, 5.1, 5.2];
        let h = silverman_bandwidth(&samples);
        let grid = gaussian_kde_grid(&samples, h, -10.0, 15.0, 5001);
        assert_eq!(grid.len(), 5001);
        assert_eq!((grid[0].0, grid[5000].0), (-10.0, 15.0));
        let integral: f64 = grid
            .windows(2)
            .map(|w| 0.5 * (w[0].1 + w[1].1) * (w[1].0 - w[0].0))
            .sum();
        assert!(close(integral, 1.0, 1e-6), "integral = {integral}");
        assert_eq!(gaussian_kde_grid(&samples, h, 0.0, 1.0, 0).len(), 2);
    }
}
