//! `cargo xtask stability`: the paper's Lyapunov certificate γ_cert for one experiment config,
//! per error-coordinate choice, beside the boundary γ* of the linearised attacked dynamics.

use std::path::PathBuf;

use anyhow::{Context, Result};
use serde_json::{Value, json};
use sosh_report::export::UsageError;
use sosh_sim::ConfigError;
use sosh_sim::config::{ExperimentConfig, GraphSpec, Limits, MethodSpec, human_bytes};
use sosh_stability::{
    Analysis, AttackedSystem, Coordinates, Network, SearchOptions, SimulationOptions, analyse,
};

/// Arguments of `cargo xtask stability`.
#[derive(Debug, clap::Args)]
pub struct StabilityArgs {
    /// Experiment config (graph, formation, dt, attack.agents; γ and M from the first
    /// `sosh_oracle` method).
    config: PathBuf,
    /// Print one JSON object instead of the text report.
    #[arg(long)]
    json: bool,
    /// Override γ (default: the first `sosh_oracle` method's gamma, else 0.3).
    #[arg(long)]
    gamma: Option<f64>,
    /// Override M (default: the first `sosh_oracle` method's m, else 0.5).
    #[arg(long)]
    m: Option<f64>,
    /// Override the config's step size Δt.
    #[arg(long)]
    dt: Option<f64>,
    /// Scale α of the Lyapunov right-hand side −αI (γ_cert does not depend on it).
    #[arg(long, default_value_t = 1.0)]
    alpha: f64,
}

/// Parameters of the attacked theory dynamics that are not part of the experiment schema.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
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
        let bad = |name: &str, what: &str, v: String| {
            Err(ConfigError::new(
                format!("{prefix}.{name}"),
                format!("{what}, got {v}"),
            ))
        };
        for (name, v) in [("gamma", self.gamma), ("m", self.m)] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(name, "must be finite and >= 0", v.to_string());
            }
        }
        if !(self.alpha.is_finite() && self.alpha > 0.0) {
            return bad("alpha", "must be finite and > 0", self.alpha.to_string());
        }
        if !(self.initial_norm.is_finite() && self.initial_norm > 0.0) {
            return bad(
                "initial_norm",
                "must be finite and > 0",
                self.initial_norm.to_string(),
            );
        }
        if !(self.divergence_norm.is_finite() && self.divergence_norm > 0.0) {
            return bad(
                "divergence_norm",
                "must be finite and > 0",
                self.divergence_norm.to_string(),
            );
        }
        if self.steps < 2 {
            return bad("steps", "must be >= 2", self.steps.to_string());
        }
        // The simulated decay costs one dense step per step; a typo must not hang.
        if self.steps > MAX_THEORY_STEPS {
            return bad(
                "steps",
                &format!("must be <= {MAX_THEORY_STEPS}"),
                self.steps.to_string(),
            );
        }
        if let Some(f) = self.dt_fraction
            && !(f.is_finite() && f > 0.0)
        {
            return bad("dt_fraction", "must be finite and > 0", f.to_string());
        }
        Ok(())
    }
}

/// Largest `theory.steps` of the simulated decay.
const MAX_THEORY_STEPS: usize = 10_000_000;

/// Dense matrices of the state dimension the analysis holds at once (closed loop, its
/// powers, the Lyapunov iterate and increment, eigen-decomposition workspace), with margin.
const DENSE_MATRICES: f64 = 16.0;

