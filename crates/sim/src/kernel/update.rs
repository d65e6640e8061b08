//! One step's update of a run of agents: [`StepCtx`], the inputs every agent reads, and the
//! per-agent and lane-wise updates that write the new states.

use super::*;

/// Read-only inputs of one step's update: the honest broadcasts read through `H`, the
/// states through `Z` (plain arrays, or shared by a team).
pub(super) struct StepCtx<'a, const D: usize, K, H: ?Sized> {
    pub(super) kernel: &'a K,
    pub(super) offsets: &'a [u32],
    pub(super) targets: &'a [u32],
    pub(super) honest: &'a H,
    pub(super) z: &'a [[f64; D]],
    /// The agents' own desired positions.
    pub(super) p: &'a [[f64; D]],
    /// The desired positions of the agents `targets` points at.
    pub(super) p_neighbours: &'a [[f64; D]],
    /// Patched links of this step, grouped by receiver (empty when no attack is active).
    pub(super) special: &'a [(usize, [f64; D])],
    pub(super) first_special: &'a [u32],
    /// Links that can be silent or late: the value delivered on every link and what arrived
    /// on each (empty: every link takes part in control), read instead of `honest` and
    /// `special` (serial only: indexed by the global link).
    pub(super) delivered: Option<(&'a [[f64; D]], &'a [Arrival])>,
    /// Double integrators: each agent's velocity (updated by its own agent) and `k_v`.
    pub(super) velocity: Option<(&'a [Cell<[f64; D]>], f64)>,
    pub(super) process: Option<&'a [f64]>,
    pub(super) dt: f64,
    pub(super) bound: f64,
    /// [`max_abs_position`]: a deviation with `|z| + p_max <= bound` is inside the bound.
    pub(super) p_max: f64,
}

/// Where the update writes an agent's new state.
pub(super) trait Put<const D: usize> {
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
    pub(super) fn reading<'b, H2: StateView<D> + ?Sized>(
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
    pub(super) fn plain(&self) -> bool {
        self.delivered.is_none() && self.velocity.is_none()
    }

    /// `z_i ← z_i − Δt u_i (+ w_i)` for agents `first..first + out.len()`, adding the new
    /// states to `sum` in agent order when `SUM` (the [`chunk_sum`] of a chunk when started
    /// from zero); returns whether any of them left the
    /// divergence bound (on the absolute state `x = z + p`).
    #[inline(always)]
    pub(super) fn update<const SUM: bool, const PLAIN: bool, O: Put<D>>(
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
    pub(super) fn update_lanes<const SUM: bool, const PLAIN: bool, O: Put<D>>(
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
    pub(super) fn update_chunk<O: Put<D>>(
        &self,
        first: usize,
        out: impl ExactSizeIterator<Item = O>,
        scratch: &mut KernelScratch,
        sum: &mut [f64; D],
    ) -> bool {
        if self.plain() {
            Update::<D, K, H, _, true, true>::new(self, first, out, scratch, sum).run()
        } else {
            Update::<D, K, H, _, true, false>::new(self, first, out, scratch, sum).run()
        }
    }

    /// Agent `i`'s new state from state `zi`, and whether `x = z + p` stayed inside
    /// `[−bound, bound]` (false when it is not finite: `!(|x| <= bound)`).
    #[inline(always)]
    pub(super) fn agent<const PLAIN: bool>(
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
    pub(super) fn finish<const PLAIN: bool>(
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
    pub(super) fn delivered_control(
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
    pub(super) fn patched(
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

/// One call of [`StepCtx::update`] as a pulp operation ([`vectorized`]): pulp runs it inside
/// a function compiled for the widest vector instructions the machine has, and every call
/// from there down to the kernels' loops is `#[inline(always)]`, so the loops are compiled for
/// those instructions. (A closure's body is not inlined there: it was compiled for baseline
/// x86-64, SSE2, whatever the dispatch chose.)
pub(super) struct Update<
    's,
    'a,
    const D: usize,
    K,
    H: ?Sized,
    I,
    const SUM: bool,
    const PLAIN: bool,
> {
    ctx: &'s StepCtx<'a, D, K, H>,
    first: usize,
    out: I,
    scratch: &'s mut KernelScratch,
    sum: &'s mut [f64; D],
}

impl<'s, 'a, const D: usize, K, H: ?Sized, I, const SUM: bool, const PLAIN: bool>
    Update<'s, 'a, D, K, H, I, SUM, PLAIN>
{
    /// `ctx.update::<SUM, PLAIN>(first, out, scratch, sum)`, to be run.
    pub(super) fn new(
        ctx: &'s StepCtx<'a, D, K, H>,
        first: usize,
        out: I,
        scratch: &'s mut KernelScratch,
        sum: &'s mut [f64; D],
    ) -> Self {
        Self {
            ctx,
            first,
            out,
            scratch,
            sum,
        }
    }
}

impl<const D: usize, K, H, I, O, const SUM: bool, const PLAIN: bool>
    Update<'_, '_, D, K, H, I, SUM, PLAIN>
where
    K: LocalKernel,
    H: StateView<D> + ?Sized,
    I: ExactSizeIterator<Item = O>,
    O: Put<D>,
{
    /// Runs the update, compiled for the machine's widest vector instructions when the kernel
    /// [`vectorizes`](LocalKernel::vectorizes) and the step is `PLAIN`, else for the baseline: the
    /// no-mitigation and Huber loops ran 17% and 7% slower compiled for AVX2, and W-MSR's
    /// with double integrators 1.8 times slower.
    #[inline(always)]
    pub(super) fn run(self) -> bool {
        if PLAIN && self.ctx.kernel.vectorizes() {
            vectorized(self)
        } else {
            self.ctx
                .update::<SUM, PLAIN, O>(self.first, self.out, self.scratch, self.sum)
        }
    }
}

impl<const D: usize, K, H, I, O, const SUM: bool, const PLAIN: bool> pulp::WithSimd
    for Update<'_, '_, D, K, H, I, SUM, PLAIN>
where
    K: LocalKernel,
    H: StateView<D> + ?Sized,
    I: ExactSizeIterator<Item = O>,
    O: Put<D>,
{
    type Output = bool;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> bool {
        self.ctx
            .update::<SUM, PLAIN, O>(self.first, self.out, self.scratch, self.sum)
    }
}
