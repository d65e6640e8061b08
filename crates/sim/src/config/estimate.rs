//! The resource estimate of a config: the bytes of every buffer a run allocates, by
//! phase, and the check against the limits before anything is built.

use super::memory::Sizes;
use super::*;
use sosh_config::experiment::{replay_bytes, rows_bytes};

/// The resource estimate of a config: the memory and work of its trials, from the engine's layouts.
pub trait Resources {
    /// Estimated bytes of the validated [`Experiment`] itself (its graph, formation,
    /// detection thresholds and lists, without any run), e.g. for a sweep that holds every
    /// point's: the `experiment` term of [`Resources::memory`].
    fn resident_bytes(&self) -> f64;

    /// The memory of running this config, term by term (see [`MemoryTerms`]), with
    /// [`ESTIMATE_THREADS`] trials at once: what [`Resources::estimate`] checks.
    fn memory(&self) -> MemoryTerms;

    /// [`Resources::memory`] with at most `threads` trials running at once (a
    /// machine's actual count, e.g. for a sweep's dry run).
    fn memory_with(&self, threads: usize) -> MemoryTerms;

    /// Estimates the peak memory and the work of running this config, from its sizes only:
    /// the run, its detection study (every scenario and κ-sweep run, each validated as an
    /// experiment of its own) and everything validation builds. Every list of the config
    /// counts, and nothing depends on the machine (see [`ESTIMATE_THREADS`]), so a config is
    /// accepted or refused alike everywhere.
    fn estimate(&self) -> Estimate;

    /// Rejects a config with a list longer than [`MAX_LIST_ENTRIES`], or whose estimated
    /// memory or work exceeds `limits` (memory never beyond [`MAX_ADDRESSABLE_BYTES`]).
    fn check_resources(&self, limits: &Limits) -> Result<(), ConfigError>;
}

impl Resources for ExperimentConfig {
    fn resident_bytes(&self) -> f64 {
        self.memory().experiment
    }

    fn memory(&self) -> MemoryTerms {
        self.memory_parts(ESTIMATE_THREADS).0
    }

    fn memory_with(&self, threads: usize) -> MemoryTerms {
        self.memory_parts(threads.max(1)).0
    }

