//! What the local kernels read on links that come and go, laid out so that a step is the
//! static update on other arrays: [`HeldLinks`] for packet loss with held values, and
//! [`SubgraphLinks`] for a network that switches among listed graphs or a digraph whose
//! one-way arcs leave slots of the undirected layout empty.
//!
//! The static update reads agent `i`'s neighbours through its CSR row: value
//! `y[targets[l]]` and position `p[targets[l]]` per link `l`. Under loss it reads instead
//! through a per-step row of sources into an extended broadcast array, and on a switching
//! network through the current graph's own CSR. Either way the kernels' loops, lanes
//! included, are those of the static run, and a step adds work only for the links that
//! changed.

use crate::directed::Directed;
use crate::network::Losses;
use crate::topology::{Switching, SwitchingState};

/// Packet loss with held values, when a message arrives at once or is lost (no delays, no
/// denial of service, no oracle substitutes).
///
/// Link `l` reads slot `sources[l]` of `values = [broadcasts (n) | tail]`: its sender's
/// broadcast `targets[l]`, or a tail slot holding what the link delivered last. A link reads
/// the tail while it is lost (the value it held since its last delivery) and while it
/// carries a spoofed value. The tail is rebuilt each step in link order from the last
/// step's values (two buffers), so it stays as short as the list of such links and the
/// update reads it front to back. Positions are laid out alike. A step costs the static
/// update, a copy of the broadcasts and of the links' senders (in the same pass as the
/// draws, when they are per directed link), and work per lost or spoofed link.
pub(crate) struct HeldLinks<const D: usize> {
    losses: Losses,
    /// This step's values and the last step's.
    values: [Vec<[f64; D]>; 2],
    /// Empty when the kernel reads no positions.
    positions: Vec<[f64; D]>,
    p: Vec<[f64; D]>,
    /// This step's slot per link and the last step's.
    sources: [Vec<u32>; 2],
}

/// Links per block of the draws ([`Losses::draw_blocks`]).
const BLOCK: usize = 64;

impl<const D: usize> HeldLinks<D> {
    /// For `n` agents with positions `p` and CSR links `targets`, with the positions laid
    /// out if `positions` (a kernel that reads them); `None` when `n + e` slots do not fit
    /// `u32` indices.
    pub(crate) fn new(
        losses: Losses,
        p: &[[f64; D]],
        targets: &[u32],
        positions: bool,
    ) -> Option<Self> {
        u32::try_from(p.len() + targets.len()).ok()?;
        Some(Self {
            losses,
            values: [p.to_vec(), p.to_vec()],
            positions: if positions { p.to_vec() } else { Vec::new() },
            p: p.to_vec(),
            sources: [targets.to_vec(), targets.to_vec()],
        })
    }

    /// Step `k`: draws its losses (none at step 0) and lays out what every link delivers:
    /// `honest` (the broadcasts, `n` agents), and on the links out of attacked agents the
    /// spoofed values `spoofed` (CSR link, value) unless they are lost. Call for `k = 0, 1,
    /// ...` in turn.
    pub(crate) fn step(
        &mut self,
        k: usize,
        honest: &[[f64; D]],
        spoofed: impl Iterator<Item = (usize, [f64; D])>,
        targets: &[u32],
    ) {
        let n = honest.len();
        let Self {
            losses,
            values,
            positions,
            p,
            sources,
        } = self;
        values.swap(0, 1);
        sources.swap(0, 1);
        let [new, old] = values;
        let [now, last] = sources;
        new.clear();
        new.extend_from_slice(honest);
        let lay_out = !positions.is_empty();
        positions.truncate(n);
        // A lost link holds what it read at step k − 1: its sender's broadcast then, or its
        // tail slot (held, or spoofed). Slots in range of u32 (`n + e` fits, checked in
        // `new`).
        let mut hold = |l: usize, now: &mut [u32], new: &mut Vec<[f64; D]>| {
            now[l] = new.len() as u32;
            new.push(old[last[l] as usize]);
            if lay_out {
                positions.push(p[targets[l] as usize]);
            }
        };
        // Every link reads its sender but the lost ones. Per directed link in one pass with
        // the draws, a block of links at a time (a copy streams, where undoing last step's
        // slots one by one missed the cache once per link).
        let drawn = k > 0
            && losses.draw_blocks(|base, mut mask| {
                match (
                    now[base..].first_chunk_mut::<BLOCK>(),
                    targets[base..].first_chunk::<BLOCK>(),
                ) {
                    (Some(to), Some(from)) => *to = *from,
                    _ => now[base..].copy_from_slice(&targets[base..]),
                }
                while mask != 0 {
                    hold(base + mask.trailing_zeros() as usize, now, new);
                    mask &= mask - 1;
                }
            });
        if !drawn {
            now.copy_from_slice(targets);
            if k > 0 {
                for &l in losses.draw() {
                    hold(l, now, new);
                }
            }
        }
        for (l, v) in spoofed {
            if (now[l] as usize) < n {
                now[l] = new.len() as u32;
                new.push(v);
                if lay_out {
                    positions.push(p[targets[l] as usize]);
                }
            }
        }
    }

