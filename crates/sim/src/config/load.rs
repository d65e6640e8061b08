//! Reading a config (TOML text into the spec types, key paths in errors) and validating it
//! into an [`Experiment`].

use super::*;

/// Validation of a config into the engine's checked [`Experiment`].
pub trait Validate {
    /// Checks every value and builds the [`Experiment`]: cheap, and free of I/O. With
    /// `[detection]` its thresholds are not known yet: [`Experiment::calibrate`] is the
    /// explicit step that reads the thresholds file or runs the inline calibration.
    fn validate(self) -> Result<Experiment, ConfigError>;

    /// As [`Validate::validate`] followed by [`Experiment::calibrate`], but with given
    /// thresholds instead of those named by `detection.thresholds` (e.g. to run variants of a
    /// config on one calibration); nothing is read or simulated.
    fn validate_with_thresholds(
        self,
        thresholds: Option<Thresholds>,
    ) -> Result<Experiment, ConfigError>;

    /// Checks every value as [`Validate::validate`] does, without the inline
    /// threshold calibration (nothing is simulated); returns the warnings.
    fn check(&self) -> Result<Vec<String>, ConfigError>;
}

impl Validate for ExperimentConfig {
    fn validate(self) -> Result<Experiment, ConfigError> {
        self.build(None, false, Vec::new())
    }

    fn validate_with_thresholds(
        self,
        thresholds: Option<Thresholds>,
    ) -> Result<Experiment, ConfigError> {
        self.build(thresholds, true, Vec::new())
    }

    fn check(&self) -> Result<Vec<String>, ConfigError> {
        // Before the copy: nothing proportional to a list is allocated unless it fits.
        self.check_resources(&Limits::current())?;
        self.clone()
            .build(None, false, Vec::new())
            .map(|e| e.warnings)
    }
}

/// The build of an experiment from a config, and the checks it makes on the way.
pub(crate) trait Build {
    /// Builds the experiment; `custom` holds the objects of the `kind = "custom"` methods,
    /// matched by name.
    fn build(
        self,
        thresholds: Option<Thresholds>,
        calibrate: bool,
        custom: Vec<Box<dyn Mitigation>>,
    ) -> Result<Experiment, ConfigError>;

    /// `trials`, `steps`, the resources, `dt` and `divergence_bound`, in that order.
    fn check_run_settings(&self) -> Result<(), ConfigError>;

    /// The detection study's scenario labels and attacks and its κ sweep.
    fn check_detection_lists(
        &self,
        graph: &Graph,
        formation: &Formation,
    ) -> Result<(), ConfigError>;

    /// `[trajectories]`, checked.
    fn built_trajectories(&self) -> Result<Option<crate::trajectory::TrajectorySpec>, ConfigError>;

    /// At least one method, each name usable as a file stem.
    fn check_method_names(&self) -> Result<(), ConfigError>;
}

