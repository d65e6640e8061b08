//! The trial loop of the built-in methods: struct-of-arrays state in deviation coordinates
//! `z = x − p`, CSR neighbour lists, one monomorphised kernel per method chosen once per
//! trial, no allocation per step, and optionally the agents of a step split across threads.
//!
//! Only what differs from the honest broadcasts is materialised per step: the received
//! values on links from attacked agents (a few links), kept beside the agents that read
//! them. Everything else an agent reads straight from the broadcast array. The arithmetic of
//! a step is the same however it is split (fixed chunks, reduced in chunk order), so the
//! output does not depend on [`Parallelism`] or the thread count.

use std::cell::Cell;
use std::sync::{Mutex, RwLock, RwLockReadGuard};
use std::time::Instant;

use sosh_mitigate::kernel::{
    HuberKernel, KernelScratch, LocalKernel, NoneKernel, Received, ReceivedLanes, WmsrKernel,
    hallucinate_oracle_deviation,
};
use sosh_mitigate::{Arrival, Kernel};

use crate::attack::AttackMemory;
use crate::dynamics::Dynamics;
use crate::experiment::Experiment;
use crate::kernel_links::{HeldLinks, SubgraphLinks};
use crate::network::{Delivery, Losses};
use crate::step::{
    CHUNK, Parallelism, StateView, chunk_sq, chunk_sum, formation_error_chunked,
    formation_error_from_partials, formation_error_from_sums, mean_from_sums, record_memory,
    to_arrays,
};
use crate::team::{
    Block, Blocks, MAX_TEAM, PoisonOnPanic, SpinBarrier, Split, SplitChooser, split_chunks,
};
use crate::trial::{TrialOutcome, TrialSetup};

/// Runs one trial with `kernel`; `None` when the dimension has no kernel (then the
/// per-agent rules run from `setup`, untouched). A local kernel frees the setup's initial
/// states once its layout holds them.
pub(crate) fn simulate(
    exp: &Experiment,
    kernel: Kernel,
    method: usize,
    trial: usize,
    setup: &mut TrialSetup,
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
    setup: &mut TrialSetup,
    par: Parallelism,
) -> Option<TrialOutcome> {
    let (m, t) = (method, trial);
    match kernel {
        Kernel::Pipeline { detection, oracle } => {
            crate::kernel_pipeline::run::<D>(exp, &detection, oracle, m, t, &*setup, par, None)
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
pub(crate) struct Direct<'a, const D: usize, H: ?Sized> {
    targets: &'a [u32],
    y: &'a H,
    p: &'a [[f64; D]],
}

impl<const D: usize, H: StateView<D> + ?Sized> Received<D> for Direct<'_, D, H> {
    #[inline(always)]
    fn degree(&self) -> usize {
        self.targets.len()
    }
    #[inline(always)]
    fn get(&self, s: usize) -> [f64; D] {
        self.y.at(self.targets[s] as usize)
    }
    #[inline(always)]
    fn position(&self, s: usize) -> [f64; D] {
        self.p[self.targets[s] as usize]
    }
}

/// Runs `f` compiled for the widest vector instructions this machine has (AVX2 on x86-64),
/// chosen at run time: the lanes' loops then work on 4 doubles per instruction. The
/// operations are the same IEEE ones (no contraction into fused multiply-adds), so the
/// same bits on any machine.
#[inline(always)]
fn vectorized<R>(f: impl FnOnce() -> R) -> R {
    pulp::Arch::new().dispatch(f)
}

/// Agents updated side by side by a kernel with lanes ([`LocalKernel::control_lanes`]).
const LANES: usize = 4;

/// The neighbour slots of [`LANES`] consecutive agents of one degree, read straight from
/// the broadcast array.
struct DirectLanes<'a, const D: usize, const L: usize> {
    targets: [&'a [u32]; L],
    slots: usize,
    y: &'a [[f64; D]],
    p: &'a [[f64; D]],
}

impl<const D: usize, const L: usize> ReceivedLanes<D, L> for DirectLanes<'_, D, L> {
    const PADDED: bool = false;
    #[inline(always)]
    fn slots(&self) -> usize {
        self.slots
    }
    #[inline(always)]
    fn degrees(&self) -> [usize; L] {
        [self.slots; L]
    }
    #[inline(always)]
    fn get(&self, s: usize) -> [[f64; D]; L] {
        std::array::from_fn(|l| self.y[self.targets[l][s] as usize])
    }
    #[inline(always)]
    fn position(&self, s: usize) -> [[f64; D]; L] {
        std::array::from_fn(|l| self.p[self.targets[l][s] as usize])
    }
}

/// Neighbour slots of an agent with spoofed (or substituted) links: the honest broadcast,
/// except on the links listed in `special` (sorted by slot).
struct Patched<'a, const D: usize, H: ?Sized> {
    direct: Direct<'a, D, H>,
    special: &'a [(usize, [f64; D])],
}

impl<const D: usize, H: StateView<D> + ?Sized> Received<D> for Patched<'_, D, H> {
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

/// Largest degree whose links in use are gathered on the stack when some are left out.
const COMPACT: usize = 64;

/// The links in use of an agent of a larger degree, some left out: slot `s` is the `s`-th
/// link in use.
struct Masked<'a, const D: usize> {
    row: &'a [[f64; D]],
    targets: &'a [u32],
    slots: &'a [usize],
    p: &'a [[f64; D]],
}

impl<const D: usize> Received<D> for Masked<'_, D> {
    fn degree(&self) -> usize {
        self.slots.len()
    }
    fn get(&self, s: usize) -> [f64; D] {
        self.row[self.slots[s]]
    }
    fn position(&self, s: usize) -> [f64; D] {
        self.p[self.targets[self.slots[s]] as usize]
    }
}

/// The delivered links of [`LANES`] consecutive agents of one degree (`links`, their links
/// in CSR order), side by side.
struct LinkLanes<'a, const D: usize, const L: usize> {
    links: &'a [[f64; D]],
    targets: [&'a [u32]; L],
    slots: usize,
    p: &'a [[f64; D]],
}

impl<const D: usize, const L: usize> ReceivedLanes<D, L> for LinkLanes<'_, D, L> {
    const PADDED: bool = false;
    #[inline(always)]
    fn slots(&self) -> usize {
        self.slots
    }
    #[inline(always)]
    fn degrees(&self) -> [usize; L] {
        [self.slots; L]
    }
    #[inline(always)]
    fn get(&self, s: usize) -> [[f64; D]; L] {
        std::array::from_fn(|l| self.links[l * self.slots + s])
    }
    #[inline(always)]
    fn position(&self, s: usize) -> [[f64; D]; L] {
        std::array::from_fn(|l| self.p[self.targets[l][s] as usize])
    }
}

/// The largest `|p|` of any coordinate. `|z| + p_max <= bound` implies `|z + p| <= bound`
/// for every agent, in floating point too, because rounding is monotone:
/// `|fl(z + p)| <= fl(|z| + |p|) <= fl(|z| + p_max)`.
fn max_abs_position<const D: usize>(p: &[[f64; D]]) -> f64 {
    p.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()))
}

/// Bytes a trial's [`Layout`] adds to the experiment's for `n` agents (its neighbour
/// indices and positions are the graph's and the formation's): the CSR offsets as `u32`.
pub(crate) fn layout_bytes(n: f64, _links: f64) -> f64 {
    4.0 * (n + 1.0)
}

/// What a trial's loop needs of the graph and the formation, in the kernels' layout: the
/// graph's own 4-byte neighbour lists and the formation's positions, read in place.
struct Layout<'a, const D: usize> {
    offsets: Vec<u32>,
    targets: &'a [u32],
    p: &'a [[f64; D]],
    /// [`max_abs_position`] of `p`.
    p_max: f64,
    /// Initial states in deviation coordinates.
    z0: Vec<[f64; D]>,
}

impl<'a, const D: usize> Layout<'a, D> {
    /// `None` when the graph has too many nodes or links for `u32` indices.
    fn new(exp: &'a Experiment, setup: &TrialSetup) -> Option<Self> {
        let (offsets, targets) = exp.graph.csr_u32()?;
        // Offsets as u32 halve the bytes the hot loop streams per agent.
        let offsets = offsets
            .iter()
            .map(|&o| u32::try_from(o))
            .collect::<Result<Vec<u32>, _>>()
            .ok()?;
        let (p, _) = exp.formation.positions().as_chunks::<D>();
        let mut z0: Vec<[f64; D]> = to_arrays(&setup.x0);
        for (zi, pi) in z0.iter_mut().zip(p) {
            for c in 0..D {
                zi[c] -= pi[c];
            }
        }
        Some(Self {
            offsets,
            targets,
            p_max: max_abs_position(p),
            p,
            z0,
        })
    }

