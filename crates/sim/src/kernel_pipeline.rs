//! The SOSH pipeline (nominal predictor; nominal or oracle hallucination) over flat
//! CSR-indexed per-link arrays, in deviation coordinates.
//!
//! It computes what the per-agent rules of [`sosh_mitigate::SoshPipeline`] compute (paper,
//! "Response Mechanism": predict → residual → test → disconnect → hallucinate → control) and
//! reports the same flags, detections and false-alarm counts, with two changes of layout:
//! per-link state lives in arrays indexed by the link, and the neighbours of `j` that `i`
//! sees (the terms of the nominal prediction) are a precomputed list per link, or its
//! complement taken off the agent's total when that is shorter. Where `i` and `j` have the
//! same closed neighbourhood (every link of a complete graph) the complement is `j` alone, so
//! a complete graph costs `O(links)` per step and memory `O(links)`, not `O(links · degree)`.

use std::sync::Arc;

use sosh_mitigate::kernel::hallucinate_oracle_deviation;
use sosh_mitigate::{DetectionSetup, LinkStatus};

use crate::attack::AttackMemory;
use crate::experiment::Experiment;
use crate::step::{CHUNK, Parallelism, formation_error_chunked, record_memory, to_arrays};
use crate::trial::{AlarmCounts, FlagEvent, TrialOutcome, TrialSetup, new_detections};
use sosh_detect::{AnyDetector, FlagRule, ResidualDetector, Stats};

/// Entries of the per-link lists of seen neighbours beyond which the kernel declines (and
/// the per-agent rules run): 2²⁶ entries, 256 MB.
const COMMON_BUDGET: usize = 1 << 26;

