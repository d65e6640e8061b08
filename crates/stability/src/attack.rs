//! The attacked theory dynamics in deviation coordinates z = X − p:
//! z[k+1] = Γ z − P f(z), f(z) = γ z + Δ(z), Δ(z)_a = (M/2) ‖z_a‖ z_a on each attacked block a.
//!
//! Its linearisation at z = 0 is Γ − γP. At γ = 0 it is Γ, whose consensus (translation) mode
//! 1 ⊗ v has eigenvalue 1: the attack term is the only thing anchoring absolute position, so
//! the whole z can only decay for γ > 0.

use faer::Mat;

use crate::StabilityError;
use crate::network::Network;
use crate::spectral::spectral_radius;

/// Options of the γ* search.
#[derive(Debug, Clone, Copy)]
pub struct SearchOptions {
    /// Upper end of the scanned γ range (γ* ≤ 2 whenever P ≠ 0, since (Γ − γP)_aa ≤ 1 − γ).
    pub gamma_max: f64,
    /// Number of scan points in (0, gamma_max].
    pub scan_points: usize,
    /// Bisection tolerance on γ.
    pub tolerance: f64,
}

impl Default for SearchOptions {
    fn default() -> Self {
        SearchOptions {
            gamma_max: 2.5,
            scan_points: 250,
            tolerance: 1e-9,
        }
    }
}

/// Result of simulating the attacked dynamics.
#[derive(Debug, Clone)]
pub struct Simulation {
    /// `V[k] = ‖z[k]‖²` for the steps simulated.
    pub v: Vec<f64>,
    /// Per-step contraction factor of ‖z‖, `(V[K]/V[K₀])^{1/(2(K−K₀))}` with K the last step
    /// (or the first with ‖z‖ > `10‖z[0]‖`) and K₀ = K/2; comparable with ρ(Γ − γP).
    pub decay_rate: f64,
    /// Whether ‖z‖ left the divergence bound (or became non-finite).
    pub diverged: bool,
}

/// Options of [`AttackedSystem::simulate`].
#[derive(Debug, Clone, Copy)]
pub struct SimulationOptions {
    /// Maximum number of steps K.
    pub steps: usize,
    /// `‖z[0]‖` (the direction is a fixed pseudo-random vector seeded by `seed`).
    pub initial_norm: f64,
    /// Seed of the initial direction.
    pub seed: u64,
    /// ‖z‖ above this counts as diverged.
    pub divergence_bound: f64,
}

impl Default for SimulationOptions {
    fn default() -> Self {
        SimulationOptions {
            steps: 2000,
            initial_norm: 1e-3,
            seed: 1,
            divergence_bound: 1.0,
        }
    }
}

/// Γ and P of the attacked network, with the attacked agent list.
#[derive(Debug, Clone)]
pub struct AttackedSystem {
    gamma: Mat<f64>,
    /// Γ row-major, for the simulation's matrix–vector products.
    gamma_rows: Vec<f64>,
    selector: Mat<f64>,
    attacked: Vec<usize>,
    dim: usize,
}

impl AttackedSystem {
    /// The attacked system of `network` at step size `dt` with agents `attacked` compromised.
    pub fn new(
        network: &Network,
        dt: f64,
        attacked: &[usize],
    ) -> Result<AttackedSystem, StabilityError> {
        let selector = network.selector(attacked)?;
        let mut attacked = attacked.to_vec();
        attacked.sort_unstable();
        attacked.dedup();
        let gamma = network.nominal_closed_loop(dt);
        let n = gamma.nrows();
        let gamma_rows = (0..n * n).map(|k| gamma[(k / n, k % n)]).collect();
        Ok(AttackedSystem {
            gamma,
            gamma_rows,
            selector,
            attacked,
            dim: network.dim(),
        })
    }

    /// The nominal closed loop Γ.
    pub fn nominal(&self) -> &Mat<f64> {
        &self.gamma
    }

    /// The selector P.
    pub fn selector(&self) -> &Mat<f64> {
        &self.selector
    }

    /// Attacked agents, sorted and deduplicated.
    pub fn attacked(&self) -> &[usize] {
        &self.attacked
    }

    /// The linearisation Γ − γP at z = 0.
    pub fn linearisation(&self, gamma: f64) -> Mat<f64> {
        &self.gamma - faer::Scale(gamma) * &self.selector
    }

    /// ρ(Γ − γP).
    pub fn rho_linear(&self, gamma: f64) -> Result<f64, StabilityError> {
        spectral_radius(self.linearisation(gamma).as_ref())
    }

    /// The empirical boundary γ*: the smallest γ > 0 with ρ(Γ − γP) ≥ 1, found by a scan over
    /// (0, γ_max] and bisection of the first sign change. `None` if there is no attacked agent
    /// (ρ = 1 for every γ) or the scan finds no instability up to γ_max. Returns values close to
    /// 0 when the system is unstable for every γ > 0 (e.g. Δt ≥ 2/λ_max(L)).
    pub fn gamma_star(&self, opts: SearchOptions) -> Result<Option<f64>, StabilityError> {
        if self.attacked.is_empty() {
            return Ok(None);
        }
        first_instability(|g| self.rho_linear(g), opts)
    }