    fn estimate(&self) -> Estimate {
        let (n, edges, build, graph) = self.graph.size();
        let (dim, dim_key) = self.formation.dim();
        let trials = self.trials as f64;
        let steps = self.steps as f64;
        let points = steps + 1.0;
        let methods = self.method.len().max(1) as f64;
        let det = self.detection.as_ref();
        let scenarios = det.map_or(0.0, |d| d.scenario.len() as f64);
        let kappas = det.map_or(0.0, |d| d.kappa_sweep.len() as f64);
        // The κ sweep runs each κ on the main attack, every scenario and an attack-free run.
        let roc_runs = kappas * (scenarios + 2.0);
        // Experiments validated and held besides this one.
        let derived = scenarios + roc_runs;
        let inline = det.filter(|d| d.thresholds == "inline");
        let cal_trials = inline.map_or(0.0, |d| d.calibration_trials as f64);
        let nodes_links = n + 2.0 * edges;
        let per_step = nodes_links * dim;
        let (_, list_entries, list_key) = self.lists();

        let f_trials = Factor::scalar("trials", self.trials);
        let f_steps = Factor::scalar("steps", self.steps);
        let f_methods = Factor::list("method", self.method.len());
        let f_scenarios = Factor::list("detection.scenario", det.map_or(0, |d| d.scenario.len()));
        let f_kappas = Factor::list(
            "detection.kappa_sweep",
            det.map_or(0, |d| d.kappa_sweep.len()),
        );
        let f_bootstrap = Factor::scalar("metrics.bootstrap", self.metrics.bootstrap);
        let f_calibration = Factor::scalar(
            "detection.calibration_trials",
            inline.map_or(0, |d| d.calibration_trials),
        );
        // What one step costs: the graph, or the state dimension.
        let f_space = largest([graph.sized(nodes_links), dim_key.sized(dim)]);

        // Memory: the sum of the buffers a run allocates, term by term (see `memory_parts`).
        let (terms, [f_experiment, f_derived, f_outcomes, f_phase]) =
            self.memory_parts(ESTIMATE_THREADS);
        let phase = terms.total() - terms.experiment - terms.derived - terms.outcomes;
        let (memory, f_memory) = total([
            (terms.experiment, f_experiment),
            (terms.derived, f_derived),
            (terms.outcomes, f_outcomes),
            (phase, f_phase),
        ]);

        // Work: simulation, the detection study's runs, inline calibration (again for the κ
        // sweep's in-sample rates), bootstrap, graph construction, and validation's passes
        // over the lists (and W-MSR's over the agents).
        let sim = methods * trials * steps * per_step;
        let f_sim = largest([
            f_trials.clone(),
            f_steps.clone(),
            f_space.clone(),
            f_methods.clone(),
        ]);
        let extra = (scenarios * methods + roc_runs) * trials * steps * per_step;
        let f_extra = largest([
            f_kappas.sized(roc_runs),
            f_scenarios.sized(scenarios * methods),
            f_trials,
            f_steps,
            f_space.clone(),
        ]);
        let cal_runs = if kappas > 0.0 { 2.0 } else { 1.0 };
        let cal = cal_runs * cal_trials * steps * per_step;
        let boot = methods * self.metrics.bootstrap as f64 * trials * points * (1.0 + scenarios);
        let builds = build * (1.0 + derived);
        let f_builds = largest([
            graph.sized(build),
            f_kappas.sized(roc_runs),
            f_scenarios.sized(scenarios),
        ]);
        let wmsr = self
            .method
            .iter()
            .filter(|m| matches!(m, MethodSpec::Wmsr { .. }))
            .count() as f64;
        let checks = (1.0 + derived) * (list_entries + wmsr * nodes_links);
        let f_checks = largest([
            list_key.sized(list_entries),
            f_space.sized(wmsr * nodes_links),
            f_kappas.sized(roc_runs),
            f_scenarios.sized(scenarios),
        ]);
        let (work, f_work) = total([
            (builds, f_builds),
            (cal, f_calibration),
            (boot, f_bootstrap),
            (sim, f_sim),
            (extra, f_extra),
            (checks, f_checks),
        ]);
        let key = |f: Factor| (f.key.to_string(), f.value);
        Estimate {
            memory_bytes: memory,
            memory_key: key(f_memory),
            work,
            work_key: key(f_work),
        }
    }

    fn check_resources(&self, limits: &Limits) -> Result<(), ConfigError> {
        let det = self.detection.as_ref();
        for (key, len) in [
            ("method", self.method.len()),
            ("detection.scenario", det.map_or(0, |d| d.scenario.len())),
            (
                "detection.kappa_sweep",
                det.map_or(0, |d| d.kappa_sweep.len()),
            ),
            (
                "trajectories.trials",
                self.trajectories.as_ref().map_or(0, |t| t.trials.len()),
            ),
        ] {
            if len > MAX_LIST_ENTRIES {
                return Err(ConfigError::new(
                    key,
                    format!("has {len} entries, at most {MAX_LIST_ENTRIES}"),
                ));
            }
        }
        let e = self.estimate();
        // A limit that is not a number is no limit given.
        let or_default = |limit: f64, default: f64| if limit.is_nan() { default } else { limit };
        let memory_limit = or_default(limits.memory_bytes, Limits::default().memory_bytes);
        let work_limit = or_default(limits.work, Limits::default().work);
        let value = shown(&e.memory_key.1);
        if e.memory_bytes.is_nan() || e.memory_bytes > memory_limit.min(MAX_ADDRESSABLE_BYTES) {
            let message = if memory_limit >= MAX_ADDRESSABLE_BYTES {
                format!(
                    "{value} needs an estimated {} of memory, more than a 64-bit process can address ({}): it cannot be allocated",
                    human_bytes(e.memory_bytes),
                    human_bytes(MAX_ADDRESSABLE_BYTES)
                )
            } else {
                format!(
                    "{value} needs an estimated {} of memory, above the limit of {} (raise it with --max-memory-gb)",
                    human_bytes(e.memory_bytes),
                    human_bytes(memory_limit)
                )
            };
            return Err(ConfigError::new(e.memory_key.0.clone(), message));
        }
        if e.work.is_nan() || e.work > work_limit {
            return Err(ConfigError::new(
                e.work_key.0.clone(),
                format!(
                    "{} needs an estimated {:.2e} updates of work, above the limit of {:.0e} (raise it with --max-work)",
                    shown(&e.work_key.1),
                    e.work,
                    work_limit
                ),
            ));
        }
        Ok(())
    }
}

