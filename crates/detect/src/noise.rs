//! Process and broadcast (measurement) noise: zero-mean Gaussian or uniform, one scale each.

use rand::Rng;

use crate::error::DetectError;

/// A scalar zero-mean noise distribution, applied independently to every coordinate.
///
/// `scale` is the standard deviation for both shapes, so a Gaussian and a uniform noise of the
/// same scale have the same variance (the uniform one lives on `[−√3·scale, √3·scale]`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Noise {
    /// No noise; draws nothing from the random stream.
    #[default]
    None,
    /// `N(0, scale²)`, by Box–Muller: exactly two uniform draws per sample.
    Gaussian {
        /// Standard deviation.
        scale: f64,
    },
    /// `U([−√3·scale, √3·scale])`: exactly one uniform draw per sample.
    Uniform {
        /// Standard deviation.
        scale: f64,
    },
}

impl Noise {
    /// Gaussian noise with standard deviation `scale ≥ 0`.
    pub fn gaussian(scale: f64) -> Result<Self, DetectError> {
        check_scale(scale).map(|scale| Noise::Gaussian { scale })
    }

    /// Uniform noise with standard deviation `scale ≥ 0`.
    pub fn uniform(scale: f64) -> Result<Self, DetectError> {
        check_scale(scale).map(|scale| Noise::Uniform { scale })
    }

    /// Standard deviation of one coordinate.
    pub fn std_dev(&self) -> f64 {
        match *self {
            Noise::None => 0.0,
            Noise::Gaussian { scale } | Noise::Uniform { scale } => scale,
        }
    }

    /// Whether drawing consumes random numbers (false only for [`Noise::None`]).
    pub fn is_active(&self) -> bool {
        !matches!(self, Noise::None)
    }

    /// One sample. The number of uniform draws depends only on the variant, never on the
    /// values, so a fixed sequence of calls consumes a fixed part of the stream.
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        match *self {
            Noise::None => 0.0,
            Noise::Gaussian { scale } => {
                let u1: f64 = 1.0 - rng.random::<f64>(); // (0, 1]
                let u2: f64 = rng.random::<f64>();
                scale * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
            }
            Noise::Uniform { scale } => {
                let u: f64 = rng.random::<f64>();
                scale * 3f64.sqrt() * (2.0 * u - 1.0)
            }
        }
    }

    /// Fills `out` with independent samples, in order.
    pub fn fill<R: Rng + ?Sized>(&self, rng: &mut R, out: &mut [f64]) {
        for o in out {
            *o = self.sample(rng);
        }
    }
}

fn check_scale(scale: f64) -> Result<f64, DetectError> {
    if scale.is_finite() && scale >= 0.0 {
        Ok(scale)
    } else {
        Err(DetectError::out_of_range("scale", "finite and >= 0", scale))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn moments(noise: Noise, n: usize) -> (f64, f64, f64) {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let xs: Vec<f64> = (0..n).map(|_| noise.sample(&mut rng)).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        let max = xs.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        (mean, var.sqrt(), max)
    }

    #[test]
    fn gaussian_and_uniform_have_the_configured_standard_deviation() {
        let (m, s, _) = moments(Noise::gaussian(0.5).unwrap(), 200_000);
        assert!(m.abs() < 0.005 && (s - 0.5).abs() < 0.005, "{m} {s}");
        let (m, s, max) = moments(Noise::uniform(0.5).unwrap(), 200_000);
        assert!(m.abs() < 0.005 && (s - 0.5).abs() < 0.005, "{m} {s}");
        assert!(max <= 0.5 * 3f64.sqrt());
    }

    #[test]
    fn draw_counts_are_fixed_per_variant() {
        let mut a = ChaCha8Rng::seed_from_u64(1);
        let mut b = ChaCha8Rng::seed_from_u64(1);
        Noise::gaussian(1.0).unwrap().sample(&mut a);
        let _: f64 = b.random();
        let _: f64 = b.random();
        assert_eq!(a.random::<u64>(), b.random::<u64>());
        let mut c = ChaCha8Rng::seed_from_u64(1);
        assert_eq!(Noise::None.sample(&mut c), 0.0);
        assert_eq!(
            c.random::<u64>(),
            ChaCha8Rng::seed_from_u64(1).random::<u64>()
        );
    }

    #[test]
    fn rejects_negative_or_nan_scale() {
        assert!(Noise::gaussian(-1.0).is_err());
        assert!(Noise::uniform(f64::NAN).is_err());
    }
}