/// Deterministic 64-bit mix of a node index (splitmix64), for neighbourhood fingerprints.
fn mix(i: usize) -> u64 {
    let mut x = (i as u64).wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// Sees every agent's link statuses after its step-`k` control, as in `simulate_with`.
pub(crate) type Observer<'a> = &'a mut dyn FnMut(usize, usize, &[LinkStatus]);

/// Runs one trial; `None` when the per-link lists would exceed [`COMMON_BUDGET`] or the
/// thresholds do not cover the graph (the per-agent rules then run and report it).
#[allow(clippy::too_many_arguments)]
pub(crate) fn run<const D: usize>(
    exp: &Experiment,
    det: &Arc<DetectionSetup>,
    oracle: Option<(f64, f64)>,
    method: usize,
    trial: usize,
    setup: &TrialSetup,
    par: Parallelism,
    mut observer: Option<Observer<'_>>,
) -> Option<TrialOutcome> {
    let g = &exp.graph;
    let n = g.n_nodes();
    let (offsets, targets) = g.csr();
    let links = targets.len();
    if links >= u32::MAX as usize {
        return None;
    }
    let dt = exp.config.dt;
    let steps = exp.config.steps;
    let bound = exp.config.divergence_bound;
    let attack = &setup.attack;
    let mut noise = setup.noise(exp);
    let mut memory = AttackMemory::new(attack, D);

    // Thresholds per link and agent (a monitor never fires).
    let (mut delta, mut mean, mut std) = (
        vec![f64::INFINITY; links],
        vec![0.0; links],
        vec![0.0; links],
    );
    let mut agent_delta = vec![f64::INFINITY; n];
    let rule = match &det.thresholds {
        None => FlagRule::Link,
        Some(th) => {
            for i in 0..n {
                for l in offsets[i]..offsets[i + 1] {
                    // Thresholds come sorted like the CSR lists; search only if they are not.
                    let s = match th.links.get(l) {
                        Some(e) if (e.agent, e.neighbor) == (i, targets[l]) => &e.stats,
                        _ => th.link(i, targets[l])?,
                    };
                    delta[l] = s.threshold(det.kappa, det.floor);
                    mean[l] = s.mean;
                    std[l] = s.std;
                }
                agent_delta[i] = th.agents.get(i)?.threshold(det.kappa, det.floor);
            }
            det.rule
        }
    };
    let delta_sq: Vec<f64> = delta.iter().map(|&d| square_threshold(d)).collect();
    // A sequential detector per link (none for the paper's κσ test, or a monitor).
    let mut seq: Vec<AnyDetector> = match (&det.sequential, &det.thresholds) {
        (Some(proto), Some(_)) => vec![proto.clone(); links],
        _ => Vec::new(),
    };
    // Neighbour indices as u32, list entries (slots) as u16: fewer bytes per link-step.
    let Ok(tgt) = targets
        .iter()
        .map(|&j| u32::try_from(j))
        .collect::<Result<Vec<u32>, _>>()
    else {
        return None;
    };
    if (0..n).any(|i| offsets[i + 1] - offsets[i] >= u16::MAX as usize) {
        return None;
    }
    let warm_up = det.warm_up.max(1);

    // Seen neighbours per link, as the shorter of two lists: the terms N_j ∩ (N_i ∪ {i}) to
    // add, or (`subtract[l]`) the complement (N_i ∪ {i}) \ N_j to take off the agent's total.
    // Where the closed neighbourhoods agree (fingerprints, so a complete graph never merges
    // lists) the complement is j alone.
    let print: Vec<u64> = (0..n)
        .map(|i| {
            targets[offsets[i]..offsets[i + 1]]
                .iter()
                .fold(mix(i), |h, &l| h.wrapping_add(mix(l)))
        })
        .collect();
    let deg = |i: usize| offsets[i + 1] - offsets[i];
    // `list_at[l]`: start of link l's entries, with bit 31 set when they are subtracted.
    let mut list_at = vec![0u32; links + 1];
    let mut list: Vec<u16> = Vec::new();
    let (mut add, mut take) = (Vec::new(), Vec::new());
    for i in 0..n {
        let mine = &targets[offsets[i]..offsets[i + 1]];
        for l in offsets[i]..offsets[i + 1] {
            let j = targets[l];
            let theirs = &targets[offsets[j]..offsets[j + 1]];
            let start = list.len() as u32;
            if deg(i) == deg(j) && print[i] == print[j] {
                list_at[l] = start | SUBTRACT;
                list.push((l - offsets[i]) as u16);
            } else {
                add.clear();
                take.clear();
                // Entries are i's slots; slot `deg(i)` stands for i's own previous state.
                // One merge of the two sorted lists gives both the seen terms and the rest.
                let (mut a, mut b) = (0, 0);
                while a < mine.len() || b < theirs.len() {
                    let (m, t) = (mine.get(a), theirs.get(b));
                    match (m, t) {
                        (Some(&x), Some(&y)) if x == y => {
                            add.push(a as u16);
                            a += 1;
                            b += 1;
                        }
                        (Some(&x), Some(&y)) if x < y => {
                            take.push(a as u16);
                            a += 1;
                        }
                        (Some(_), None) => {
                            take.push(a as u16);
                            a += 1;
                        }
                        (_, Some(&y)) => {
                            if y == i {
                                add.push(deg(i) as u16);
                            }
                            b += 1;
                        }
                        (None, None) => unreachable!("loop condition"),
                    }
                }
                if take.len() < add.len() {
                    list_at[l] = start | SUBTRACT;
                    list.extend_from_slice(&take);
                } else {
                    list_at[l] = start;
                    list.extend_from_slice(&add);
                }
                if list.len() > COMMON_BUDGET {
                    return None;
                }
            }
        }
    }
    list_at[links] = list.len() as u32;

    let p: Vec<[f64; D]> = to_arrays(exp.formation.positions());
    let mut z: Vec<[f64; D]> = to_arrays(&setup.x0);
    for (zi, pi) in z.iter_mut().zip(&p) {
        for c in 0..D {
            zi[c] -= pi[c];
        }
    }
    let mut z_prev = z.clone();
    let mut next = z.clone();
    // Double integrators: velocities, zero at k = 0, each updated by its own agent.
    let (mut velocity, k_v) = match exp.dynamics {
        crate::dynamics::Dynamics::Single => (Vec::new(), None),
        crate::dynamics::Dynamics::Double { k_v } => (vec![[0.0; D]; n], Some(k_v)),
    };
    let noisy_broadcast = noise.broadcast().is_some();
    let mut honest_buf: Vec<[f64; D]> = if noisy_broadcast {
        z.clone()
    } else {
        Vec::new()
    };

    // Per-link state at k − 1 and k.
    // What i received from j at k − 1 is the broadcast array of k − 1 (or the spoofed value
    // of an attacked link), and what it held is that unless the link is flagged: only the
    // hallucinations of flagged links are stored per link, so a step streams few bytes.
    let mut honest_prev: Vec<[f64; D]> = if noisy_broadcast {
        z.clone()
    } else {
        Vec::new()
    };
    let mut halluc = vec![[0.0; D]; links];
    let mut flagged = vec![false; links];
    let mut agree = vec![0u32; links];
    // Flagged links per agent: an agent with none (the common case) takes the fast path.
    let mut n_flagged = vec![0u32; n];

    // Links out of attacked agents, whose received value is the attack's.
    let attacked_set = attack.agents();
    let mut abs_buf = vec![[0.0; D]; attacked_set.len()];
    let mut spoof_at = vec![u32::MAX; links];
    let mut spoofed_prev: Vec<[f64; D]> = Vec::new();
    let mut spoofed: Vec<(usize, usize, [f64; D])> = Vec::new();
    let mut near_attacked = vec![false; n];
    for i in 0..n {
        for l in offsets[i]..offsets[i + 1] {
            if attacked_set.binary_search(&targets[l]).is_ok() {
                spoof_at[l] = spoofed.len() as u32;
                spoofed.push((i, l, [0.0; D]));
                spoofed_prev.push([0.0; D]);
                near_attacked[i] = true;
            }
        }
    }

    let mut detections = new_detections(exp, attack);
    let mut det_at = vec![u32::MAX; links];
    for (d_idx, d) in detections.iter().enumerate() {
        let i = d.observer;
        if let Ok(t) = targets[offsets[i]..offsets[i + 1]].binary_search(&d.attacker) {
            det_at[offsets[i] + t] = d_idx as u32;
        }
    }
    let mut flags = Vec::new();
    let mut alarms = AlarmCounts::default();
    let mut attacked_now = vec![false; n];

    let chunks = n.div_ceil(CHUNK).max(1);
    let mut partial = vec![0.0f64; chunks];
    let mut partial_sums = vec![[0.0f64; D]; chunks];
    let mut curve = Vec::with_capacity(steps + 1);
    let mut diverged_at = None;
    let (mut honest_abs, mut out_abs) = ([0.0; D], [0.0; D]);
    let onset = attack.start();
    let mut accs: Vec<Acc<D>> = (0..n.div_ceil(CHUNK).max(1))
        .map(|_| Acc::default())
        .collect();

    for k in 0..=steps {
        curve.push(formation_error_chunked(
            &z,
            &mut partial_sums,
            &mut partial,
            Parallelism::Serial,
        ));
        if k == steps {
            break;
        }
        noise.draw_step();
        if noisy_broadcast {
            std::mem::swap(&mut honest_prev, &mut honest_buf);
        }
        if let Some(v) = noise.broadcast() {
            for (j, yj) in honest_buf.iter_mut().enumerate() {
                for c in 0..D {
                    yj[c] = z[j][c] + v[j * D + c];
                }
            }
        }
        let honest: &[[f64; D]] = if noisy_broadcast { &honest_buf } else { &z };
        let honest_prev: &[[f64; D]] = if noisy_broadcast {
            &honest_prev
        } else {
            &z_prev
        };
        record_memory(&mut memory, k, attacked_set, honest, &p, &mut abs_buf);
        for &a in attacked_set {
            attacked_now[a] = attack.is_active(a, k);
        }
        for ((i, l, val), prev) in spoofed.iter_mut().zip(spoofed_prev.iter_mut()) {
            *prev = *val;
            let j = targets[*l];
            for c in 0..D {
                honest_abs[c] = honest[j][c] + p[j][c];
            }
            attack.received_in(
                j,
                *i,
                k,
                &honest_abs,
                &memory,
                noise.injected(j),
                &mut out_abs,
            );
            *val = std::array::from_fn(|c| out_abs[c] - p[j][c]);
        }
        let step = Step {
            k,
            warm: k >= warm_up,
            onset,
            dt,
            bound,
            rule,
            reconnect: det.reconnect,
            oracle,
            any_attacked: !attacked_set.is_empty(),
            offsets,
            tgt: &tgt,
            list: &list,
            list_at: &list_at,
            delta: &delta,
            delta_sq: &delta_sq,
            near_attacked: &near_attacked,
            mean: &mean,
            std: &std,
            agent_delta: &agent_delta,
            honest,
            z: &z,
            z_prev: &z_prev,
            p: &p,
            honest_prev,
            spoofed_prev: &spoofed_prev,
            spoof_at: &spoof_at,
            spoofed: &spoofed,
            attacked_now: &attacked_now,
            det_at: &det_at,
            process: noise.process(),
            k_v,
        };
        let whole = Links {
            first: 0,
            next: &mut next,
            halluc: &mut halluc,
            flagged: &mut flagged,
            agree: &mut agree,
            n_flagged: &mut n_flagged,
            seq: &mut seq,
            velocity: &mut velocity,
        };
        // Agents split into fixed chunks: each chunk's counts and events are kept apart and
        // merged in chunk order, so the result is the same serial or parallel.
        match (&mut observer, par) {
            (Some(obs), _) => step.chunk(whole, &mut accs[0], Some(&mut **obs), n),
            (None, Parallelism::Serial) => step.chunks(whole, &mut accs, false),
            (None, Parallelism::Agents) => step.chunks(whole, &mut accs, true),
        }
        let mut diverged = false;
        for acc in accs.iter_mut() {
            alarms.add(&acc.alarms);
            acc.alarms = AlarmCounts::default();
            flags.append(&mut acc.flags);
            for &h in &acc.hits {
                let d = &mut detections[h as usize];
                if d.detected_at.is_none() {
                    d.detected_at = Some(k);
                }
            }
            acc.hits.clear();
            diverged |= std::mem::take(&mut acc.diverged);
        }
        std::mem::swap(&mut z_prev, &mut z);
        std::mem::swap(&mut z, &mut next);
        if diverged {
            diverged_at = Some(k + 1);
            break;
        }
    }
    Some(TrialOutcome {
        method,
        trial,
        curve,
        diverged_at,
        attackers: attack.agents().to_vec(),
        flags,
        detections,
        alarms,
    })
}

/// Bit 31 of a `list_at` entry: the link's entries are the complement, taken off the total.
const SUBTRACT: u32 = 1 << 31;

/// Largest degree whose held values the fast path gathers on the stack, in a buffer of
/// 16 or 32 values (with the agent's own state; a power of two, so that a masked index needs
/// no bounds check).
const GATHER: usize = 31;

/// The largest `t` with `√t ≤ δ` (correctly rounded square root), so that `r = √(sq) > δ`
/// exactly when `sq > t` and the fast path tests a link without the square root. The square
/// root is monotone, so the exceedance set is `sq > t`; `δ²` is within an ulp of `t` and
/// the two walks only fix that ulp.
fn square_threshold(delta: f64) -> f64 {
    if delta.is_nan() {
        return f64::NAN;
    }
    if delta < 0.0 {
        return -1.0;
    }
    if delta == f64::INFINITY {
        return f64::INFINITY;
    }
    let mut t = delta * delta;
    if t == f64::INFINITY {
        // Every finite square has a root below δ; only an infinite one exceeds it.
        return f64::MAX;
    }
    while t > 0.0 && t.sqrt() > delta {
        t = t.next_down();
    }
    while t.next_up() < f64::INFINITY && t.next_up().sqrt() <= delta {
        t = t.next_up();
    }
    t
}

/// Read-only inputs of one step of the pipeline.
struct Step<'a, const D: usize> {
    k: usize,
    warm: bool,
    onset: usize,
    dt: f64,
    bound: f64,
    rule: FlagRule,
    reconnect: Option<usize>,
    oracle: Option<(f64, f64)>,
    any_attacked: bool,
    offsets: &'a [usize],
    tgt: &'a [u32],
    list: &'a [u16],
    list_at: &'a [u32],
    delta: &'a [f64],
    delta_sq: &'a [f64],
    near_attacked: &'a [bool],
    mean: &'a [f64],
    std: &'a [f64],
    agent_delta: &'a [f64],
    honest: &'a [[f64; D]],
    z: &'a [[f64; D]],
    z_prev: &'a [[f64; D]],
    p: &'a [[f64; D]],
    honest_prev: &'a [[f64; D]],
    spoofed_prev: &'a [[f64; D]],
    spoof_at: &'a [u32],
    spoofed: &'a [(usize, usize, [f64; D])],
    attacked_now: &'a [bool],
    det_at: &'a [u32],
    process: Option<&'a [f64]>,
    /// Double integrators' `k_v` (`None`: single integrators).
    k_v: Option<f64>,
}

