//! The closed loop that the simulator runs under the SOSH oracle, in the simulator's own
//! absolute state X (not the paper's deviation model of [`crate::AttackedSystem`]).
//!
//! Each agent i updates x_i⁺ = x_i − Δt Σ_{j∼i} (x_i − y_j − d_ij), d_ij = p_i − p_j, where
//! every neighbour of an attacked agent a uses the hallucination y_a = f(x_a) = γx_a + Δ(x_a),
//! Δ(x) = (M/2)‖x‖x, computed from a's true state, and y_j = x_j otherwise:
//!
//! ```text
//! X⁺ = Φ(X) = X − Δt [(D ⊗ Iₙ) X − (A ⊗ Iₙ) Y(X) − (L ⊗ Iₙ) p]
//! ```
//!
//! Since f(0) = 0 and f′(0) = γI, the formation placed with the attacked agent at the origin
//! is an equilibrium when one agent is attacked, and the linearisation there is
//!
//! ```text
//! J(γ) = Γ + (γ − 1) B,   Γ = I − Δt (L ⊗ Iₙ),   B = Δt (A E_a ⊗ Iₙ)
//! ```
//!
//! E_a selecting the attacked columns; it does not depend on M or on the formation. At γ = 1
//! it is Γ, whose consensus mode has eigenvalue 1, so γ = 1 is always on the boundary: for
//! γ > 1 the hallucination amplifies the attacked agent's state around the loop. Writing
//! J(γ) = J₀ + γB with J₀ = Γ − B (neighbours ignore the attacked agent) puts the loop in the
//! form the paper's derivation needs: a Schur nominal part J₀ and an injected γB.

use faer::Mat;

use crate::StabilityError;
use crate::attack::{
    SearchOptions, Simulation, SimulationOptions, first_instability, initial_direction,
};
use crate::certificate::{Certificate, certify, injection_bounds};
use crate::network::Network;
use crate::spectral::{spectral_norm, spectral_radius};

/// The simulated oracle loop of one network, step size and attacked set.
#[derive(Debug, Clone)]
pub struct OracleLoop {
    /// Γ = I − Δt (L ⊗ Iₙ).
    nominal: Mat<f64>,
    /// B = Δt (A E_a ⊗ Iₙ).
    injection: Mat<f64>,
    /// Adjacency as neighbour lists, for the nonlinear step.
    neighbours: Vec<Vec<usize>>,
    attacked: Vec<bool>,
    dt: f64,
    dim: usize,
}

/// The paper's bound applied to the simulated loop, and the loop's own spectral facts.
#[derive(Debug, Clone)]
pub struct LoopReport {
    /// γ of the report.
    pub gamma: f64,
    /// ρ(J(γ)), the simulated loop's linearisation at its equilibrium.
    pub rho: f64,
    /// The smallest γ > 0 with ρ(J(γ)) ≥ 1 (`None` if none up to the search's γ_max).
    pub gamma_star: Option<f64>,
    /// λ_max(Q) of J(γ)ᵀQJ(γ) − Q = −αI when ρ(J(γ)) < 1: a Lyapunov certificate of the
    /// simulated loop at this γ (`None` when it is not Schur).
    pub lyapunov: Option<Certificate>,
    /// ρ(J₀), the loop without the attacked agent's influence.
    pub rho_disconnected: f64,
    /// ‖B‖₂.
    pub injection_norm: f64,
    /// The paper's condition in the loop's own terms, γ < √(α/λ_max(Q₀)) / ‖B‖₂ with
    /// J₀ᵀQ₀J₀ − Q₀ = −αI: the cross term dropped as in the paper, so not a proof.
    pub gamma_cert_paper_form: Option<f64>,
    /// A proven sufficient condition, the cross term kept (triangle inequality in ‖·‖_Q₀):
    /// γ < (1 − √(1 − α/λ_max(Q₀))) / (√κ(Q₀) ‖B‖₂).
    pub gamma_cert_cross_term: Option<f64>,
}

impl OracleLoop {
    /// The loop of `network` at step size `dt` with `attacked` agents using the oracle.
    pub fn new(network: &Network, dt: f64, attacked: &[usize]) -> Result<Self, StabilityError> {
        let n_agents = network.n_agents();
        let dim = network.dim();
        let mut is_attacked = vec![false; n_agents];
        for &a in attacked {
            if a >= n_agents {
                return Err(StabilityError::AgentOutOfRange { agent: a, n_agents });
            }
            is_attacked[a] = true;
        }
        let mut neighbours = vec![Vec::new(); n_agents];
        for &(i, j) in network.edges() {
            neighbours[i].push(j);
            neighbours[j].push(i);
        }
        let s = network.state_dim();
        let mut injection = Mat::<f64>::zeros(s, s);
        for (i, list) in neighbours.iter().enumerate() {
            for &j in list.iter().filter(|&&j| is_attacked[j]) {
                for c in 0..dim {
                    injection[(i * dim + c, j * dim + c)] = dt;
                }
            }
        }
        Ok(Self {
            nominal: network.nominal_closed_loop(dt),
            injection,
            neighbours,
            attacked: is_attacked,
            dt,
            dim,
        })
    }