/// The parts the resource estimate is built from.
pub(crate) trait EstimateParts {
    /// Bytes of the config's lists as a validated experiment holds them (the spec and its
    /// built copies), their number of entries, and the list that takes the most.
    fn lists(&self) -> (f64, f64, Factor);

    /// The terms of [`MemoryTerms`] and the keys that drive the experiment, the derived
    /// experiments, the outcomes and the largest phase.
    ///
    /// Every term is the sum of the buffers the engine allocates for it, from the config's
    /// sizes alone (`n` agents, `L = 2|E|` directed links, dimension `d`, `s` steps), each
    /// buffer named beside its bytes. Where a size is not known before building (the lists
    /// of seen neighbours of the pipeline kernel), the bound the code guarantees is used.
    fn memory_parts(&self, threads: usize) -> (MemoryTerms, [Factor; 4]);
}

impl EstimateParts for ExperimentConfig {
    fn lists(&self) -> (f64, f64, Factor) {
        let mut lists: Vec<(f64, f64, Factor)> = vec![(
            METHOD_BYTES * self.method.len() as f64,
            self.method.len() as f64,
            Factor::list("method", self.method.len()),
        )];
        if let GraphSpec::Edges { edges, .. } = &self.graph {
            // The spec and the edge list handed to the graph.
            let len = edges.len();
            lists.push((
                32.0 * len as f64,
                len as f64,
                Factor::list("graph.edges", len),
            ));
        }
        if let GraphSpec::DirectedEdges { arcs, .. } = &self.graph {
            // The spec, the arc list, its check's set and the digraph's arcs and lists.
            let len = arcs.len();
            lists.push((
                96.0 * len as f64,
                len as f64,
                Factor::list("graph.arcs", len),
            ));
        }
        if let FormationSpec::Positions { positions } = &self.formation {
            let len = positions.len();
            let bytes = 2.0 * rows_bytes(positions);
            lists.push((bytes, len as f64, Factor::list("formation.positions", len)));
        }
        if let Some(states) = &self.initial.states {
            let len = states.len();
            // The spec and the flat copy.
            let bytes = 2.0 * rows_bytes(states);
            lists.push((bytes, len as f64, Factor::list("initial.states", len)));
        }
        let attack_bytes = |a: &AttackSpec| {
            24.0 * a.agents.len() as f64 + 8.0 * a.vector.as_ref().map_or(0, Vec::len) as f64
        };
        if let Some(a) = &self.attack {
            let len = a.agents.len() + a.vector.as_ref().map_or(0, Vec::len);
            lists.push((
                attack_bytes(a),
                len as f64,
                Factor::list("attack.agents", len),
            ));
        }
        if let Some(d) = &self.detection {
            let len = d.kappa_sweep.len();
            lists.push((
                8.0 * len as f64,
                len as f64,
                Factor::list("detection.kappa_sweep", len),
            ));
            let len = d.scenario.len();
            let bytes: f64 = d
                .scenario
                .iter()
                .map(|s| {
                    std::mem::size_of::<ScenarioSpec>() as f64
                        + s.label.len() as f64
                        + s.attack.as_ref().map_or(0.0, attack_bytes)
                })
                .sum();
            lists.push((bytes, len as f64, Factor::list("detection.scenario", len)));
        }
        if let Some(t) = &self.trajectories {
            let len = t.trials.len();
            lists.push((
                16.0 * len as f64,
                len as f64,
                Factor::list("trajectories.trials", len),
            ));
        }
        let bytes = lists.iter().map(|l| l.0).sum();
        let entries = lists.iter().map(|l| l.1).sum();
        let top = lists
            .into_iter()
            .reduce(|a, b| if b.0 > a.0 { b } else { a })
            .map(|l| l.2)
            .expect("the method list");
        (bytes, entries, top)
    }

