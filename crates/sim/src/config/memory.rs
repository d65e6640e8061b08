//! The memory of one running trial in each loop that can run it, of inline calibration
//! and of recorded trajectories: the phase terms of the resource estimate (`estimate.rs`).

use super::*;

/// The sizes the memory terms are computed from: `n` agents, `links` directed links,
/// dimension `d`, `steps` steps.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Sizes {
    pub(super) n: f64,
    pub(super) links: f64,
    pub(super) d: f64,
    pub(super) steps: f64,
}

/// Bytes of one running trial in each loop that can run it.
pub(crate) struct TrialLoops {
    /// The pipeline kernel.
    pub(super) pipeline: f64,
    /// The per-agent rules, without and with a detecting rule.
    pub(super) rules: [f64; 2],
    /// Whether the kernels take the trials (dimension, attack, network), and whether the
    /// detector's predictor is nominal.
    pub(super) kernels: bool,
    pub(super) nominal: bool,
    /// The largest trial, and the largest on a team of threads (zero when no team runs).
    pub(super) trial: f64,
    pub(super) team_trial: f64,
    /// Trials running at once.
    pub(super) at_once: f64,
}

/// Bytes of a running trial in each of the engine's layouts.
pub(crate) trait MemoryParts {
    /// Bytes a trial's network adds (links that can be silent or late, double integrators'
    /// velocities, a proximity network's grid) and whether links can be silent.
    fn network_bytes(&self, z: Sizes) -> (f64, bool);

    /// Bytes of one running trial in each loop that can run it, and of the largest (see
    /// [`TrialLoops`]), with at most `threads` trials at once.
    fn trial_loops(&self, z: Sizes, threads: usize, replay: f64) -> TrialLoops;

    /// Bytes of a trial in the pipeline kernel and through the per-agent rules (without and
    /// with a detecting rule), on top of `common`.
    fn pipeline_and_rules_bytes(
        &self,
        z: Sizes,
        common: f64,
        noisy_broadcast: bool,
    ) -> (f64, [f64; 2]);

    /// Bytes of inline calibration (none without it) and the key that drives them.
    fn calibration_bytes(
        &self,
        z: Sizes,
        threads: usize,
        loops: &TrialLoops,
        thresholds: f64,
        f_space: &Factor,
    ) -> (f64, Factor);

    /// Bytes of recording the trajectories (none without them) and the key that drives them.
    fn trajectory_bytes(
        &self,
        z: Sizes,
        loops: &TrialLoops,
        graph: &Factor,
        f_space: &Factor,
    ) -> (f64, Factor);
}

impl MemoryParts for ExperimentConfig {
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
            // step's graphs (at most the graph's links, 8 per link, and 16 per agent); the
            // tracker's candidates, within a radius a quarter wider (1.25^d as many as
            // links, 13 bytes each in cell order with the staged graph, 4 as the grid builds
            // them and 8 in its scan), a third graph (4 per link), its offsets, cell order
            // and positions (24 + 16 d per agent).
            + if net.proximity.is_some() {
                links * (13.0 + 25.0 * 1.25f64.powf(d)) + n * (64.0 + 24.0 * d)
            } else {
                0.0
            };
        (network, silent)
    }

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
}
