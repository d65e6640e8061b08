//! `[dynamics]`: the agents' model. Single integrators (the paper's
//! `x[k+1] = x[k] − Δt·u[k]`) or double integrators with velocity damping.
//!
//! A double integrator keeps a velocity `v_i` (zero at `k = 0`) and broadcasts its position;
//! the control input `u_i` of every method is unchanged and acts as an acceleration, with the
//! semi-implicit Euler update
//!
//! ```text
//! v_i[k+1] = v_i[k] − Δt (u_i[k] + k_v v_i[k])
//! x_i[k+1] = x_i[k] + Δt v_i[k+1]
//! ```
//!
//! Attack-free, in the Laplacian's eigenbasis each mode `λ` evolves by
//!
//! ```text
//! M(λ) = [ 1 − Δt²λ   Δt(1 − Δt k_v) ]      trace 2 − Δt k_v − Δt²λ,
//!        [ −Δt λ      1 − Δt k_v     ]      determinant 1 − Δt k_v,
//! ```
//!
//! so (Jury's conditions) every mode `λ > 0` decays exactly when `0 < Δt k_v < 2` and
//! `Δt² λ < 4 − 2 Δt k_v`; the check uses `λ_max(L)` ([`double_integrator_radius`] gives
//! the spectral radius itself). At rest (`v = 0`) the update is at equilibrium exactly where
//! `u = 0`, the single integrator's equilibrium, so constant attacks settle at the same
//! formation error.

use crate::spec::{ConfigError, DynamicsKindSpec, DynamicsSpec};

/// The checked model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Dynamics {
    /// Single integrators.
    Single,
    /// Double integrators with damping `k_v > 0`.
    Double {
        /// Velocity damping gain.
        k_v: f64,
    },
}

impl Dynamics {
    /// Checks `dynamics.k_v` (required, finite and `> 0`, for double integrators only).
    pub fn from_spec(spec: &DynamicsSpec) -> Result<Dynamics, ConfigError> {
        match (spec.kind, spec.k_v) {
            (DynamicsKindSpec::Single, None) => Ok(Dynamics::Single),
            (DynamicsKindSpec::Single, Some(_)) => Err(ConfigError::new(
                "dynamics.k_v",
                "only used by kind = \"double\"",
            )),
            (DynamicsKindSpec::Double, None) => Err(ConfigError::new(
                "dynamics.k_v",
                "required for kind = \"double\" (finite and > 0)",
            )),
            (DynamicsKindSpec::Double, Some(k)) if k.is_finite() && k > 0.0 => {
                Ok(Dynamics::Double { k_v: k })
            }
            (DynamicsKindSpec::Double, Some(k)) => Err(ConfigError::new(
                "dynamics.k_v",
                format!("must be finite and > 0, got {k}"),
            )),
        }
    }
}

/// Spectral radius of the attack-free double-integrator update `M(λ)` for one Laplacian
/// eigenvalue `λ`.
pub fn double_integrator_radius(dt: f64, k_v: f64, lambda: f64) -> f64 {
    let t = 2.0 - dt * k_v - dt * dt * lambda;
    let d = 1.0 - dt * k_v;
    let disc = t * t - 4.0 * d;
    if disc >= 0.0 {
        let s = disc.sqrt();
        ((t + s) / 2.0).abs().max(((t - s) / 2.0).abs())
    } else {
        // Complex pair: |μ|² = det.
        d.abs().sqrt()
    }
}

/// Spectral radius of `M(λ)` for a complex eigenvalue `λ = re + i·im` (a digraph's
/// Laplacian): the larger modulus of the roots of `μ² − tμ + d` with the complex trace
/// `t = 2 − Δt k_v − Δt²λ` and the real determinant `d = 1 − Δt k_v`. Equals
/// [`double_integrator_radius`] for `im = 0`.
pub fn double_integrator_radius_complex(dt: f64, k_v: f64, re: f64, im: f64) -> f64 {
    let t = (2.0 - dt * k_v - dt * dt * re, -dt * dt * im);
    let d = 1.0 - dt * k_v;
    // The discriminant t² − 4d and its principal square root.
    let disc = (t.0 * t.0 - t.1 * t.1 - 4.0 * d, 2.0 * t.0 * t.1);
    let modulus = disc.0.hypot(disc.1);
    let s_re = ((modulus + disc.0) / 2.0).max(0.0).sqrt();
    let s_im = ((modulus - disc.0) / 2.0).max(0.0).sqrt().copysign(disc.1);
    let root = |sign: f64| ((t.0 + sign * s_re) / 2.0).hypot((t.1 + sign * s_im) / 2.0);
    root(1.0).max(root(-1.0))
}

