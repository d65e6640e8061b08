//! The trial loop of the built-in methods: struct-of-arrays state in deviation coordinates
//! `z = x − p`, CSR neighbour lists, one monomorphised kernel per method chosen once per
//! trial, no allocation per step, and optionally the agents of a step split across threads.
//!
//! Only what differs from the honest broadcasts is materialised per step: the received
//! values on links from attacked agents (a few links), kept beside the agents that read
//! them. Everything else an agent reads straight from the broadcast array. The arithmetic of
//! a step is the same however it is split (fixed chunks, reduced in chunk order), so the
//! output does not depend on [`Parallelism`] or the thread count.

use rayon::prelude::*;
use sosh_mitigate::Kernel;
use sosh_mitigate::kernel::{
    HuberKernel, KernelScratch, LocalKernel, NoneKernel, Received, WmsrKernel,
    hallucinate_oracle_deviation,
};

use crate::attack::AttackMemory;
use crate::experiment::Experiment;
use crate::step::{
    CHUNK, Parallelism, chunk_sq, chunk_sum, formation_error_chunked,
    formation_error_from_partials, formation_error_from_sums, mean_from_sums, record_memory,
    to_arrays,
};
use crate::trial::{TrialOutcome, TrialSetup};

/// Runs one trial with `kernel`; `None` when the dimension has no kernel (then the
/// per-agent rules run).
pub(crate) fn simulate(
    exp: &Experiment,
    kernel: Kernel,
    method: usize,
    trial: usize,
    setup: &TrialSetup,
    par: Parallelism,
) -> Option<TrialOutcome> {
    match exp.formation.dim() {
        1 => dispatch::<1>(exp, kernel, method, trial, setup, par),
        2 => dispatch::<2>(exp, kernel, method, trial, setup, par),
        3 => dispatch::<3>(exp, kernel, method, trial, setup, par),
        _ => None,
    }
}

fn dispatch<const D: usize>(
    exp: &Experiment,
    kernel: Kernel,
    method: usize,
    trial: usize,
    setup: &TrialSetup,
    par: Parallelism,
) -> Option<TrialOutcome> {
    let (m, t) = (method, trial);
    match kernel {
        Kernel::Pipeline { detection, oracle } => {
            crate::kernel_pipeline::run::<D>(exp, &detection, oracle, m, t, setup, par, None)
        }
        Kernel::None => run::<D, _>(exp, &NoneKernel, None, m, t, setup, par),
        Kernel::Huber { c } => run::<D, _>(exp, &HuberKernel { c }, None, m, t, setup, par),
        Kernel::Wmsr { f, variant } => {
            run::<D, _>(exp, &WmsrKernel { f, variant }, None, m, t, setup, par)
        }
        Kernel::SoshOracle { gamma, m: mm } => {
            run::<D, _>(exp, &NoneKernel, Some((gamma, mm)), m, t, setup, par)
        }
    }
}

/// The pipeline kernel with an observer of every agent's link statuses (calibration).
pub(crate) fn pipeline_observed<const D: usize>(
    exp: &Experiment,
    detection: &std::sync::Arc<sosh_mitigate::DetectionSetup>,
    oracle: Option<(f64, f64)>,
    method: usize,
    trial: usize,
    setup: &TrialSetup,
    observer: &mut dyn FnMut(usize, usize, &[sosh_mitigate::LinkStatus]),
) -> Option<TrialOutcome> {
    crate::kernel_pipeline::run::<D>(
        exp,
        detection,
        oracle,
        method,
        trial,
        setup,
        Parallelism::Serial,
        Some(observer),
    )
}

/// Neighbour slots read straight from the broadcast array.
pub(crate) struct Direct<'a, const D: usize> {
    targets: &'a [u32],
    y: &'a [[f64; D]],
    p: &'a [[f64; D]],
}

impl<const D: usize> Received<D> for Direct<'_, D> {
    #[inline(always)]
    fn degree(&self) -> usize {
        self.targets.len()
    }
    #[inline(always)]
    fn get(&self, s: usize) -> [f64; D] {
        self.y[self.targets[s] as usize]
    }
    #[inline(always)]
    fn position(&self, s: usize) -> [f64; D] {
        self.p[self.targets[s] as usize]
    }
}

/// Neighbour slots of an agent with spoofed (or substituted) links: the honest broadcast,
/// except on the links listed in `special` (sorted by slot).
struct Patched<'a, const D: usize> {
    direct: Direct<'a, D>,
    special: &'a [(usize, [f64; D])],
}

