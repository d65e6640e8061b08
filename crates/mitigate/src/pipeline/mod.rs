//! The full SOSH pipeline: detect → disconnect → hallucinate → control (paper, "Response
//! Mechanism"), run by every agent on what it receives.
//!
//! At step `k` agent `i`
//!
//! 1. predicts each neighbour's broadcast `x̂_j[k]` with its [`Predictor`] from the values it
//!    held for `j` (and, for the nominal model, for `j`'s in-neighbours that it hears) at `k − 1`;
//! 2. forms the residuals `r_ij = ‖y_j[k] − x̂_j[k]‖` (eq. residual) and, once warmed up,
//!    tests the trusted links with its [`Detector`] (eq. residual_detect);
//! 3. disconnects every flagged `j` and from then on uses a hallucinated value `h_j[k]`,
//!    advanced every step by the [`Hallucination`] model;
//! 4. applies the consensus input `u_i = Σ_j (x_i − b_j − d_ij)` with `b_j = y_j` for trusted
//!    and `b_j = h_j` for disconnected neighbours.
//!
//! Disconnection latches unless a reconnection policy is set: after `m` consecutive steps in
//! which `j`'s broadcasts agree with the prediction again (`r_ij ≤ δ_ij`), `j` is trusted again.
//! While `j` is disconnected its residual is computed from its own received broadcasts (and
//! `i`'s held values of the others), so a false alarm on an honest neighbour heals, while a
//! biased broadcast stays inconsistent with the nominal model (its consensus term carries the
//! bias). A Taylor predictor only sees changes, so with it a constant bias reconnects soon
//! after onset; reconnection is meant for the nominal predictor.
//!
//! Only [`Hallucination::Oracle`] (the paper's `f(x) = γx + Δ(x)`, eq. fsecond, on `j`'s true
//! state) reads the ground truth, and its rules are [`OracleRule`]s.

use std::sync::Arc;

use sosh_detect::{
    AnyDetector, Detector, FlagRule, History, Predictor, ResidualDetector, Stats, TaylorFit,
    Thresholds, link_residual, nominal_predict,
};

use crate::error::MitigationError;
use crate::rule::{AgentContext, AgentRule, LinkStatus, LocalRule, Mitigation, OracleRule};
use crate::sosh_oracle::hallucinate_oracle;
use crate::view::{AgentView, Arrival, Truth};

/// How a disconnected neighbour's state is hallucinated.
#[derive(Debug, Clone, PartialEq)]
pub enum Hallucination {
    /// Taylor extrapolation (order 2: the introduction's velocity + acceleration prediction;
    /// order 1: its "first-order" alternative) of the polynomial fitted to `j`'s last `W`
    /// held values, evaluated `k − k_last` steps ahead; with fewer than `W` values held at
    /// the flag, the newest value is held.
    ///
    /// With a `horizon` H the polynomial is followed for at most H steps past the last trusted
    /// value and then held: a fit over W noisy samples says nothing about motion far beyond
    /// them, and an order-2 polynomial drifts quadratically in time. Without one (the literal
    /// reading) it is extrapolated for as long as `j` stays disconnected.
    Taylor {
        /// The polynomial fit.
        fit: TaylorFit,
        /// Steps the polynomial is followed before its value is held.
        horizon: Option<usize>,
    },
    /// Rollout of `j`'s nominal update from the values `i` holds (see
    /// [`sosh_detect::nominal_predict`]).
    Nominal,
    /// The paper's `f(x_j) = γx_j + Δ(x_j)` (eq. fsecond, `‖Δ‖ = (M/2)‖x‖²`, eq. DeltaBound)
    /// on `j`'s *true* state: an oracle.
    Oracle {
        /// Gain γ.
        gamma: f64,
        /// Curvature bound M.
        m: f64,
    },
}