    /// The linearisation J(γ) = Γ + (γ − 1)B at the equilibrium (see the module docs).
    pub fn linearisation(&self, gamma: f64) -> Mat<f64> {
        &self.nominal + faer::Scale(gamma - 1.0) * &self.injection
    }

    /// ρ(J(γ)).
    pub fn rho(&self, gamma: f64) -> Result<f64, StabilityError> {
        spectral_radius(self.linearisation(gamma).as_ref())
    }

    /// The boundary: the smallest γ > 0 with ρ(J(γ)) ≥ 1, by scan and bisection.
    pub fn gamma_star(&self, opts: SearchOptions) -> Result<Option<f64>, StabilityError> {
        if !self.attacked.iter().any(|&a| a) {
            return Ok(None);
        }
        first_instability(|g| self.rho(g), opts)
    }

    /// One step Φ(X) of the simulator's update (true states, oracle hallucinations).
    ///
    /// # Panics
    /// If `x` or `p` is not N n long.
    pub fn step(&self, x: &[f64], p: &[f64], gamma: f64, m: f64) -> Vec<f64> {
        let d = self.dim;
        assert_eq!(x.len(), self.neighbours.len() * d, "state length");
        assert_eq!(p.len(), x.len(), "formation length");
        // What each agent's neighbours use in its place.
        let mut y = x.to_vec();
        for (a, block) in y.chunks_exact_mut(d).enumerate() {
            if self.attacked[a] {
                let norm = block.iter().map(|v| v * v).sum::<f64>().sqrt();
                block.iter_mut().for_each(|v| *v *= gamma + 0.5 * m * norm);
            }
        }
        let mut out = x.to_vec();
        for (i, list) in self.neighbours.iter().enumerate() {
            for c in 0..d {
                let xi = x[i * d + c];
                let u: f64 = list
                    .iter()
                    .map(|&j| xi - y[j * d + c] - (p[i * d + c] - p[j * d + c]))
                    .sum();
                out[i * d + c] = xi - self.dt * u;
            }
        }
        out
    }

    /// The equilibrium of one attacked agent `a`: the formation `p` placed with `a` at the
    /// origin (f(0) = 0, so its neighbours see its true state there). `None` unless exactly
    /// one agent is attacked: with several, the equilibrium is not a formation.
    pub fn equilibrium(&self, p: &[f64]) -> Option<Vec<f64>> {
        let mut attacked = self.attacked.iter().enumerate().filter(|(_, a)| **a);
        let (a, _) = attacked.next()?;
        if attacked.next().is_some() {
            return None;
        }
        let d = self.dim;
        let origin = p[a * d..(a + 1) * d].to_vec();
        Some(
            p.iter()
                .enumerate()
                .map(|(k, v)| v - origin[k % d])
                .collect(),
        )
    }

    /// Iterates the simulator's update [`OracleLoop::step`] from the equilibrium of
    /// [`OracleLoop::equilibrium`] displaced by a fixed pseudo-random vector of norm
    /// `opts.initial_norm`, and fits the decay rate of the displacement as
    /// [`crate::AttackedSystem::simulate`] does. `None` without a known equilibrium.
    pub fn simulate(
        &self,
        p: &[f64],
        gamma: f64,
        m: f64,
        opts: SimulationOptions,
    ) -> Option<Simulation> {
        let eq = self.equilibrium(p)?;
        let mut w = initial_direction(eq.len(), opts.seed);
        let scale = opts.initial_norm / w.iter().map(|x| x * x).sum::<f64>().sqrt();
        let mut x: Vec<f64> = eq.iter().zip(&w).map(|(e, w)| e + scale * w).collect();
        let v0 = opts.initial_norm * opts.initial_norm;
        let mut v = vec![v0];
        let mut diverged = false;
        for _ in 0..opts.steps {
            x = self.step(&x, p, gamma, m);
            w = x.iter().zip(&eq).map(|(x, e)| x - e).collect();
            let vk: f64 = w.iter().map(|x| x * x).sum();
            v.push(vk);
            if !vk.is_finite() || vk.sqrt() > opts.divergence_bound {
                diverged = true;
                break;
            }
            // The equilibrium is O(‖p‖), so round-off floors ‖x − X*‖ near 1e-16 ‖p‖: stop
            // well above it, after ‖w‖ fell by 1e8.
            if vk < 1e-16 * v0 {
                break;
            }
        }
        Some(Simulation::fit(v, diverged))
    }