    fn n(&self) -> usize {
        self.p.len()
    }

    fn chunks(&self) -> usize {
        self.n().div_ceil(CHUNK).max(1)
    }
}

/// The links out of attacked agents and what their receivers get on them at this step.
struct Spoofing<const D: usize> {
    /// Links from attacked agents, grouped by receiver.
    links: Vec<AttackedLink>,
    /// Per agent its range in `links` (and in `special`).
    first_special: Vec<u32>,
    /// This step's received value on every link of `links`, when patched.
    special: Vec<(usize, [f64; D])>,
    /// This step's received value per attacked agent and receiver parity.
    per_sender: Vec<[[f64; D]; 2]>,
    /// 2 when the spoofed value depends on the receiver's parity (`two_faced`), else 1.
    parities: usize,
    bias: Option<[f64; D]>,
    abs_buf: Vec<[f64; D]>,
}

impl<const D: usize> Spoofing<D> {
    /// For a graph with a [`Layout`] (its 4-byte lists exist).
    fn new(exp: &Experiment, attack: &crate::Attack) -> Self {
        let (offsets, targets) = exp.graph.csr_u32().expect("a graph with a kernel layout");
        let n = exp.graph.n_nodes();
        let mut links: Vec<AttackedLink> = Vec::new();
        for i in 0..n {
            for l in offsets[i]..offsets[i + 1] {
                if let Ok(r) = attack.agents().binary_search(&(targets[l] as usize)) {
                    links.push(AttackedLink {
                        i,
                        slot: l - offsets[i],
                        r,
                    });
                }
            }
        }
        // u32: fewer links than a kernel's u32 CSR holds.
        let mut first_special = vec![0u32; n + 1];
        for l in &links {
            first_special[l.i + 1] += 1;
        }
        for i in 0..n {
            first_special[i + 1] += first_special[i];
        }
        Self {
            special: vec![(0, [0.0; D]); links.len()],
            links,
            first_special,
            per_sender: vec![[[0.0; D]; 2]; attack.agents().len()],
            parities: if attack.depends_on_receiver() { 2 } else { 1 },
            bias: match attack.kind() {
                Some(crate::attack::AttackKind::Bias { vector }) if vector.len() == D => {
                    Some(std::array::from_fn(|c| vector[c]))
                }
                _ => None,
            },
            abs_buf: vec![[0.0; D]; attack.agents().len()],
        }
    }

    /// Whether the spoofed value can be written over the attacked agent's entry of a
    /// broadcast array that every agent reads directly (every receiver gets the same value).
    fn in_place(&self) -> bool {
        self.parities == 1
    }

    /// What each receiver gets at step `k` on a link from an attacked agent: the spoofed
    /// broadcast, or for the oracle the hallucination of the sender's true state while it is
    /// attacked. Computed once per attacked agent (and receiver parity for `two_faced`) into
    /// `per_sender`; returns whether any attack is active.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn received<H: StateView<D> + ?Sized, Z: StateView<D> + ?Sized>(
        &mut self,
        k: usize,
        attack: &crate::Attack,
        oracle: Option<(f64, f64)>,
        memory: &AttackMemory,
        noise: &crate::noise::TrialNoise,
        honest: &H,
        z: &Z,
        p: &[[f64; D]],
    ) -> bool {
        let mut any_active = false;
        let mut honest_abs = [0.0; D];
        let mut out_abs = [0.0; D];
        for (r, &j) in attack.agents().iter().enumerate() {
            let active = attack.is_active(j, k);
            any_active |= active;
            let hj = honest.at(j);
            for parity in 0..self.parities {
                self.per_sender[r][parity] = match (oracle, active) {
                    (Some((gamma, m)), true) => {
                        hallucinate_oracle_deviation(gamma, m, &z.at(j), &p[j])
                    }
                    (_, false) => hj,
                    // The paper's attack, without the general path's slices: the same
                    // operations in the same order as `Attack::received_in`.
                    (None, true) if self.bias.is_some() => {
                        let b = self.bias.as_ref().expect("bias");
                        std::array::from_fn(|c| (hj[c] + p[j][c] + b[c]) - p[j][c])
                    }
                    (None, true) => {
                        for c in 0..D {
                            honest_abs[c] = hj[c] + p[j][c];
                        }
                        attack.received_in(
                            j,
                            parity,
                            k,
                            &honest_abs,
                            memory,
                            noise.injected(j),
                            &mut out_abs,
                        );
                        std::array::from_fn(|c| out_abs[c] - p[j][c])
                    }
                };
            }
        }
        any_active
    }

    /// Writes `per_sender` onto the links out of attacked agents.
    #[inline]
    fn patch_links(&mut self) {
        for (e, l) in self.special.iter_mut().zip(&self.links) {
            e.0 = l.slot;
            e.1 = self.per_sender[l.r][if self.parities == 2 { l.i % 2 } else { 0 }];
        }
    }
}

/// Where a step's update reads what agents receive.
#[derive(Debug, Clone, Copy, Default)]
struct Reads {
    /// From the broadcast array `y` (noisy broadcasts, or spoofed values written in place),
    /// else straight from the states.
    from_y: bool,
    /// Links out of attacked agents patched in `Spoofing::special`.
    patched: bool,
}

/// The serial part of step `k` before the update: its noise, the honest broadcasts
/// `ζ_j = z_j + v_j` into `y`, the attack memory, and the values on links from attacked
/// agents. `copy_states`: on a small noise-free graph the states are copied into `y` so
/// that spoofed values can be written in place.
#[allow(clippy::too_many_arguments)]
// Inlined into each loop: on a small graph its calls were a tenth of a step.
#[inline(always)]
fn before_update<const D: usize, Z: StateView<D> + ?Sized>(
    k: usize,
    attack: &crate::Attack,
    oracle: Option<(f64, f64)>,
    copy_states: bool,
    noise: &mut crate::noise::TrialNoise,
    memory: &mut AttackMemory,
    spoof: &mut Spoofing<D>,
    z: &Z,
    y: &mut Vec<[f64; D]>,
    p: &[[f64; D]],
) -> Reads {
    noise.draw_step();
    let noisy_broadcast = noise.broadcast().is_some();
    if let Some(v) = noise.broadcast() {
        for (j, yj) in y.iter_mut().enumerate() {
            let zj = z.at(j);
            for c in 0..D {
                yj[c] = zj[c] + v[j * D + c];
            }
        }
    }
    let any_active = if noisy_broadcast {
        record_memory(memory, k, attack.agents(), &y[..], p, &mut spoof.abs_buf);
        spoof.received(k, attack, oracle, memory, noise, &y[..], z, p)
    } else {
        record_memory(memory, k, attack.agents(), z, p, &mut spoof.abs_buf);
        spoof.received(k, attack, oracle, memory, noise, z, z, p)
    };
    let in_place = spoof.in_place() && (noisy_broadcast || copy_states);
    let copied = any_active && in_place && !noisy_broadcast;
    if copied {
        z.copy_into(y);
    }
    if any_active && in_place {
        for (r, &j) in attack.agents().iter().enumerate() {
            y[j] = spoof.per_sender[r][0];
        }
    } else if any_active {
        spoof.patch_links();
    }
    Reads {
        from_y: noisy_broadcast || copied,
        patched: any_active && !in_place,
    }
}

#[allow(clippy::too_many_arguments)]
fn run<const D: usize, K: LocalKernel>(
    exp: &Experiment,
    kernel: &K,
    oracle: Option<(f64, f64)>,
    method: usize,
    trial: usize,
    setup: &mut TrialSetup,
    par: Parallelism,
) -> Option<TrialOutcome> {
    let layout = Layout::<D>::new(exp, setup)?;
    // The layout holds them as deviations; the loop never reads them again.
    setup.x0 = Vec::new();
    let setup = &*setup;
    let threads = rayon::current_num_threads().min(layout.chunks());
    // Links that can be silent or late, and double integrators, run on the calling thread.
    let team = !delivers(exp, &setup.attack)
        && exp.dynamics == Dynamics::Single
        && exp.switching.is_none()
        && exp.directed.as_ref().is_none_or(|d| d.is_symmetric());
    let (curve, diverged_at) = match par {
        Parallelism::Agents if threads > 1 && team => {
            run_team(exp, kernel, oracle, setup, &layout, threads, None)
        }
        _ => run_serial(exp, kernel, oracle, trial, setup, layout, true),
    };
    Some(TrialOutcome {
        method,
        trial,
        curve,
        diverged_at,
        attackers: setup.attack.agents().to_vec(),
        flags: Vec::new(),
        detections: Vec::new(),
        alarms: Default::default(),
    })
}

