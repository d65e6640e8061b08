//! The paper's stability analysis applied to an experiment config: a [`Case`] (network, step
//! size, attacked set) built from the config and the [`Theory`] parameters of the attacked
//! dynamics (γ, M, α, the simulated decay), for `sosh stability` and stability sweeps.
//!
//! The analysis itself is `sosh-stability`'s, which knows nothing of configs or of the
//! simulator; this module only maps one onto the other.

use serde::Deserialize;
use sosh_stability::{
    Analysis, AttackedSystem, Network, SearchOptions, SimulationOptions, StabilityError, analyse,
};

use crate::config::{ConfigError, ExperimentConfig, MethodSpec};

/// A stability case that cannot be built or analysed.
#[derive(Debug, thiserror::Error)]
pub enum TheoryError {
    /// A config value the analysis cannot use.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The analysis failed (e.g. an eigen-solver did not converge).
    #[error("stability analysis")]
    Stability(#[from] StabilityError),
}

/// Parameters of the attacked theory dynamics that are not part of the experiment schema.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Theory {
    /// Linear gain γ of the hallucination f(x) = γx + Δ(x).
    pub gamma: f64,
    /// Curvature bound M of Δ, ‖Δ(x)‖ ≤ (M/2)‖x‖².
    pub m: f64,
    /// Lyapunov scale α.
    #[serde(default = "default_alpha")]
    pub alpha: f64,
    /// If set, Δt = dt_fraction · 2/λ_max(L) replaces the config's dt.
    #[serde(default)]
    pub dt_fraction: Option<f64>,
    /// ‖z[0]‖ of the simulated decay.
    #[serde(default = "default_initial_norm")]
    pub initial_norm: f64,
    /// Steps of the simulated decay.
    #[serde(default = "default_steps")]
    pub steps: usize,
    /// Seed of the initial direction.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// ‖z‖ above this counts as diverged (keep it O(1): beyond it Δ dominates and the fitted
    /// rate no longer measures the local dynamics).
    #[serde(default = "default_divergence_norm")]
    pub divergence_norm: f64,
}

fn default_alpha() -> f64 {
    1.0
}
fn default_initial_norm() -> f64 {
    1e-3
}
fn default_divergence_norm() -> f64 {
    1.0
}
fn default_steps() -> usize {
    2000
}
fn default_seed() -> u64 {
    1
}

impl Theory {
    /// γ and M from the first `sosh_oracle` method of `cfg` (0.3 and 0.5 if there is none).
    pub fn from_config(cfg: &ExperimentConfig) -> Theory {
        let (gamma, m) = cfg
            .method
            .iter()
            .find_map(|m| match m {
                MethodSpec::SoshOracle { gamma, m } => Some((*gamma, *m)),
                _ => None,
            })
            .unwrap_or((0.3, 0.5));
        Theory {
            gamma,
            m,
            alpha: default_alpha(),
            dt_fraction: None,
            initial_norm: default_initial_norm(),
            steps: default_steps(),
            seed: default_seed(),
            divergence_norm: default_divergence_norm(),
        }
    }

    /// Checks the domains, naming the offending key under `prefix`.
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        let check = |name: &str, ok: bool, want: &str, v: f64| {
            if ok {
                Ok(())
            } else {
                Err(ConfigError::new(
                    format!("{prefix}.{name}"),
                    format!("must be {want}, got {v}"),
                ))
            }
        };
        let nonneg = |v: f64| v.is_finite() && v >= 0.0;
        let pos = |v: f64| v.is_finite() && v > 0.0;
        check("gamma", nonneg(self.gamma), "finite and >= 0", self.gamma)?;
        check("m", nonneg(self.m), "finite and >= 0", self.m)?;
        check("alpha", pos(self.alpha), "finite and > 0", self.alpha)?;
        check(
            "initial_norm",
            pos(self.initial_norm),
            "finite and > 0",
            self.initial_norm,
        )?;
        check("steps", self.steps >= 2, ">= 2", self.steps as f64)?;
        if let Some(f) = self.dt_fraction {
            check("dt_fraction", pos(f), "finite and > 0", f)?;
        }
        Ok(())
    }
}