    /// What the update reads this step: the broadcasts and the tail, the positions laid out
    /// alike (`p` itself when the kernel reads none), and each link's slot.
    pub(crate) fn view(&self) -> (&[[f64; D]], &[[f64; D]], &[u32]) {
        let positions = if self.positions.is_empty() {
            &self.p
        } else {
            &self.positions
        };
        (&self.values[0], positions, &self.sources[0])
    }

    /// Bytes of this layout for `n` agents and `links` links lost with probability `loss`:
    /// per link its two sources (8), the draw's byte (1), and the lost list (8); per agent
    /// and tail slot two buffers of values, the positions and their copy (32 d).
    pub(crate) fn bytes(n: f64, links: f64, loss: f64, dim: f64) -> f64 {
        links * 17.0 + (n + loss * links) * 32.0 * dim
    }
}

/// One listed graph of a switching network as the kernels read it: its own CSR lists (the
/// universe's links it holds, in the universe's order, so every agent's links in use come
/// in slot order as the rules see them) and where the spoofed links land in it.
struct SubGraph {
    offsets: Vec<u32>,
    targets: Vec<u32>,
    /// Per agent the start of its spoofed links present in this graph, and per such link
    /// its index among the universe's spoofed links and its slot here.
    first_special: Vec<u32>,
    special: Vec<(usize, usize)>,
}

/// What the update reads of the current graph of a switching network.
pub(crate) struct CurrentGraph<'a, const D: usize> {
    pub(crate) offsets: &'a [u32],
    pub(crate) targets: &'a [u32],
    /// Spoofed links (slot, value), grouped by receiver from `first_special[i]`.
    pub(crate) special: &'a [(usize, [f64; D])],
    pub(crate) first_special: &'a [u32],
}

/// Where a trial's links in use come from.
enum InUse<'a> {
    /// A switching network: its listed graphs, and the trial's schedule.
    Switching(&'a Switching, Box<SwitchingState<'a>>),
    /// A digraph: the arcs present, at every step (one graph).
    Directed(&'a Directed),
}

/// A switching network or a digraph with one-way arcs through the kernels, when nothing
/// else silences a link (no loss, delays or denial of service): each step runs the static
/// update on the current graph's own CSR lists, built when the graph first comes up.
pub(crate) struct SubgraphLinks<'a, const D: usize> {
    in_use: InUse<'a>,
    graphs: Vec<Option<SubGraph>>,
    current: usize,
    /// This step's spoofed values on the current graph's links (slot, value), grouped by
    /// receiver as `SubGraph::first_special` says.
    special: Vec<(usize, [f64; D])>,
}