/// The warning for an unstable double-integrator update, if `Δt`, `k_v` and `λ_max(L)` make
/// one (see the module's stability conditions).
pub fn double_integrator_warning(dt: f64, k_v: f64, lambda_max: f64) -> Option<String> {
    let rho = double_integrator_radius(dt, k_v, lambda_max);
    (rho >= 1.0).then(|| {
        format!(
            "dynamics: the attack-free double-integrator update is unstable (spectral radius {rho:.6} at λ_max(L) = {lambda_max:.6}; it needs 0 < Δt·k_v < 2 and Δt²·λ_max < 4 − 2Δt·k_v)"
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The spectral radius of the 2×2 matrix by power iteration, independent of the formula.
    fn radius_by_iteration(dt: f64, k_v: f64, lambda: f64) -> f64 {
        let m = [
            [1.0 - dt * dt * lambda, dt * (1.0 - dt * k_v)],
            [-dt * lambda, 1.0 - dt * k_v],
        ];
        let mut v = [1.0, 0.3];
        let mut growth = 1.0;
        let steps = 4000;
        let mut log_norm = 0.0;
        for _ in 0..steps {
            let w = [
                m[0][0] * v[0] + m[0][1] * v[1],
                m[1][0] * v[0] + m[1][1] * v[1],
            ];
            growth = (w[0] * w[0] + w[1] * w[1]).sqrt();
            log_norm += growth.ln();
            v = [w[0] / growth, w[1] / growth];
        }
        let _ = growth;
        (log_norm / steps as f64).exp()
    }

    #[test]
    fn the_closed_form_radius_matches_the_iterated_matrix() {
        for (dt, k_v, lambda) in [
            (0.05, 2.0, 5.0),
            (0.05, 0.5, 5.0),
            (0.1, 1.0, 20.0),
            (0.5, 3.0, 10.0),
            (0.3, 1.0, 1.0),
        ] {
            let a = double_integrator_radius(dt, k_v, lambda);
            let b = radius_by_iteration(dt, k_v, lambda);
            assert!((a - b).abs() < 2e-3, "{dt} {k_v} {lambda}: {a} vs {b}");
        }
    }

    /// The complex-eigenvalue radius by power iteration on the complex 2×2 matrix.
    fn complex_radius_by_iteration(dt: f64, k_v: f64, lambda: (f64, f64)) -> f64 {
        type C = (f64, f64);
        let mul = |a: C, b: C| (a.0 * b.0 - a.1 * b.1, a.0 * b.1 + a.1 * b.0);
        let add = |a: C, b: C| (a.0 + b.0, a.1 + b.1);
        let m = [
            [
                (1.0 - dt * dt * lambda.0, -dt * dt * lambda.1),
                (dt * (1.0 - dt * k_v), 0.0),
            ],
            [(-dt * lambda.0, -dt * lambda.1), (1.0 - dt * k_v, 0.0)],
        ];
        let mut v: [C; 2] = [(1.0, 0.2), (0.3, -0.1)];
        let steps = 4000;
        let mut log_norm = 0.0;
        for _ in 0..steps {
            let w = [
                add(mul(m[0][0], v[0]), mul(m[0][1], v[1])),
                add(mul(m[1][0], v[0]), mul(m[1][1], v[1])),
            ];
            let norm = (w[0].0.powi(2) + w[0].1.powi(2) + w[1].0.powi(2) + w[1].1.powi(2)).sqrt();
            log_norm += norm.ln();
            v = [
                (w[0].0 / norm, w[0].1 / norm),
                (w[1].0 / norm, w[1].1 / norm),
            ];
        }
        (log_norm / steps as f64).exp()
    }

    #[test]
    fn the_complex_radius_matches_the_iterated_matrix_and_the_real_one() {
        for (dt, k_v, lambda) in [
            (0.05, 2.0, (5.0, 3.0)),
            (0.1, 1.0, (1.5, -0.87)),
            (0.3, 1.0, (1.0, 1.0)),
            (0.5, 3.0, (10.0, 4.0)),
            (0.4, 0.5, (2.0, -6.0)),
        ] {
            let a = double_integrator_radius_complex(dt, k_v, lambda.0, lambda.1);
            let b = complex_radius_by_iteration(dt, k_v, lambda);
            assert!((a - b).abs() < 2e-3, "{dt} {k_v} {lambda:?}: {a} vs {b}");
        }
        for (dt, k_v, lambda) in [(0.05, 2.0, 5.0), (0.5, 3.0, 10.0), (0.3, 1.0, 1.0)] {
            let a = double_integrator_radius_complex(dt, k_v, lambda, 0.0);
            let b = double_integrator_radius(dt, k_v, lambda);
            assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        }
    }

    #[test]
    fn the_warning_follows_jurys_conditions() {
        // Δt²λ = 4 − 2Δt k_v is the boundary.
        let (dt, k_v) = (0.1, 5.0);
        let boundary = (4.0 - 2.0 * dt * k_v) / (dt * dt);
        assert!(double_integrator_warning(dt, k_v, boundary * 0.99).is_none());
        assert!(double_integrator_warning(dt, k_v, boundary * 1.01).is_some());
        assert!(
            double_integrator_warning(0.5, 4.5, 1.0).is_some(),
            "Δt k_v > 2"
        );
    }

    #[test]
    fn k_v_is_checked() {
        let spec = |kind, k_v| DynamicsSpec { kind, k_v };
        assert_eq!(
            Dynamics::from_spec(&spec(DynamicsKindSpec::Double, Some(2.0))).unwrap(),
            Dynamics::Double { k_v: 2.0 }
        );
        for (s, msg) in [
            (
                spec(DynamicsKindSpec::Double, None),
                "dynamics.k_v: required for kind = \"double\" (finite and > 0)",
            ),
            (
                spec(DynamicsKindSpec::Double, Some(-1.0)),
                "dynamics.k_v: must be finite and > 0, got -1",
            ),
            (
                spec(DynamicsKindSpec::Single, Some(1.0)),
                "dynamics.k_v: only used by kind = \"double\"",
            ),
        ] {
            assert_eq!(Dynamics::from_spec(&s).unwrap_err().to_string(), msg);
        }
    }
}