/// A trial's formation errors `V[k]` and the step it diverged at.
type Curve = (Vec<f64>, Option<usize>);

/// Whether a trial's links can be silent or late (packet loss, delays, denial of service):
/// its loop then keeps the value received on every link ([`Delivery`]).
fn delivers(exp: &Experiment, attack: &crate::Attack) -> bool {
    exp.network.lossy() || exp.network.delayed() || attack.is_dos()
}

/// What the links deliver at one step when they can be silent or late: the received value
/// on every link (deviation coordinates, CSR order) and which links take part in control,
/// as the per-agent rules see them.
struct Delivered<'a, const D: usize> {
    delivery: Delivery,
    /// The CSR lists as [`Delivery::deliver`] takes them.
    offsets: &'a [usize],
    targets: &'a [usize],
    links: Vec<[f64; D]>,
    /// What arrived on every link, when some link is [`Arrival::Absent`] (else empty: every
    /// link takes part in control).
    arrivals: Vec<Arrival>,
    /// The delivered values the oracle's substitutes stand over for one step, put back by
    /// [`Self::restore`] (what arrived last stays what a link holds).
    saved: Vec<(usize, [f64; D])>,
}

impl<'a, const D: usize> Delivered<'a, D> {
    /// Puts back the delivered values under this step's oracle substitutes.
    fn restore(&mut self) {
        for (at, v) in self.saved.drain(..) {
            self.links[at] = v;
        }
    }

    /// `None` when every message arrives at once.
    fn new(exp: &'a Experiment, attack: &crate::Attack, trial: usize) -> Option<Self> {
        let delivery = Delivery::new(exp, attack, trial)?;
        let (offsets, targets) = exp.graph.csr();
        Some(Self {
            delivery,
            offsets,
            targets,
            links: vec![[0.0; D]; targets.len()],
            arrivals: Vec::new(),
            saved: Vec::new(),
        })
    }

    /// Step `k`: every link's sent value (the broadcast read through `honest`, or the
    /// patched value of a link out of an attacked agent), delivered (loss, delays, silence,
    /// the last value that arrived); then for the SOSH oracle the substitute of every
    /// attacked agent on its links, used whatever arrived (as its rule does).
    #[allow(clippy::too_many_arguments)]
    fn step<H: StateView<D> + ?Sized>(
        &mut self,
        k: usize,
        attack: &crate::Attack,
        oracle: Option<(f64, f64)>,
        honest: &H,
        spoof: &Spoofing<D>,
        patched: bool,
        z: &[[f64; D]],
        p: &[[f64; D]],
    ) {
        let arrivals = if self.delivery.undelayed() {
            // `links` holds every link's last delivered value: only what arrives is written.
            let arrivals = self
                .delivery
                .arrivals(k, attack, self.offsets, self.targets);
            for ((r, &j), &a) in self.links.iter_mut().zip(self.targets).zip(arrivals) {
                if a == Arrival::Fresh {
                    *r = honest.at(j);
                }
            }
            if patched {
                for (e, l) in spoof.special.iter().zip(&spoof.links) {
                    let at = self.offsets[l.i] + e.0;
                    if arrivals[at] == Arrival::Fresh {
                        self.links[at] = e.1;
                    }
                }
            }
            arrivals
        } else {
            for (r, &j) in self.links.iter_mut().zip(self.targets) {
                *r = honest.at(j);
            }
            if patched {
                for (e, l) in spoof.special.iter().zip(&spoof.links) {
                    self.links[self.offsets[l.i] + e.0] = e.1;
                }
            }
            self.delivery.deliver(
                k,
                attack,
                self.offsets,
                self.targets,
                self.links.as_flattened_mut(),
            )
        };
        self.arrivals.clear();
        if arrivals.contains(&Arrival::Absent) {
            self.arrivals.extend_from_slice(arrivals);
        }
        if let Some((gamma, m)) = oracle {
            for l in &spoof.links {
                let j = attack.agents()[l.r];
                if attack.is_active(j, k) {
                    let at = self.offsets[l.i] + l.slot;
                    self.saved.push((at, self.links[at]));
                    self.links[at] = hallucinate_oracle_deviation(gamma, m, &z[j], &p[j]);
                    if let Some(a) = self.arrivals.get_mut(at) {
                        *a = Arrival::Fresh;
                    }
                }
            }
        }
    }
}

/// The held links of a trial with packet loss and held values, when its messages are never
/// late nor silenced by the attack and no oracle substitutes: [`HeldLinks`] (else the
/// general [`Delivered`]).
fn held_links_for<const D: usize>(
    exp: &Experiment,
    attack: &crate::Attack,
    oracle: Option<(f64, f64)>,
    trial: usize,
    layout: &Layout<'_, D>,
    positions: bool,
) -> Option<HeldLinks<D>> {
    let net = exp.network;
    if !net.lossy() || net.delayed() || !net.hold || attack.is_dos() || oracle.is_some() {
        return None;
    }
    let (offsets, targets) = exp.graph.csr();
    let losses = Losses::new(&net, offsets, targets, exp.config.seed, trial)?;
    HeldLinks::new(losses, layout.p, layout.targets, positions)
}

/// The trial loop on the calling thread (`held_links`: lossy links through [`HeldLinks`]
/// where they can, else all through [`Delivered`]).
fn run_serial<const D: usize, K: LocalKernel>(
    exp: &Experiment,
    kernel: &K,
    oracle: Option<(f64, f64)>,
    trial: usize,
    setup: &TrialSetup,
    mut layout: Layout<'_, D>,
    held_links: bool,
) -> Curve {
    let n = layout.n();
    let (steps, dt, bound) = (exp.config.steps, exp.config.dt, exp.config.divergence_bound);
    let attack = &setup.attack;
    let mut noise = setup.noise(exp);
    let mut memory = AttackMemory::new(attack, D);
    let mut spoof = Spoofing::<D>::new(exp, attack);
    let p = layout.p;
    let mut z = std::mem::take(&mut layout.z0);
    let mut next = z.clone();
    // The broadcast array: noisy broadcasts, or on a small graph a copy of the states (a
    // few cache lines) to write spoofed values into. On a large noise-free graph copying the
    // states would cost more than patching the few links out of attacked agents.
    let mut y: Vec<[f64; D]> = if noise.broadcast().is_some() {
        z.clone()
    } else {
        Vec::new()
    };

    // Lost links holding their last value: the static update on an extended broadcast
    // array. Other links that can be silent or late: every link's value is kept (else none
    // is). A switching network or one-way arcs: the static update on the current graph's
    // lists.
    let mut held = held_links
        .then(|| {
            held_links_for(
                exp,
                attack,
                oracle,
                trial,
                &layout,
                kernel.reads_positions(),
            )
        })
        .flatten();
    let mut delivered = if held.is_some() {
        None
    } else {
        Delivered::<D>::new(exp, attack, trial)
    };
    let mut switched = match (&exp.switching, &exp.directed) {
        (Some(model), _) => Some(SubgraphLinks::<D>::switching(model, exp.config.seed, trial)),
        (None, Some(d)) if !d.is_symmetric() => Some(SubgraphLinks::<D>::directed(d)),
        _ => None,
    };
    // Double integrators: velocities, zero at k = 0, updated in place by their own agent.
    let (mut velocity, k_v) = match exp.dynamics {
        Dynamics::Single => (Vec::new(), None),
        Dynamics::Double { k_v } => (vec![[0.0; D]; n], Some(k_v)),
    };
    let velocity = Cell::from_mut(&mut velocity[..]).as_slice_of_cells();

    let chunks = layout.chunks();
    let mut scratch = KernelScratch::default();
    let mut partial = vec![0.0f64; chunks];
    // The first pass of `V[k]` per chunk: of the initial states here, then of each step's
    // new states as the update writes them.
    let mut partial_sums: Vec<[f64; D]> = z.chunks(CHUNK).map(chunk_sum).collect();
    let mut curve = Vec::with_capacity(steps + 1);
    let mut diverged_at = None;

    for k in 0..=steps {
        // `V[k]`: of one chunk right here; of several, its second pass runs in the same pass
        // over the chunks as the update, from the mean of the chunk sums the previous
        // update left.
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
                Parallelism::Serial,
            ));
        }
        if k == steps {
            if chunks > 1 {
                curve.push(formation_error_from_sums(
                    &z,
                    &partial_sums,
                    &mut partial,
                    Parallelism::Serial,
                ));
            }
            break;
        }
        // Delivered links carry the attack's values; the oracle's substitutes come after.
        let reads = before_update(
            k,
            attack,
            if delivered.is_some() { None } else { oracle },
            n <= CHUNK,
            &mut noise,
            &mut memory,
            &mut spoof,
            &z[..],
            &mut y,
            p,
        );
        let honest: &[[f64; D]] = if reads.from_y { &y[..] } else { &z[..] };
        if let Some(d) = delivered.as_mut() {
            d.step(k, attack, oracle, honest, &spoof, reads.patched, &z, p);
        }
        let (mut offsets, mut targets, mut honest, mut p_neighbours) =
            (&layout.offsets[..], layout.targets, honest, p);
        let (mut special, mut first_special) = if reads.patched && delivered.is_none() {
            (&spoof.special[..], &spoof.first_special[..])
        } else {
            (&[][..], &spoof.first_special[..])
        };
        if let Some(h) = held.as_mut() {
            let spoofed = special
                .iter()
                .zip(&spoof.links)
                .map(|(e, l)| (layout.offsets[l.i] as usize + e.0, e.1));
            h.step(k, honest, spoofed, layout.targets);
            (honest, p_neighbours, targets) = h.view();
            special = &[];
        }
        if let Some(sw) = switched.as_mut() {
            let at = spoof.links.iter().map(|l| (l.i, l.slot));
            sw.advance(k, &layout.offsets, layout.targets, at);
            let g = sw.view((!special.is_empty()).then_some(special));
            (offsets, targets, special, first_special) =
                (g.offsets, g.targets, g.special, g.first_special);
        }
        let ctx = StepCtx {
            kernel,
            offsets,
            targets,
            honest,
            z: &z[..],
            p,
            p_neighbours,
            special,
            first_special,
            delivered: delivered.as_ref().map(|d| (&d.links[..], &d.arrivals[..])),
            velocity: k_v.map(|k_v| (velocity, k_v)),
            process: noise.process(),
            dt,
            bound,
            p_max: layout.p_max,
        };
        let mut diverged = false;
        if chunks == 1 {
            // One chunk: `V[k]` reads the states from cache; adding them up here as well
            // made the W-MSR loops slower.
            diverged = vectorized(|| {
                if ctx.plain() {
                    ctx.update::<false, true, _>(0, next.iter_mut(), &mut scratch, &mut [0.0; D])
                } else {
                    ctx.update::<false, false, _>(0, next.iter_mut(), &mut scratch, &mut [0.0; D])
                }
            });
        } else {
            for (c, ((out, sum), q)) in next
                .chunks_mut(CHUNK)
                .zip(partial_sums.iter_mut())
                .zip(partial.iter_mut())
                .enumerate()
            {
                let first = c * CHUNK;
                *q = chunk_sq(z[first..first + out.len()].iter().copied(), &mean);
                *sum = [0.0; D];
                diverged |= ctx.update_chunk(first, out.iter_mut(), &mut scratch, sum);
            }
            curve.push(formation_error_from_partials(n, &partial));
        }
        if let Some(d) = delivered.as_mut() {
            d.restore();
        }
        std::mem::swap(&mut z, &mut next);
        if diverged {
            diverged_at = Some(k + 1);
            break;
        }
    }
    (curve, diverged_at)
}