impl Hallucination {
    /// Name used in configs and tables: `taylor2`, `taylor1`, `nominal`, `oracle`.
    pub fn name(&self) -> String {
        match self {
            Hallucination::Taylor { fit, horizon: None } => format!("taylor{}", fit.order()),
            Hallucination::Taylor {
                fit,
                horizon: Some(h),
            } => format!("taylor{}_h{h}", fit.order()),
            Hallucination::Nominal => "nominal".into(),
            Hallucination::Oracle { .. } => "oracle".into(),
        }
    }
}

/// Detection settings shared by every agent of a method.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectionSetup {
    /// Predictor of the residuals.
    pub predictor: Predictor,
    /// Calibrated statistics; `None` monitors without ever flagging (used to calibrate).
    pub thresholds: Option<Arc<Thresholds>>,
    /// `κ` in `δ = r̄ + κσ`.
    pub kappa: f64,
    /// Lower bound of every threshold (guards noise-free runs against round-off alarms).
    pub floor: f64,
    /// How an alarm names a neighbour.
    pub rule: FlagRule,
    /// No test before this step (and never before the predictor has its history).
    pub warm_up: usize,
    /// Reconnect after this many consecutive agreeing steps; `None` latches.
    pub reconnect: Option<usize>,
    /// A per-link residual test in place of the paper's `r > δ` (a copy per link, fed the
    /// link's residual with its calibration statistics); `None` is the paper's κσ test.
    /// Needs the per-link flag rule.
    pub sequential: Option<AnyDetector>,
}

impl DetectionSetup {
    /// Monitoring only: residuals are computed, nothing is ever flagged.
    pub fn monitor(predictor: Predictor, warm_up: usize) -> Self {
        Self {
            predictor,
            thresholds: None,
            kappa: 0.0,
            floor: 0.0,
            rule: FlagRule::Link,
            warm_up,
            reconnect: None,
            sequential: None,
        }
    }

    /// Checks `κ ≥ 0`, `floor ≥ 0` and `reconnect ≥ 1`.
    pub fn validate(&self) -> Result<(), MitigationError> {
        if !(self.kappa.is_finite() && self.kappa >= 0.0) {
            return Err(MitigationError::out_of_range(
                "kappa",
                "finite and >= 0",
                self.kappa,
            ));
        }
        if !(self.floor.is_finite() && self.floor >= 0.0) {
            return Err(MitigationError::out_of_range(
                "floor",
                "finite and >= 0",
                self.floor,
            ));
        }
        if self.reconnect == Some(0) {
            return Err(MitigationError::out_of_range(
                "reconnect",
                ">= 1 (omit it to latch)",
                0.0,
            ));
        }
        Ok(())
    }
}

/// The SOSH pipeline as a [`Mitigation`]: one detector + hallucination model per agent.
#[derive(Debug, Clone)]
pub struct SoshPipeline {
    name: String,
    detection: Arc<DetectionSetup>,
    hallucination: Hallucination,
    hallucinate_missing: bool,
}

impl SoshPipeline {
    /// The pipeline named `sosh_<hallucination>` (or `name`).
    pub fn new(
        detection: Arc<DetectionSetup>,
        hallucination: Hallucination,
        name: Option<String>,
    ) -> Result<Self, MitigationError> {
        detection.validate()?;
        if let Hallucination::Oracle { gamma, m } = hallucination {
            crate::SoshOracle::new(gamma, m)?;
        }
        let name = name.unwrap_or_else(|| format!("sosh_{}", hallucination.name()));
        Ok(Self {
            name,
            detection,
            hallucination,
            hallucinate_missing: false,
        })
    }

    /// With `on`, a trusted link on which nothing arrived and whose last value the network
    /// holds ([`Arrival::Held`]) is controlled on the hallucination, as
    /// a flagged one is, instead of on the held value. The detector is not involved: the
    /// link is still trusted and is tested again when a message arrives. The stand-in also
    /// becomes the predictor's base for the link, so the first message after a gap is tested
    /// against a prediction of the present, not of the step after the last message that
    /// arrived. A pipeline with it runs through its rules (it has no kernel).
    pub fn hallucinating_missing(mut self, on: bool) -> Self {
        self.hallucinate_missing = on;
        self
    }

