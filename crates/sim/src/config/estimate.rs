//! The resource estimate of a config: the bytes of every buffer a run allocates, by
//! phase, and the check against the limits before anything is built.

use super::sizes::{replay_bytes, rows_bytes};
use super::*;

/// The sizes the memory terms are computed from: `n` agents, `links` directed links,
/// dimension `d`, `steps` steps.
#[derive(Debug, Clone, Copy)]
struct Sizes {
    n: f64,
    links: f64,
    d: f64,
    steps: f64,
}

/// Bytes of one running trial in each loop that can run it.
struct TrialLoops {
    /// The pipeline kernel.
    pipeline: f64,
    /// The per-agent rules, without and with a detecting rule.
    rules: [f64; 2],
    /// Whether the kernels take the trials (dimension, attack, network), and whether the
    /// detector's predictor is nominal.
    kernels: bool,
    nominal: bool,
    /// The largest trial, and the largest on a team of threads (zero when no team runs).
    trial: f64,
    team_trial: f64,
    /// Trials running at once.
    at_once: f64,
}

impl ExperimentConfig {
    /// Bytes of the config's lists as a validated experiment holds them (the spec and its
    /// built copies), their number of entries, and the list that takes the most.
    pub(super) fn lists(&self) -> (f64, f64, Factor) {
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

    /// Estimated bytes of the validated [`Experiment`] itself (its graph, formation,
    /// detection thresholds and lists, without any run), e.g. for a sweep that holds every
    /// point's: the `experiment` term of [`ExperimentConfig::memory`].
    pub fn resident_bytes(&self) -> f64 {
        self.memory().experiment
    }

    /// The memory of running this config, term by term (see [`MemoryTerms`]), with
    /// [`ESTIMATE_THREADS`] trials at once: what [`ExperimentConfig::estimate`] checks.
    pub fn memory(&self) -> MemoryTerms {
        self.memory_parts(ESTIMATE_THREADS).0
    }

    /// [`ExperimentConfig::memory`] with at most `threads` trials running at once (a
    /// machine's actual count, e.g. for a sweep's dry run).
    pub fn memory_with(&self, threads: usize) -> MemoryTerms {
        self.memory_parts(threads.max(1)).0
    }

    /// The terms of [`MemoryTerms`] and the keys that drive the experiment, the derived
    /// experiments, the outcomes and the largest phase.
    ///
    /// Every term is the sum of the buffers the engine allocates for it, from the config's
    /// sizes alone (`n` agents, `L = 2|E|` directed links, dimension `d`, `s` steps), each
    /// buffer named beside its bytes. Where a size is not known before building (the lists
    /// of seen neighbours of the pipeline kernel), the bound the code guarantees is used.
    pub(super) fn memory_parts(&self, threads: usize) -> (MemoryTerms, [Factor; 4]) {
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

    /// Bytes a trial's network adds (links that can be silent or late, double integrators'
    /// velocities, a proximity network's grid) and whether links can be silent.
    fn network_bytes(&self, z: Sizes) -> (f64, bool) {
        let Sizes { n, links, d, .. } = z;
        // Links that can be silent or late: per link whether a message arrived, what the
        // receiver uses (1 + 1 bytes) and the last value received (8 d); with delays, the
        // messages in flight over `delay_max + 1` steps (8 d + 8 per link and step) and the
        // newest delivered (8). Double integrators keep velocities (8 n d).
        let net = &self.network;
        let det = self.detection.as_ref();
        let dos = self
            .attack
            .iter()
            .chain(
                det.iter()
                    .flat_map(|dd| dd.scenario.iter().flat_map(|s| &s.attack)),
            )
            .any(|a| a.kind == AttackKindSpec::Dos);
        let in_flight = net.delay_max.unwrap_or(net.delay) as f64;
        let silent = net.loss > 0.0 || in_flight > 0.0 || dos;
        // Loss with held values and nothing else silent: the local kernels' extended
        // broadcast array (`HeldLinks`), else every link's delivered value.
        let held = net.loss > 0.0 && in_flight == 0.0 && !dos && net.missing == MissingSpec::Hold;
        let delivered = links * (2.0 + 8.0 * d);
        let network = if held {
            delivered.max(crate::kernel::links::HeldLinks::<1>::bytes(n, links, net.loss, d))
        } else if silent {
            delivered
        } else {
            0.0
        }
            + if in_flight > 0.0 {
                links * ((in_flight + 1.0) * (8.0 * d + 8.0) + 8.0)
            } else {
                0.0
            }
            + if self.dynamics.kind == DynamicsKindSpec::Double {
                8.0 * n * d
            } else {
                0.0
            }
            // A proximity network: the marks per link (1), and the cell grid's agents, cells
            // and sorted positions (4 + 16 + 4 + 8 d per agent) with this and the last
            // step's graphs (at most the graph's links, 8 per link, and 16 per agent).
            + if net.proximity.is_some() {
                links * 9.0 + n * (40.0 + 8.0 * d)
            } else {
                0.0
            };
        (network, silent)
    }

    /// Bytes of one running trial in each loop that can run it, and of the largest (see
    /// [`TrialLoops`]), with at most `threads` trials at once.
    fn trial_loops(&self, z: Sizes, threads: usize, replay: f64) -> TrialLoops {
        let Sizes { n, links, d, steps } = z;
        let points = steps + 1.0;
        let det = self.detection.as_ref();
        let net = &self.network;
        let (network, silent) = self.network_bytes(z);
        // One running trial. Common to every loop: the initial states (8 n d), the curve
        // (8 per step), this step's noise draws (8 n d per active term), an attack's
        // replayed window (`replay`) and the network's buffers.
        let noise_terms = [&self.noise.process, &self.noise.broadcast]
            .iter()
            .filter(|t| t.kind != NoiseKindSpec::None)
            .count() as f64;
        let noisy_broadcast = self.noise.broadcast.kind != NoiseKindSpec::None;
        let common = 8.0 * n * d + 8.0 * points + 8.0 * n * d * noise_terms + replay + network;
        // A local kernel (none, Huber, W-MSR, the oracle), one thread: the CSR offsets as
        // u32 (the neighbour indices and positions are read from the experiment's), the
        // states (the initial deviations, which replace the initial states above) and the
        // next states (8 n d more), the broadcast array under broadcast noise (8 n d), and
        // the start of each agent's patched links (4 n).
        let local = common
            + crate::kernel::layout_bytes(n, links)
            + 8.0 * n * d
            + if noisy_broadcast { 8.0 * n * d } else { 0.0 }
            + 4.0 * n;
        // The same trial on a team of threads: the initial deviations (8 n d) that both
        // parities of the blocks' states (in place of the states above) start from, and each
        // block's own CSR (4 per link and agent).
        let team = local + 8.0 * n * d + 4.0 * links + 4.0 * n;
        let (pipeline_kernel, rules) = self.pipeline_and_rules_bytes(z, common, noisy_broadcast);
        let nominal = det.is_some_and(|dd| dd.predictor == PredictorSpec::Nominal);
        // Trials the kernels decline run through the rules (see `runner::kernel_allowed`).
        let stealthy = self
            .attack
            .iter()
            .any(|a| a.kind == AttackKindSpec::Stealthy);
        // One-way arcs count as one listed graph (a digraph given with both arcs of every
        // link is counted alike, an overestimate).
        let switching = net
            .switching
            .as_ref()
            .map(|sw| sw.graphs.len() as f64)
            .or(self.graph.is_directed().then_some(1.0));
        let marked = (switching.is_some() && silent) || net.proximity.is_some();
        let kernels = d <= 3.0 && !stealthy && !marked;
        // A switching network or one-way arcs through the local kernels: each listed graph's
        // own lists.
        let local = local
            + switching.map_or(0.0, |g| {
                crate::kernel::links::SubgraphLinks::<1>::bytes(g, n, links)
            });
        let method_trial = |m: &MethodSpec| -> (f64, bool) {
            match m {
                MethodSpec::Sosh {
                    hallucination,
                    hallucinate_missing,
                    ..
                } if kernels
                    && !silent
                    && !hallucinate_missing
                    && nominal
                    && matches!(
                        hallucination,
                        HallucinationSpec::Nominal | HallucinationSpec::Oracle
                    ) =>
                {
                    (pipeline_kernel, false)
                }
                MethodSpec::Sosh { .. } => (rules[1], false),
                MethodSpec::SoshOracle { .. } if switching.is_some() => (rules[0], false),
                MethodSpec::Custom { .. } => (rules[0], false),
                _ if kernels => (local, true),
                _ => (rules[0], false),
            }
        };
        let per_method: Vec<(f64, bool)> = self.method.iter().map(method_trial).collect();
        let trial = per_method.iter().map(|t| t.0).fold(common, f64::max);
        let jobs = self.method.len().max(1) as f64 * self.trials as f64;
        let at_once = jobs.min(threads as f64);
        // Fewer jobs than threads on a large graph: one trial at a time, split across agents.
        let team_trial = if n >= crate::runner::AGENT_PARALLEL_MIN as f64 && jobs < threads as f64 {
            per_method
                .iter()
                .map(|&(t, is_local)| if is_local { t - local + team } else { t })
                .fold(0.0, f64::max)
        } else {
            0.0
        };
        TrialLoops {
            pipeline: pipeline_kernel,
            rules,
            kernels,
            nominal,
            trial,
            team_trial,
            at_once,
        }
    }

    /// Bytes of a trial in the pipeline kernel and through the per-agent rules (without and
    /// with a detecting rule), on top of `common`.
    fn pipeline_and_rules_bytes(
        &self,
        z: Sizes,
        common: f64,
        noisy_broadcast: bool,
    ) -> (f64, [f64; 2]) {
        let Sizes { n, links, d, .. } = z;
        // The pipeline kernel. Per link: thresholds, means and deviations (24), squared
        // thresholds (8), neighbour (4), list start (4), the list of seen neighbours (2 per
        // entry, at most half the degree plus one; one on a complete graph), the held
        // hallucination (8 d), flag (1), agreement count (4), spoofed and detection slots
        // (8). Per agent: its threshold and fingerprint (16), positions, states, previous
        // and next states (32 d), counters (6), and two broadcast arrays under broadcast
        // noise (16 d). The kernel reads the graph's wide CSR view.
        let entries = match self.graph {
            GraphSpec::Complete { .. } => 1.0,
            _ => links / n.max(1.0) / 2.0 + 1.0,
        };
        let pipeline_kernel = common
            + Graph::wide_view_bytes(n, links)
            + links * (53.0 + 8.0 * d + 2.0 * entries)
            + n * (22.0 + 32.0 * d + if noisy_broadcast { 16.0 * d } else { 0.0 });
        // The trial loop through per-agent rules (dimensions above 3, other predictors and
        // hallucinations, recorded trajectories): desired displacements and received values
        // per link (16 d), a flag per link, four state arrays (32 n d), one rule per agent,
        // and a detecting rule's per-link state: its seen neighbours' values (degree ×
        // (40 + 8 d)) and two histories of `window` broadcasts.
        let window = self
            .detection
            .as_ref()
            .map_or(0, |dd| dd.window.unwrap_or(3)) as f64;
        let detecting_rule_link =
            links / n.max(1.0) * (40.0 + 8.0 * d) + 16.0 * d * (window + 1.0) + 64.0;
        let rules = |detecting: bool| {
            common
                + Graph::wide_view_bytes(n, links)
                + links * (16.0 * d + 1.0)
                + 32.0 * n * d
                + RULE_AGENT_BYTES * n
                + if detecting {
                    links * detecting_rule_link
                } else {
                    0.0
                }
        };
        (pipeline_kernel, [rules(false), rules(true)])
    }

    /// Bytes of inline calibration (none without it) and the key that drives them.
    fn calibration_bytes(
        &self,
        z: Sizes,
        threads: usize,
        loops: &TrialLoops,
        thresholds: f64,
        f_space: &Factor,
    ) -> (f64, Factor) {
        let Sizes { n, links, d, steps } = z;
        let inline = self
            .detection
            .as_ref()
            .filter(|dd| dd.thresholds == "inline");
        // Inline calibration, before the run: the calibration experiment's copy of the graph
        // and formation, the kept residuals (at most 2²² of them) and the merged calibrator,
        // then the larger of two stages: the trials at once, each with its calibrator and
        // monitoring pipeline; or the finish, into the thresholds, with one trial replayed
        // when the residuals were not kept.
        inline.map_or_else(
            || (0.0, f_space.clone()),
            |dd| {
                let cal_trials = dd.calibration_trials as f64;
                let cal_at_once = cal_trials.min(threads as f64);
                let calibrator = CALIBRATOR_LINK_BYTES * links + CALIBRATOR_AGENT_BYTES * n;
                let samples = links * steps * cal_trials;
                let stored = samples.min(CALIBRATION_STORE);
                let monitor = if loops.kernels && loops.nominal {
                    loops.pipeline
                } else {
                    loops.rules[1]
                };
                let replayed = if samples > CALIBRATION_STORE {
                    monitor
                } else {
                    0.0
                };
                let bytes = EXPERIMENT_BYTES
                    + Graph::estimated_bytes(n, links)
                    + 8.0 * n * d
                    + 8.0 * stored
                    + calibrator
                    + (cal_at_once * (calibrator + monitor)).max(thresholds + replayed);
                let f = largest([
                    f_space.clone(),
                    Factor::scalar("detection.calibration_trials", dd.calibration_trials)
                        .sized(cal_at_once),
                ]);
                (bytes, f)
            },
        )
    }

    /// Bytes of recording the trajectories (none without them) and the key that drives them.
    fn trajectory_bytes(
        &self,
        z: Sizes,
        loops: &TrialLoops,
        graph: &Factor,
        f_space: &Factor,
    ) -> (f64, Factor) {
        let Sizes { n, links, d, steps } = z;
        let methods = self.method.len().max(1) as f64;
        // Recorded trajectories, after the run: per (method, listed trial) and kept frame
        // the states (8 n d), received and used values (16 L d) and flags (L), its copy of
        // the CSR, and the trial that records it (through the rules).
        self.trajectories.as_ref().map_or_else(
            || (0.0, f_space.clone()),
            |t| {
                let stride = t.stride.max(1);
                let kept = (steps / stride as f64).ceil();
                let recorded = methods * t.trials.len() as f64;
                let frame = 8.0 * n * d + 16.0 * links * d + links + 96.0;
                let each = kept * frame + 8.0 * (n + 1.0 + links) + 8.0 * n * d;
                let recorder = self
                    .method
                    .iter()
                    .map(|m| loops.rules[usize::from(matches!(m, MethodSpec::Sosh { .. }))])
                    .fold(0.0, f64::max);
                let f = largest([
                    graph.sized(n),
                    Factor::scalar("trajectories.stride", stride).sized(kept),
                    Factor::list("trajectories.trials", t.trials.len()),
                ]);
                (recorded * each + recorder, f)
            },
        )
    }

    /// Estimates the peak memory and the work of running this config, from its sizes only:
    /// the run, its detection study (every scenario and κ-sweep run, each validated as an
    /// experiment of its own) and everything validation builds. Every list of the config
    /// counts, and nothing depends on the machine (see [`ESTIMATE_THREADS`]), so a config is
    /// accepted or refused alike everywhere.
    pub fn estimate(&self) -> Estimate {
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

    /// Rejects a config with a list longer than [`MAX_LIST_ENTRIES`], or whose estimated
    /// memory or work exceeds `limits` (memory never beyond [`MAX_ADDRESSABLE_BYTES`]).
    pub fn check_resources(&self, limits: &Limits) -> Result<(), ConfigError> {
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