/// What the leader of a team sets up for a step and its threads read during the update.
struct Phase<const D: usize> {
    k: usize,
    done: bool,
    /// The mean state `z̄[k]` for the second pass of `V[k]`.
    mean: [f64; D],
    reads: Reads,
    noise: crate::noise::TrialNoise,
    spoof: Spoofing<D>,
    y: Vec<[f64; D]>,
}

/// What a team thread leaves per chunk after a step: the [`chunk_sum`] of the new states,
/// the [`chunk_sq`] of the old ones, and whether an agent left the divergence bound.
#[derive(Debug, Clone, Copy)]
struct ChunkOut<const D: usize> {
    sum: [f64; D],
    sq: f64,
    diverged: bool,
}

/// The states of a team's trial at one parity of the step: one block per thread, each
/// written by its thread during a step and read by all during the next.
type BlockStates<const D: usize> = Vec<RwLock<Vec<[f64; D]>>>;

/// Read guards of every block, held for one phase of a step.
struct Guards<'a, const D: usize>([Option<RwLockReadGuard<'a, Vec<[f64; D]>>>; MAX_TEAM]);

impl<'a, const D: usize> Guards<'a, D> {
    fn read(blocks: &'a BlockStates<D>) -> Self {
        Self(std::array::from_fn(|b| {
            blocks.get(b).map(|l| l.read().expect("team block"))
        }))
    }

    fn view(&self, starts: &'a [usize], block_of_chunk: &'a [u8]) -> Blocks<'_, D> {
        Blocks::new(
            std::array::from_fn(|b| self.0[b].as_deref().map_or(&[][..], |v| &v[..])),
            starts,
            block_of_chunk,
        )
    }
}