    /// Whether held links are hallucinated (see [`SoshPipeline::hallucinating_missing`]).
    pub fn hallucinates_missing(&self) -> bool {
        self.hallucinate_missing
    }

    /// The detection settings.
    pub fn detection(&self) -> &DetectionSetup {
        &self.detection
    }

    /// The hallucination model.
    pub fn hallucination(&self) -> &Hallucination {
        &self.hallucination
    }
}

impl Mitigation for SoshPipeline {
    fn name(&self) -> String {
        self.name.clone()
    }
    fn is_oracle(&self) -> bool {
        matches!(self.hallucination, Hallucination::Oracle { .. })
    }
    fn kernel(&self) -> Option<crate::Kernel> {
        if self.hallucinate_missing {
            return None;
        }
        let oracle = match (&self.detection.predictor, &self.hallucination) {
            (Predictor::Nominal, Hallucination::Nominal) => None,
            (Predictor::Nominal, Hallucination::Oracle { gamma, m }) => Some((*gamma, *m)),
            _ => return None,
        };
        Some(crate::Kernel::Pipeline {
            detection: self.detection.clone(),
            oracle,
        })
    }
    fn agent_rule(&self, ctx: &AgentContext<'_>) -> AgentRule {
        let mut core = PipelineCore::new(ctx, &self.detection, self.hallucination.clone());
        core.hallucinate_missing = self.hallucinate_missing;
        if self.is_oracle() {
            AgentRule::Oracle(Box::new(OraclePipelineRule(core)))
        } else {
            AgentRule::Local(Box::new(PipelineRule(core)))
        }
    }
}

/// Where agent `i` gets its value of one of `j`'s neighbours `l`.
#[derive(Debug, Clone, Copy)]
enum Source {
    /// `l = i`: its own previous state.
    Own,
    /// `l` is `i`'s neighbour in this slot.
    Slot(usize),
}

/// Per agent, per trial state of the pipeline.
#[derive(Debug, Clone)]
struct PipelineCore {
    dim: usize,
    dt: f64,
    neighbors: Vec<usize>,
    predictor: Predictor,
    hallucination: Hallucination,
    detector: Detector,
    /// Per-slot sequential detectors and their links' statistics (empty: the κσ test).
    sequential: Vec<(AnyDetector, Stats)>,
    warm_up: usize,
    reconnect: Option<usize>,
    /// Control held links on the hallucination.
    hallucinate_missing: bool,
    /// For each slot: the neighbours of `j` that `i` sees, with `d_jl`.
    seen: Vec<Vec<(Source, Vec<f64>)>>,
    /// Values held for each neighbour (trusted broadcasts or hallucinations), oldest first.
    beliefs: Vec<History>,
    /// Broadcasts received from each neighbour, trusted or not, oldest first.
    raw: Vec<History>,
    own_prev: Vec<f64>,
    /// Taylor hallucination: fitted coefficients and the step of the newest trusted value.
    fit: Vec<Option<(Vec<f64>, usize)>>,
    agree: Vec<usize>,
    flagged_list: Vec<usize>,
    status: Vec<LinkStatus>,
    // Scratch.
    predicted: Vec<f64>,
    residuals: Vec<Option<f64>>,
    tested: Vec<Option<f64>>,
    alarms: Vec<bool>,
    held: Vec<f64>,
    scratch: Vec<f64>,
}