impl<'a, const D: usize> SubgraphLinks<'a, D> {
    /// A switching network's trial `trial` (its schedule's stream of `seed`).
    pub(crate) fn switching(model: &'a Switching, seed: u64, trial: usize) -> Self {
        Self {
            in_use: InUse::Switching(model, Box::new(model.trial(seed, trial))),
            graphs: (0..model.len()).map(|_| None).collect(),
            current: 0,
            special: Vec::new(),
        }
    }

    /// A digraph's arcs over the undirected layout.
    pub(crate) fn directed(digraph: &'a Directed) -> Self {
        Self {
            in_use: InUse::Directed(digraph),
            graphs: vec![None],
            current: 0,
            special: Vec::new(),
        }
    }

    fn present(&self, g: usize, l: usize) -> bool {
        match &self.in_use {
            InUse::Switching(model, _) => model.present(g, l),
            InUse::Directed(d) => d.present(l),
        }
    }

    /// Moves to step `k` (call for `k = 0, 1, ...` in turn): its graph, built from the
    /// universe's CSR lists (`offsets`, `targets`) when it first comes up, and the spoofed
    /// links `spoofed_at` (per universe spoofed link, receiver and slot) that it holds.
    pub(crate) fn advance(
        &mut self,
        k: usize,
        offsets: &[u32],
        targets: &[u32],
        spoofed_at: impl Iterator<Item = (usize, usize)> + Clone,
    ) {
        let g = match &mut self.in_use {
            InUse::Switching(_, state) => state.advance(k),
            InUse::Directed(_) => 0,
        };
        self.current = g;
        if self.graphs[g].is_none() {
            self.graphs[g] = Some(self.build(g, offsets, targets, spoofed_at));
        }
    }

    fn build(
        &self,
        g: usize,
        offsets: &[u32],
        targets: &[u32],
        spoofed_at: impl Iterator<Item = (usize, usize)>,
    ) -> SubGraph {
        let n = offsets.len() - 1;
        let mut sub = SubGraph {
            offsets: Vec::with_capacity(n + 1),
            targets: Vec::new(),
            first_special: vec![0; n + 1],
            special: Vec::new(),
        };
        // Per universe link its slot in this graph (u32::MAX: absent).
        let mut slot = vec![u32::MAX; targets.len()];
        sub.offsets.push(0);
        for i in 0..n {
            let start = sub.targets.len();
            for l in offsets[i] as usize..offsets[i + 1] as usize {
                if self.present(g, l) {
                    slot[l] = (sub.targets.len() - start) as u32;
                    sub.targets.push(targets[l]);
                }
            }
            // Fewer links than the universe's u32 CSR holds.
            sub.offsets.push(sub.targets.len() as u32);
        }
        for (m, (i, s)) in spoofed_at.enumerate() {
            let at = slot[offsets[i] as usize + s];
            if at != u32::MAX {
                sub.special.push((m, at as usize));
                sub.first_special[i + 1] += 1;
            }
        }
        for i in 0..n {
            sub.first_special[i + 1] += sub.first_special[i];
        }
        sub
    }

    /// The current graph's CSR lists, its spoofed links this step (their values taken from
    /// `spoofed`, the universe's spoofed links in order; empty when no attack is active)
    /// and where each agent's start.
    pub(crate) fn view(&mut self, spoofed: Option<&[(usize, [f64; D])]>) -> CurrentGraph<'_, D> {
        let sub = self.graphs[self.current]
            .as_ref()
            .expect("advanced to this graph");
        self.special.clear();
        if let Some(values) = spoofed {
            self.special
                .extend(sub.special.iter().map(|&(m, s)| (s, values[m].1)));
        }
        CurrentGraph {
            offsets: &sub.offsets,
            targets: &sub.targets,
            special: &self.special,
            first_special: &sub.first_special,
        }
    }

    /// Bytes of the listed graphs' CSR lists when all come up (per graph 4 per agent and at
    /// most 4 per link, plus the spoofed links' starts, 4 per agent).
    pub(crate) fn bytes(graphs: f64, n: f64, links: f64) -> f64 {
        graphs * (8.0 * n + 4.0 * links)
    }
}