/// The trial loop on a [team](crate::team) of `threads` threads: the calling thread leads
/// (the serial part of each step and the reductions) and updates the first block. Each
/// step's arithmetic is that of [`run_serial`] on more than one chunk, so the same bits.
///
/// Agents whose neighbours all lie in their thread's block read them straight from the
/// block; the others (at the ends of a block on a lattice) read through [`Blocks`].
fn run_team<const D: usize, K: LocalKernel>(
    exp: &Experiment,
    kernel: &K,
    oracle: Option<(f64, f64)>,
    setup: &TrialSetup,
    layout: &Layout<'_, D>,
    threads: usize,
    force: Option<Split>,
) -> Curve {
    let n = layout.n();
    let (steps, dt, bound) = (exp.config.steps, exp.config.dt, exp.config.divergence_bound);
    let attack = &setup.attack;
    let chunks = layout.chunks();
    let threads = threads.min(MAX_TEAM);
    let blocks: Vec<Block> = split_chunks(&layout.offsets, threads)
        .into_iter()
        .map(|r| Block::new(&layout.offsets, layout.targets, n, r))
        .collect();
    let starts: Vec<usize> = blocks.iter().map(|b| b.agents.start).collect();
    let mut block_of_chunk = vec![0u8; chunks];
    for (t, b) in blocks.iter().enumerate() {
        for c in b.chunks.clone() {
            block_of_chunk[c] = t as u8;
        }
    }
    let new_states = || -> BlockStates<D> {
        blocks
            .iter()
            .map(|b| RwLock::new(layout.z0[b.agents.clone()].to_vec()))
            .collect()
    };
    let states = [new_states(), new_states()];
    let chunk_range = |c: usize| c * CHUNK..((c + 1) * CHUNK).min(n);
    let outs: Vec<Mutex<ChunkOut<D>>> = (0..chunks)
        .map(|c| {
            Mutex::new(ChunkOut {
                sum: chunk_sum(&layout.z0[chunk_range(c)]),
                sq: 0.0,
                diverged: false,
            })
        })
        .collect();
    let noise = setup.noise(exp);
    let y = if noise.broadcast().is_some() {
        layout.z0.clone()
    } else {
        Vec::new()
    };
    let phase = RwLock::new(Phase {
        k: 0,
        done: false,
        mean: [0.0; D],
        reads: Reads::default(),
        noise,
        spoof: Spoofing::<D>::new(exp, attack),
        y,
    });
    let barrier = SpinBarrier::new(threads);

    // Thread `t`'s share of a step: its block. Every guard is dropped before the barrier.
    let update_block = |t: usize, scratch: &mut KernelScratch| {
        let ph = phase.read().expect("team phase");
        let block = &blocks[t];
        let a = block.agents.clone();
        let cur = Guards::read(&states[ph.k % 2]);
        let all = cur.view(&starts, &block_of_chunk);
        let own: &[[f64; D]] = cur.0[t].as_deref().expect("own block");
        let mut next = states[(ph.k + 1) % 2][t].write().expect("team block");
        let local = StepCtx {
            kernel,
            offsets: &block.offsets,
            targets: &block.targets,
            honest: if ph.reads.from_y {
                &ph.y[a.clone()]
            } else {
                own
            },
            z: own,
            p: &layout.p[a.clone()],
            p_neighbours: &layout.p[a.clone()],
            special: if ph.reads.patched {
                &ph.spoof.special
            } else {
                &[]
            },
            first_special: &ph.spoof.first_special[a.start..=a.end],
            delivered: None,
            velocity: None,
            process: ph.noise.process().map(|w| &w[a.start * D..a.end * D]),
            dt,
            bound,
            p_max: layout.p_max,
        };
        let mut segments = block.segments.iter().peekable();
        for c in block.chunks.clone() {
            let range = chunk_range(c);
            let (first, end) = (range.start - a.start, range.end - a.start);
            let sq = chunk_sq(own[first..end].iter().copied(), &ph.mean);
            let mut sum = [0.0; D];
            let mut diverged = false;
            while let Some((seg, interior)) = segments.next_if(|(r, _)| r.start < end) {
                let out = next[seg.clone()].iter_mut();
                diverged |= match (interior, ph.reads.from_y) {
                    (true, _) => local.update_chunk(seg.start, out, scratch, &mut sum),
                    (false, true) => local
                        .reading(&ph.y[..], layout.p)
                        .update_chunk(seg.start, out, scratch, &mut sum),
                    (false, false) => local
                        .reading(&all, layout.p)
                        .update_chunk(seg.start, out, scratch, &mut sum),
                };
            }
            *outs[c].lock().expect("team chunk") = ChunkOut { sum, sq, diverged };
        }
    };

    std::thread::scope(|s| {
        // The team's other threads, started at the first step run as a team.
        let spawn_helpers = || {
            for t in 1..threads {
                let (barrier, update_block, phase) = (&barrier, &update_block, &phase);
                s.spawn(move || {
                    let _poison = PoisonOnPanic(barrier);
                    let mut scratch = KernelScratch::default();
                    loop {
                        barrier.wait();
                        if phase.read().expect("team phase").done {
                            break;
                        }
                        update_block(t, &mut scratch);
                        barrier.wait();
                    }
                });
            }
        };
        let mut helpers = false;

        let _poison = PoisonOnPanic(&barrier);
        let mut chooser = SplitChooser::default();
        let mut memory = AttackMemory::new(attack, D);
        let mut scratch = KernelScratch::default();
        let mut partial_sums: Vec<[f64; D]> = outs
            .iter()
            .map(|o| o.lock().expect("team chunk").sum)
            .collect();
        let mut partial = vec![0.0f64; chunks];
        let mut curve = Vec::with_capacity(steps + 1);
        let mut diverged_at = None;
        for k in 0..=steps {
            let mean = mean_from_sums(&partial_sums, n);
            {
                let cur = Guards::read(&states[k % 2]);
                let z = cur.view(&starts, &block_of_chunk);
                if k == steps {
                    for (c, q) in partial.iter_mut().enumerate() {
                        *q = chunk_sq(z.states(chunk_range(c)), &mean);
                    }
                    curve.push(formation_error_from_partials(n, &partial));
                    break;
                }
                let mut guard = phase.write().expect("team phase");
                let ph = &mut *guard;
                ph.k = k;
                ph.mean = mean;
                ph.reads = before_update(
                    k,
                    attack,
                    oracle,
                    false,
                    &mut ph.noise,
                    &mut memory,
                    &mut ph.spoof,
                    &z,
                    &mut ph.y,
                    layout.p,
                );
            }
            let split = match force {
                Some(f) => f,
                None => chooser.split(),
            };
            let started = Instant::now();
            match split {
                Split::Team => {
                    if !helpers {
                        spawn_helpers();
                        helpers = true;
                    }
                    barrier.wait();
                    update_block(0, &mut scratch);
                    barrier.wait();
                }
                Split::Alone => {
                    for t in 0..threads {
                        update_block(t, &mut scratch);
                    }
                }
            }
            chooser.record(split, started.elapsed().as_secs_f64());
            if helpers && force.is_none() && chooser.alone_for_good() {
                // The team was not faster: its threads stop, the leader goes on alone.
                phase.write().expect("team phase").done = true;
                barrier.wait();
                helpers = false;
            }
            let mut diverged = false;
            for ((o, sum), q) in outs.iter().zip(&mut partial_sums).zip(&mut partial) {
                let o = o.lock().expect("team chunk");
                (*sum, *q) = (o.sum, o.sq);
                diverged |= o.diverged;
            }
            curve.push(formation_error_from_partials(n, &partial));
            if diverged {
                diverged_at = Some(k + 1);
                break;
            }
        }
        if helpers {
            phase.write().expect("team phase").done = true;
            barrier.wait();
        }
        (curve, diverged_at)
    })
}

/// Read-only inputs of one step's update: the honest broadcasts read through `H`, the
/// states through `Z` (plain arrays, or shared by a team).
struct StepCtx<'a, const D: usize, K, H: ?Sized> {
    kernel: &'a K,
    offsets: &'a [u32],
    targets: &'a [u32],
    honest: &'a H,
    z: &'a [[f64; D]],
    /// The agents' own desired positions.
    p: &'a [[f64; D]],
    /// The desired positions of the agents `targets` points at.
    p_neighbours: &'a [[f64; D]],
    /// Patched links of this step, grouped by receiver (empty when no attack is active).
    special: &'a [(usize, [f64; D])],
    first_special: &'a [u32],
    /// Links that can be silent or late: the value delivered on every link and what arrived
    /// on each (empty: every link takes part in control), read instead of `honest` and
    /// `special` (serial only: indexed by the global link).
    delivered: Option<(&'a [[f64; D]], &'a [Arrival])>,
    /// Double integrators: each agent's velocity (updated by its own agent) and `k_v`.
    velocity: Option<(&'a [Cell<[f64; D]>], f64)>,
    process: Option<&'a [f64]>,
    dt: f64,
    bound: f64,
    /// [`max_abs_position`]: a deviation with `|z| + p_max <= bound` is inside the bound.
    p_max: f64,
}

/// Where the update writes an agent's new state.
trait Put<const D: usize> {
    fn put(self, v: [f64; D]);
}

impl<const D: usize> Put<D> for &mut [f64; D] {
    #[inline(always)]
    fn put(self, v: [f64; D]) {
        *self = v;
    }
}