impl PipelineCore {
    fn new(ctx: &AgentContext<'_>, det: &DetectionSetup, hallucination: Hallucination) -> Self {
        let i = ctx.agent;
        let neighbors = ctx.graph.neighbors(i).to_vec();
        let dim = ctx.formation.dim();
        let deg = neighbors.len();
        let detector = match &det.thresholds {
            None => Detector::never(deg),
            Some(th) => Detector::new(th, i, &neighbors, det.kappa, det.floor, det.rule)
                .unwrap_or_else(|e| panic!("thresholds were validated against the graph: {e}")),
        };
        let sequential = match (&det.sequential, &det.thresholds) {
            (Some(proto), Some(th)) => neighbors
                .iter()
                .map(|&j| {
                    let stats = *th
                        .link(i, j)
                        .unwrap_or_else(|| panic!("thresholds were validated against the graph"));
                    (proto.clone(), stats)
                })
                .collect(),
            _ => Vec::new(),
        };
        // The nominal model of `j` sums over `j`'s in-neighbours `l` (those `j` receives
        // from) whose values `i` holds: itself, or a neighbour `i` receives from. On an
        // undirected network these are `j`'s neighbours in `i`'s closed neighbourhood; a
        // neighbour `i` does not hear at all gets no model.
        let hears = |from: usize, to: usize| ctx.digraph.is_none_or(|d| d.has_arc(from, to));
        let seen = neighbors
            .iter()
            .map(|&j| {
                if !hears(j, i) {
                    return Vec::new();
                }
                ctx.graph
                    .neighbors(j)
                    .iter()
                    .filter(|&&l| hears(l, j))
                    .filter_map(|&l| {
                        let src = if l == i {
                            Some(Source::Own)
                        } else if hears(l, i) {
                            neighbors.binary_search(&l).ok().map(Source::Slot)
                        } else {
                            None
                        };
                        src.map(|s| (s, ctx.formation.displacement(j, l)))
                    })
                    .collect()
            })
            .collect();
        let cap = det
            .predictor
            .min_history()
            .max(match &hallucination {
                Hallucination::Taylor { fit, .. } => fit.window(),
                _ => 1,
            })
            .max(1);
        Self {
            dim,
            dt: ctx.dt,
            predictor: det.predictor.clone(),
            hallucination,
            detector,
            sequential,
            warm_up: det.warm_up.max(det.predictor.min_history()),
            reconnect: det.reconnect,
            hallucinate_missing: false,
            seen,
            beliefs: vec![History::new(dim, cap); deg],
            raw: vec![History::new(dim, det.predictor.min_history().max(1)); deg],
            own_prev: Vec::new(),
            fit: vec![None; deg],
            agree: vec![0; deg],
            flagged_list: Vec::new(),
            status: neighbors
                .iter()
                .map(|&j| LinkStatus {
                    neighbor: j,
                    residual: None,
                    tested: false,
                    alarm: false,
                    flagged: false,
                })
                .collect(),
            neighbors,
            predicted: vec![0.0; deg * dim],
            residuals: vec![None; deg],
            tested: vec![None; deg],
            alarms: vec![false; deg],
            held: vec![0.0; deg * dim],
            scratch: vec![0.0; dim],
        }
    }

    /// Nominal-model value of slot `s` one step after `prev_j`, with the held values of
    /// `j`'s neighbours.
    fn nominal(&self, s: usize, prev_j: &[f64], out: &mut [f64]) {
        let terms = self.seen[s].iter().map(|(src, d)| {
            let b = match *src {
                Source::Own => &self.own_prev[..],
                Source::Slot(t) => self.beliefs[t].back(0),
            };
            (b, &d[..])
        });
        nominal_predict(prev_j, terms, self.dt, out);
    }

