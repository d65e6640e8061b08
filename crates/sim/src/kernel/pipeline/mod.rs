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

mod general;
mod step;
#[cfg(test)]
mod tests;

use step::*;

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