    fn memory_parts(&self, threads: usize) -> (MemoryTerms, [Factor; 4]) {
        let (n, edges, _, graph) = self.graph.size();
        let (d, dim_key) = self.formation.dim();
        let links = 2.0 * edges;
        let trials = self.trials as f64;
        let steps = self.steps as f64;
        let points = steps + 1.0;
        let methods = self.method.len().max(1) as f64;
        let det = self.detection.as_ref();
        let scenarios = det.map_or(0.0, |dd| dd.scenario.len() as f64);
        let kappas = det.map_or(0.0, |dd| dd.kappa_sweep.len() as f64);
        let roc_runs = kappas * (scenarios + 2.0);
        let derived = scenarios + roc_runs;
        let (list_bytes, _, list_key) = self.lists();
        let f_trials = Factor::scalar("trials", self.trials);
        let f_steps = Factor::scalar("steps", self.steps);
        let f_methods = Factor::list("method", self.method.len());
        let f_scenarios = Factor::list("detection.scenario", det.map_or(0, |dd| dd.scenario.len()));
        let f_kappas = Factor::list(
            "detection.kappa_sweep",
            det.map_or(0, |dd| dd.kappa_sweep.len()),
        );
        let f_space = largest([graph.sized(n + links), dim_key.sized(d)]);

        // The experiment: the graph in its CSR layout, the formation's positions (8 n d),
        // the detection thresholds (per link and agent) and the config's lists.
        let thresholds = det.map_or(0.0, |_| {
            THRESHOLD_LINK_BYTES * links + THRESHOLD_AGENT_BYTES * n
        });
        // A digraph's arcs (16 each, at most one per link), in- and out-lists (8 per arc,
        // 16 per agent) and the mask of its missing arcs (1 per link).
        let directed = if self.graph.is_directed() {
            25.0 * links + 16.0 * n
        } else {
            0.0
        };
        let built = Graph::estimated_bytes(n, links) + 8.0 * n * d + thresholds + directed;
        let one = EXPERIMENT_BYTES + built + list_bytes;
        let f_experiment = if list_bytes > built {
            list_key.clone()
        } else {
            f_space.clone()
        };
        // Every scenario and κ-sweep run is an experiment of its own.
        let derived_bytes = derived * one;
        let f_derived = largest([
            f_kappas.sized(roc_runs),
            f_scenarios.sized(scenarios),
            if built >= list_bytes {
                graph.sized(one / EXPERIMENT_BYTES)
            } else {
                list_key.sized(one / EXPERIMENT_BYTES)
            },
        ]);
        // Outcomes kept for the summaries and tables: per (method, trial) of the run and of
        // each scenario its curve (with the summary's and the table's copies) and record;
        // the bootstrap's resample means and the per-trial metric columns.
        let runs = methods * trials * (1.0 + scenarios);
        let curves = runs * (CURVE_BYTES * points + OUTCOME_BYTES);
        let boot = 32.0 * self.metrics.bootstrap as f64 + 8.0 * trials * points;
        let f_outcomes = if boot > curves {
            Factor::scalar("metrics.bootstrap", self.metrics.bootstrap)
        } else {
            largest([
                f_trials.clone(),
                f_steps.clone(),
                f_methods.clone(),
                f_scenarios.sized(1.0 + scenarios),
            ])
        };

        // An attack's replayed window, in every trial loop.
        let replay = self
            .attack
            .iter()
            .chain(
                det.iter()
                    .flat_map(|dd| dd.scenario.iter().flat_map(|s| &s.attack)),
            )
            .map(|a| replay_bytes(a, n, steps, d))
            .fold(0.0, f64::max);
        let sizes = Sizes { n, links, d, steps };
        let loops = self.trial_loops(sizes, threads, replay);
        let (trial, team_trial, at_once) = (loops.trial, loops.team_trial, loops.at_once);
        let f_trial = if replay > trial - replay {
            largest([f_steps.clone(), f_space.clone()])
        } else {
            f_space.clone()
        };

        let (calibration, f_calibration) =
            self.calibration_bytes(sizes, threads, &loops, thresholds, &f_space);
        let (trajectories, f_traj) = self.trajectory_bytes(sizes, &loops, &graph, &f_space);
        let terms = MemoryTerms {
            experiment: one,
            derived: derived_bytes,
            outcomes: curves + boot,
            trial,
            trials_at_once: at_once,
            team_trial,
            calibration,
            trajectories,
        };
        let running = terms.running();
        let f_phase = if calibration >= running && calibration >= trajectories {
            f_calibration
        } else if trajectories >= running {
            f_traj
        } else {
            f_trial
        };
        (terms, [f_experiment, f_derived, f_outcomes, f_phase])
    }
}