/// One configured system: network, step size and attacked set.
#[derive(Debug, Clone)]
pub struct Case {
    /// Graph label from the config (e.g. `complete5`).
    pub graph: String,
    /// The network.
    pub network: Network,
    /// Step size actually used.
    pub dt: f64,
    /// Attacked agents (empty without an `[attack]` table).
    pub attacked: Vec<usize>,
}

impl Case {
    /// Builds graph and formation from `cfg` (the formation only fixes the dimension n: the
    /// deviation dynamics z = X − p do not depend on p).
    pub fn from_config(cfg: &ExperimentConfig, theory: &Theory) -> Result<Case, TheoryError> {
        let graph = cfg.graph.build()?;
        let formation = cfg.formation.build(graph.n_nodes())?;
        let network = Network::from_graph(&graph, formation.dim())
            .map_err(|e| ConfigError::new("graph", e.to_string()))?;
        let attacked = cfg
            .attack
            .as_ref()
            .map(|a| a.agents.clone())
            .unwrap_or_default();
        if let Some(&a) = attacked.iter().find(|&&a| a >= graph.n_nodes()) {
            return Err(ConfigError::new(
                "attack.agents",
                format!("agent {a} out of range for {} agents", graph.n_nodes()),
            )
            .into());
        }
        if !graph.is_connected() {
            return Err(ConfigError::new(
                "graph",
                format!("{} is disconnected", cfg.graph.label()),
            )
            .into());
        }
        let dt = match theory.dt_fraction {
            Some(f) => f * network.step_size_limit()?,
            None => cfg.dt,
        };
        if !(dt.is_finite() && dt > 0.0) {
            return Err(ConfigError::new("dt", format!("must be finite and > 0, got {dt}")).into());
        }
        Ok(Case {
            graph: cfg.graph.label(),
            network,
            dt,
            attacked,
        })
    }

    /// The full analysis (certificates and γ*) of this case.
    pub fn analyse(&self, alpha: f64) -> Result<Analysis, TheoryError> {
        Ok(analyse(
            &self.network,
            self.dt,
            &self.attacked,
            alpha,
            SearchOptions::default(),
        )?)
    }

    /// ρ(Γ − γP) and the simulated decay of the nonlinear attacked dynamics at (γ, M).
    pub fn at_gamma(&self, theory: &Theory) -> Result<AtGamma, TheoryError> {
        let sys = AttackedSystem::new(&self.network, self.dt, &self.attacked)?;
        let rho_linear = sys.rho_linear(theory.gamma)?;
        let sim = sys.simulate(
            theory.gamma,
            theory.m,
            SimulationOptions {
                steps: theory.steps,
                initial_norm: theory.initial_norm,
                seed: theory.seed,
                divergence_bound: theory.divergence_norm,
            },
        );
        let final_norm = sim.v.last().copied().unwrap_or(f64::NAN).sqrt();
        let stable_sim = !sim.diverged && sim.decay_rate < 1.0 && final_norm < theory.initial_norm;
        Ok(AtGamma {
            rho_linear,
            decay_rate_sim: sim.decay_rate,
            diverged_sim: sim.diverged,
            stable_sim,
        })
    }
}

/// Linearised and simulated behaviour at one γ.
#[derive(Debug, Clone, Copy)]
pub struct AtGamma {
    /// ρ(Γ − γP).
    pub rho_linear: f64,
    /// Fitted per-step contraction of ‖z‖ in simulation.
    pub decay_rate_sim: f64,
    /// Whether the simulation left the divergence bound.
    pub diverged_sim: bool,
    /// Not diverged, decay rate < 1 and ‖z[K]‖ < ‖z[0]‖.
    pub stable_sim: bool,
}
