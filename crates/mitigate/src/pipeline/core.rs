//! [`PipelineCore`]: one agent's per-trial state of the pipeline and its step (predict,
//! test, disconnect or reconnect, hallucinate, control).

use sosh_detect::{
    AnyDetector, Detector, History, Predictor, ResidualDetector, Stats, TaylorFit, link_residual,
    nominal_predict,
};

use super::hallucination::Hallucination;
use crate::detection::DetectionSetup;
use crate::hallucinate::hallucinate_oracle;
use crate::rule::{AgentContext, LinkStatus};
use crate::view::{AgentView, Arrival, Truth};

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
pub(super) struct PipelineCore {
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
    pub(super) hallucinate_missing: bool,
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
    pub(super) flagged_list: Vec<usize>,
    pub(super) status: Vec<LinkStatus>,
    // Scratch.
    predicted: Vec<f64>,
    residuals: Vec<Option<f64>>,
    tested: Vec<Option<f64>>,
    alarms: Vec<bool>,
    pub(super) held: Vec<f64>,
    scratch: Vec<f64>,
}

/// For each neighbour slot of agent `ctx.agent`, the terms of its nominal model that the agent
/// can evaluate: where it gets each term's value and the displacement `d_jl`.
fn nominal_sources(ctx: &AgentContext<'_>, neighbors: &[usize]) -> Vec<Vec<(Source, Vec<f64>)>> {
    // The nominal model of `j` sums over `j`'s in-neighbours `l` (those `j` receives
    // from) whose values `i` holds: itself, or a neighbour `i` receives from. On an
    // undirected network these are `j`'s neighbours in `i`'s closed neighbourhood; a
    // neighbour `i` does not hear at all gets no model.
    let i = ctx.agent;
    let hears = |from: usize, to: usize| ctx.digraph.is_none_or(|d| d.has_arc(from, to));
    neighbors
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
        .collect()
}

impl PipelineCore {
    pub(super) fn new(
        ctx: &AgentContext<'_>,
        det: &DetectionSetup,
        hallucination: Hallucination,
    ) -> Self {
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
        let seen = nominal_sources(ctx, &neighbors);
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

    /// One step of agent `i` (see the module documentation of the pipeline): writes `u_i`.
    pub(super) fn step(&mut self, view: &AgentView<'_>, truth: Option<&Truth<'_>>, u: &mut [f64]) {
        let warm = !self.own_prev.is_empty() && view.k >= self.warm_up;
        // One per-agent buffer instead of an allocation per link and step.
        let mut p = std::mem::take(&mut self.scratch);
        self.predict(view, warm, &mut p);
        self.test_links();
        self.update_links(view.k);
        self.hold(view, truth, &mut p);
        self.scratch = p;
        self.control(view, u);
        self.remember(view);
    }

    /// Steps 1–2: predicts each slot's broadcast and forms the residuals. `j`'s own past comes
    /// from what it broadcast (equal to the held values while trusted), so a disconnected `j`
    /// is tested on whether its broadcasts are consistent again, not on whether they match
    /// the hallucination.
    fn predict(&mut self, view: &AgentView<'_>, warm: bool, p: &mut [f64]) {
        let (d, deg) = (self.dim, self.neighbors.len());
        for s in 0..deg {
            p.iter_mut().for_each(|v| *v = 0.0);
            // Nothing arrived: no residual, and the detector's state waits for the next one.
            let ok = warm
                && view.arrived(s)
                && self.raw[s].len() >= self.predictor.min_history()
                && match &self.predictor {
                    Predictor::Nominal => {
                        self.nominal(s, self.raw[s].back(0), p);
                        true
                    }
                    Predictor::Taylor(t) => t.predict(&self.raw[s], p),
                };
            self.residuals[s] = ok.then(|| link_residual(view.received_from(s), p));
            self.predicted[s * d..(s + 1) * d].copy_from_slice(p);
            let trusted = !self.status[s].flagged;
            self.tested[s] = if trusted { self.residuals[s] } else { None };
        }
    }

    /// Tests the trusted links (eq. residual_detect), or feeds their sequential detectors.
    fn test_links(&mut self) {
        if self.sequential.is_empty() {
            self.detector.alarms(&self.tested, &mut self.alarms);
        } else {
            for (s, (det, stats)) in self.sequential.iter_mut().enumerate() {
                self.alarms[s] = self.tested[s].is_some_and(|r| det.step(r, stats));
            }
        }
    }

    /// Step 3: disconnects on an alarm, or reconnects after `m` agreeing steps.
    fn update_links(&mut self, k: usize) {
        let d = self.dim;
        for s in 0..self.neighbors.len() {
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
    }

    /// The values used for control, into `self.held`: broadcasts, or hallucinations advanced
    /// to step `k`.
    fn hold(&mut self, view: &AgentView<'_>, truth: Option<&Truth<'_>>, b: &mut [f64]) {
        let (d, k) = (self.dim, view.k);
        for s in 0..self.neighbors.len() {
            b.iter_mut().for_each(|v| *v = 0.0);
            let lost = self.hallucinate_missing && view.arrival(s) == Arrival::Held;
            if !self.status[s].flagged && !lost {
                b.copy_from_slice(view.received_from(s));
            } else {
                match &self.hallucination {
                    // A held link: the fit of its last W values, one step ahead.
                    Hallucination::Taylor { fit: t, .. } if !self.status[s].flagged => {
                        if !t.predict(&self.beliefs[s], b) {
                            b.copy_from_slice(view.received_from(s));
                        }
                    }
                    Hallucination::Taylor { horizon, .. } => {
                        let (coef, at) = self.fit[s].as_ref().expect("fitted when flagged");
                        let ahead = horizon.map_or(k - at, |h| (k - at).min(h));
                        TaylorFit::evaluate(coef, ahead as f64, b);
                    }
                    Hallucination::Nominal => self.nominal(s, self.beliefs[s].back(0), b),
                    Hallucination::Oracle { gamma, m } => {
                        let t = truth.expect("oracle hallucination is run as an OracleRule");
                        hallucinate_oracle(*gamma, *m, t.state(self.neighbors[s], d), b);
                    }
                }
            }
            self.held[s * d..(s + 1) * d].copy_from_slice(b);
        }
    }

    /// Step 4: control on the held values (a trusted link on which nothing arrived holds what
    /// arrived last, or is left out under the `absent` rule).
    fn control(&self, view: &AgentView<'_>, u: &mut [f64]) {
        let d = self.dim;
        for s in 0..self.neighbors.len() {
            if !self.status[s].flagged && !view.in_use(s) {
                continue;
            }
            let b = &self.held[s * d..(s + 1) * d];
            let dij = view.desired_to(s);
            for c in 0..d {
                u[c] += view.own[c] - b[c] - dij[c];
            }
        }
    }

    /// Keeps this step's values for the next: beliefs, the predictor's base, the own state
    /// and the list of disconnected neighbours.
    fn remember(&mut self, view: &AgentView<'_>) {
        let d = self.dim;
        for s in 0..self.neighbors.len() {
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
        for s in 0..self.neighbors.len() {
            if self.status[s].flagged {
                self.flagged_list.push(self.neighbors[s]);
            }
        }
    }
}