impl Build for ExperimentConfig {
    fn build(
        self,
        thresholds: Option<Thresholds>,
        calibrate: bool,
        mut custom: Vec<Box<dyn Mitigation>>,
    ) -> Result<Experiment, ConfigError> {
        self.check_run_settings()?;
        check_file_stem("name", &self.name)?;
        let (graph, digraph) = self.graph.build_network()?;
        let formation = self.formation.build(graph.n_nodes())?;
        self.check_divergence_bound(&formation)?;
        self.check_detection_lists(&graph, &formation)?;
        let initial = self.initial.build(graph.n_nodes(), formation.dim())?;
        let attack = match &self.attack {
            None => Attack::none(graph.n_nodes()),
            Some(spec) => {
                check_attack(spec, self.steps)?;
                Attack::from_spec(spec, graph.n_nodes(), formation.dim())?
            }
        };
        let metrics = MetricSpec::from_spec(&self.metrics, self.steps, self.dt)?;
        if let Some(m) = self.metrics.min_survivors
            && !(1..=self.trials).contains(&m)
        {
            return Err(ConfigError::new(
                "metrics.min_survivors",
                format!("must be in 1..=trials = {}, got {m}", self.trials),
            ));
        }
        let noise = NoiseModels {
            process: self.noise.process.build("noise.process")?,
            broadcast: self.noise.broadcast.build("noise.broadcast")?,
        };
        let trajectories = self.built_trajectories()?;
        self.check_method_names()?;
        if digraph.is_some() && self.network.switching.is_some() {
            return Err(ConfigError::new(
                "network.switching",
                "is not available on a directed graph (the listed graphs are undirected; use an undirected graph kind)",
            ));
        }
        let switching = match &self.network.switching {
            None => None,
            Some(spec) => {
                check_switching_size(spec, &graph, &Limits::current())?;
                let model = crate::topology::Switching::from_spec(spec, &graph)?;
                Some(std::sync::Arc::new(model))
            }
        };
        let mut warnings = self.warnings(&graph, digraph.as_ref());
        if let Some(sw) = &switching {
            warnings.extend(sw.warnings(&graph, self.steps));
        }
        if digraph.is_some()
            && let Some(key) = self.stealthy_attack_key()
        {
            return Err(ConfigError::new(
                key,
                "\"stealthy\" is not available on a directed graph (the attacker reconstructs its receivers' predictions over undirected links; use an undirected graph kind)",
            ));
        }
        let directed = digraph.map(|d| crate::directed::Directed::new(d, &graph));
        let network = crate::network::Network::from_spec(&self.network, formation.dim())?;
        if let Some(rule) = &network.proximity {
            warnings.extend(crate::proximity::formation_warning(rule, &formation));
        }
        warnings.extend(hallucinate_missing_warnings(
            &self.method,
            &network,
            attack.is_dos(),
        ));
        let dynamics = crate::dynamics::Dynamics::from_spec(&self.dynamics)?;
        let mut exp = Experiment {
            config: self.with_defaults_written(),
            graph,
            directed,
            formation,
            initial,
            attack,
            metrics,
            methods: Vec::new(),
            noise,
            network,
            switching,
            dynamics,
            detection: None,
            warnings,
            trajectories,
        };
        if let Some(spec) = exp.config.detection.clone() {
            exp.detection = Some(crate::calibrate::detection_info(
                &exp, &spec, thresholds, calibrate,
            )?);
        }
        if exp.attack.stealthy().is_some() && exp.detection.is_none() {
            return Err(ConfigError::new(
                "attack.kind",
                "\"stealthy\" needs a [detection] section (the thresholds it stays under)",
            ));
        }
        exp.methods = built_methods(&exp, &mut custom)?;
        Ok(exp)
    }