/// The per-agent and per-link outputs of a run of consecutive agents from `first` on (link
/// arrays start at that agent's first link).
struct Links<'a, const D: usize> {
    first: usize,
    next: &'a mut [[f64; D]],
    halluc: &'a mut [[f64; D]],
    flagged: &'a mut [bool],
    agree: &'a mut [u32],
    n_flagged: &'a mut [u32],
    /// Per-link sequential detectors (empty for the κσ test).
    seq: &'a mut [AnyDetector],
    /// Double integrators: the agents' velocities (empty for single integrators).
    velocity: &'a mut [[f64; D]],
}

impl<'a, const D: usize> Links<'a, D> {
    /// Splits off the agents before `at` (absolute index), whose links end at `link_at`
    /// (relative to this run's first link).
    fn split(self, at: usize, link_at: usize) -> (Links<'a, D>, Links<'a, D>) {
        let (n0, n1) = self.next.split_at_mut(at - self.first);
        let (c0, c1) = self.n_flagged.split_at_mut(at - self.first);
        let lo = link_at;
        let (h0, h1) = self.halluc.split_at_mut(lo);
        let (f0, f1) = self.flagged.split_at_mut(lo);
        let (g0, g1) = self.agree.split_at_mut(lo);
        let (s0, s1) = self
            .seq
            .split_at_mut(if self.seq.is_empty() { 0 } else { lo });
        let (v0, v1) = self.velocity.split_at_mut(if self.velocity.is_empty() {
            0
        } else {
            at - self.first
        });
        (
            Links {
                first: self.first,
                next: n0,
                halluc: h0,
                flagged: f0,
                agree: g0,
                n_flagged: c0,
                seq: s0,
                velocity: v0,
            },
            Links {
                first: at,
                next: n1,
                halluc: h1,
                flagged: f1,
                agree: g1,
                n_flagged: c1,
                seq: s1,
                velocity: v1,
            },
        )
    }
}

