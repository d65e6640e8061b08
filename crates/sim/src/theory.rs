//! The paper's stability analysis applied to an experiment config: a [`Case`] (network, step
//! size, attacked set) built from the config and the [`Theory`] parameters of the attacked
//! dynamics (γ, M, α, the simulated decay), for `sosh stability` and stability sweeps.
//!
//! The analysis itself is `sosh-stability`'s, which knows nothing of configs or of the
//! simulator; this module only maps one onto the other.

use sosh_stability::{
    Analysis, AttackedSystem, LoopReport, Network, OracleLoop, PipelineLoop, PipelineReport,
    SearchOptions, SimulationOptions, StabilityError, analyse,
};

use crate::config::{ConfigError, ExperimentConfig, GraphSpec, Limits, Validate, human_bytes};
pub use crate::spec::Theory;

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

/// Dense matrices of the state dimension the analysis holds at once (closed loop, its
/// powers, the Lyapunov iterate and increment, eigen-decomposition workspace), with margin.
const DENSE_MATRICES: f64 = 16.0;

/// Refuses a network whose dense analysis (memory ~ s², work ~ s³ in the largest dense
/// dimension s: agents × dim for the state, links × dim for the full-edge coordinates)
/// exceeds the limits (memory never beyond what can be allocated), before any matrix is
/// allocated.
fn check_analysis_size(
    cfg: &ExperimentConfig,
    n_agents: usize,
    n_links: usize,
    dim: usize,
) -> Result<(), ConfigError> {
    let mut limits = Limits::current();
    limits.memory_bytes = limits
        .memory_bytes
        .min(crate::config::MAX_ADDRESSABLE_BYTES);
    let s = n_agents.max(n_links) as f64 * dim as f64;
    let key = graph_size_key(cfg);
    let memory = DENSE_MATRICES * s * s * 8.0;
    if memory > limits.memory_bytes {
        return Err(ConfigError::new(
            key,
            format!(
                "{n_agents} agents and {n_links} links (dense dimension {s}) need an estimated {} of memory for the dense stability analysis, above the limit of {} (raise it with --max-memory-gb)",
                human_bytes(memory),
                human_bytes(limits.memory_bytes)
            ),
        ));
    }
    // About a hundred dense products (doubling steps, eigenvalues, the γ* bisection).
    let work = 100.0 * s * s * s;
    if work > limits.work {
        return Err(ConfigError::new(
            key,
            format!(
                "{n_agents} agents and {n_links} links (dense dimension {s}) need an estimated {work:.2e} updates of work for the dense stability analysis, above the limit of {:.0e} (raise it with --max-work)",
                limits.work
            ),
        ));
    }
    Ok(())
}

/// The config key that sets the number of agents.
fn graph_size_key(cfg: &ExperimentConfig) -> &'static str {
    match &cfg.graph {
        GraphSpec::Grid { rows, cols } if cols > rows => "graph.cols",
        GraphSpec::Grid { .. } => "graph.rows",
        _ => "graph.n",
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
    /// Formation positions p (N n), which place the simulated loop's equilibrium.
    pub formation: Vec<f64>,
}