    /// The analysis at `gamma`: radius, boundary, the loop's Lyapunov certificate and the
    /// paper's bound in the loop's terms, with Lyapunov scale `alpha`.
    pub fn report(
        &self,
        gamma: f64,
        alpha: f64,
        search: SearchOptions,
    ) -> Result<LoopReport, StabilityError> {
        let j = self.linearisation(gamma);
        let rho = spectral_radius(j.as_ref())?;
        let lyapunov = if rho < 1.0 {
            Some(certify(j.as_ref(), alpha)?)
        } else {
            None
        };
        let j0 = &self.nominal - &self.injection;
        let rho_disconnected = spectral_radius(j0.as_ref())?;
        let injection_norm = spectral_norm(self.injection.as_ref())?;
        let (paper, cross) = if rho_disconnected < 1.0 {
            injection_bounds(j0.as_ref(), injection_norm, alpha)?
        } else {
            (None, None)
        };
        Ok(LoopReport {
            gamma,
            rho,
            gamma_star: self.gamma_star(search)?,
            lyapunov,
            rho_disconnected,
            injection_norm,
            gamma_cert_paper_form: paper,
            gamma_cert_cross_term: cross,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn complete(n: usize) -> Network {
        let edges: Vec<(usize, usize)> = (0..n)
            .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
            .collect();
        Network::from_edges(n, &edges, 2).unwrap()
    }

    /// The linearisation is the Jacobian of the nonlinear step at the equilibrium (finite
    /// differences), and the formation with the attacked agent at the origin is a fixed point.
    #[test]
    fn linearisation_is_the_jacobian_of_the_step_at_the_equilibrium() {
        let net =
            Network::from_edges(5, &[(0, 1), (1, 2), (2, 3), (3, 4), (4, 0), (0, 2)], 2).unwrap();
        let lp = OracleLoop::new(&net, 0.1, &[2]).unwrap();
        let mut p: Vec<f64> = (0..10).map(|k| (k as f64 * 0.7).sin()).collect();
        let (a0, a1) = (p[4], p[5]);
        for i in 0..5 {
            p[2 * i] -= a0;
            p[2 * i + 1] -= a1;
        }
        let (gamma, m) = (0.4, 0.5);
        let fixed = lp.step(&p, &p, gamma, m);
        assert!(fixed.iter().zip(&p).all(|(a, b)| (a - b).abs() < 1e-15));
        let j = lp.linearisation(gamma);
        let h = 1e-7;
        for col in 0..10 {
            let mut x = p.clone();
            x[col] += h;
            let fx = lp.step(&x, &p, gamma, m);
            for row in 0..10 {
                let fd = (fx[row] - p[row]) / h;
                assert!((fd - j[(row, col)]).abs() < 1e-6, "({row}, {col})");
            }
        }
    }

    /// K5, Δt = 0.05: the simulated loop's boundary is γ = 1 exactly; K5, Δt = 0.38, γ = 0.3
    /// (where the theory model diverges) has radius 0.9.
    #[test]
    fn boundary_is_one_and_the_counterexample_is_stable() {
        let lp = OracleLoop::new(&complete(5), 0.05, &[2]).unwrap();
        let star = lp.gamma_star(SearchOptions::default()).unwrap().unwrap();
        assert!((star - 1.0).abs() < 1e-6, "{star}");
        assert!(lp.rho(0.95).unwrap() < 1.0 && lp.rho(1.05).unwrap() > 1.0);
        let lp = OracleLoop::new(&complete(5), 0.38, &[2]).unwrap();
        assert!((lp.rho(0.3).unwrap() - 0.9).abs() < 1e-9);
    }

    /// ‖B‖₂ = Δt √deg(a) for one attacked agent, and the bounds scale as the certificate of J₀.
    #[test]
    fn injection_norm_and_bounds() {
        let lp = OracleLoop::new(&complete(5), 0.05, &[2]).unwrap();
        let r = lp.report(0.3, 1.0, SearchOptions::default()).unwrap();
        assert!((r.injection_norm - 0.05 * 2.0).abs() < 1e-12);
        let cross = r.gamma_cert_cross_term.unwrap();
        let paper = r.gamma_cert_paper_form.unwrap();
        // The proven bound lies below the true boundary; the paper's form need not.
        assert!(cross < r.gamma_star.unwrap());
        assert!(paper > cross);
        let q = r.lyapunov.unwrap();
        assert!(q.residual < 1e-10);
    }

    /// The nonlinear loop decays at ρ(J(γ)) near its equilibrium, and grows beyond γ = 1.
    #[test]
    fn simulated_decay_matches_the_radius() {
        let lp = OracleLoop::new(&complete(5), 0.05, &[2]).unwrap();
        let p: Vec<f64> = (0..10).map(|k| k as f64 * 0.3).collect();
        let opts = SimulationOptions {
            steps: 4000,
            ..SimulationOptions::default()
        };
        for gamma in [0.3, 0.9] {
            let sim = lp.simulate(&p, gamma, 0.5, opts).unwrap();
            let rho = lp.rho(gamma).unwrap();
            assert!(
                !sim.diverged && (sim.decay_rate - rho).abs() < 1e-4,
                "{gamma}: {} vs {rho}, {} steps",
                sim.decay_rate,
                sim.v.len()
            );
        }
        let sim = lp.simulate(&p, 1.2, 0.0, opts).unwrap();
        assert!(sim.diverged);
        assert!(
            OracleLoop::new(&complete(5), 0.05, &[1, 2])
                .unwrap()
                .equilibrium(&p)
                .is_none()
        );
    }
}