    /// One step z ↦ Γz − P(γz + Δ(z)) with Δ(z)_a = (M/2)‖z_a‖ z_a.
    ///
    /// # Panics
    /// If `z.len()` differs from N n.
    pub fn step(&self, z: &[f64], gamma: f64, m: f64) -> Vec<f64> {
        let n = self.gamma.nrows();
        assert_eq!(z.len(), n, "state length");
        let mut out: Vec<f64> = self
            .gamma_rows
            .chunks_exact(n)
            .map(|row| row.iter().zip(z).map(|(g, x)| g * x).sum())
            .collect();
        for &a in &self.attacked {
            let block = &z[a * self.dim..(a + 1) * self.dim];
            let norm = block.iter().map(|x| x * x).sum::<f64>().sqrt();
            for c in 0..self.dim {
                let x = block[c];
                out[a * self.dim + c] -= gamma * x + 0.5 * m * norm * x;
            }
        }
        out
    }

    /// Simulates from a fixed pseudo-random `z[0]` and fits the decay rate of ‖z‖.
    ///
    /// The run stops early when ‖z‖ falls below `1e-12 ‖z[0]‖` (the fit then uses the steps done)
    /// or exceeds the divergence bound.
    pub fn simulate(&self, gamma: f64, m: f64, opts: SimulationOptions) -> Simulation {
        let n = self.gamma.nrows();
        let mut z = initial_direction(n, opts.seed);
        let scale = opts.initial_norm / z.iter().map(|x| x * x).sum::<f64>().sqrt();
        z.iter_mut().for_each(|x| *x *= scale);
        let v0 = opts.initial_norm * opts.initial_norm;
        let mut v = vec![v0];
        let mut diverged = false;
        for _ in 0..opts.steps {
            z = self.step(&z, gamma, m);
            let vk: f64 = z.iter().map(|x| x * x).sum();
            v.push(vk);
            if !vk.is_finite() || vk.sqrt() > opts.divergence_bound {
                diverged = true;
                break;
            }
            if vk < 1e-24 * v0 {
                break;
            }
        }
        Simulation::fit(v, diverged)
    }
}

impl Simulation {
    /// The decay rate of `v` (`V[k] = ‖z[k]‖²`, `v[0]` the start): fitted on the second half of
    /// the run, but only while ‖z‖ ≤ 10 ‖z₀‖, since a growing run is soon dominated by Δ and
    /// the rate should describe the local dynamics.
    pub(crate) fn fit(v: Vec<f64>, diverged: bool) -> Simulation {
        let v0 = v[0];
        let k = v
            .iter()
            .position(|&x| x > 100.0 * v0)
            .unwrap_or(v.len() - 1)
            .max(1)
            .min(v.len() - 1);
        let k0 = k / 2;
        let decay_rate = if k > k0 && v[k0] > 0.0 && v[k].is_finite() {
            (v[k] / v[k0]).powf(1.0 / (2.0 * (k - k0) as f64))
        } else if diverged {
            f64::INFINITY
        } else {
            f64::NAN
        };
        Simulation {
            v,
            decay_rate,
            diverged,
        }
    }
}

/// The smallest γ in (0, γ_max] with `rho(γ) ≥ 1`: scan, then bisect the first stable →
/// unstable transition (the point before the first scan point is γ = 0). `None` if every scan
/// point is stable.
pub fn first_instability(
    rho: impl Fn(f64) -> Result<f64, StabilityError>,
    opts: SearchOptions,
) -> Result<Option<f64>, StabilityError> {
    if opts.gamma_max.is_nan() || opts.gamma_max <= 0.0 || opts.scan_points == 0 {
        return Err(StabilityError::InvalidParameter {
            name: "search",
            reason: "gamma_max must be > 0 and scan_points >= 1".into(),
        });
    }
    let mut lo = 0.0;
    for i in 1..=opts.scan_points {
        let g = opts.gamma_max * i as f64 / opts.scan_points as f64;
        if rho(g)? >= 1.0 {
            let mut hi = g;
            while hi - lo > opts.tolerance {
                let mid = 0.5 * (lo + hi);
                if rho(mid)? >= 1.0 { hi = mid } else { lo = mid }
            }
            return Ok(Some(0.5 * (lo + hi)));
        }
        lo = g;
    }
    Ok(None)
}

/// A fixed pseudo-random vector with entries in [−1, 1) (splitmix64), so runs are reproducible
/// without a random-number dependency.
pub(crate) fn initial_direction(len: usize, seed: u64) -> Vec<f64> {
    let mut state = seed;
    (0..len)
        .map(|_| {
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut x = state;
            x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            x ^= x >> 31;
            (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        })
        .collect()
}