impl<const D: usize> Received<D> for Patched<'_, D> {
    #[inline]
    fn degree(&self) -> usize {
        self.direct.degree()
    }
    #[inline]
    fn get(&self, s: usize) -> [f64; D] {
        match self.special.binary_search_by_key(&s, |e| e.0) {
            Ok(at) => self.special[at].1,
            Err(_) => self.direct.get(s),
        }
    }
    #[inline]
    fn position(&self, s: usize) -> [f64; D] {
        self.direct.position(s)
    }
}

/// A link into an attacked agent: receiver `i`, slot `s`, rank `r` of the sender among the
/// attacked agents.
#[derive(Debug, Clone, Copy)]
struct AttackedLink {
    i: usize,
    slot: usize,
    r: usize,
}

/// Neighbour slots of an agent with patched links, copied once into a stack buffer (the
/// common case of a small degree).
struct Gathered<'a, const D: usize> {
    y: &'a [[f64; D]],
    targets: &'a [u32],
    p: &'a [[f64; D]],
}

impl<const D: usize> Received<D> for Gathered<'_, D> {
    #[inline(always)]
    fn degree(&self) -> usize {
        self.y.len()
    }
    #[inline(always)]
    fn get(&self, s: usize) -> [f64; D] {
        self.y[s]
    }
    #[inline(always)]
    fn position(&self, s: usize) -> [f64; D] {
        self.p[self.targets[s] as usize]
    }
}

/// Largest degree gathered on the stack.
const GATHER: usize = 12;

