//! The trial loop on a team of threads: the leader's serial part, each thread's block of
//! chunks, and the barrier between them.

use super::*;

/// What the leader of a team sets up for a step and its threads read during the update.
pub(super) struct Phase<const D: usize> {
    pub(super) k: usize,
    pub(super) done: bool,
    /// The mean state `z̄[k]` for the second pass of `V[k]`.
    pub(super) mean: [f64; D],
    pub(super) reads: Reads,
    pub(super) noise: crate::noise::TrialNoise,
    pub(super) spoof: Spoofing<D>,
    pub(super) y: Vec<[f64; D]>,
}

/// What a team thread leaves per chunk after a step: the [`chunk_sum`] of the new states,
/// the [`chunk_sq`] of the old ones, and whether an agent left the divergence bound.
#[derive(Debug, Clone, Copy)]
pub(super) struct ChunkOut<const D: usize> {
    pub(super) sum: [f64; D],
    pub(super) sq: f64,
    pub(super) diverged: bool,
}

/// The states of a team's trial at one parity of the step: one block per thread, each
/// written by its thread during a step and read by all during the next.
pub(super) type BlockStates<const D: usize> = Vec<RwLock<Vec<[f64; D]>>>;

/// Read guards of every block, held for one phase of a step.
pub(super) struct Guards<'a, const D: usize>(
    [Option<RwLockReadGuard<'a, Vec<[f64; D]>>>; MAX_TEAM],
);

impl<'a, const D: usize> Guards<'a, D> {
    pub(super) fn read(blocks: &'a BlockStates<D>) -> Self {
        Self(std::array::from_fn(|b| {
            blocks.get(b).map(|l| l.read().expect("team block"))
        }))
    }

    pub(super) fn view(&self, starts: &'a [usize], block_of_chunk: &'a [u8]) -> Blocks<'_, D> {
        Blocks::new(
            std::array::from_fn(|b| self.0[b].as_deref().map_or(&[][..], |v| &v[..])),
            starts,
            block_of_chunk,
        )
    }
}

/// A team's blocks of agents and what they share: each thread's CSR block, both parities
/// of the block states, and per chunk what its thread left after a step.
struct Team<'a, 'l, const D: usize> {
    layout: &'a Layout<'l, D>,
    blocks: Vec<Block>,
    /// Each block's first agent, and per chunk its block.
    starts: Vec<usize>,
    block_of_chunk: Vec<u8>,
    states: [BlockStates<D>; 2],
    outs: Vec<Mutex<ChunkOut<D>>>,
}

impl<'a, 'l, const D: usize> Team<'a, 'l, D> {
    /// The blocks of `layout` for `threads` threads, at the initial states.
    fn new(layout: &'a Layout<'l, D>, threads: usize) -> Self {
        let n = layout.n();
        let chunks = layout.chunks();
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
        Self {
            layout,
            blocks,
            starts,
            block_of_chunk,
            states,
            outs,
        }
    }

    /// What the threads left per chunk after a step, into the chunk sums and the second
    /// pass's partials; whether an agent left the divergence bound.
    fn collect(&self, partial_sums: &mut [[f64; D]], partial: &mut [f64]) -> bool {
        let mut diverged = false;
        for ((o, sum), q) in self.outs.iter().zip(partial_sums).zip(partial) {
            let o = o.lock().expect("team chunk");
            (*sum, *q) = (o.sum, o.sq);
            diverged |= o.diverged;
        }
        diverged
    }

    /// `V[k]` of the last step's states (parity `k`), from their chunk means `mean`.
    fn final_error(&self, k: usize, mean: &[f64; D], partial: &mut [f64]) -> f64 {
        let cur = Guards::read(&self.states[k % 2]);
        let z = cur.view(&self.starts, &self.block_of_chunk);
        for (c, q) in partial.iter_mut().enumerate() {
            *q = chunk_sq(z.states(self.chunk_range(c)), mean);
        }
        formation_error_from_partials(self.layout.n(), partial)
    }