impl<'a, const D: usize, K: LocalKernel, H> StepCtx<'a, D, K, H>
where
    H: StateView<D> + ?Sized,
{
    /// The same inputs with the neighbours' broadcasts and positions read from `honest` and
    /// `p_neighbours` instead.
    fn reading<'b, H2: StateView<D> + ?Sized>(
        &self,
        honest: &'b H2,
        p_neighbours: &'b [[f64; D]],
    ) -> StepCtx<'b, D, K, H2>
    where
        'a: 'b,
    {
        StepCtx {
            kernel: self.kernel,
            offsets: self.offsets,
            targets: self.targets,
            honest,
            z: self.z,
            p: self.p,
            p_neighbours,
            special: self.special,
            first_special: self.first_special,
            delivered: self.delivered,
            velocity: self.velocity,
            process: self.process,
            dt: self.dt,
            bound: self.bound,
            p_max: self.p_max,
        }
    }

    /// Whether the step reads no delivered links and moves single integrators: its update
    /// is then compiled without either (`PLAIN`), as the static loop was.
    fn plain(&self) -> bool {
        self.delivered.is_none() && self.velocity.is_none()
    }

    /// `z_i ← z_i − Δt u_i (+ w_i)` for agents `first..first + out.len()`, adding the new
    /// states to `sum` in agent order when `SUM` (the [`chunk_sum`] of a chunk when started
    /// from zero); returns whether any of them left the
    /// divergence bound (on the absolute state `x = z + p`).
    #[inline(always)]
    fn update<const SUM: bool, const PLAIN: bool, O: Put<D>>(
        &self,
        first: usize,
        out: impl ExactSizeIterator<Item = O>,
        scratch: &mut KernelScratch,
        sum: &mut [f64; D],
    ) -> bool {
        if self.kernel.has_lanes()
            && let Some(y) = self.honest.as_slice()
        {
            return self.update_lanes::<SUM, PLAIN, O>(first, out, scratch, sum, y);
        }
        let count = out.len();
        // Slices of exactly this chunk, so the loop indexes without bounds checks.
        let ps = &self.p[first..first + count];
        let offs = &self.offsets[first..=first + count];
        let mut inside = true;
        // Carried on from `sum`, so a chunk may be updated in several runs of agents.
        let mut s = *sum;
        for (r, ((o, zi), pi)) in out.zip(&self.z[first..first + count]).zip(ps).enumerate() {
            let at = offs[r] as usize;
            let targets = &self.targets[at..offs[r + 1] as usize];
            let (v, ok) = self.agent::<PLAIN>(first + r, zi, pi, at, targets, scratch);
            inside &= ok;
            if SUM {
                for c in 0..D {
                    s[c] += v[c];
                }
            }
            o.put(v);
        }
        if SUM {
            *sum = s;
        }
        !inside
    }

    /// [`Self::update`] with [`LANES`] agents at a time through the kernel's lanes, when the
    /// broadcasts are one array `y`: each group of consecutive agents of one degree without
    /// patched links runs side by side, the others and the last few one by one. Each agent's arithmetic is that of [`Self::agent`], and the
    /// states are summed and written in agent order, so the same bits.
    #[inline(always)]
    fn update_lanes<const SUM: bool, const PLAIN: bool, O: Put<D>>(
        &self,
        first: usize,
        mut out: impl ExactSizeIterator<Item = O>,
        scratch: &mut KernelScratch,
        sum: &mut [f64; D],
        y: &[[f64; D]],
    ) -> bool {
        let count = out.len();
        let zs = &self.z[first..first + count];
        let ps = &self.p[first..first + count];
        let offs = &self.offsets[first..=first + count];
        let mut inside = true;
        let mut s = *sum;
        let mut emit = |v: [f64; D], ok: bool, o: Option<O>| {
            inside &= ok;
            if SUM {
                for c in 0..D {
                    s[c] += v[c];
                }
            }
            o.expect("one output per agent").put(v);
        };
        let mut r = 0;
        while r + LANES <= count {
            let at = |l: usize| offs[r + l] as usize;
            let degrees: [usize; LANES] = std::array::from_fn(|l| at(l + 1) - at(l));
            let slots = degrees.iter().copied().max().unwrap_or(0);
            let patched = !self.special.is_empty()
                && self.first_special[first + r] != self.first_special[first + r + LANES];
            // Delivered links: side by side when every link of the group takes part.
            let delivered = self.delivered.filter(|_| !PLAIN).map(|(links, arrivals)| {
                let (a, b) = (at(0), at(LANES));
                let absent = arrivals
                    .get(a..b)
                    .is_some_and(|r| r.contains(&Arrival::Absent));
                (&links[a..b], !absent)
            });
            let z4: [[f64; D]; LANES] = std::array::from_fn(|l| zs[r + l]);
            let p4: [[f64; D]; LANES] = std::array::from_fn(|l| ps[r + l]);
            // Groups whose degrees differ run one by one: padded to the largest degree (which
            // the kernels' lanes allow) they ran slower on a random geometric graph.
            let uniform = degrees.iter().all(|&d| d == slots);
            let u = if patched || !uniform {
                None
            } else if let Some((links, all_in_use)) = delivered {
                all_in_use.then(|| {
                    let o = at(0);
                    let lanes = LinkLanes::<D, LANES> {
                        links,
                        targets: std::array::from_fn(|l| {
                            &self.targets[o + l * slots..o + (l + 1) * slots]
                        }),
                        slots,
                        p: self.p_neighbours,
                    };
                    self.kernel.control_lanes(&z4, &p4, &lanes)
                })
            } else {
                let o = at(0);
                let lanes = DirectLanes::<D, LANES> {
                    targets: std::array::from_fn(|l| {
                        &self.targets[o + l * slots..o + (l + 1) * slots]
                    }),
                    slots,
                    y,
                    p: self.p_neighbours,
                };
                Some(self.kernel.control_lanes(&z4, &p4, &lanes))
            };
            for l in 0..LANES {
                let i = first + r + l;
                let (v, ok) = match u {
                    Some(u) => self.finish::<PLAIN>(i, &z4[l], &p4[l], u[l]),
                    None => {
                        let targets = &self.targets[at(l)..at(l + 1)];
                        self.agent::<PLAIN>(i, &z4[l], &p4[l], at(l), targets, scratch)
                    }
                };
                emit(v, ok, out.next());
            }
            r += LANES;
        }
        while r < count {
            let at = offs[r] as usize;
            let targets = &self.targets[at..offs[r + 1] as usize];
            let (v, ok) = self.agent::<PLAIN>(first + r, &zs[r], &ps[r], at, targets, scratch);
            emit(v, ok, out.next());
            r += 1;
        }
        if SUM {
            *sum = s;
        }
        !inside
    }

    /// [`Self::update`] with the chunk sum, kept out of the trial loops: inlined into them it
    /// spilled registers in the link loop. (One chunk is updated inline: on a small graph
    /// the call's setup is a part of the step.)
    #[inline(never)]
    fn update_chunk<O: Put<D>>(
        &self,
        first: usize,
        out: impl ExactSizeIterator<Item = O>,
        scratch: &mut KernelScratch,
        sum: &mut [f64; D],
    ) -> bool {
        if self.plain() {
            vectorized(|| self.update::<true, true, O>(first, out, scratch, sum))
        } else {
            vectorized(|| self.update::<true, false, O>(first, out, scratch, sum))
        }
    }

    /// Agent `i`'s new state from state `zi`, and whether `x = z + p` stayed inside
    /// `[−bound, bound]` (false when it is not finite: `!(|x| <= bound)`).
    #[inline(always)]
    fn agent<const PLAIN: bool>(
        &self,
        i: usize,
        zi: &[f64; D],
        pi: &[f64; D],
        at: usize,
        targets: &[u32],
        scratch: &mut KernelScratch,
    ) -> ([f64; D], bool) {
        if let Some((links, arrivals)) = self.delivered.filter(|_| !PLAIN) {
            let row = &links[at..at + targets.len()];
            let mask = arrivals.get(at..at + targets.len()).unwrap_or(&[]);
            let u = self.delivered_control(zi, pi, row, mask, targets, scratch);
            return self.finish::<PLAIN>(i, zi, pi, u);
        }
        let direct = Direct {
            targets,
            y: self.honest,
            p: self.p_neighbours,
        };
        let special = if self.special.is_empty() {
            &[][..]
        } else {
            &self.special[self.first_special[i] as usize..self.first_special[i + 1] as usize]
        };
        let u = if special.is_empty() {
            self.kernel.control(zi, pi, &direct, scratch)
        } else {
            self.patched(zi, pi, direct, special, scratch)
        };
        self.finish::<PLAIN>(i, zi, pi, u)
    }

    /// Agent `i`'s new state from state `zi` and input `u`, and whether `x = z + p` stayed
    /// inside `[−bound, bound]` (false when it is not finite: `!(|x| <= bound)`).
    #[inline(always)]
    fn finish<const PLAIN: bool>(
        &self,
        i: usize,
        zi: &[f64; D],
        pi: &[f64; D],
        u: [f64; D],
    ) -> ([f64; D], bool) {
        let w = self.process.map(|w| &w[i * D..(i + 1) * D]);
        // Loops over the coordinates without branches inside, so they run side by side in one
        // register.
        let mut o: [f64; D] = match self.velocity.filter(|_| !PLAIN) {
            None => std::array::from_fn(|c| zi[c] - self.dt * u[c]),
            // The rules' semi-implicit Euler step: v ← v − Δt (u + k_v v), then z + Δt v.
            Some((velocity, k_v)) => {
                let v0 = velocity[i].get();
                let v: [f64; D] = std::array::from_fn(|c| v0[c] - self.dt * (u[c] + k_v * v0[c]));
                velocity[i].set(v);
                std::array::from_fn(|c| zi[c] + self.dt * v[c])
            }
        };
        if let Some(w) = w {
            for c in 0..D {
                o[c] += w[c];
            }
        }
        let away = o
            .iter()
            .fold(true, |a, v| a & (v.abs() + self.p_max <= self.bound));
        // `p` is read only near the bound, which keeps it out of the memory traffic; away
        // from it `|z| + p_max <= bound` already implies `|x| <= bound`.
        let inside = away || (0..D).all(|c| (o[c] + pi[c]).abs() <= self.bound);
        (o, inside)
    }

    /// An agent's input from the values delivered on its links (`row`), leaving out the
    /// links `mask` marks [`Arrival::Absent`] (empty: none): the kernel sees the links in
    /// use in slot order, as the rules rank and sum only those.
    #[inline(never)]
    fn delivered_control(
        &self,
        zi: &[f64; D],
        pi: &[f64; D],
        row: &[[f64; D]],
        mask: &[Arrival],
        targets: &[u32],
        scratch: &mut KernelScratch,
    ) -> [f64; D] {
        let p = self.p_neighbours;
        if !mask.contains(&Arrival::Absent) {
            let g = Gathered { y: row, targets, p };
            return self.kernel.control(zi, pi, &g, scratch);
        }
        if row.len() <= COMPACT {
            let (mut y, mut t) = ([[0.0; D]; COMPACT], [0u32; COMPACT]);
            let mut m = 0;
            for ((v, &j), &u) in row.iter().zip(targets).zip(mask) {
                y[m] = *v;
                t[m] = j;
                m += usize::from(u != Arrival::Absent);
            }
            let g = Gathered {
                y: &y[..m],
                targets: &t[..m],
                p,
            };
            self.kernel.control(zi, pi, &g, scratch)
        } else {
            let slots: Vec<usize> = (0..row.len())
                .filter(|&s| mask[s] != Arrival::Absent)
                .collect();
            let g = Masked {
                row,
                targets,
                slots: &slots,
                p,
            };
            self.kernel.control(zi, pi, &g, scratch)
        }
    }

    /// An agent with patched links (spoofed or substituted), gathered on the stack when its
    /// degree is small.
    #[inline(never)]
    fn patched(
        &self,
        zi: &[f64; D],
        pi: &[f64; D],
        direct: Direct<'_, D, H>,
        special: &[(usize, [f64; D])],
        scratch: &mut KernelScratch,
    ) -> [f64; D] {
        let deg = direct.targets.len();
        if deg <= GATHER {
            let mut buf = [[0.0; D]; GATHER];
            for (b, &j) in buf.iter_mut().zip(direct.targets) {
                *b = self.honest.at(j as usize);
            }
            for &(s, v) in special {
                buf[s] = v;
            }
            let g = Gathered {
                y: &buf[..deg],
                targets: direct.targets,
                p: self.p_neighbours,
            };
            self.kernel.control(zi, pi, &g, scratch)
        } else {
            let patched = Patched { direct, special };
            self.kernel.control(zi, pi, &patched, scratch)
        }
    }
}

