//! [`ExperimentBuilder`]: an experiment assembled in Rust, with methods written in Rust beside
//! the built-in ones. A TOML config is one way to fill it; the builder is the other.
//!
//! The builder fills the same [`ExperimentConfig`] a TOML file does, so a built experiment is
//! validated by exactly the same checks, its resolved config (`config.toml` of a run) says
//! what was run, and a custom method appears there as `kind = "custom"` with its name.

use sosh_mitigate::Mitigation;

use crate::config::{
    AttackSpec, Build, ConfigError, DetectionSpec, Experiment, ExperimentConfig, FormationSpec,
    GraphSpec, InitialSpec, MethodSpec, MetricsSpec, NoiseSpec, TrajectoriesSpec,
};

/// Builds an [`Experiment`] step by step; [`ExperimentBuilder::build`] validates it once.
///
/// Defaults: seed 0, 1 trial, 200 steps, Δt = 0.05, divergence bound 10⁶, initial states
/// uniform on `[0, 1]^n`, a polygon formation of radius 1, no attack, no noise, the default
/// metrics. Graph and at least one method are required.
///
/// ```
/// use sosh_sim::{ExperimentBuilder, run_all};
/// use sosh_sim::config::{AttackSpec, GraphSpec, InitialSpec, MethodSpec};
///
/// let exp = ExperimentBuilder::new("demo")
///     .graph(GraphSpec::Complete { n: 5 })
///     .initial(InitialSpec::uniform(-0.5, 1.5))
///     .attack(AttackSpec::bias(vec![2], vec![3.0, 3.0]))
///     .trials(3)
///     .method(MethodSpec::None)
///     .build()
///     .unwrap();
/// // Without mitigation the spoofed agent ends offset by b/N: V = ½ (N−1) ‖b/N‖² = 1.44.
/// for outcome in run_all(&exp, &|| {}) {
///     assert!((exp.metrics.evaluate(&outcome.curve).v_inf - 1.44).abs() < 1e-9);
/// }
/// ```
pub struct ExperimentBuilder {
    config: ExperimentConfig,
    graph: bool,
    custom: Vec<Box<dyn Mitigation>>,
}

impl std::fmt::Debug for ExperimentBuilder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ExperimentBuilder")
            .field("config", &self.config)
            .finish_non_exhaustive()
    }
}

impl ExperimentBuilder {
    /// A builder for an experiment called `name` (used in file names and tables).
    pub fn new(name: impl Into<String>) -> ExperimentBuilder {
        ExperimentBuilder {
            config: ExperimentConfig {
                name: name.into(),
                seed: 0,
                trials: 1,
                steps: 200,
                dt: 0.05,
                divergence_bound: 1e6,
                graph: GraphSpec::Complete { n: 1 },
                formation: FormationSpec::Polygon { radius: 1.0 },
                initial: InitialSpec::uniform(0.0, 1.0),
                attack: None,
                metrics: MetricsSpec::default(),
                noise: NoiseSpec::default(),
                network: Default::default(),
                dynamics: Default::default(),
                detection: None,
                trajectories: None,
                method: Vec::new(),
            },
            graph: false,
            custom: Vec::new(),
        }
    }

    /// Starts from a config (e.g. one read from TOML) and changes it in code.
    pub fn from_config(config: ExperimentConfig) -> ExperimentBuilder {
        ExperimentBuilder {
            config,
            graph: true,
            custom: Vec::new(),
        }
    }

    /// Master seed: trial `t` draws from the ChaCha stream `t` of this seed.
    pub fn seed(mut self, seed: u64) -> Self {
        self.config.seed = seed;
        self
    }

    /// Number of Monte Carlo trials.
    pub fn trials(mut self, trials: usize) -> Self {
        self.config.trials = trials;
        self
    }

    /// Number of updates; `V[k]` is recorded for `k = 0..=steps`.
    pub fn steps(mut self, steps: usize) -> Self {
        self.config.steps = steps;
        self
    }

    /// Step size Δt.
    pub fn dt(mut self, dt: f64) -> Self {
        self.config.dt = dt;
        self
    }

    /// A trial whose state leaves `[−bound, bound]` is reported as diverged.
    pub fn divergence_bound(mut self, bound: f64) -> Self {
        self.config.divergence_bound = bound;
        self
    }

    /// Communication graph (required).
    pub fn graph(mut self, graph: GraphSpec) -> Self {
        self.config.graph = graph;
        self.graph = true;
        self
    }

    /// Desired formation.
    pub fn formation(mut self, formation: FormationSpec) -> Self {
        self.config.formation = formation;
        self
    }

    /// Initial states: [`InitialSpec::uniform`] per trial or explicit [`InitialSpec::states`].
    pub fn initial(mut self, initial: InitialSpec) -> Self {
        self.config.initial = initial;
        self
    }

    /// The attack (default: attack-free).
    pub fn attack(mut self, attack: AttackSpec) -> Self {
        self.config.attack = Some(attack);
        self
    }

    /// Process and broadcast noise.
    pub fn noise(mut self, noise: NoiseSpec) -> Self {
        self.config.noise = noise;
        self
    }

    /// Residual detection, needed by `MethodSpec::Sosh`.
    pub fn detection(mut self, detection: DetectionSpec) -> Self {
        self.config.detection = Some(detection);
        self
    }

    /// Metric definitions.
    pub fn metrics(mut self, metrics: MetricsSpec) -> Self {
        self.config.metrics = metrics;
        self
    }

    /// Records per-agent trajectories of some trials.
    pub fn trajectories(mut self, trajectories: TrajectoriesSpec) -> Self {
        self.config.trajectories = Some(trajectories);
        self
    }

    /// Adds a built-in method (table order is the order of the calls).
    pub fn method(mut self, method: MethodSpec) -> Self {
        self.config.method.push(method);
        self
    }

    /// Adds a method written in Rust. It runs through the per-agent rules (it sees only what
    /// its agent receives, see [`sosh_mitigate::LocalRule`]) and appears in every output
    /// under its [`Mitigation::name`], which must be unique and usable as a file name.
    pub fn custom_method(mut self, method: impl Mitigation + 'static) -> Self {
        self.config.method.push(MethodSpec::Custom {
            name: method.name(),
        });
        self.custom.push(Box::new(method));
        self
    }

    /// The config the builder has filled so far.
    pub fn config(&self) -> &ExperimentConfig {
        &self.config
    }

    /// Validates everything, as [`Validate::validate`](crate::Validate::validate) does for a TOML config. With
    /// [`ExperimentBuilder::detection`], call [`Experiment::calibrate`] on the result before
    /// running it.
    ///
    /// # Errors
    /// A [`ConfigError`] naming the config key of the first invalid value (`graph` when no
    /// graph was given).
    pub fn build(self) -> Result<Experiment, ConfigError> {
        if !self.graph {
            return Err(ConfigError::new("graph", "required: call .graph(...)"));
        }
        self.config.build(None, true, self.custom)
    }
}

impl Experiment {
    /// A builder for an experiment called `name`; see [`ExperimentBuilder`].
    pub fn builder(name: impl Into<String>) -> ExperimentBuilder {
        ExperimentBuilder::new(name)
    }
}
