//! The trial loop on the calling thread, with the links that can be silent or late
//! ([`Delivered`]) and lossy links holding their values.

use super::*;

/// What the links deliver at one step when they can be silent or late: the received value
/// on every link (deviation coordinates, CSR order) and which links take part in control,
/// as the per-agent rules see them.
pub(super) struct Delivered<'a, const D: usize> {
    pub(super) delivery: Delivery,
    /// The CSR lists as [`Delivery::deliver`] takes them.
    pub(super) offsets: &'a [usize],
    pub(super) targets: &'a [usize],
    pub(super) links: Vec<[f64; D]>,
    /// What arrived on every link, when some link is [`Arrival::Absent`] (else empty: every
    /// link takes part in control).
    pub(super) arrivals: Vec<Arrival>,
    /// The delivered values the oracle's substitutes stand over for one step, put back by
    /// [`Self::restore`] (what arrived last stays what a link holds).
    pub(super) saved: Vec<(usize, [f64; D])>,
}

impl<'a, const D: usize> Delivered<'a, D> {
    /// Puts back the delivered values under this step's oracle substitutes.
    pub(super) fn restore(&mut self) {
        for (at, v) in self.saved.drain(..) {
            self.links[at] = v;
        }
    }

    /// `None` when every message arrives at once.
    pub(super) fn new(exp: &'a Experiment, attack: &crate::Attack, trial: usize) -> Option<Self> {
        let delivery = Delivery::new(
            exp.network,
            &exp.graph,
            (exp.formation.dim(), exp.config.seed),
            attack,
            trial,
        )?;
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
    pub(super) fn step<H: StateView<D> + ?Sized>(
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
pub(super) fn held_links_for<const D: usize>(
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

/// What a trial's links need besides the static layout: lost links holding their last value
/// (the static update on an extended broadcast array); other links that can be silent or
/// late (every link's value kept, else none is); a switching network or one-way arcs (the
/// static update on the current graph's lists).
type TrialLinks<'a, const D: usize> = (
    Option<HeldLinks<D>>,
    Option<Delivered<'a, D>>,
    Option<SubgraphLinks<'a, D>>,
);

/// The [`TrialLinks`] of trial `trial` (`held_links`: lossy links through [`HeldLinks`] where
/// they can).
fn trial_links<'a, const D: usize, K: LocalKernel>(
    exp: &'a Experiment,
    kernel: &K,
    oracle: Option<(f64, f64)>,
    trial: usize,
    setup: &TrialSetup,
    layout: &Layout<'_, D>,
    held_links: bool,
) -> TrialLinks<'a, D> {
    let attack = &setup.attack;
    let held = held_links
        .then(|| held_links_for(exp, attack, oracle, trial, layout, kernel.reads_positions()))
        .flatten();
    let delivered = if held.is_some() {
        None
    } else {
        Delivered::<D>::new(exp, attack, trial)
    };
    let switched = match (&exp.switching, &exp.directed) {
        (Some(model), _) => Some(SubgraphLinks::<D>::switching(model, exp.config.seed, trial)),
        (None, Some(d)) if !d.is_symmetric() => Some(SubgraphLinks::<D>::directed(d)),
        _ => None,
    };
    (held, delivered, switched)
}

/// What the update of one step reads on the links: the CSR lists, the broadcasts and
/// neighbours' positions through them, and the patched links.
struct StepLinks<'a, const D: usize> {
    offsets: &'a [u32],
    targets: &'a [u32],
    honest: &'a [[f64; D]],
    p_neighbours: &'a [[f64; D]],
    special: &'a [(usize, [f64; D])],
    first_special: &'a [u32],
}

