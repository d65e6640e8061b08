//! The stealthy attacker who knows the detector: it knows the receiver's nominal predictor
//! and threshold, and broadcasts the largest deviation that keeps the residual at `ρ·δ`.
//!
//! Receiver `i` predicts `x̂_j[k]` and flags `j` when `r_ij = ‖y_j − x̂_j‖ > δ_ij`. Every
//! broadcast in the ball `‖y − x̂_j‖ ≤ ρδ` keeps the residual at or below `ρδ`; the one that
//! pushes farthest along a unit drift direction `u` is its boundary point
//!
//! ```text
//! y = x̂_j + ρ δ u,        r_ij = ‖y − x̂_j‖ = ρ δ
//! ```
//!
//! so for `ρ < 1` the κσ test never flags it (in exact arithmetic; in floating point the
//! residual is `ρδ` to a few ulps, far below `δ` unless `ρ` is within round-off of 1), and for
//! `ρ > 1` it always does. Relative to the value `x_j` the attacker would truthfully send,
//! the lie injected this step is `y − x_j`; its component along `u`, `⟨y − x_j, u⟩`, is the
//! drift gained this step (negative when the honest value already lies beyond the ball).
//!
//! An attacker who does not know `δ` exactly but knows the calibration statistics `r̄`, `σ`
//! assumes a `κ̂` and uses `δ̂ = max(r̄ + κ̂σ, floor)`
//! ([`StealthyAttack::broadcast_from_stats`]); it stays unflagged by the κσ test at `κ`
//! whenever `ρ·δ̂ < δ`, e.g. `ρ < 1` and `κ̂ ≤ κ`.

use crate::error::DetectError;
use crate::threshold::Stats;

/// How far `‖u‖` may be from 1 for a drift direction.
pub const UNIT_TOLERANCE: f64 = 1e-9;

/// A stealthy attack's parameters, checked: the fraction `ρ` of the threshold and the unit
/// drift direction `u`.
#[derive(Debug, Clone, PartialEq)]
pub struct StealthyAttack {
    rho: f64,
    direction: Vec<f64>,
}

impl StealthyAttack {
    /// `rho` finite and `> 0`; `direction` non-empty with `|‖u‖ − 1| ≤ UNIT_TOLERANCE`.
    pub fn new(rho: f64, direction: &[f64]) -> Result<Self, DetectError> {
        if !(rho.is_finite() && rho > 0.0) {
            return Err(DetectError::out_of_range("rho", "finite and > 0", rho));
        }
        let norm = direction.iter().map(|u| u * u).sum::<f64>().sqrt();
        let off = (norm - 1.0).abs();
        if direction.is_empty() || off.is_nan() || off > UNIT_TOLERANCE {
            return Err(DetectError::out_of_range(
                "direction",
                format!("a unit vector (norm within {UNIT_TOLERANCE} of 1)"),
                norm,
            ));
        }
        Ok(Self {
            rho,
            direction: direction.to_vec(),
        })
    }

    /// `ρ`.
    pub fn rho(&self) -> f64 {
        self.rho
    }

    /// The drift direction `u`.
    pub fn direction(&self) -> &[f64] {
        &self.direction
    }

    /// Writes the broadcast `y = x̂ + ρδu` into `out` and returns the drift gained along
    /// `u` relative to the truthful value, `⟨y − truthful, u⟩`.
    ///
    /// `predicted` is the receiver's prediction `x̂_j[k]`, `delta` its threshold `δ_ij`
    /// (finite, `≥ 0`); `predicted`, `truthful` and `out` have the direction's dimension.
    pub fn broadcast(
        &self,
        predicted: &[f64],
        delta: f64,
        truthful: &[f64],
        out: &mut [f64],
    ) -> Result<f64, DetectError> {
        if !(delta.is_finite() && delta >= 0.0) {
            return Err(DetectError::out_of_range("delta", "finite and ≥ 0", delta));
        }
        let dim = self.direction.len();
        for (name, got) in [
            ("predicted", predicted.len()),
            ("truthful", truthful.len()),
            ("out", out.len()),
        ] {
            if got != dim {
                return Err(DetectError::LengthMismatch {
                    name,
                    expected: dim,
                    got,
                });
            }
        }
        let radius = self.rho * delta;
        let mut gain = 0.0;
        for c in 0..dim {
            out[c] = predicted[c] + radius * self.direction[c];
            gain += (out[c] - truthful[c]) * self.direction[c];
        }
        Ok(gain)
    }