    fn check_run_settings(&self) -> Result<(), ConfigError> {
        if self.trials == 0 {
            return Err(ConfigError::new("trials", "must be >= 1, got 0"));
        }
        if self.steps == 0 {
            return Err(ConfigError::new("steps", "must be >= 1, got 0"));
        }
        if self.steps.checked_add(1).is_none() {
            return Err(ConfigError::new(
                "steps",
                format!("{} is too large", self.steps),
            ));
        }
        // Before anything is built: no size below can exhaust memory or time.
        self.check_resources(&Limits::current())?;
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(ConfigError::new(
                "dt",
                format!("must be finite and > 0, got {}", shown_number(self.dt)),
            ));
        }
        if !(self.divergence_bound.is_finite() && self.divergence_bound > 0.0) {
            return Err(ConfigError::new(
                "divergence_bound",
                format!(
                    "must be finite and > 0, got {}",
                    shown_number(self.divergence_bound)
                ),
            ));
        }
        Ok(())
    }

    fn check_detection_lists(
        &self,
        graph: &Graph,
        formation: &Formation,
    ) -> Result<(), ConfigError> {
        if let Some(det) = &self.detection {
            let mut labels = std::collections::BTreeSet::new();
            for (i, sc) in det.scenario.iter().enumerate() {
                let key = format!("detection.scenario[{i}]");
                check_file_stem(&format!("{key}.label"), &sc.label)?;
                if !labels.insert(sc.label.as_str()) {
                    return Err(ConfigError::new(
                        format!("{key}.label"),
                        format!("\"{}\" is used twice", sc.label),
                    ));
                }
                if let Some(a) = &sc.attack {
                    check_attack(a, self.steps).map_err(|e| e.within(&key))?;
                    Attack::from_spec(a, graph.n_nodes(), formation.dim())
                        .map_err(|e| e.within(&key))?;
                }
            }
            for (i, &kappa) in det.kappa_sweep.iter().enumerate() {
                if !(kappa.is_finite() && kappa >= 0.0) {
                    return Err(ConfigError::new(
                        format!("detection.kappa_sweep[{i}]"),
                        format!("must be finite and >= 0, got {}", shown_number(kappa)),
                    ));
                }
            }
        }
        Ok(())
    }

    fn built_trajectories(&self) -> Result<Option<crate::trajectory::TrajectorySpec>, ConfigError> {
        Ok(match &self.trajectories {
            None => None,
            Some(t) => {
                if t.stride == 0 {
                    return Err(ConfigError::new(
                        "trajectories.stride",
                        "must be >= 1, got 0",
                    ));
                }
                if let Some(&bad) = t.trials.iter().find(|&&x| x >= self.trials) {
                    return Err(ConfigError::new(
                        "trajectories.trials",
                        format!("trial {bad} out of range (allowed 0..={})", self.trials - 1),
                    ));
                }
                Some(crate::trajectory::TrajectorySpec {
                    stride: t.stride,
                    trials: t.trials.clone(),
                })
            }
        })
    }

    fn check_method_names(&self) -> Result<(), ConfigError> {
        if self.method.is_empty() {
            return Err(ConfigError::new(
                "method",
                "at least one [[method]] is required (kinds: none, sosh_oracle, wmsr, huber, sosh)",
            ));
        }
        for (i, m) in self.method.iter().enumerate() {
            if let MethodSpec::Sosh {
                name: Some(name), ..
            }
            | MethodSpec::Custom { name } = m
            {
                check_file_stem(&format!("method[{i}].name"), name)?;
            }
        }
        Ok(())
    }
}

/// The methods of `exp`'s config in table order: `kind = "custom"` ones taken from `custom`
/// by name, SOSH pipelines with a detector of their own set up for it; no name twice.
fn built_methods(
    exp: &Experiment,
    custom: &mut Vec<Box<dyn Mitigation>>,
) -> Result<Vec<Box<dyn Mitigation>>, ConfigError> {
    let setup = exp.detection.as_ref().map(|d| &d.setup);
    let mut methods = Vec::with_capacity(exp.config.method.len());
    for (i, m) in exp.config.method.iter().enumerate() {
        let key = format!("method[{i}]");
        methods.push(match m {
            MethodSpec::Custom { name } => match custom.iter().position(|c| c.name() == *name) {
                Some(at) => custom.swap_remove(at),
                None => m.build_with(&key, setup)?,
            },
            MethodSpec::Sosh {
                detector: Some(d), ..
            } if !d.is_paper() && setup.is_some() => {
                let own = with_detector(exp, setup.expect("checked"), d, &key)?;
                m.build_with(&key, Some(&own))?
            }
            _ => m.build_with(&key, setup)?,
        });
    }
    let mut names: Vec<String> = methods.iter().map(|m| m.name()).collect();
    names.sort();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        return Err(ConfigError::new(
            "method",
            format!("method \"{}\" is listed twice", w[0]),
        ));
    }
    Ok(methods)
}

/// `hallucinate_missing` where no link is ever held: on a network where every message
/// arrives (no loss, delay or denial of service), or under `network.missing = "absent"`.
pub(super) fn hallucinate_missing_warnings(
    methods: &[MethodSpec],
    network: &crate::network::Network,
    dos: bool,
) -> Vec<String> {
    let silent = network.lossy() || network.delayed() || dos;
    let why = if !network.hold {
        "network.missing = \"absent\" leaves links out instead of holding them"
    } else if !silent {
        "every message arrives (no loss, delay or denial of service)"
    } else {
        return Vec::new();
    };
    methods
        .iter()
        .enumerate()
        .filter(|(_, m)| {
            matches!(
                m,
                MethodSpec::Sosh {
                    hallucinate_missing: true,
                    ..
                }
            )
        })
        .map(|(i, _)| format!("method[{i}].hallucinate_missing has no effect: {why}"))
        .collect()
}