/// One agent's per-link state: hallucinations, flags, agreeing-step counts and sequential
/// detectors (empty for the κσ test) of its links.
struct AgentLinks<'a, const D: usize> {
    halluc: &'a mut [[f64; D]],
    flagged: &'a mut [bool],
    agree: &'a mut [u32],
    seq: &'a mut [AnyDetector],
}

/// What a chunk of agents reports from one step, and its scratch.
struct Acc<const D: usize> {
    alarms: AlarmCounts,
    flags: Vec<FlagEvent>,
    hits: Vec<u32>,
    diverged: bool,
    vals: Vec<[f64; D]>,
    ys: Vec<[f64; D]>,
    res: Vec<f64>,
    status: Vec<LinkStatus>,
}

impl<const D: usize> Default for Acc<D> {
    fn default() -> Self {
        Self {
            alarms: AlarmCounts::default(),
            flags: Vec::new(),
            hits: Vec::new(),
            diverged: false,
            vals: Vec::new(),
            ys: Vec::new(),
            res: Vec::new(),
            status: Vec::new(),
        }
    }
}

impl<const D: usize> Step<'_, D> {
    /// Link `l`'s calibration statistics, for a sequential detector.
    #[inline(always)]
    fn stats(&self, l: usize) -> Stats {
        Stats {
            count: 0,
            mean: self.mean[l],
            std: self.std[l],
        }
    }

    /// What link `l`'s receiver gets at this step.
    #[inline]
    fn received(&self, l: usize) -> [f64; D] {
        match self.spoof_at[l] {
            u32::MAX => self.honest[self.tgt[l] as usize],
            s => self.spoofed[s as usize].2,
        }
    }

    /// What link `l`'s receiver got at the previous step.
    #[inline]
    fn received_prev(&self, l: usize) -> [f64; D] {
        match self.spoof_at[l] {
            u32::MAX => self.honest_prev[self.tgt[l] as usize],
            s => self.spoofed_prev[s as usize],
        }
    }

    /// Nominal update of `j` (link `l`) from `from` and i's held values at k − 1 (`vals`,
    /// own state last, summing to `total`): `from − Δt Σ_seen (from − b)`.
    #[inline(always)]
    fn nominal(&self, l: usize, from: &[f64; D], vals: &[[f64; D]], total: &[f64; D]) -> [f64; D] {
        let (at, end) = (self.list_at[l], self.list_at[l + 1] & !SUBTRACT);
        let start = at & !SUBTRACT;
        let terms = &self.list[start as usize..end as usize];
        let mut sb = [0.0; D];
        for &e in terms {
            let b = vals[e as usize];
            for c in 0..D {
                sb[c] += b[c];
            }
        }
        let (cnt, sum_b) = if at & SUBTRACT != 0 {
            let all: [f64; D] = std::array::from_fn(|c| total[c] - sb[c]);
            (vals.len() as f64 - terms.len() as f64, all)
        } else {
            (terms.len() as f64, sb)
        };
        std::array::from_fn(|c| from[c] - self.dt * (cnt * from[c] - sum_b[c]))
    }

    /// [`Step::nominal`] over the fast path's stack buffer (the entries are below its
    /// length, so masking them changes nothing and spares the bounds checks).
    #[inline(always)]
    fn nominal_held<const B: usize>(
        &self,
        l: usize,
        from: &[f64; D],
        buf: &[[f64; D]; B],
        closed: f64,
        total: &[f64; D],
    ) -> [f64; D] {
        let (at, end) = (self.list_at[l], self.list_at[l + 1] & !SUBTRACT);
        let start = at & !SUBTRACT;
        let terms = &self.list[start as usize..end as usize];
        let mut sb = [0.0; D];
        for &e in terms {
            let b = buf[e as usize & (B - 1)];
            for c in 0..D {
                sb[c] += b[c];
            }
        }
        let (cnt, sum_b) = if at & SUBTRACT != 0 {
            let all: [f64; D] = std::array::from_fn(|c| total[c] - sb[c]);
            (closed - terms.len() as f64, all)
        } else {
            (terms.len() as f64, sb)
        };
        std::array::from_fn(|c| from[c] - self.dt * (cnt * from[c] - sum_b[c]))
    }

    /// Runs every chunk of `CHUNK` agents, in parallel halves when `parallel`.
    fn chunks(&self, links: Links<'_, D>, accs: &mut [Acc<D>], parallel: bool) {
        let n = self.offsets.len() - 1;
        if accs.len() == 1 {
            self.chunk(links, &mut accs[0], None, n);
            return;
        }
        let mid = accs.len() / 2;
        let at = links.first + mid * CHUNK;
        let link_at = self.offsets[at] - self.offsets[links.first];
        let (left, right) = links.split(at, link_at);
        let (a0, a1) = accs.split_at_mut(mid);
        if parallel {
            rayon::join(
                || self.chunks(left, a0, true),
                || self.chunks(right, a1, true),
            );
        } else {
            self.chunks(left, a0, false);
            self.chunks(right, a1, false);
        }
    }

    /// One step of agents `links.first..` up to `links.next.len()` of them (at most `last`).
    fn chunk(
        &self,
        links: Links<'_, D>,
        acc: &mut Acc<D>,
        mut observer: Option<Observer<'_>>,
        last: usize,
    ) {
        let Links {
            first,
            next,
            halluc,
            flagged,
            agree,
            n_flagged,
            seq,
            velocity,
        } = links;
        let base = self.offsets[first];
        let count = next.len().min(last - first);
        // The fast path covers agents with no spoofed neighbour under the per-link rule,
        // unobserved: it does what the general path does for them, in the same order, with
        // its values on the stack and the tests `√sq > δ`, `√sq ≤ δ` as `sq > t`, `sq ≤ t`.
        let fast = observer.is_none() && self.rule == FlagRule::Link;
        for r in 0..count {
            let i = first + r;
            let range = self.offsets[i] - base..self.offsets[i + 1] - base;
            let deg = range.len();
            let sq: &mut [AnyDetector] = if seq.is_empty() {
                &mut []
            } else {
                &mut seq[range.clone()]
            };
            let (u, nf) = if fast && !self.near_attacked[i] && deg <= GATHER {
                let (h, f, a) = (
                    &mut halluc[range.clone()],
                    &mut flagged[range.clone()],
                    &mut agree[range],
                );
                let own = AgentLinks {
                    halluc: h,
                    flagged: f,
                    agree: a,
                    seq: sq,
                };
                if deg < 16 {
                    self.unspoofed::<16>(i, own, n_flagged[r], acc)
                } else {
                    self.unspoofed::<32>(i, own, n_flagged[r], acc)
                }
            } else {
                let own = AgentLinks {
                    halluc: &mut halluc[range.clone()],
                    flagged: &mut flagged[range.clone()],
                    agree: &mut agree[range],
                    seq: sq,
                };
                self.general(i, own, acc, observer.as_mut())
            };
            n_flagged[r] = nf;
            self.finish(i, u, &mut next[r], velocity.get_mut(r), acc);
        }
    }

    /// The fast path of agent `i` (degree below `B`, no spoofed neighbour, per-link rule, no
    /// observer), with `was_flagged` of its links flagged before the step: its
    /// control input and how many links are flagged after.
    #[inline(always)]
    fn unspoofed<const B: usize>(
        &self,
        i: usize,
        own: AgentLinks<'_, D>,
        was_flagged: u32,
        acc: &mut Acc<D>,
    ) -> ([f64; D], u32) {
        let AgentLinks {
            halluc,
            flagged,
            agree,
            seq,
        } = own;
        let (k, warm) = (self.k, self.warm);
        let range = self.offsets[i]..self.offsets[i + 1];
        let deg = range.len();
        let tg = &self.tgt[range.clone()];
        let zi = self.z[i];
        let mut u = [0.0; D];
        if !warm && was_flagged == 0 {
            // Before the warm-up nothing is tested and, with no flags, all is received.
            for &j in tg {
                let y = self.honest[j as usize];
                for c in 0..D {
                    u[c] += zi[c] - y[c];
                }
            }
            return (u, 0);
        }
        let flagged = &mut flagged[..deg];
        let halluc = &mut halluc[..deg];
        let agree = &mut agree[..deg];
        // i's values at k − 1 (held per slot, then its own state) and their sum.
        let mut buf = [[0.0; D]; B];
        if was_flagged == 0 {
            for (b, &j) in buf.iter_mut().zip(tg) {
                *b = self.honest_prev[j as usize];
            }
        } else {
            for (q, (b, &j)) in buf.iter_mut().zip(tg).enumerate() {
                *b = if flagged[q] {
                    halluc[q]
                } else {
                    self.honest_prev[j as usize]
                };
            }
        }
        buf[deg] = self.z_prev[i];
        let closed = (deg + 1) as f64;
        let mut total = [0.0; D];
        for v in &buf[..=deg] {
            for c in 0..D {
                total[c] += v[c];
            }
        }
        let limits = &self.delta_sq[range.clone()];
        let (mut tests, mut alarms, mut n_flagged) = (0u64, 0u64, 0u32);
        for (q, (&j, &limit)) in tg.iter().zip(limits).enumerate() {
            let l = range.start + q;
            let y = self.honest[j as usize];
            let was = flagged[q];
            // A flagged link's residual matters only to reconnect it.
            if warm && (!was || self.reconnect.is_some()) {
                // A trusted link held what it received.
                let prev = if was {
                    self.honest_prev[j as usize]
                } else {
                    buf[q]
                };
                let pred = self.nominal_held(l, &prev, &buf, closed, &total);
                let mut sq = 0.0;
                for c in 0..D {
                    let e = y[c] - pred[c];
                    sq += e * e;
                }
                if !was {
                    tests += 1;
                    let alarm = if seq.is_empty() {
                        sq > limit
                    } else {
                        seq[q].step(sq.sqrt(), &self.stats(l))
                    };
                    if alarm {
                        alarms += 1;
                        flagged[q] = true;
                        agree[q] = 0;
                        acc.flags.push(FlagEvent {
                            step: k,
                            agent: i,
                            neighbor: j as usize,
                            attacked: false,
                        });
                    }
                } else if let Some(m) = self.reconnect {
                    let agrees = if seq.is_empty() {
                        sq <= limit
                    } else {
                        !seq[q].step(sq.sqrt(), &self.stats(l))
                    };
                    if agrees {
                        agree[q] += 1;
                        if agree[q] as usize >= m {
                            flagged[q] = false;
                            if let Some(d) = seq.get_mut(q) {
                                d.reset();
                            }
                        }
                    } else {
                        agree[q] = 0;
                    }
                }
            }
            let b = if !flagged[q] {
                y
            } else {
                let h = match self.oracle {
                    None => self.nominal_held(l, &buf[q], &buf, closed, &total),
                    Some((gamma, m)) => hallucinate_oracle_deviation(
                        gamma,
                        m,
                        &self.z[j as usize],
                        &self.p[j as usize],
                    ),
                };
                halluc[q] = h;
                h
            };
            for c in 0..D {
                u[c] += zi[c] - b[c];
            }
            n_flagged += u32::from(flagged[q]);
        }
        acc.alarms.link_tests += tests;
        acc.alarms.false_alarms += alarms;
        if deg > 0 {
            let (any_tested, any_false) = (u64::from(tests > 0), u64::from(alarms > 0));
            acc.alarms.agent_steps += any_tested;
            acc.alarms.agent_false_alarm_steps += any_false;
            if self.any_attacked && k < self.onset {
                acc.alarms.pre_onset_agent_steps += any_tested;
                acc.alarms.pre_onset_false_alarm_steps += any_false;
            }
        }
        (u, n_flagged)
    }

    /// Agent `i`'s update from its control input `u`.
    #[inline(always)]
    fn finish(
        &self,
        i: usize,
        u: [f64; D],
        out: &mut [f64; D],
        velocity: Option<&mut [f64; D]>,
        acc: &mut Acc<D>,
    ) {
        // Double integrators: the rules' semi-implicit Euler step, v ← v − Δt (u + k_v v).
        let step: [f64; D] = match (self.k_v, velocity) {
            (Some(k_v), Some(vel)) => {
                for c in 0..D {
                    vel[c] -= self.dt * (u[c] + k_v * vel[c]);
                }
                *vel
            }
            _ => u,
        };
        let double = self.k_v.is_some();
        for c in 0..D {
            let mut v = if double {
                self.z[i][c] + self.dt * step[c]
            } else {
                self.z[i][c] - self.dt * step[c]
            };
            if let Some(w) = self.process {
                v += w[i * D + c];
            }
            out[c] = v;
            acc.diverged |=
                !(v + self.p[i][c]).is_finite() || (v + self.p[i][c]).abs() > self.bound;
        }
    }

    /// Agent `i` through every stage with its links' state (`halluc`, `flagged`, `agree`
    /// of its own links): its control input and how many of its links are flagged after.
    fn general(
        &self,
        i: usize,
        own: AgentLinks<'_, D>,
        acc: &mut Acc<D>,
        observer: Option<&mut Observer<'_>>,
    ) -> ([f64; D], u32) {
        let AgentLinks {
            halluc,
            flagged,
            agree,
            seq,
        } = own;
        let (k, warm) = (self.k, self.warm);
        let range = self.offsets[i]..self.offsets[i + 1];
        let zi = self.z[i];
        // i's values at k − 1: held values per slot, then its own state; and their sum.
        acc.vals.clear();
        for (q, l) in range.clone().enumerate() {
            acc.vals.push(if flagged[q] {
                halluc[q]
            } else {
                self.received_prev(l)
            });
        }
        acc.vals.push(self.z_prev[i]);
        acc.res.clear();
        let vals = &acc.vals;
        let mut total = [0.0; D];
        for v in vals {
            for c in 0..D {
                total[c] += v[c];
            }
        }
        // 1–2. Predict and form residuals of every link.
        let mut tested_sum = 0.0;
        acc.ys.clear();
        for (q, l) in range.clone().enumerate() {
            let y = self.received(l);
            acc.ys.push(y);
            acc.res.push(if warm {
                // A trusted link held what it received.
                let prev = if flagged[q] {
                    self.received_prev(l)
                } else {
                    vals[q]
                };
                let pred = self.nominal(l, &prev, vals, &total);
                let mut sq = 0.0;
                for c in 0..D {
                    let e = y[c] - pred[c];
                    sq += e * e;
                }
                sq.sqrt()
            } else {
                f64::NAN
            });
            if !flagged[q] && warm {
                tested_sum += acc.res[q];
            }
        }
        // Alarms on the trusted, warmed-up links (eq. residual_detect).
        let agent_pick = if self.rule == FlagRule::Agent && warm && tested_sum > self.agent_delta[i]
        {
            let mut best: Option<(usize, f64)> = None;
            for (q, l) in range.clone().enumerate() {
                if flagged[q] {
                    continue;
                }
                let e = acc.res[q] - self.mean[l];
                let zs = if self.std[l] > 0.0 {
                    e / self.std[l]
                } else {
                    e * 1e12
                };
                // Ties keep the lower slot, as the rules do.
                if best.is_none_or(|(_, b)| zs.total_cmp(&b).is_gt()) {
                    best = Some((l, zs));
                }
            }
            best.map(|b| b.0)
        } else {
            None
        };
        // 3. Disconnect or reconnect; 4. control on the held values; accounting.
        let mut u = [0.0; D];
        let (mut any_tested, mut any_false) = (false, false);
        let mut n_flagged = 0;
        acc.status.clear();
        for (q, l) in range.clone().enumerate() {
            let j = self.tgt[l] as usize;
            let r = acc.res[q];
            let tested = warm && !flagged[q];
            let alarm = match self.rule {
                FlagRule::Link if !seq.is_empty() => tested && seq[q].step(r, &self.stats(l)),
                FlagRule::Link => tested && r > self.delta[l],
                FlagRule::Agent => agent_pick == Some(l),
            };
            let was = flagged[q];
            if !was {
                if alarm {
                    flagged[q] = true;
                    agree[q] = 0;
                }
            } else if let (Some(m), true) = (self.reconnect, warm) {
                let agrees = if seq.is_empty() {
                    r <= self.delta[l]
                } else {
                    !seq[q].step(r, &self.stats(l))
                };
                if agrees {
                    agree[q] += 1;
                    if agree[q] as usize >= m {
                        flagged[q] = false;
                        if let Some(d) = seq.get_mut(q) {
                            d.reset();
                        }
                    }
                } else {
                    agree[q] = 0;
                }
            }
            if observer.is_some() {
                acc.status.push(LinkStatus {
                    neighbor: j,
                    residual: warm.then_some(r),
                    tested,
                    alarm,
                    flagged: flagged[q],
                });
            }
            let b = if !flagged[q] {
                acc.ys[q]
            } else {
                let h = match self.oracle {
                    None => self.nominal(l, &vals[q], vals, &total),
                    Some((gamma, m)) => {
                        hallucinate_oracle_deviation(gamma, m, &self.z[j], &self.p[j])
                    }
                };
                halluc[q] = h;
                h
            };
            for c in 0..D {
                u[c] += zi[c] - b[c];
            }
            if tested && !self.attacked_now[j] {
                any_tested = true;
                acc.alarms.link_tests += 1;
                if alarm {
                    any_false = true;
                    acc.alarms.false_alarms += 1;
                }
            }
            if flagged[q] && !was {
                acc.flags.push(FlagEvent {
                    step: k,
                    agent: i,
                    neighbor: j,
                    attacked: self.attacked_now[j],
                });
            }
            if flagged[q] && k >= self.onset && self.det_at[l] != u32::MAX {
                acc.hits.push(self.det_at[l]);
            }
            n_flagged += u32::from(flagged[q]);
        }
        if let Some(obs) = observer {
            obs(k, i, &acc.status);
        }
        if !range.is_empty() {
            acc.alarms.agent_steps += u64::from(any_tested);
            acc.alarms.agent_false_alarm_steps += u64::from(any_false);
            if self.any_attacked && k < self.onset {
                acc.alarms.pre_onset_agent_steps += u64::from(any_tested);
                acc.alarms.pre_onset_false_alarm_steps += u64::from(any_false);
            }
        }
        (u, n_flagged)
    }
}