#[cfg(test)]
mod tests {
    //! The lanes and the team's splits against the agent-by-agent loop, bit for bit.

    use sosh_mitigate::WmsrVariant;

    use super::*;
    use crate::ExperimentConfig;
    use crate::trial::trial_setup;

    /// A kernel with its lanes hidden: the simulator runs it agent by agent.
    struct OneByOne<K>(K);

    impl<K: LocalKernel> LocalKernel for OneByOne<K> {
        fn reads_positions(&self) -> bool {
            self.0.reads_positions()
        }
        fn control<const D: usize, R: Received<D>>(
            &self,
            z: &[f64; D],
            p: &[f64; D],
            received: &R,
            scratch: &mut KernelScratch,
        ) -> [f64; D] {
            self.0.control(z, p, received, scratch)
        }
    }

    fn experiment(graph: &str, dim: usize, attack: &str, noise: &str) -> Experiment {
        let text = format!(
            "name = \"lanes\"\nseed = 3\ntrials = 1\nsteps = 12\ndt = 0.05\n\
             [graph]\n{graph}\n[formation]\nkind = \"line\"\nspacing = 0.3\ndim = {dim}\n\
             [initial]\nlow = -0.5\nhigh = 1.5\n[attack]\n{attack}\n\
             [metrics]\nv_at = 3\nsteady_window = [8, 11]\nauc_end = 3\nbootstrap = 10\n\
             {noise}\n[[method]]\nkind = \"none\"\n"
        );
        ExperimentConfig::from_toml_str(&text)
            .unwrap()
            .validate()
            .unwrap()
    }

    /// The curve of one trial of `kernel` through [`run`], and on a team of 2 with each
    /// forced split.
    fn curves<const D: usize, K: LocalKernel>(exp: &Experiment, kernel: &K) -> Vec<Curve> {
        let mut setup = trial_setup(exp, 0);
        let serial = run::<D, K>(exp, kernel, None, 0, 0, &mut setup, Parallelism::Serial)
            .expect("a kernel layout");
        let mut out = vec![(serial.curve, serial.diverged_at)];
        let setup = trial_setup(exp, 0);
        let layout = Layout::<D>::new(exp, &setup).expect("a kernel layout");
        if layout.chunks() > 1 {
            for force in [Some(Split::Alone), Some(Split::Team), None] {
                out.push(run_team(exp, kernel, None, &setup, &layout, 2, force));
            }
        }
        out
    }