/// The experiment's detection settings with method `key`'s own detector: built, and with
/// `false_alarm_rate` calibrated once the thresholds are known (before that, validation
/// builds it with its smallest parameter).
pub(super) fn with_detector(
    exp: &Experiment,
    base: &Arc<DetectionSetup>,
    spec: &DetectorSpec,
    key: &str,
) -> Result<Arc<DetectionSetup>, ConfigError> {
    let key = format!("{key}.detector");
    if base.rule != FlagRule::Link {
        return Err(ConfigError::new(
            "detection.flag_rule",
            format!(
                "must be \"link\" with {key}.kind = \"{}\" (the agent rule pools κσ residuals)",
                spec.name()
            ),
        ));
    }
    let trials = exp
        .config
        .detection
        .as_ref()
        .map_or(0, |d| d.calibration_trials);
    let detector = match (spec.false_alarm_rate(), &base.thresholds) {
        (Some(rate), Some(_)) => {
            spec.build(&key, base.floor)?;
            crate::false_alarm::calibrate_detector(exp, base, trials, spec, rate, &key)?
        }
        _ => spec.build(&key, base.floor)?,
    };
    Ok(Arc::new(DetectionSetup {
        sequential: Some(detector),
        ..(**base).clone()
    }))
}

impl Experiment {
    /// Loads, validates and calibrates a config file.
    pub fn load(path: &Path) -> Result<Experiment, ConfigError> {
        ExperimentConfig::load(path)?.validate()?.calibrate()
    }

    /// Whether the experiment has `[detection]` but no thresholds yet (see
    /// [`Experiment::calibrate`]); such an experiment cannot be run.
    pub fn needs_calibration(&self) -> bool {
        self.detection
            .as_ref()
            .is_some_and(|d| d.setup.thresholds.is_none())
    }

    /// The explicit calibration step of an experiment with `[detection]`: reads the
    /// thresholds file named by `detection.thresholds` (relative paths were resolved against
    /// the config's folder by [`ExperimentConfig::load`]) or, for `"inline"`, runs
    /// `detection.calibration_trials` attack-free Monte Carlo trials (paper, "Threshold
    /// Selection"). Does nothing when there is nothing to calibrate.
    ///
    /// # Errors
    /// A thresholds file that cannot be read or does not fit the graph or the predictor,
    /// naming `detection.thresholds`.
    pub fn calibrate(self) -> Result<Experiment, ConfigError> {
        if !self.needs_calibration() {
            return Ok(self);
        }
        let custom = self
            .config
            .method
            .iter()
            .zip(self.methods)
            .filter(|(spec, _)| matches!(spec, MethodSpec::Custom { .. }))
            .map(|(_, m)| m)
            .collect();
        self.config.build(None, true, custom)
    }

    /// Agents attacked at some step.
    pub fn attacked_agents(&self) -> &[usize] {
        self.attack.agents()
    }
}

/// Checks of an attack that need the horizon or concern repeated agents (the rest is
/// checked by [`Attack::from_spec`]).
pub(super) fn check_attack(spec: &AttackSpec, steps: usize) -> Result<(), ConfigError> {
    if spec.start >= steps {
        return Err(ConfigError::new(
            "attack.start",
            format!(
                "must be < steps = {steps} (the last broadcast used is at step {}), got {}: the attack would never act",
                steps - 1,
                spec.start
            ),
        ));
    }
    let mut seen = std::collections::BTreeSet::new();
    if let Some(a) = spec.agents.iter().find(|a| !seen.insert(**a)) {
        return Err(ConfigError::new(
            "attack.agents",
            format!("agent {a} is listed twice"),
        ));
    }
    Ok(())
}