#[cfg(test)]
mod tests {
    use super::square_threshold;

    #[test]
    fn squared_thresholds_test_exactly_like_the_square_root() {
        // Deltas of every scale, and squares around their thresholds to the last ulp.
        let mut x = 0x2545_F491_4F6C_DD1Du64;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        let mut deltas = vec![0.0, 1.0, 0.041184, 2.0f64.sqrt(), 1e-300, 1e200, f64::MAX];
        deltas.extend((0..2000).map(|_| f64::from_bits(next() >> 1)));
        for d in deltas {
            let t = square_threshold(d);
            let mut sq = (d * d).min(f64::MAX);
            // Squares are never negative.
            for _ in 0..4 {
                sq = sq.next_down().max(0.0);
            }
            for _ in 0..8 {
                assert_eq!(sq.sqrt() > d, sq > t, "delta {d:e}, sq {sq:e}");
                assert_eq!(sq.sqrt() <= d, sq <= t, "delta {d:e}, sq {sq:e}");
                sq = sq.next_up();
            }
        }
        let special = [0.0, 1.0, f64::MAX, f64::INFINITY, f64::NAN];
        for d in [-1.0, 0.0, f64::MAX, f64::INFINITY, f64::NAN] {
            let t = square_threshold(d);
            for sq in special {
                assert_eq!(sq.sqrt() > d, sq > t, "delta {d:e}, sq {sq:e}");
                assert_eq!(sq.sqrt() <= d, sq <= t, "delta {d:e}, sq {sq:e}");
            }
        }
    }
}