    /// The leader's serial part of step `k`: the phase the threads read, with what `reads`
    /// (the attack's and noise's setup) makes of the current states.
    fn begin_step(
        &self,
        k: usize,
        mean: [f64; D],
        ph: &mut Phase<D>,
        reads: impl FnOnce(&mut Phase<D>, &Blocks<'_, D>) -> Reads,
    ) {
        let cur = Guards::read(&self.states[k % 2]);
        let z = cur.view(&self.starts, &self.block_of_chunk);
        ph.k = k;
        ph.mean = mean;
        ph.reads = reads(ph, &z);
    }

    /// The agents of chunk `c`.
    fn chunk_range(&self, c: usize) -> std::ops::Range<usize> {
        c * CHUNK..((c + 1) * CHUNK).min(self.layout.n())
    }

    /// Thread `t`'s share of step `ph.k`: its block, with the step's `(Δt, bound)`. Every
    /// guard is dropped before it returns (and so before the barrier).
    fn update_block<K: LocalKernel>(
        &self,
        t: usize,
        kernel: &K,
        ph: &Phase<D>,
        (dt, bound): (f64, f64),
        scratch: &mut KernelScratch,
    ) {
        let block = &self.blocks[t];
        let a = block.agents.clone();
        let cur = Guards::read(&self.states[ph.k % 2]);
        let all = cur.view(&self.starts, &self.block_of_chunk);
        let own: &[[f64; D]] = cur.0[t].as_deref().expect("own block");
        let mut next = self.states[(ph.k + 1) % 2][t].write().expect("team block");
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
            p: &self.layout.p[a.clone()],
            p_neighbours: &self.layout.p[a.clone()],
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
            p_max: self.layout.p_max,
        };
        let mut segments = block.segments.iter().peekable();
        for c in block.chunks.clone() {
            let range = self.chunk_range(c);
            let (first, end) = (range.start - a.start, range.end - a.start);
            let sq = chunk_sq(own[first..end].iter().copied(), &ph.mean);
            let mut sum = [0.0; D];
            let mut diverged = false;
            while let Some((seg, interior)) = segments.next_if(|(r, _)| r.start < end) {
                let out = next[seg.clone()].iter_mut();
                diverged |= match (interior, ph.reads.from_y) {
                    (true, _) => local.update_chunk(seg.start, out, scratch, &mut sum),
                    (false, true) => local
                        .reading(&ph.y[..], self.layout.p)
                        .update_chunk(seg.start, out, scratch, &mut sum),
                    (false, false) => local
                        .reading(&all, self.layout.p)
                        .update_chunk(seg.start, out, scratch, &mut sum),
                };
            }
            *self.outs[c].lock().expect("team chunk") = ChunkOut { sum, sq, diverged };
        }
    }
}

/// Team thread `t`: between two barriers of each step its share of the update, until the
/// leader sets `done`.
fn helper_thread<const D: usize>(
    t: usize,
    barrier: &SpinBarrier,
    phase: &RwLock<Phase<D>>,
    update_block: &(impl Fn(usize, &mut KernelScratch) + Sync),
) {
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
}

/// The trial loop on a [team](crate::team) of `threads` threads: the calling thread leads
/// (the serial part of each step and the reductions) and updates the first block. Each
/// step's arithmetic is that of [`run_serial`] on more than one chunk, so the same bits.
///
/// Agents whose neighbours all lie in their thread's block read them straight from the
/// block; the others (at the ends of a block on a lattice) read through [`Blocks`].
pub(super) fn run_team<const D: usize, K: LocalKernel>(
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
    let team = Team::new(layout, threads);
    let outs = &team.outs;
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

    // Thread `t`'s share of a step: its block.
    let update_block = |t: usize, scratch: &mut KernelScratch| {
        team.update_block(
            t,
            kernel,
            &phase.read().expect("team phase"),
            (dt, bound),
            scratch,
        );
    };

    std::thread::scope(|s| {
        // The team's other threads, started at the first step run as a team.
        let spawn_helpers = || {
            for t in 1..threads {
                let (barrier, update_block, phase) = (&barrier, &update_block, &phase);
                s.spawn(move || helper_thread(t, barrier, phase, update_block));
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
            if k == steps {
                curve.push(team.final_error(k, &mean, &mut partial));
                break;
            }
            team.begin_step(k, mean, &mut phase.write().expect("team phase"), |ph, z| {
                before_update(
                    k,
                    attack,
                    oracle,
                    false,
                    &mut ph.noise,
                    &mut memory,
                    &mut ph.spoof,
                    z,
                    &mut ph.y,
                    layout.p,
                )
            });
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
            let diverged = team.collect(&mut partial_sums, &mut partial);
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