/// Refuses a network whose dense analysis (memory ~ s², work ~ s³ in the state dimension
/// s = agents × dim) exceeds the limits, before any matrix is allocated.
fn check_analysis_size(
    cfg: &ExperimentConfig,
    n_agents: usize,
    dim: usize,
) -> Result<(), ConfigError> {
    let limits = Limits::current();
    let s = n_agents as f64 * dim as f64;
    let key = graph_size_key(cfg);
    let memory = DENSE_MATRICES * s * s * 8.0;
    if memory > limits.memory_bytes {
        return Err(ConfigError::new(
            key,
            format!(
                "{n_agents} agents (state dimension {s}) need an estimated {} of memory for the dense stability analysis, above the limit of {} (raise it with --max-memory-gb)",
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
                "{n_agents} agents (state dimension {s}) need an estimated {work:.2e} updates of work for the dense stability analysis, above the limit of {:.0e} (raise it with --max-work)",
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
}

impl Case {
    /// Builds graph and formation from `cfg` (the formation only fixes the dimension n: the
    /// deviation dynamics z = X − p do not depend on p).
    /// The config is checked like a run's first (every value, the resource estimate), so
    /// nothing large is allocated; input errors are [`ConfigError`]s naming their key.
    pub fn from_config(cfg: &ExperimentConfig, theory: &Theory) -> Result<Case> {
        cfg.check()?;
        let graph = cfg
            .graph
            .build()
            .map_err(|e| ConfigError::new("graph", e.to_string()))?;
        let formation = cfg
            .formation
            .build(graph.n_nodes())
            .map_err(|e| ConfigError::new("formation", e.to_string()))?;
        check_analysis_size(cfg, graph.n_nodes(), formation.dim())?;
        let network = Network::from_graph(&graph, formation.dim()).context("graph")?;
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
        })
    }

    /// The full analysis (certificates and γ*) of this case.
    pub fn analyse(&self, alpha: f64) -> Result<Analysis> {
        Ok(analyse(
            &self.network,
            self.dt,
            &self.attacked,
            alpha,
            SearchOptions::default(),
        )?)
    }

    /// ρ(Γ − γP) and the simulated decay of the nonlinear attacked dynamics at (γ, M).
    pub fn at_gamma(&self, theory: &Theory) -> Result<AtGamma> {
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

/// Runs the subcommand.
pub fn run(args: StabilityArgs) -> Result<()> {
    let report = build_report(&args)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", render_text(&report));
    }
    Ok(())
}

/// Computes the report for the arguments' config and overrides.
fn build_report(args: &StabilityArgs) -> Result<Value> {
    let flag_error = |m: String| -> anyhow::Error { UsageError(m).into() };
    for (flag, value) in [("--gamma", args.gamma), ("--m", args.m)] {
        if let Some(v) = value
            && !(v.is_finite() && v >= 0.0)
        {
            return Err(flag_error(format!(
                "{flag}: must be finite and >= 0, got {v}"
            )));
        }
    }
    if let Some(dt) = args.dt
        && !(dt.is_finite() && dt > 0.0)
    {
        return Err(flag_error(format!(
            "--dt: must be finite and > 0, got {dt}"
        )));
    }
    if !(args.alpha.is_finite() && args.alpha > 0.0) {
        return Err(flag_error(format!(
            "--alpha: must be finite and > 0, got {}",
            args.alpha
        )));
    }
    let mut cfg = ExperimentConfig::load(&args.config)?;
    if let Some(dt) = args.dt {
        cfg.dt = dt;
    }
    let mut theory = Theory::from_config(&cfg);
    if let Some(g) = args.gamma {
        theory.gamma = g;
    }
    if let Some(m) = args.m {
        theory.m = m;
    }
    theory.alpha = args.alpha;
    theory.validate("theory")?;
    let case = Case::from_config(&cfg, &theory)?;
    let analysis = case.analyse(theory.alpha)?;
    let at = case.at_gamma(&theory)?;
    Ok(to_json(
        &args.config.display().to_string(),
        &case,
        &theory,
        &analysis,
        &at,
    ))
}

/// The report as one JSON object: top-level keys for the default (disagreement) coordinates
/// and a `coordinates` object per choice.
pub fn to_json(config: &str, case: &Case, theory: &Theory, a: &Analysis, at: &AtGamma) -> Value {
    let mut coords = serde_json::Map::new();
    let mut max_residual: f64 = 0.0;
    for r in &a.coordinates {
        let entry = match &r.certificate {
            Ok(c) => {
                max_residual = max_residual.max(c.residual);
                json!({
                    "error_dim": r.error_dim,
                    "schur": true,
                    "rho_nominal": r.rho_nominal,
                    "alpha": c.alpha,
                    "lambda_max_q": c.lambda_max_q,
                    "lambda_min_q": c.lambda_min_q,
                    "gamma_cert": c.gamma_cert,
                    "gamma_cert_cross_term": c.gamma_cert_cross_term,
                    "lyapunov_residual": c.residual,
                })
            }
            Err(e) => json!({
                "error_dim": r.error_dim,
                "schur": false,
                "rho_nominal": r.rho_nominal,
                "gamma_cert": Value::Null,
                "reason": e.to_string(),
            }),
        };
        coords.insert(r.coordinates.name().to_string(), entry);
    }
    let default = a.coordinate(Coordinates::Disagreement);
    let cert = default.certificate.as_ref().ok();
    let tree = a
        .coordinate(Coordinates::SpanningTree)
        .certificate
        .as_ref()
        .ok();
    let gamma_cert = cert.map(|c| c.gamma_cert);
    json!({
        "config": config,
        "graph": case.graph,
        "n_agents": case.network.n_agents(),
        "dim": case.network.dim(),
        "dt": case.dt,
        "attacked": a.attacked,
        "lambda_max_l": a.lambda_max_l,
        "step_size_limit": a.step_size_limit,
        "rho_full_state": a.rho_full_state,
        "alpha": theory.alpha,
        "rho_nominal": default.rho_nominal,
        "lambda_max_q": cert.map(|c| c.lambda_max_q),
        "gamma_cert": gamma_cert,
        "gamma_cert_tree": tree.map(|c| c.gamma_cert),
        "gamma_cert_cross_term": cert.map(|c| c.gamma_cert_cross_term),
        "lyapunov_residual": max_residual,
        "gamma_star": a.gamma_star,
        "gamma_star_error_model": a.gamma_star_error_model,
        "coordinates": Value::Object(coords),
        "gamma": theory.gamma,
        "m": theory.m,
        "rho_linear": at.rho_linear,
        "decay_rate_sim": at.decay_rate_sim,
        "stable_linear": at.rho_linear < 1.0,
        "stable_sim": at.stable_sim,
        "certified": gamma_cert.map(|g| theory.gamma < g),
    })
}

fn num(v: &Value) -> String {
    match v.as_f64() {
        Some(x) if x != 0.0 && (x.abs() < 1e-4 || x.abs() >= 1e6) => format!("{x:.3e}"),
        Some(x) => format!("{x:.6}"),
        None if v.is_null() => "none".into(),
        None => v.to_string(),
    }
}

/// The human-readable report.
fn render_text(r: &Value) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    writeln!(
        s,
        "config                  {}",
        r["config"].as_str().unwrap_or("")
    )
    .unwrap();
    writeln!(
        s,
        "graph                   {} (N = {}, n = {}), dt = {}, attacked {}",
        r["graph"].as_str().unwrap_or(""),
        r["n_agents"],
        r["dim"],
        num(&r["dt"]),
        r["attacked"]
    )
    .unwrap();
    writeln!(
        s,
        "lambda_max(L)           {}   step-size limit 2/lambda_max(L) = {}",
        num(&r["lambda_max_l"]),
        num(&r["step_size_limit"])
    )
    .unwrap();
    let rho_full = r["rho_full_state"].as_f64().unwrap_or(f64::NAN);
    let why = if (rho_full - 1.0).abs() < 1e-9 {
        "(consensus mode, marginal)"
    } else {
        "(beyond the step-size limit: unstable)"
    };
    writeln!(
        s,
        "rho(Gamma) full state   {}   {why}",
        num(&r["rho_full_state"])
    )
    .unwrap();
    writeln!(s, "alpha                   {}", num(&r["alpha"])).unwrap();
    writeln!(s).unwrap();
    writeln!(
        s,
        "{:<14}{:>5}{:>14}{:>14}{:>14}{:>14}{:>16}{:>12}",
        "coordinates",
        "dim",
        "rho_nominal",
        "lambda_max_q",
        "lambda_min_q",
        "gamma_cert",
        "cert_cross_term",
        "residual"
    )
    .unwrap();
    for c in Coordinates::ALL {
        let e = &r["coordinates"][c.name()];
        if e["schur"].as_bool() == Some(true) {
            writeln!(
                s,
                "{:<14}{:>5}{:>14}{:>14}{:>14}{:>14}{:>16}{:>12}",
                c.name(),
                e["error_dim"].to_string(),
                num(&e["rho_nominal"]),
                num(&e["lambda_max_q"]),
                num(&e["lambda_min_q"]),
                num(&e["gamma_cert"]),
                num(&e["gamma_cert_cross_term"]),
                format!(
                    "{:.1e}",
                    e["lyapunov_residual"].as_f64().unwrap_or(f64::NAN)
                ),
            )
            .unwrap();
        } else {
            writeln!(
                s,
                "{:<14}{:>5}{:>14}   not Schur: {}",
                c.name(),
                e["error_dim"].to_string(),
                num(&e["rho_nominal"]),
                e["reason"].as_str().unwrap_or("")
            )
            .unwrap();
        }
    }
    writeln!(s).unwrap();
    writeln!(
        s,
        "gamma_star              {}   (rho(Gamma - gamma P) reaches 1)",
        num(&r["gamma_star"])
    )
    .unwrap();
    writeln!(
        s,
        "gamma_star_error_model  {}   (rho(Gamma_e - gamma U^T P U) reaches 1)",
        num(&r["gamma_star_error_model"])
    )
    .unwrap();
    writeln!(
        s,
        "at gamma = {}, M = {}: rho_linear = {}, decay_rate_sim = {}, stable_sim = {}, certified = {}",
        num(&r["gamma"]),
        num(&r["m"]),
        num(&r["rho_linear"]),
        num(&r["decay_rate_sim"]),
        r["stable_sim"],
        r["certified"]
    ).unwrap();
    s
}

#[cfg(test)]
mod doc_tests {
    use super::*;

    /// docs/theory.md quotes the command's output for the paper's setup and the Δt = 0.38
    /// counterexample; this fails when the numbers change and the page was not updated.
    #[test]
    fn theory_doc_quotes_the_current_output() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let doc = std::fs::read_to_string(root.join("docs/theory.md")).unwrap();
        for (dt, gamma) in [(None, None), (Some(0.38), Some(0.3))] {
            let args = StabilityArgs {
                config: "configs/paper.toml".into(),
                json: false,
                gamma,
                m: None,
                dt,
                alpha: 1.0,
            };
            let args_abs = StabilityArgs {
                config: root.join("configs/paper.toml"),
                ..args
            };
            let mut report = build_report(&args_abs).unwrap();
            // The page shows the path as typed from the repository root.
            report["config"] = Value::from("configs/paper.toml");
            for line in render_text(&report).lines().filter(|l| !l.is_empty()) {
                assert!(doc.contains(line), "docs/theory.md is missing: {line}");
            }
        }
    }
}