#[allow(clippy::too_many_arguments)]
fn run<const D: usize, K: LocalKernel>(
    exp: &Experiment,
    kernel: &K,
    oracle: Option<(f64, f64)>,
    method: usize,
    trial: usize,
    setup: &TrialSetup,
    par: Parallelism,
) -> Option<TrialOutcome> {
    let g = &exp.graph;
    let n = g.n_nodes();
    let dt = exp.config.dt;
    let steps = exp.config.steps;
    let bound = exp.config.divergence_bound;
    let (offsets, targets) = g.csr();
    // Neighbour indices as u32 halve the bytes the hot loop streams per link.
    let Ok(targets32) = targets
        .iter()
        .map(|&j| u32::try_from(j))
        .collect::<Result<Vec<u32>, _>>()
    else {
        return None;
    };
    let attack = &setup.attack;
    let mut noise = setup.noise(exp);
    let mut memory = AttackMemory::new(attack, D);

    let p: Vec<[f64; D]> = to_arrays(exp.formation.positions());
    let mut z: Vec<[f64; D]> = to_arrays(&setup.x0);
    for (zi, pi) in z.iter_mut().zip(&p) {
        for c in 0..D {
            zi[c] -= pi[c];
        }
    }
    let mut next = z.clone();
    let noisy_broadcast = noise.broadcast().is_some();
    let mut y: Vec<[f64; D]> = if noisy_broadcast {
        z.clone()
    } else {
        Vec::new()
    };

    // Links from attacked agents, grouped by receiver; per agent its range in that list.
    let mut links: Vec<AttackedLink> = Vec::new();
    for i in 0..n {
        for l in offsets[i]..offsets[i + 1] {
            let j = targets[l];
            if let Ok(r) = attack.agents().binary_search(&j) {
                links.push(AttackedLink {
                    i,
                    slot: l - offsets[i],
                    r,
                });
            }
        }
    }
    let mut special: Vec<(usize, [f64; D])> = vec![(0, [0.0; D]); links.len()];
    let parities = if attack.depends_on_receiver() { 2 } else { 1 };
    // Unless the spoofed value depends on the receiver, every receiver gets the same value
    // from an attacked agent, so it can be written over that agent's entry of a broadcast
    // array that every agent reads directly: the noisy broadcasts `y`, or on a small graph a
    // copy of the states (a few cache lines). On a large noise-free graph copying the states
    // would cost more than patching the few links out of attacked agents.
    let in_place = parities == 1 && (noisy_broadcast || n <= CHUNK);
    let bias: Option<[f64; D]> = match attack.kind() {
        Some(crate::attack::AttackKind::Bias { vector }) if vector.len() == D => {
            Some(std::array::from_fn(|c| vector[c]))
        }
        _ => None,
    };
    let mut per_sender = vec![[[0.0; D]; 2]; attack.agents().len()];
    let mut abs_buf = vec![[0.0; D]; attack.agents().len()];
    let mut first_special = vec![0usize; n + 1];
    for l in &links {
        first_special[l.i + 1] += 1;
    }
    for i in 0..n {
        first_special[i + 1] += first_special[i];
    }

    let chunks = n.div_ceil(CHUNK).max(1);
    let mut scratch: Vec<KernelScratch> = vec![KernelScratch::default(); chunks];
    let mut partial = vec![0.0f64; chunks];
    // The first pass of `V[k]` per chunk: of the initial states here, then of each step's
    // new states as the update writes them.
    let mut partial_sums: Vec<[f64; D]> = z.chunks(CHUNK).map(chunk_sum).collect();
    let mut diverged_chunk = vec![false; chunks];
    let mut curve = Vec::with_capacity(steps + 1);
    let mut diverged_at = None;
    let mut honest_abs = [0.0; D];
    let mut out_abs = [0.0; D];

    for k in 0..=steps {
        // `V[k]`: of one chunk right here; of several, its second pass runs in the same pass
        // over the chunks as the update (one parallel region per step, not two), from the
        // mean of the chunk sums the previous update left.
        let mean = if chunks > 1 {
            mean_from_sums(&partial_sums, n)
        } else {
            [0.0; D]
        };
        if chunks == 1 {
            curve.push(formation_error_chunked(
                &z,
                &mut partial_sums,
                &mut partial,
                par,
            ));
        }
        if k == steps {
            if chunks > 1 {
                curve.push(formation_error_from_sums(
                    &z,
                    &partial_sums,
                    &mut partial,
                    par,
                ));
            }
            break;
        }
        noise.draw_step();
        // Honest broadcasts ζ_j = z_j + v_j.
        if let Some(v) = noise.broadcast() {
            for (j, yj) in y.iter_mut().enumerate() {
                for c in 0..D {
                    yj[c] = z[j][c] + v[j * D + c];
                }
            }
        }
        let honest: &[[f64; D]] = if noisy_broadcast { &y } else { &z };
        record_memory(&mut memory, k, attack.agents(), honest, &p, &mut abs_buf);
        // What each receiver gets on a link from an attacked agent: the spoofed broadcast, or
        // for the oracle the hallucination of the sender's true state while it is attacked.
        // Computed once per attacked agent (and receiver parity for `two_faced`).
        let mut any_active = false;
        for (r, &j) in attack.agents().iter().enumerate() {
            let active = attack.is_active(j, k);
            any_active |= active;
            for parity in 0..parities {
                per_sender[r][parity] = match (oracle, active) {
                    (Some((gamma, m)), true) => {
                        hallucinate_oracle_deviation(gamma, m, &z[j], &p[j])
                    }
                    (_, false) => honest[j],
                    // The paper's attack, without the general path's slices: the same
                    // operations in the same order as `Attack::received_in`.
                    (None, true) if bias.is_some() => {
                        let b = bias.as_ref().expect("bias");
                        std::array::from_fn(|c| (honest[j][c] + p[j][c] + b[c]) - p[j][c])
                    }
                    (None, true) => {
                        for c in 0..D {
                            honest_abs[c] = honest[j][c] + p[j][c];
                        }
                        attack.received_in(
                            j,
                            parity,
                            k,
                            &honest_abs,
                            &memory,
                            noise.injected(j),
                            &mut out_abs,
                        );
                        std::array::from_fn(|c| out_abs[c] - p[j][c])
                    }
                };
            }
        }
        let copied = any_active && in_place && !noisy_broadcast;
        if copied {
            y.clear();
            y.extend_from_slice(&z);
        }
        if any_active && in_place {
            for (r, &j) in attack.agents().iter().enumerate() {
                y[j] = per_sender[r][0];
            }
        } else if any_active {
            for (e, l) in special.iter_mut().zip(&links) {
                e.0 = l.slot;
                e.1 = per_sender[l.r][if parities == 2 { l.i % 2 } else { 0 }];
            }
        }
        let honest: &[[f64; D]] = if noisy_broadcast || copied { &y } else { &z };
        let process = noise.process();
        let ctx = StepCtx {
            kernel,
            offsets,
            targets: &targets32,
            honest,
            z: &z,
            p: &p,
            special: if any_active && !in_place {
                &special
            } else {
                &[]
            },
            first_special: &first_special,
            process,
            dt,
            bound,
        };
        match par {
            Parallelism::Serial if chunks == 1 => {
                // One chunk: `V[k]` reads the states from cache; adding them up here as
                // well made the W-MSR loops slower.
                diverged_chunk[0] =
                    ctx.update::<false>(0, &mut next, &mut scratch[0], &mut partial_sums[0]);
            }
            Parallelism::Serial => {
                for (c, ((((out, s), d), sum), q)) in next
                    .chunks_mut(CHUNK)
                    .zip(scratch.iter_mut())
                    .zip(diverged_chunk.iter_mut())
                    .zip(partial_sums.iter_mut())
                    .zip(partial.iter_mut())
                    .enumerate()
                {
                    *q = chunk_sq(&z[c * CHUNK..c * CHUNK + out.len()], &mean);
                    *d = ctx.update::<true>(c * CHUNK, out, s, sum);
                }
            }
            Parallelism::Agents => {
                next.par_chunks_mut(CHUNK)
                    .zip(scratch.par_iter_mut())
                    .zip(diverged_chunk.par_iter_mut())
                    .zip(partial_sums.par_iter_mut())
                    .zip(partial.par_iter_mut())
                    .enumerate()
                    .for_each(|(c, ((((out, s), d), sum), q))| {
                        *q = chunk_sq(&z[c * CHUNK..c * CHUNK + out.len()], &mean);
                        *d = ctx.update::<true>(c * CHUNK, out, s, sum);
                    });
            }
        }
        if chunks > 1 {
            curve.push(formation_error_from_partials(n, &partial));
        }
        std::mem::swap(&mut z, &mut next);
        if diverged_chunk.iter().any(|&d| d) {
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
        flags: Vec::new(),
        detections: Vec::new(),
        alarms: Default::default(),
    })
}