/// Step `k`'s [`StepLinks`]: the static layout with the spoofed links patched (when
/// `patched`), or the held links' extended arrays, on the current graph of a switching
/// network or the arcs of a digraph.
fn step_links<'a, const D: usize>(
    k: usize,
    layout: &'a Layout<'_, D>,
    honest: &'a [[f64; D]],
    spoof: &'a Spoofing<D>,
    patched: bool,
    held: Option<&'a mut HeldLinks<D>>,
    switched: Option<&'a mut SubgraphLinks<'_, D>>,
) -> StepLinks<'a, D> {
    let mut out = StepLinks {
        offsets: &layout.offsets[..],
        targets: layout.targets,
        honest,
        p_neighbours: layout.p,
        special: if patched { &spoof.special[..] } else { &[][..] },
        first_special: &spoof.first_special[..],
    };
    if let Some(h) = held {
        let spoofed = out
            .special
            .iter()
            .zip(&spoof.links)
            .map(|(e, l)| (layout.offsets[l.i] as usize + e.0, e.1));
        h.step(k, honest, spoofed, layout.targets);
        (out.honest, out.p_neighbours, out.targets) = h.view();
        out.special = &[];
    }
    if let Some(sw) = switched {
        let at = spoof.links.iter().map(|l| (l.i, l.slot));
        sw.advance(k, &layout.offsets, layout.targets, at);
        let g = sw.view((!out.special.is_empty()).then_some(out.special));
        (out.offsets, out.targets, out.special, out.first_special) =
            (g.offsets, g.targets, g.special, g.first_special);
    }
    out
}

impl<const D: usize, K: LocalKernel> StepCtx<'_, D, K, [[f64; D]]> {
    /// Every agent's next state from `z` into `next`; on more than one chunk also each
    /// chunk's [`chunk_sum`] of the new states (`sums`) and [`chunk_sq`] of the old ones
    /// about `mean` (`partial`), the two passes of `V`. Whether an agent left the bound.
    fn update_states(
        &self,
        z: &[[f64; D]],
        next: &mut [[f64; D]],
        mean: &[f64; D],
        sums: &mut [[f64; D]],
        partial: &mut [f64],
        scratch: &mut KernelScratch,
    ) -> bool {
        if sums.len() == 1 {
            // One chunk: `V[k]` reads the states from cache; adding them up here as well
            // made the W-MSR loops slower.
            let (out, sum) = (next.iter_mut(), &mut [0.0; D]);
            return if self.plain() {
                Update::<D, K, _, _, false, true>::new(self, 0, out, scratch, sum).run()
            } else {
                Update::<D, K, _, _, false, false>::new(self, 0, out, scratch, sum).run()
            };
        }
        let mut diverged = false;
        for (c, ((out, sum), q)) in next
            .chunks_mut(CHUNK)
            .zip(sums.iter_mut())
            .zip(partial.iter_mut())
            .enumerate()
        {
            let first = c * CHUNK;
            *q = chunk_sq(z[first..first + out.len()].iter().copied(), mean);
            *sum = [0.0; D];
            diverged |= self.update_chunk(first, out.iter_mut(), scratch, sum);
        }
        diverged
    }
}

/// `V[k]` before step `k`'s update: of one chunk right here; of several, its second pass
/// runs in the same pass over the chunks as the update, from the mean of the chunk sums the
/// previous update left (returned), except after the `last` step, whose `V` is pushed here
/// (and `None` returned).
fn error_before_step<const D: usize>(
    last: bool,
    z: &[[f64; D]],
    partial_sums: &mut [[f64; D]],
    partial: &mut [f64],
    curve: &mut Vec<f64>,
) -> Option<[f64; D]> {
    let chunks = partial_sums.len();
    let mean = if chunks > 1 {
        mean_from_sums(partial_sums, z.len())
    } else {
        [0.0; D]
    };
    if chunks == 1 {
        curve.push(formation_error_chunked(
            z,
            partial_sums,
            partial,
            Parallelism::Serial,
        ));
    }
    if last {
        if chunks > 1 {
            curve.push(formation_error_from_sums(
                z,
                partial_sums,
                partial,
                Parallelism::Serial,
            ));
        }
        return None;
    }
    Some(mean)
}

/// The trial loop on the calling thread (`held_links`: lossy links through [`HeldLinks`]
/// where they can, else all through [`Delivered`]).
pub(super) fn run_serial<const D: usize, K: LocalKernel>(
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

    let (mut held, mut delivered, mut switched) =
        trial_links(exp, kernel, oracle, trial, setup, &layout, held_links);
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
        let Some(mean) =
            error_before_step(k == steps, &z, &mut partial_sums, &mut partial, &mut curve)
        else {
            break;
        };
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
        let StepLinks {
            offsets,
            targets,
            honest,
            p_neighbours,
            special,
            first_special,
        } = step_links(
            k,
            &layout,
            honest,
            &spoof,
            reads.patched && delivered.is_none(),
            held.as_mut(),
            switched.as_mut(),
        );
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
        let diverged = ctx.update_states(
            &z,
            &mut next,
            &mean,
            &mut partial_sums,
            &mut partial,
            &mut scratch,
        );
        if chunks > 1 {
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