    /// [`StealthyAttack::broadcast`] for an attacker who knows only the link's calibration
    /// statistics and assumes `κ̂ = assumed_kappa` (finite) and the threshold floor
    /// (finite, `≥ 0`): `δ̂ = max(r̄ + κ̂σ, floor)`.
    pub fn broadcast_from_stats(
        &self,
        predicted: &[f64],
        stats: &Stats,
        assumed_kappa: f64,
        floor: f64,
        truthful: &[f64],
        out: &mut [f64],
    ) -> Result<f64, DetectError> {
        if !assumed_kappa.is_finite() {
            return Err(DetectError::out_of_range(
                "assumed_kappa",
                "finite",
                assumed_kappa,
            ));
        }
        if !(floor.is_finite() && floor >= 0.0) {
            return Err(DetectError::out_of_range("floor", "finite and ≥ 0", floor));
        }
        let delta = stats.threshold(assumed_kappa, floor).max(0.0);
        self.broadcast(predicted, delta, truthful, out)
    }
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::residual::link_residual;
    use crate::sequential::{KappaSigma, ResidualDetector};

    fn unit(rng: &mut ChaCha8Rng, dim: usize) -> Vec<f64> {
        loop {
            let u: Vec<f64> = (0..dim).map(|_| rng.random::<f64>() - 0.5).collect();
            let n = u.iter().map(|x| x * x).sum::<f64>().sqrt();
            if n > 0.1 {
                return u.iter().map(|x| x / n).collect();
            }
        }
    }

    #[test]
    fn noise_free_kappa_sigma_never_flags_below_the_threshold_and_always_above() {
        let mut rng = ChaCha8Rng::seed_from_u64(29);
        // Noise-free: r̄ = σ = 0 and the floor is the threshold; and a noisy calibration.
        let links = [
            (
                Stats {
                    count: 100,
                    mean: 0.0,
                    std: 0.0,
                },
                1e-6,
            ),
            (
                Stats {
                    count: 100,
                    mean: 0.02,
                    std: 0.01,
                },
                0.0,
            ),
        ];
        for (stats, floor) in links {
            let mut ks = KappaSigma::new(3.0, floor).unwrap();
            let delta = stats.threshold(3.0, floor);
            for dim in 1..=3 {
                for _ in 0..500 {
                    let u = unit(&mut rng, dim);
                    let predicted: Vec<f64> = (0..dim)
                        .map(|_| 100.0 * (rng.random::<f64>() - 0.5))
                        .collect();
                    let mut y = vec![0.0; dim];
                    for rho in [0.1, 0.5, 0.9, 0.99, 0.999] {
                        let attack = StealthyAttack::new(rho, &u).unwrap();
                        // Truthful = predicted (exact predictor): the gain is ρδ.
                        let gain = attack
                            .broadcast(&predicted, delta, &predicted, &mut y)
                            .unwrap();
                        assert!((gain - rho * delta).abs() <= 1e-9 * delta.max(1.0));
                        let r = link_residual(&y, &predicted);
                        assert!((r - rho * delta).abs() <= 1e-6 * delta);
                        assert!(!ks.step(r, &stats), "ρ = {rho}: r = {r} > δ = {delta}");
                    }
                    for rho in [1.001, 1.01, 1.5, 3.0] {
                        let attack = StealthyAttack::new(rho, &u).unwrap();
                        attack
                            .broadcast(&predicted, delta, &predicted, &mut y)
                            .unwrap();
                        let r = link_residual(&y, &predicted);
                        assert!(ks.step(r, &stats), "ρ = {rho}: r = {r} ≤ δ = {delta}");
                    }
                }
            }
        }
    }