    fn step(&mut self, view: &AgentView<'_>, truth: Option<&Truth<'_>>, u: &mut [f64]) {
        let (d, deg, k) = (self.dim, self.neighbors.len(), view.k);
        let warm = !self.own_prev.is_empty() && k >= self.warm_up;
        // 1–2. Predict and form residuals. `j`'s own past comes from what it broadcast (equal
        // to the held values while trusted), so a disconnected `j` is tested on whether its
        // broadcasts are consistent again, not on whether they match the hallucination.
        // One per-agent buffer instead of an allocation per link and step.
        let mut p = std::mem::take(&mut self.scratch);
        for s in 0..deg {
            p.iter_mut().for_each(|v| *v = 0.0);
            // Nothing arrived: no residual, and the detector's state waits for the next one.
            let ok = warm
                && view.arrived(s)
                && self.raw[s].len() >= self.predictor.min_history()
                && match &self.predictor {
                    Predictor::Nominal => {
                        self.nominal(s, self.raw[s].back(0), &mut p);
                        true
                    }
                    Predictor::Taylor(t) => t.predict(&self.raw[s], &mut p),
                };
            self.residuals[s] = ok.then(|| link_residual(view.received_from(s), &p));
            self.predicted[s * d..(s + 1) * d].copy_from_slice(&p);
            let trusted = !self.status[s].flagged;
            self.tested[s] = if trusted { self.residuals[s] } else { None };
        }
        // Test the trusted links (eq. residual_detect), or feed their sequential detectors.
        if self.sequential.is_empty() {
            self.detector.alarms(&self.tested, &mut self.alarms);
        } else {
            for (s, (det, stats)) in self.sequential.iter_mut().enumerate() {
                self.alarms[s] = self.tested[s].is_some_and(|r| det.step(r, stats));
            }
        }
        // 3. Disconnect, or reconnect after m agreeing steps.
        for s in 0..deg {
            let st = &mut self.status[s];
            st.residual = self.residuals[s];
            st.tested = self.tested[s].is_some();
            st.alarm = self.alarms[s];
            if !st.flagged {
                if self.alarms[s] {
                    st.flagged = true;
                    self.agree[s] = 0;
                    self.fit[s] = match &self.hallucination {
                        Hallucination::Taylor { fit: t, .. } => {
                            // Until `W` values are held the fit is not made and the newest
                            // value is held instead: fits of a few early, transient samples
                            // extrapolate badly and turn false alarms into cascades.
                            let coef = t.coefficients(&self.beliefs[s]).unwrap_or_else(|| {
                                let mut c = vec![0.0; (t.order() + 1) * d];
                                c[..d].copy_from_slice(self.beliefs[s].back(0));
                                c
                            });
                            Some((coef, k - 1))
                        }
                        _ => None,
                    };
                }
            } else if let (Some(m), Some(r)) = (self.reconnect, self.residuals[s]) {
                // A flagged link's sequential detector keeps being fed: it agrees while it
                // would not alarm, and starts over once the link is trusted again.
                let agrees = match self.sequential.get_mut(s) {
                    None => r <= self.detector.link_threshold(s),
                    Some((det, stats)) => !det.step(r, stats),
                };
                if agrees {
                    self.agree[s] += 1;
                    if self.agree[s] >= m {
                        st.flagged = false;
                        self.fit[s] = None;
                        if let Some((det, _)) = self.sequential.get_mut(s) {
                            det.reset();
                        }
                    }
                } else {
                    self.agree[s] = 0;
                }
            }
        }
        // Values used for control: broadcasts, or hallucinations advanced to step k.
        let mut b = p;
        for s in 0..deg {
            b.iter_mut().for_each(|v| *v = 0.0);
            let lost = self.hallucinate_missing && view.arrival(s) == Arrival::Held;
            if !self.status[s].flagged && !lost {
                b.copy_from_slice(view.received_from(s));
            } else {
                match &self.hallucination {
                    // A held link: the fit of its last W values, one step ahead.
                    Hallucination::Taylor { fit: t, .. } if !self.status[s].flagged => {
                        if !t.predict(&self.beliefs[s], &mut b) {
                            b.copy_from_slice(view.received_from(s));
                        }
                    }
                    Hallucination::Taylor { horizon, .. } => {
                        let (coef, at) = self.fit[s].as_ref().expect("fitted when flagged");
                        let ahead = horizon.map_or(k - at, |h| (k - at).min(h));
                        TaylorFit::evaluate(coef, ahead as f64, &mut b);
                    }
                    Hallucination::Nominal => self.nominal(s, self.beliefs[s].back(0), &mut b),
                    Hallucination::Oracle { gamma, m } => {
                        let t = truth.expect("oracle hallucination is run as an OracleRule");
                        hallucinate_oracle(*gamma, *m, t.state(self.neighbors[s], d), &mut b);
                    }
                }
            }
            self.held[s * d..(s + 1) * d].copy_from_slice(&b);
        }
        self.scratch = b;
        // 4. Control on the held values (a trusted link on which nothing arrived holds what
        // arrived last, or is left out under the `absent` rule).
        for s in 0..deg {
            if !self.status[s].flagged && !view.in_use(s) {
                continue;
            }
            let b = &self.held[s * d..(s + 1) * d];
            let dij = view.desired_to(s);
            for c in 0..d {
                u[c] += view.own[c] - b[c] - dij[c];
            }
        }
        for s in 0..deg {
            self.beliefs[s].push(&self.held[s * d..(s + 1) * d]);
            // The predictor's base is j's last message that arrived, or, with
            // `hallucinate_missing`, the hallucination that stood in for a missing one (so the
            // first message after a gap is tested against a current prediction).
            if view.arrived(s) {
                self.raw[s].push(view.received_from(s));
            } else if self.hallucinate_missing
                && view.arrival(s) == Arrival::Held
                && !self.status[s].flagged
            {
                self.raw[s].push(&self.held[s * d..(s + 1) * d]);
            }
        }
        self.own_prev.clear();
        self.own_prev.extend_from_slice(view.own);
        self.flagged_list.clear();
        for s in 0..deg {
            if self.status[s].flagged {
                self.flagged_list.push(self.neighbors[s]);
            }
        }
    }
}