/// Read-only inputs of one step's update.
struct StepCtx<'a, const D: usize, K> {
    kernel: &'a K,
    offsets: &'a [usize],
    targets: &'a [u32],
    honest: &'a [[f64; D]],
    z: &'a [[f64; D]],
    p: &'a [[f64; D]],
    /// Patched links of this step, grouped by receiver (empty when no attack is active).
    special: &'a [(usize, [f64; D])],
    first_special: &'a [usize],
    process: Option<&'a [f64]>,
    dt: f64,
    bound: f64,
}

impl<const D: usize, K: LocalKernel> StepCtx<'_, D, K> {
    /// `z_i ← z_i − Δt u_i (+ w_i)` for agents `first..first + out.len()`, with `sum` the
    /// [`chunk_sum`] of the new states when `SUM`; returns whether any of them left the
    /// divergence bound (on the absolute state `x = z + p`).
    #[inline]
    fn update<const SUM: bool>(
        &self,
        first: usize,
        out: &mut [[f64; D]],
        scratch: &mut KernelScratch,
        sum: &mut [f64; D],
    ) -> bool {
        let count = out.len();
        // Slices of exactly this chunk, so the loop indexes without bounds checks.
        let zs = &self.z[first..first + count];
        let ps = &self.p[first..first + count];
        let offs = &self.offsets[first..=first + count];
        let mut inside = true;
        let mut s = [0.0; D];
        for (r, ((o, zi), pi)) in out.iter_mut().zip(zs).zip(ps).enumerate() {
            let targets = &self.targets[offs[r]..offs[r + 1]];
            inside &= self.agent(first + r, zi, pi, targets, o, scratch);
            if SUM {
                for c in 0..D {
                    s[c] += o[c];
                }
            }
        }
        if SUM {
            *sum = s;
        }
        !inside
    }

    /// Agent `i`'s update from state `zi` into `o`; whether `x = z + p` stayed inside
    /// `[−bound, bound]` (false when it is not finite: `!(|x| <= bound)`).
    #[inline(always)]
    fn agent(
        &self,
        i: usize,
        zi: &[f64; D],
        pi: &[f64; D],
        targets: &[u32],
        o: &mut [f64; D],
        scratch: &mut KernelScratch,
    ) -> bool {
        let direct = Direct {
            targets,
            y: self.honest,
            p: self.p,
        };
        let special = if self.special.is_empty() {
            &[][..]
        } else {
            &self.special[self.first_special[i]..self.first_special[i + 1]]
        };
        let u = if special.is_empty() {
            self.kernel.control(zi, pi, &direct, scratch)
        } else {
            self.patched(zi, pi, direct, special, scratch)
        };
        let w = self.process.map(|w| &w[i * D..(i + 1) * D]);
        let mut inside = true;
        for c in 0..D {
            let mut v = zi[c] - self.dt * u[c];
            if let Some(w) = w {
                v += w[c];
            }
            o[c] = v;
            inside &= (v + pi[c]).abs() <= self.bound;
        }
        inside
    }

    /// An agent with patched links (spoofed or substituted), gathered on the stack when its
    /// degree is small.
    #[inline(never)]
    fn patched(
        &self,
        zi: &[f64; D],
        pi: &[f64; D],
        direct: Direct<'_, D>,
        special: &[(usize, [f64; D])],
        scratch: &mut KernelScratch,
    ) -> [f64; D] {
        let deg = direct.targets.len();
        if deg <= GATHER {
            let mut buf = [[0.0; D]; GATHER];
            for (b, &j) in buf.iter_mut().zip(direct.targets) {
                *b = self.honest[j as usize];
            }
            for &(s, v) in special {
                buf[s] = v;
            }
            let g = Gathered {
                y: &buf[..deg],
                targets: direct.targets,
                p: self.p,
            };
            self.kernel.control(zi, pi, &g, scratch)
        } else {
            let patched = Patched { direct, special };
            self.kernel.control(zi, pi, &patched, scratch)
        }
    }
}