    fn same_bits<const D: usize, K: LocalKernel>(exp: &Experiment, kernel: K, what: &str) {
        let lanes = curves::<D, K>(exp, &kernel);
        let one = curves::<D, _>(exp, &OneByOne(kernel));
        let bits = |c: &Curve| (c.0.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), c.1);
        for (a, b) in lanes
            .iter()
            .chain(&one[1..])
            .zip(std::iter::repeat(&one[0]))
        {
            assert_eq!(bits(a), bits(b), "{what}");
        }
        assert!(lanes[0].0.iter().all(|v| v.is_finite()), "{what}");
    }

    fn all_kernels<const D: usize>(exp: &Experiment, what: &str) {
        same_bits::<D, _>(exp, NoneKernel, &format!("none {what}"));
        for c in [0.05, 1.0] {
            same_bits::<D, _>(exp, HuberKernel { c }, &format!("huber {c} {what}"));
        }
        for variant in [
            WmsrVariant::Standard,
            WmsrVariant::Trimmed,
            WmsrVariant::Distance,
            WmsrVariant::Residual,
        ] {
            for f in [1, 2] {
                let k = WmsrKernel { f, variant };
                same_bits::<D, _>(exp, k, &format!("wmsr {variant:?} F = {f} {what}"));
            }
        }
    }

    /// Trial 0 of `mitigation` through its kernel (called directly, so not the rules) and
    /// through its rules: the same curve to rounding (the kernels work in deviation
    /// coordinates) and the same divergence. Returns the kernel's curve.
    fn kernel_follows_rules(
        exp: &Experiment,
        mitigation: &dyn sosh_mitigate::Mitigation,
        what: &str,
    ) -> Vec<f64> {
        let kernel = mitigation.kernel().expect("a built-in kernel");
        let mut setup = trial_setup(exp, 0);
        let fast =
            simulate(exp, kernel, 0, 0, &mut setup, Parallelism::Serial).expect("a kernel layout");
        let slow = crate::runner::simulate_with(
            exp,
            mitigation,
            0,
            0,
            trial_setup(exp, 0),
            &mut |_, _, _| {},
        );
        assert_eq!(fast.diverged_at, slow.diverged_at, "{what}");
        assert_eq!(fast.curve.len(), slow.curve.len(), "{what}");
        for (a, b) in fast.curve.iter().zip(&slow.curve) {
            assert!(
                (a - b).abs() <= 1e-9 * a.abs().max(b.abs()) + 1e-13,
                "{what}: {a} vs {b}"
            );
        }
        fast.curve
    }

    /// Links that can be silent or late and double integrators through the kernels
    /// themselves (called here directly, so not the rules), against the rules of the same
    /// methods: the same curves to rounding (the kernels work in deviation coordinates).
    #[test]
    fn kernels_run_lossy_links_and_double_integrators_as_the_rules_do() {
        use sosh_mitigate::{Huber, Mitigation, NoMitigation, SoshOracle, Wmsr};
        let methods: Vec<Box<dyn Mitigation>> = vec![
            Box::new(NoMitigation),
            Box::new(Huber::new(0.5).unwrap()),
            Box::new(Wmsr::new(1, WmsrVariant::Standard).unwrap()),
            Box::new(Wmsr::new(2, WmsrVariant::Trimmed).unwrap()),
            Box::new(Wmsr::new(1, WmsrVariant::Distance).unwrap()),
            Box::new(Wmsr::new(1, WmsrVariant::Residual).unwrap()),
            Box::new(SoshOracle::new(0.3, 0.5).unwrap()),
        ];
        // Degrees of about 20, and about 100 (beyond the stack buffer of links in use).
        let graphs = [
            "kind = \"random_geometric\"\nn = 60\nradius = 0.35\nseed = 4",
            "kind = \"random_geometric\"\nn = 150\nradius = 0.6\nseed = 4",
        ];
        let bias = "agents = [2, 9]\nkind = \"bias\"\nvector = [2.0, 2.0]\nend = 7";
        let dos = "agents = [5]\nkind = \"dos\"\nstart = 2\nend = 9";
        let two_faced = "agents = [2]\nkind = \"two_faced\"\nvector = [1.0, -1.0]\nend = 9";
        for (attack, extra) in [
            (bias, "[network]\nloss = 0.3\nmissing = \"absent\""),
            (bias, "[network]\nloss = 0.3"),
            (two_faced, "[network]\nloss = 0.4\nloss_symmetric = true"),
            (two_faced, "[network]\nloss = 1.0"),
            (bias, "[network]\nloss = 0.2\ndelay = 1\ndelay_max = 3"),
            (bias, "[dynamics]\nkind = \"double\"\nk_v = 2.0"),
            (
                dos,
                "[network]\nmissing = \"absent\"\n[dynamics]\nkind = \"double\"\nk_v = 2.0",
            ),
        ] {
            for graph in graphs {
                let exp = experiment(graph, 2, attack, extra);
                for mitigation in &methods {
                    let what = format!("{} / {attack} / {extra}", mitigation.name());
                    kernel_follows_rules(&exp, mitigation.as_ref(), &what);
                }
            }
        }
    }

    /// A switching network through the kernels (each step on the current graph's own
    /// lists) against the rules, which leave the links outside it out: the same curves to
    /// rounding, with spoofed links in and out of the current graph.
    #[test]
    fn kernels_run_switching_networks_as_the_rules_do() {
        use sosh_mitigate::{Huber, Mitigation, NoMitigation, Wmsr};
        let methods: Vec<Box<dyn Mitigation>> = vec![
            Box::new(NoMitigation),
            Box::new(Huber::new(0.5).unwrap()),
            Box::new(Wmsr::new(1, WmsrVariant::Standard).unwrap()),
            Box::new(Wmsr::new(1, WmsrVariant::Distance).unwrap()),
            Box::new(Wmsr::new(2, WmsrVariant::Residual).unwrap()),
        ];
        let graph = "kind = \"circulant\"\nn = 40\nk = 3";
        let graphs = "graphs = [{ kind = \"circulant\", n = 40, k = 3 }, \
                      { kind = \"cycle\", n = 40 }, \
                      { kind = \"edges\", n = 40, edges = [[0, 2], [2, 4], [1, 3]] }]";
        let bias = "agents = [2, 9]\nkind = \"bias\"\nvector = [2.0, 2.0]\nend = 9";
        let two_faced = "agents = [3]\nkind = \"two_faced\"\nvector = [1.0, -1.0]\nstart = 2";
        for (attack, schedule) in [
            (bias, "period = 2"),
            (two_faced, "at = [1, 4, 5, 9]"),
            (
                two_faced,
                "markov = [[0.5, 0.5, 0.0], [0.2, 0.5, 0.3], [0.6, 0.0, 0.4]]",
            ),
        ] {
            let extra = format!("[network.switching]\n{graphs}\n{schedule}");
            let exp = experiment(graph, 2, attack, &extra);
            let fixed = experiment(graph, 2, attack, "");
            for mitigation in &methods {
                let kernel = mitigation.kernel().expect("a built-in kernel");
                let mut setup = trial_setup(&fixed, 0);
                let still = simulate(&fixed, kernel, 0, 0, &mut setup, Parallelism::Serial)
                    .expect("a kernel layout");
                let what = format!("{} / {attack} / {schedule}", mitigation.name());
                let curve = kernel_follows_rules(&exp, mitigation.as_ref(), &what);
                assert_ne!(curve, still.curve, "{what}: the switching changes the run");
            }
        }
    }

    /// A digraph with one-way arcs through the kernels (the static update on its arcs'
    /// own lists) against the rules, which leave the missing arcs out: the same curves to
    /// rounding, with spoofed links on one-way arcs.
    #[test]
    fn kernels_run_one_way_digraphs_as_the_rules_do() {
        use sosh_mitigate::{Huber, Mitigation, NoMitigation, Wmsr};
        let methods: Vec<Box<dyn Mitigation>> = vec![
            Box::new(NoMitigation),
            Box::new(Huber::new(0.5).unwrap()),
            Box::new(Wmsr::new(1, WmsrVariant::Standard).unwrap()),
            Box::new(Wmsr::new(1, WmsrVariant::Distance).unwrap()),
            Box::new(Wmsr::new(1, WmsrVariant::Residual).unwrap()),
        ];
        let bias = "agents = [2, 9]\nkind = \"bias\"\nvector = [2.0, 2.0]\nend = 9";
        let two_faced = "agents = [3]\nkind = \"two_faced\"\nvector = [1.0, -1.0]\nstart = 2";
        for graph in [
            "kind = \"directed_circulant\"\nn = 30\nk = 4",
            "kind = \"directed_ring\"\nn = 30",
        ] {
            for attack in [bias, two_faced] {
                let exp = experiment(graph, 2, attack, "");
                assert!(exp.directed.as_ref().is_some_and(|d| !d.is_symmetric()));
                for mitigation in &methods {
                    let what = format!("{} / {graph} / {attack}", mitigation.name());
                    kernel_follows_rules(&exp, mitigation.as_ref(), &what);
                }
            }
        }
    }

    /// Lossy links holding their last value through [`HeldLinks`] against the general
    /// [`Delivered`] path, bit for bit: the same values in the same order reach every
    /// kernel. Two chunks, so the spoofed links are patched rather than written in place.
    #[test]
    fn held_links_give_the_bits_of_every_delivered_link() {
        let bias = "agents = [2, 4100]\nkind = \"bias\"\nvector = [2.0, 2.0]\nend = 7";
        let two_faced = "agents = [3]\nkind = \"two_faced\"\nvector = [1.0, -1.0]\nstart = 2";
        let noisy = "[noise.broadcast]\nkind = \"gaussian\"\nscale = 0.02";
        for (graph, attack, extra) in [
            (
                "kind = \"circulant\"\nn = 4200\nk = 2",
                bias,
                "[network]\nloss = 0.3",
            ),
            (
                "kind = \"circulant\"\nn = 4200\nk = 2",
                two_faced,
                "[network]\nloss = 0.5",
            ),
            (
                "kind = \"random_geometric\"\nn = 300\nradius = 0.2\nseed = 4",
                two_faced,
                &format!("[network]\nloss = 0.2\nloss_symmetric = true\n{noisy}"),
            ),
            (
                "kind = \"random_geometric\"\nn = 300\nradius = 0.2\nseed = 4",
                "agents = [2, 250]\nkind = \"bias\"\nvector = [2.0, 2.0]\nend = 7",
                "[network]\nloss = 0.9\n[dynamics]\nkind = \"double\"\nk_v = 2.0",
            ),
        ] {
            let exp = experiment(graph, 2, attack, extra);
            let bits = |c: &Curve| (c.0.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), c.1);
            let run = |kernel: &dyn Fn(bool) -> Curve| (kernel(true), kernel(false));
            let check = |name: &str, (held, general): (Curve, Curve)| {
                assert_eq!(bits(&held), bits(&general), "{name} / {attack} / {extra}");
                assert!(held.0.iter().all(|v| v.is_finite()), "{name}");
            };
            fn serial<const D: usize, K: LocalKernel>(
                exp: &Experiment,
                k: &K,
                held: bool,
            ) -> Curve {
                let setup = trial_setup(exp, 0);
                let layout = Layout::<D>::new(exp, &setup).expect("a kernel layout");
                run_serial(exp, k, None, 0, &setup, layout, held)
            }
            check("none", run(&|h| serial::<2, _>(&exp, &NoneKernel, h)));
            check(
                "huber",
                run(&|h| serial::<2, _>(&exp, &HuberKernel { c: 0.5 }, h)),
            );
            for variant in [
                WmsrVariant::Standard,
                WmsrVariant::Distance,
                WmsrVariant::Residual,
            ] {
                let k = WmsrKernel { f: 1, variant };
                check(
                    &format!("{variant:?}"),
                    run(&|h| serial::<2, _>(&exp, &k, h)),
                );
            }
        }
    }

    #[test]
    fn lanes_and_splits_give_the_bits_of_one_agent_at_a_time() {
        let graphs = [
            // Every degree equal; two chunks, so the team runs.
            "kind = \"circulant\"\nn = 4200\nk = 2",
            // Degrees from 0 to over 20 in one graph: groups of one degree side by side
            // beside groups of differing degrees and isolated agents, one by one.
            "kind = \"random_geometric\"\nn = 700\nradius = 0.08\nseed = 4",
        ];
        let noisy = "[noise.process]\nkind = \"gaussian\"\nscale = 0.01\n\
                     [noise.broadcast]\nkind = \"gaussian\"\nscale = 0.02";
        for g in graphs {
            for dim in 1..=3 {
                let v = vec!["2.0"; dim].join(", ");
                let attacks = [
                    format!("agents = [2, 9, 690]\nkind = \"bias\"\nvector = [{v}]"),
                    format!("agents = [3]\nkind = \"two_faced\"\nvector = [{v}]\nstart = 2"),
                ];
                for a in &attacks {
                    for noise in ["", noisy] {
                        let exp = experiment(g, dim, a, noise);
                        let what = format!("{g} / dim {dim} / {a} / noise {}", !noise.is_empty());
                        match dim {
                            1 => all_kernels::<1>(&exp, &what),
                            2 => all_kernels::<2>(&exp, &what),
                            _ => all_kernels::<3>(&exp, &what),
                        }
                    }
                }
            }
        }
    }
}