/// The pipeline with a non-oracle hallucination model: uses only the agent's view.
#[derive(Debug, Clone)]
struct PipelineRule(PipelineCore);

impl LocalRule for PipelineRule {
    fn control(&mut self, view: &AgentView<'_>, u: &mut [f64]) {
        self.0.step(view, None, u);
    }
    fn flagged(&self) -> &[usize] {
        &self.0.flagged_list
    }
    fn links(&self) -> &[LinkStatus] {
        &self.0.status
    }
    fn used(&self) -> &[f64] {
        &self.0.held
    }
}

/// The pipeline with the oracle hallucination `f(x_j)` on true states.
#[derive(Debug, Clone)]
struct OraclePipelineRule(PipelineCore);

impl OracleRule for OraclePipelineRule {
    fn control(&mut self, view: &AgentView<'_>, truth: &Truth<'_>, u: &mut [f64]) {
        self.0.step(view, Some(truth), u);
    }
    fn links(&self) -> &[LinkStatus] {
        &self.0.status
    }
    fn used(&self) -> &[f64] {
        &self.0.held
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sosh_detect::{LinkStats, Stats};
    use sosh_graph::{Formation, Graph};

    /// Thresholds with δ = 0.5 on every link of `g` (mean 0.5, σ 0).
    fn flat_thresholds(g: &Graph) -> Arc<Thresholds> {
        let st = Stats {
            count: 1,
            mean: 0.5,
            std: 0.0,
        };
        let mut links = Vec::new();
        for i in 0..g.n_nodes() {
            for &j in g.neighbors(i) {
                links.push(LinkStats {
                    agent: i,
                    neighbor: j,
                    stats: st,
                });
            }
        }
        Arc::new(Thresholds {
            predictor: "nominal".into(),
            warm_up: 1,
            links,
            agents: vec![st; g.n_nodes()],
        })
    }

    fn setup(g: &Graph, predictor: Predictor, reconnect: Option<usize>) -> Arc<DetectionSetup> {
        Arc::new(DetectionSetup {
            predictor,
            thresholds: Some(flat_thresholds(g)),
            kappa: 3.0,
            floor: 0.0,
            rule: FlagRule::Link,
            warm_up: 1,
            reconnect,
            sequential: None,
        })
    }

    /// Agent 0 of a 1-D path 0 – 1 with zero displacements: neighbour 1 broadcasts `ys[k]`.
    fn drive(method: &SoshPipeline, own: &[f64], ys: &[f64]) -> (Vec<f64>, Vec<bool>) {
        let g = Graph::path(2).unwrap();
        let f = Formation::from_positions(vec![vec![0.0], vec![0.0]]).unwrap();
        let ctx = AgentContext {
            agent: 0,
            graph: &g,
            digraph: None,
            formation: &f,
            dt: 0.1,
        };
        let AgentRule::Local(mut rule) = method.agent_rule(&ctx) else {
            panic!("local expected")
        };
        let mut us = Vec::new();
        let mut flags = Vec::new();
        for (k, (&x, &y)) in own.iter().zip(ys).enumerate() {
            let view = AgentView {
                agent: 0,
                k,
                own: &[x],
                neighbors: &[1],
                received: &[y],
                desired: &[0.0],
                arrivals: &[],
            };
            let mut u = [0.0];
            rule.control(&view, &mut u);
            us.push(u[0]);
            flags.push(!rule.flagged().is_empty());
        }
        (us, flags)
    }

    #[test]
    fn taylor2_hallucination_continues_the_trusted_parabola() {
        let g = Graph::path(2).unwrap();
        let p = SoshPipeline::new(
            setup(&g, Predictor::Taylor(TaylorFit::new(2, 3).unwrap()), None),
            Hallucination::Taylor {
                fit: TaylorFit::new(2, 3).unwrap(),
                horizon: None,
            },
            None,
        )
        .unwrap();
        assert_eq!(p.name(), "sosh_taylor2");
        // j follows t² for k < 5, then jumps by 10 and stays spoofed.
        let ys: Vec<f64> = (0..8)
            .map(|k| {
                let t = k as f64;
                t * t + if k >= 5 { 10.0 } else { 0.0 }
            })
            .collect();
        let own = vec![0.0; 8];
        let (us, flags) = drive(&p, &own, &ys);
        assert_eq!(flags, [false, false, false, false, false, true, true, true]);
        // Before the flag u = 0 − y; after it u = −t² (the parabola continued), not −(t² + 10).
        for k in 0..8 {
            let t = k as f64;
            assert!((us[k] + t * t).abs() < 1e-9, "k = {k}: {}", us[k]);
        }
    }

    #[test]
    fn taylor2_with_horizon_follows_the_parabola_then_holds() {
        let g = Graph::path(2).unwrap();
        let p = SoshPipeline::new(
            setup(&g, Predictor::Taylor(TaylorFit::new(2, 3).unwrap()), None),
            Hallucination::Taylor {
                fit: TaylorFit::new(2, 3).unwrap(),
                horizon: Some(2),
            },
            None,
        )
        .unwrap();
        assert_eq!(p.name(), "sosh_taylor2_h2");
        let ys: Vec<f64> = (0..10)
            .map(|k| {
                let t = k as f64;
                t * t + if k >= 5 { 10.0 } else { 0.0 }
            })
            .collect();
        let (us, _) = drive(&p, &[0.0; 10], &ys);
        // Last trusted value at k = 4; the parabola is followed to k = 6 and then held at 36.
        for k in 0..10 {
            let t = (k.min(6)) as f64;
            assert!((us[k] + t * t).abs() < 1e-9, "k = {k}: {}", us[k]);
        }
    }

    #[test]
    fn taylor1_hallucination_is_a_line_and_latches() {
        let g = Graph::path(2).unwrap();
        let p = SoshPipeline::new(
            setup(&g, Predictor::Taylor(TaylorFit::new(1, 2).unwrap()), None),
            Hallucination::Taylor {
                fit: TaylorFit::new(1, 2).unwrap(),
                horizon: None,
            },
            None,
        )
        .unwrap();
        // Linear 2k, spoofed by +5 only at k = 4..5, honest again afterwards.
        let ys: Vec<f64> = (0..9)
            .map(|k| 2.0 * k as f64 + if (4..=5).contains(&k) { 5.0 } else { 0.0 })
            .collect();
        let (us, flags) = drive(&p, &[0.0; 9], &ys);
        assert!(flags[4] && flags[8], "latched");
        for k in 0..9 {
            assert!((us[k] + 2.0 * k as f64).abs() < 1e-9, "k = {k}");
        }
    }

    #[test]
    fn reconnects_after_m_agreeing_steps() {
        let g = Graph::path(2).unwrap();
        let p = SoshPipeline::new(
            setup(
                &g,
                Predictor::Taylor(TaylorFit::new(1, 2).unwrap()),
                Some(2),
            ),
            Hallucination::Taylor {
                fit: TaylorFit::new(1, 2).unwrap(),
                horizon: None,
            },
            None,
        )
        .unwrap();
        let ys: Vec<f64> = (0..9)
            .map(|k| 2.0 * k as f64 + if k == 4 { 5.0 } else { 0.0 })
            .collect();
        let (_, flags) = drive(&p, &[0.0; 9], &ys);
        // Flagged at 4. Residuals come from the received broadcasts: the spike spoils the
        // first-order predictions of 5 and 6, those of 7 and 8 agree → trusted again at 8.
        assert_eq!(
            flags,
            [false, false, false, false, true, true, true, true, false]
        );
        // Nominal predictor, formed pair, one spoofed broadcast at k = 3: the prediction of 4
        // starts from the spike and disagrees, 5 and 6 agree → trusted again at 6.
        let p = SoshPipeline::new(
            setup(&g, Predictor::Nominal, Some(2)),
            Hallucination::Nominal,
            None,
        )
        .unwrap();
        let (_, flags) = drive(&p, &[1.0; 8], &[1.0, 1.0, 1.0, 4.0, 1.0, 1.0, 1.0, 1.0]);
        assert_eq!(flags, [false, false, false, true, true, true, false, false]);
        // A persisting bias b never agrees with the nominal model again, whose consensus term
        // carries Δt·b = 1 > δ: latched in effect.
        let (_, flags) = drive(
            &p,
            &[1.0; 8],
            &[1.0, 1.0, 1.0, 11.0, 11.0, 11.0, 11.0, 11.0],
        );
        assert_eq!(flags, [false, false, false, true, true, true, true, true]);
    }

    #[test]
    fn nominal_predictor_flags_a_bias_at_once_on_a_formed_pair() {
        let g = Graph::path(2).unwrap();
        let p = SoshPipeline::new(
            setup(&g, Predictor::Nominal, None),
            Hallucination::Nominal,
            None,
        )
        .unwrap();
        // Both at rest at 1.0 (formed); j's broadcast jumps by 3 at k = 3.
        let ys = [1.0, 1.0, 1.0, 4.0, 4.0, 4.0];
        let (us, flags) = drive(&p, &[1.0; 6], &ys);
        assert_eq!(flags, [false, false, false, true, true, true]);
        // The nominal rollout holds j at rest: u = 0 throughout.
        assert!(us.iter().all(|u| u.abs() < 1e-12), "{us:?}");
    }

    #[test]
    fn oracle_hallucination_is_an_oracle_rule() {
        let g = Graph::path(2).unwrap();
        let f = Formation::from_positions(vec![vec![0.0], vec![0.0]]).unwrap();
        let p = SoshPipeline::new(
            setup(&g, Predictor::Nominal, None),
            Hallucination::Oracle { gamma: 0.3, m: 0.5 },
            None,
        )
        .unwrap();
        assert!(p.is_oracle());
        let ctx = AgentContext {
            agent: 0,
            graph: &g,
            digraph: None,
            formation: &f,
            dt: 0.1,
        };
        assert!(p.agent_rule(&ctx).is_oracle());
        assert!(
            SoshPipeline::new(
                setup(&g, Predictor::Nominal, None),
                Hallucination::Oracle {
                    gamma: -1.0,
                    m: 0.5
                },
                None
            )
            .is_err()
        );
    }

    #[test]
    fn monitor_never_flags() {
        let p = SoshPipeline::new(
            Arc::new(DetectionSetup::monitor(Predictor::Nominal, 1)),
            Hallucination::Nominal,
            Some("monitor".into()),
        )
        .unwrap();
        let (_, flags) = drive(&p, &[0.0; 4], &[0.0, 100.0, -100.0, 5.0]);
        assert!(flags.iter().all(|f| !f));
    }
}
