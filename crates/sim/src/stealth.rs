//! The stealthy attacker's broadcasts in the trial loop: per link out of an attacked agent,
//! the receiver's nominal prediction as the attacker reconstructs it, pushed to `ρδ`.
//!
//! Receiver `i` predicts `j` by its nominal update (`sosh_detect::nominal_predict`) from
//! what it received from `j` at `k − 1`, its held values of the neighbours of `j` it sees and
//! its own previous state. The attacker `j` hears the same broadcasts, knows what it sent to
//! `i`, and uses `i`'s broadcast `y_i[k − 1]` for `i`'s state: without broadcast noise and
//! while `i` holds what it received (no flagged link), its prediction is `i`'s to the last
//! bit, so the residual is `ρδ` to round-off; with noise it misses by `Δt·v_i` and by any
//! hallucination `i` holds, which the margin `(1 − ρ)δ` must absorb.

use sosh_detect::nominal_predict;

use crate::experiment::Experiment;

/// What a stealthy attack needs per link out of an attacked agent, and its memory.
pub(crate) struct Stealth {
    /// `(link, receiver, sender)` for every link out of an attacked agent.
    links: Vec<(usize, usize, usize)>,
    /// Per such link: the neighbours of the sender that the receiver sees (`None`: the
    /// receiver itself, else the receiver's link to it) with `d_jl`.
    seen: Vec<Vec<(Option<usize>, Vec<f64>)>>,
    /// Per such link: `δ_ij` (or `δ̂`) the residual is kept at a fraction of.
    delta: Vec<f64>,
    /// What every link carried at `k − 1`, and the honest broadcasts of `k − 1`.
    received_prev: Vec<f64>,
    honest_prev: Vec<f64>,
    dim: usize,
}

impl Stealth {
    /// `None` unless the trial's attack is stealthy. The experiment was checked to have
    /// thresholds (a stealthy attack needs `[detection]`).
    pub(crate) fn new(exp: &Experiment, attack: &crate::Attack) -> Option<Self> {
        let (_, assumed) = attack.stealthy()?;
        let det = exp.detection.as_ref()?;
        let th = det.setup.thresholds.as_ref()?;
        let kappa = assumed.unwrap_or(det.setup.kappa);
        let (offsets, targets) = exp.graph.csr();
        let (mut links, mut seen, mut delta) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..exp.graph.n_nodes() {
            let mine = &targets[offsets[i]..offsets[i + 1]];
            for (q, &j) in mine.iter().enumerate() {
                if !attack.agents().contains(&j) {
                    continue;
                }
                links.push((offsets[i] + q, i, j));
                // The receiver's order: j's neighbours ascending, those it sees.
                seen.push(
                    exp.graph
                        .neighbors(j)
                        .iter()
                        .filter_map(|&l| {
                            let src = if l == i {
                                Some(None)
                            } else {
                                mine.binary_search(&l).ok().map(|t| Some(offsets[i] + t))
                            };
                            src.map(|s| (s, exp.formation.displacement(j, l)))
                        })
                        .collect(),
                );
                let stats = th.link(i, j)?;
                delta.push(stats.threshold(kappa, det.setup.floor).max(0.0));
            }
        }
        let dim = exp.formation.dim();
        Some(Self {
            links,
            seen,
            delta,
            received_prev: Vec::new(),
            honest_prev: Vec::new(),
            dim,
        })
    }

    /// Overwrites the values of step `k` on the links out of active attackers (`received`
    /// holds the honest broadcasts there), then remembers the step.
    pub(crate) fn apply(
        &mut self,
        k: usize,
        attack: &crate::Attack,
        dt: f64,
        honest: &[f64],
        received: &mut [f64],
    ) {
        let (d, (stealthy, _)) = (self.dim, attack.stealthy().expect("a stealthy attack"));
        if !self.received_prev.is_empty() {
            let mut pred = vec![0.0; d];
            for (e, &(l, i, j)) in self.links.iter().enumerate() {
                if !attack.is_active(j, k) {
                    continue;
                }
                let prev_j = &self.received_prev[l * d..(l + 1) * d];
                let terms = self.seen[e].iter().map(|(src, djl)| {
                    let b = match src {
                        None => &self.honest_prev[i * d..(i + 1) * d],
                        Some(m) => &self.received_prev[m * d..(m + 1) * d],
                    };
                    (b, &djl[..])
                });
                nominal_predict(prev_j, terms, dt, &mut pred);
                let truthful = &honest[j * d..(j + 1) * d];
                stealthy
                    .broadcast(
                        &pred,
                        self.delta[e],
                        truthful,
                        &mut received[l * d..(l + 1) * d],
                    )
                    .expect("δ is finite and >= 0, dimensions match");
            }
        }
        self.received_prev.clear();
        self.received_prev.extend_from_slice(received);
        self.honest_prev.clear();
        self.honest_prev.extend_from_slice(honest);
    }
}
