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
use crate::config::Experiment;
use crate::kernel::{CHUNK, Parallelism, formation_error_chunked, record_memory, to_arrays};
use crate::runner::{AlarmCounts, FlagEvent, TrialOutcome, TrialSetup, new_detections};
use sosh_detect::FlagRule;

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
    _par: Parallelism,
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
                    let s = th.link(i, targets[l])?;
                    delta[l] = s.threshold(det.kappa, det.floor);
                    mean[l] = s.mean;
                    std[l] = s.std;
                }
                agent_delta[i] = th.agents.get(i)?.threshold(det.kappa, det.floor);
            }
            det.rule
        }
    };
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
    let mut subtract = vec![false; links];
    let mut list_off = vec![0usize; links + 1];
    let mut list: Vec<u32> = Vec::new();
    let (mut add, mut take) = (Vec::new(), Vec::new());
    for i in 0..n {
        let mine = &targets[offsets[i]..offsets[i + 1]];
        for l in offsets[i]..offsets[i + 1] {
            let j = targets[l];
            let theirs = &targets[offsets[j]..offsets[j + 1]];
            if deg(i) == deg(j) && print[i] == print[j] {
                subtract[l] = true;
                list.push((l - offsets[i]) as u32);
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
                            add.push(a as u32);
                            a += 1;
                            b += 1;
                        }
                        (Some(&x), Some(&y)) if x < y => {
                            take.push(a as u32);
                            a += 1;
                        }
                        (Some(_), None) => {
                            take.push(a as u32);
                            a += 1;
                        }
                        (_, Some(&y)) => {
                            if y == i {
                                add.push(deg(i) as u32);
                            }
                            b += 1;
                        }
                        (None, None) => unreachable!("loop condition"),
                    }
                }
                if take.len() < add.len() {
                    subtract[l] = true;
                    list.extend_from_slice(&take);
                } else {
                    list.extend_from_slice(&add);
                }
                if list.len() > COMMON_BUDGET {
                    return None;
                }
            }
            list_off[l + 1] = list.len();
        }
    }

    let p: Vec<[f64; D]> = to_arrays(exp.formation.positions());
    let mut z: Vec<[f64; D]> = to_arrays(&setup.x0);
    for (zi, pi) in z.iter_mut().zip(&p) {
        for c in 0..D {
            zi[c] -= pi[c];
        }
    }
    let mut z_prev = z.clone();
    let mut next = z.clone();
    let noisy_broadcast = noise.broadcast().is_some();
    let mut honest_buf: Vec<[f64; D]> = if noisy_broadcast {
        z.clone()
    } else {
        Vec::new()
    };

    // Per-link state at k − 1 and k.
    let mut raw_prev = vec![[0.0; D]; links];
    let mut belief_prev = vec![[0.0; D]; links];
    let mut raw_next = vec![[0.0; D]; links];
    let mut belief_next = vec![[0.0; D]; links];
    let mut flagged = vec![false; links];
    let mut agree = vec![0u32; links];
    let mut residual = vec![f64::NAN; links];

    // Links out of attacked agents, whose received value is the attack's.
    let attacked_set = attack.agents();
    let mut abs_buf = vec![[0.0; D]; attacked_set.len()];
    let mut spoof_at = vec![u32::MAX; links];
    let mut spoofed: Vec<(usize, usize, [f64; D])> = Vec::new();
    for i in 0..n {
        for l in offsets[i]..offsets[i + 1] {
            if attacked_set.binary_search(&targets[l]).is_ok() {
                spoof_at[l] = spoofed.len() as u32;
                spoofed.push((i, l, [0.0; D]));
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
    let mut status: Vec<LinkStatus> = Vec::new();
    let mut vals: Vec<[f64; D]> = Vec::new();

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
        if let Some(v) = noise.broadcast() {
            for (j, yj) in honest_buf.iter_mut().enumerate() {
                for c in 0..D {
                    yj[c] = z[j][c] + v[j * D + c];
                }
            }
        }
        let honest: &[[f64; D]] = if noisy_broadcast { &honest_buf } else { &z };
        record_memory(&mut memory, k, attacked_set, honest, &p, &mut abs_buf);
        for &a in attacked_set {
            attacked_now[a] = attack.is_active(a, k);
        }
        for (i, l, val) in spoofed.iter_mut() {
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
        let received = |l: usize| -> [f64; D] {
            match spoof_at[l] {
                u32::MAX => honest[targets[l]],
                s => spoofed[s as usize].2,
            }
        };
        let warm = k >= warm_up;
        let process = noise.process();
        let mut diverged = false;
        for i in 0..n {
            let range = offsets[i]..offsets[i + 1];
            let zi = z[i];
            // i's values at k − 1: held values per slot, then its own state; and their sum.
            vals.clear();
            vals.extend_from_slice(&belief_prev[range.clone()]);
            vals.push(z_prev[i]);
            let mut total = [0.0; D];
            for v in &vals {
                for c in 0..D {
                    total[c] += v[c];
                }
            }
            // Nominal update of `j` (link l) from `from` and i's held values at k − 1:
            // `from − Δt Σ_seen (from − b_l)`.
            let closed = vals.len() as f64;
            let nominal = |l: usize, from: &[f64; D]| -> [f64; D] {
                let terms = &list[list_off[l]..list_off[l + 1]];
                let mut sb = [0.0; D];
                for &e in terms {
                    let b = vals[e as usize];
                    for c in 0..D {
                        sb[c] += b[c];
                    }
                }
                let (cnt, sum_b) = if subtract[l] {
                    let all: [f64; D] = std::array::from_fn(|c| total[c] - sb[c]);
                    (closed - terms.len() as f64, all)
                } else {
                    (terms.len() as f64, sb)
                };
                std::array::from_fn(|c| from[c] - dt * (cnt * from[c] - sum_b[c]))
            };
            // 1–2. Predict and form residuals of every link.
            let mut tested_sum = 0.0;
            for l in range.clone() {
                let y = received(l);
                raw_next[l] = y;
                residual[l] = if warm {
                    let pred = nominal(l, &raw_prev[l]);
                    let mut sq = 0.0;
                    for c in 0..D {
                        let e = y[c] - pred[c];
                        sq += e * e;
                    }
                    sq.sqrt()
                } else {
                    f64::NAN
                };
                if !flagged[l] && warm {
                    tested_sum += residual[l];
                }
            }
            // Alarms on the trusted, warmed-up links (eq. residual_detect).
            let agent_pick = if rule == FlagRule::Agent && warm && tested_sum > agent_delta[i] {
                let mut best: Option<(usize, f64)> = None;
                for l in range.clone() {
                    if flagged[l] {
                        continue;
                    }
                    let e = residual[l] - mean[l];
                    let zs = if std[l] > 0.0 { e / std[l] } else { e * 1e12 };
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
            status.clear();
            for l in range.clone() {
                let j = targets[l];
                let tested = warm && !flagged[l];
                let alarm = match rule {
                    FlagRule::Link => tested && residual[l] > delta[l],
                    FlagRule::Agent => agent_pick == Some(l),
                };
                let was = flagged[l];
                if !was {
                    if alarm {
                        flagged[l] = true;
                        agree[l] = 0;
                    }
                } else if let (Some(m), true) = (det.reconnect, warm) {
                    if residual[l] <= delta[l] {
                        agree[l] += 1;
                        if agree[l] as usize >= m {
                            flagged[l] = false;
                        }
                    } else {
                        agree[l] = 0;
                    }
                }
                if observer.is_some() {
                    status.push(LinkStatus {
                        neighbor: j,
                        residual: warm.then_some(residual[l]),
                        tested,
                        alarm,
                        flagged: flagged[l],
                    });
                }
                let y = raw_next[l];
                let b = if !flagged[l] {
                    y
                } else {
                    match oracle {
                        None => nominal(l, &belief_prev[l]),
                        Some((gamma, m)) => hallucinate_oracle_deviation(gamma, m, &z[j], &p[j]),
                    }
                };
                for c in 0..D {
                    u[c] += zi[c] - b[c];
                }
                belief_next[l] = b;
                if tested && !attacked_now[j] {
                    any_tested = true;
                    alarms.link_tests += 1;
                    if alarm {
                        any_false = true;
                        alarms.false_alarms += 1;
                    }
                }
                if flagged[l] && !was {
                    flags.push(FlagEvent {
                        step: k,
                        agent: i,
                        neighbor: j,
                        attacked: attacked_now[j],
                    });
                }
                if flagged[l] && k >= onset && det_at[l] != u32::MAX {
                    let d = &mut detections[det_at[l] as usize];
                    if d.detected_at.is_none() {
                        d.detected_at = Some(k);
                    }
                }
            }
            if let Some(obs) = observer.as_mut() {
                obs(k, i, &status);
            }
            if !range.is_empty() {
                alarms.agent_steps += u64::from(any_tested);
                alarms.agent_false_alarm_steps += u64::from(any_false);
                if !attacked_set.is_empty() && k < onset {
                    alarms.pre_onset_agent_steps += u64::from(any_tested);
                    alarms.pre_onset_false_alarm_steps += u64::from(any_false);
                }
            }
            for c in 0..D {
                let mut v = zi[c] - dt * u[c];
                if let Some(w) = process {
                    v += w[i * D + c];
                }
                next[i][c] = v;
                let x = v + p[i][c];
                diverged |= !x.is_finite() || x.abs() > bound;
            }
        }
        std::mem::swap(&mut raw_prev, &mut raw_next);
        std::mem::swap(&mut belief_prev, &mut belief_next);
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