    #[test]
    fn the_broadcast_is_the_farthest_point_along_the_direction() {
        let u = [0.6, 0.8];
        let a = StealthyAttack::new(0.5, &u).unwrap();
        let mut y = [0.0; 2];
        // x̂ = (1, 1), δ = 2: y = x̂ + 1·u. Truthful (0, 0): gain ⟨(1.6, 1.8), u⟩ = 2.4.
        let gain = a.broadcast(&[1.0, 1.0], 2.0, &[0.0, 0.0], &mut y).unwrap();
        assert!((y[0] - 1.6).abs() < 1e-15 && (y[1] - 1.8).abs() < 1e-15);
        assert!((gain - 2.4).abs() < 1e-15);
        // An honest value already past the ball along u: negative gain.
        let gain = a.broadcast(&[1.0, 1.0], 2.0, &[4.0, 5.0], &mut y).unwrap();
        assert!(gain < 0.0);
    }

    #[test]
    fn the_statistics_variant_assumes_a_kappa() {
        let stats = Stats {
            count: 100,
            mean: 0.5,
            std: 0.25,
        };
        let a = StealthyAttack::new(0.9, &[1.0]).unwrap();
        let mut y = [0.0];
        // κ̂ = 2: δ̂ = 1, y = 0.9 + x̂.
        a.broadcast_from_stats(&[3.0], &stats, 2.0, 0.0, &[3.0], &mut y)
            .unwrap();
        assert!((y[0] - 3.9).abs() < 1e-15);
        // Against the receiver's κ = 3 (δ = 1.25) an attacker assuming κ̂ ≤ 3 stays hidden,
        // one overestimating κ̂ = 5 (δ̂ = 1.75, ρδ̂ = 1.575) is flagged.
        let mut ks = KappaSigma::new(3.0, 0.0).unwrap();
        for (kappa_hat, flagged) in [(0.0, false), (2.0, false), (3.0, false), (5.0, true)] {
            a.broadcast_from_stats(&[3.0], &stats, kappa_hat, 0.0, &[3.0], &mut y)
                .unwrap();
            let r = link_residual(&y, &[3.0]);
            assert_eq!(ks.step(r, &stats), flagged, "κ̂ = {kappa_hat}");
        }
        // The floor is assumed too: σ = 0 links.
        let zero = Stats {
            count: 100,
            mean: 0.0,
            std: 0.0,
        };
        a.broadcast_from_stats(&[0.0], &zero, 3.0, 1e-3, &[0.0], &mut y)
            .unwrap();
        assert!((y[0] - 0.9e-3).abs() < 1e-18);
    }

    #[test]
    fn parameters_are_checked() {
        let name = |e: DetectError| e.name();
        assert_eq!(name(StealthyAttack::new(0.0, &[1.0]).unwrap_err()), "rho");
        assert_eq!(
            name(StealthyAttack::new(f64::NAN, &[1.0]).unwrap_err()),
            "rho"
        );
        assert_eq!(
            StealthyAttack::new(0.5, &[1.0, 1.0])
                .unwrap_err()
                .to_string(),
            format!(
                "invalid parameter direction: must be a unit vector (norm within 0.000000001 \
                 of 1), got {}",
                2f64.sqrt()
            )
        );
        assert_eq!(
            name(StealthyAttack::new(0.5, &[]).unwrap_err()),
            "direction"
        );
        let a = StealthyAttack::new(0.5, &[0.0, 1.0]).unwrap();
        let mut y = [0.0; 2];
        assert_eq!(
            a.broadcast(&[0.0; 3], 1.0, &[0.0; 2], &mut y)
                .unwrap_err()
                .to_string(),
            "invalid parameter predicted: must have 2 coordinates, got 3"
        );
        assert_eq!(
            name(a.broadcast(&[0.0; 2], -1.0, &[0.0; 2], &mut y).unwrap_err()),
            "delta"
        );
        assert_eq!(
            name(a.broadcast(&[0.0; 2], 1.0, &[0.0; 1], &mut y).unwrap_err()),
            "truthful"
        );
        let stats = Stats {
            count: 1,
            mean: 0.0,
            std: 1.0,
        };
        assert_eq!(
            name(
                a.broadcast_from_stats(&[0.0; 2], &stats, f64::NAN, 0.0, &[0.0; 2], &mut y)
                    .unwrap_err()
            ),
            "assumed_kappa"
        );
    }
}