impl Case {
    /// Builds graph and formation from `cfg` (in the theory model the formation only fixes the
    /// dimension n, since the deviation dynamics z = X − p do not depend on p; it places the
    /// simulated loop's equilibrium).
    /// The config is checked like a run's first (every value, the resource estimate), so
    /// nothing large is allocated; input errors are [`ConfigError`]s naming their key.
    pub fn from_config(cfg: &ExperimentConfig, theory: &Theory) -> Result<Case, TheoryError> {
        cfg.check()?;
        if cfg.graph.is_directed() {
            return Err(ConfigError::new(
                "graph.kind",
                format!(
                    "\"{}\" is directed: the stability analysis assumes an undirected graph (a symmetric Laplacian L = HᵀH and its error coordinates); use an undirected kind",
                    cfg.graph.kind_name()
                ),
            )
            .into());
        }
        if !cfg.dynamics.is_single() || !cfg.network.is_reliable() {
            let key = if cfg.dynamics.is_single() {
                "network"
            } else {
                "dynamics.kind"
            };
            return Err(ConfigError::new(
                key,
                "the stability analysis covers single integrators on a network that delivers every message",
            )
            .into());
        }
        let graph = cfg.graph.build()?;
        let formation = cfg.formation.build(graph.n_nodes())?;
        check_analysis_size(cfg, graph.n_nodes(), graph.edges().len(), formation.dim())?;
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
                format!(
                    "{} is disconnected (the stability analysis needs a connected graph)",
                    cfg.graph.label()
                ),
            )
            .into());
        }
        let dt = match theory.dt_fraction {
            Some(f) => f * network.step_size_limit()?,
            None => cfg.dt,
        };
        if !(dt.is_finite() && dt > 0.0) {
            let key = if theory.dt_fraction.is_some() {
                "theory.dt_fraction"
            } else {
                "dt"
            };
            return Err(
                ConfigError::new(key, format!("gives Δt = {dt}, must be finite and > 0")).into(),
            );
        }
        Ok(Case {
            graph: cfg.graph.label(),
            network,
            dt,
            attacked,
            formation: formation.positions().to_vec(),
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

impl Case {
    /// The closed loop that the simulator runs (the SOSH oracle in the absolute state, see
    /// [`OracleLoop`]) at (γ, M): its radius, boundary, Lyapunov certificate and the paper's
    /// bound in its terms, and the decay of its nonlinear update from near its equilibrium.
    pub fn oracle_loop(&self, theory: &Theory) -> Result<LoopAtGamma, TheoryError> {
        let lp = OracleLoop::new(&self.network, self.dt, &self.attacked)?;
        let report = lp.report(theory.gamma, theory.alpha, SearchOptions::default())?;
        let point = self.loop_point(&lp, theory)?;
        Ok(LoopAtGamma { report, point })
    }

    /// The simulated loop's radius and simulated decay at (γ, M) only (what a sweep needs per
    /// point; the boundary and bounds of [`Case::oracle_loop`] depend on the system alone).
    pub fn oracle_loop_point(&self, theory: &Theory) -> Result<LoopPoint, TheoryError> {
        let lp = OracleLoop::new(&self.network, self.dt, &self.attacked)?;
        self.loop_point(&lp, theory)
    }

    fn loop_point(&self, lp: &OracleLoop, theory: &Theory) -> Result<LoopPoint, TheoryError> {
        let rho = lp.rho(theory.gamma)?;
        let sim = lp.simulate(
            &self.formation,
            theory.gamma,
            theory.m,
            SimulationOptions {
                steps: theory.steps,
                initial_norm: theory.initial_norm,
                seed: theory.seed,
                divergence_bound: theory.divergence_norm,
            },
        );
        Ok(LoopPoint {
            rho,
            decay_rate_sim: sim.as_ref().map(|s| s.decay_rate),
            diverged_sim: sim.as_ref().map(|s| s.diverged),
            stable_sim: sim.as_ref().map(|s| {
                let last = s.v.last().copied().unwrap_or(f64::NAN).sqrt();
                !s.diverged && s.decay_rate < 1.0 && last < theory.initial_norm
            }),
        })
    }
}

impl Case {
    /// The closed loop that the simulator runs under the SOSH pipeline with the nominal
    /// hallucination (`sosh_nominal`) once every neighbour of each attacked agent has flagged
    /// it and nothing else is flagged (see [`PipelineLoop`]): linear in the true states and
    /// the beliefs, with no γ. Its radius ρ(R) is the formation error's per-step contraction
    /// from then on; also its Lyapunov certificate (Lyapunov scale `alpha`) and the paper's
    /// bound on the belief errors' injection.
    pub fn pipeline_loop(&self, alpha: f64) -> Result<PipelineReport, TheoryError> {
        let lp = PipelineLoop::disconnecting(&self.network, self.dt, &self.attacked)?;
        Ok(lp.report(alpha)?)
    }
}

/// The simulated loop at one γ: the system's report and the point's values.
#[derive(Debug, Clone)]
pub struct LoopAtGamma {
    /// Linearisation, boundary and bounds.
    pub report: LoopReport,
    /// Radius and simulated decay at this (γ, M).
    pub point: LoopPoint,
}

impl LoopAtGamma {
    /// ρ(J(γ)) < 1: the simulated loop's linearisation is stable at this γ.
    pub fn stable_linear(&self) -> bool {
        self.report.rho < 1.0
    }
}

/// The pipeline loop's linearisation is stable: ρ(R) < 1 and no eigenvalue 1 of R (no
/// marginal mode, which removing the attacked agents leaves when it cuts the graph).
pub fn pipeline_stable_linear(report: &PipelineReport) -> bool {
    report.rho < 1.0 && report.marginal_modes == 0
}

/// The largest Lyapunov residual over the coordinates with a certificate (0 if none has one).
pub fn max_lyapunov_residual(analysis: &Analysis) -> f64 {
    analysis
        .coordinates
        .iter()
        .filter_map(|c| c.certificate.as_ref().ok().map(|c| c.residual))
        .fold(0.0, f64::max)
}

/// The theory model's full-state radius ρ(Γ) is 1 (within 1e-9): only the consensus mode is
/// marginal. Otherwise Δt is beyond the step-size limit and the full state is unstable.
pub fn full_state_marginal(rho_full_state: f64) -> bool {
    (rho_full_state - 1.0).abs() < 1e-9
}

/// The simulated loop's radius and simulated decay at one (γ, M).
#[derive(Debug, Clone, Copy)]
pub struct LoopPoint {
    /// ρ(J(γ)).
    pub rho: f64,
    /// Fitted per-step contraction of ‖X − X*‖ under the simulator's update (`None` without
    /// a known equilibrium, i.e. unless exactly one agent is attacked).
    pub decay_rate_sim: Option<f64>,
    /// Whether that run left the divergence bound.
    pub diverged_sim: Option<bool>,
    /// Not diverged, decay rate < 1 and ‖X − X*‖ at the last step below its start.
    pub stable_sim: Option<bool>,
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
    /// Not diverged, decay rate < 1 and `‖z[K]‖ < ‖z[0]‖`.
    pub stable_sim: bool,
}

impl AtGamma {
    /// ρ(Γ − γP) < 1: the theory model's linearisation is stable at this γ.
    pub fn stable_linear(&self) -> bool {
        self.rho_linear < 1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper_case() -> (Case, Theory) {
        let text = include_str!("../../../configs/paper.toml");
        let cfg = ExperimentConfig::from_toml_str(text).unwrap();
        let theory = Theory::from_config(&cfg);
        (Case::from_config(&cfg, &theory).unwrap(), theory)
    }

    /// Stable means a radius strictly below 1; certified means γ strictly below the bound.
    #[test]
    fn verdicts_are_strict_at_the_boundary() {
        let at = |rho_linear| AtGamma {
            rho_linear,
            decay_rate_sim: 0.5,
            diverged_sim: false,
            stable_sim: true,
        };
        assert!(at(0.999).stable_linear());
        assert!(!at(1.0).stable_linear());
        assert!(!at(f64::NAN).stable_linear());

        let (case, mut theory) = paper_case();
        theory.gamma = 0.3;
        assert_eq!(theory.certified_by(None), None);
        assert_eq!(theory.certified_by(Some(0.3)), Some(false));
        assert_eq!(theory.certified_by(Some(0.31)), Some(true));
        assert_eq!(theory.certified_by(Some(0.2)), Some(false));

        let mut lp = case.oracle_loop(&theory).unwrap();
        lp.point.rho = 0.5; // the verdict is the report's radius
        lp.report.rho = 1.0;
        assert!(!lp.stable_linear());
        lp.report.rho = 0.999;
        assert!(lp.stable_linear());

        let mut p = case.pipeline_loop(theory.alpha).unwrap();
        (p.rho, p.marginal_modes) = (0.999, 0);
        assert!(pipeline_stable_linear(&p));
        (p.rho, p.marginal_modes) = (0.999, 2);
        assert!(!pipeline_stable_linear(&p));
        (p.rho, p.marginal_modes) = (1.0, 0);
        assert!(!pipeline_stable_linear(&p));

        // The largest over the certified coordinates, wherever it lies among them.
        let mut a = case.analyse(theory.alpha).unwrap();
        assert!(a.coordinates.iter().any(|c| c.certificate.is_err()));
        assert!(
            a.coordinates
                .iter()
                .filter(|c| c.certificate.is_ok())
                .count()
                >= 2
        );
        for order in [[1.0, 3.0, 2.0], [3.0, 1.0, 2.0]] {
            let certs = a
                .coordinates
                .iter_mut()
                .filter_map(|c| c.certificate.as_mut().ok());
            for (c, r) in certs.zip(order) {
                c.residual = r;
            }
            assert_eq!(max_lyapunov_residual(&a), 3.0);
        }

        assert!(full_state_marginal(1.0 + 1e-12));
        assert!(!full_state_marginal(1.2));
        assert!(!full_state_marginal(f64::NAN));
    }
}
