//! A team of threads that stays together for a whole trial: the states its threads share, the
//! spinning barrier between the phases of a step, and the split of a step's chunks.
//!
//! A step of a large trial takes about a millisecond. Handing each step to a thread pool
//! puts the helper threads to sleep between steps and wakes them at the next one, which
//! costs a tenth of the step on this kind of machine. A team instead keeps one thread per
//! core inside the trial, each always updating the same agents, and waits between phases by
//! spinning for a short while before yielding.
//!
//! A team is not always faster: on a small step, or a machine whose other cores are busy,
//! the barriers cost more than the second thread saves. The leader therefore times its
//! steps both ways ([`SplitChooser`]: every block on the leader alone, or one per thread)
//! and stays alone for the rest of the trial when the team is not faster. Both ways
//! update the same blocks with the same arithmetic, so the choice never changes a bit.

use std::ops::Range;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use crossbeam_utils::Backoff;

use crate::step::{CHUNK, StateView};

/// The most threads in a team (a step's per-thread bookkeeping lives on the stack).
pub(crate) const MAX_TEAM: usize = 16;

/// The states of all agents held in blocks, one per team thread, read as one array.
pub(crate) struct Blocks<'a, const D: usize> {
    parts: [&'a [[f64; D]]; MAX_TEAM],
    starts: &'a [usize],
    block_of_chunk: &'a [u8],
}

impl<'a, const D: usize> Blocks<'a, D> {
    /// `parts[b]` holds the agents from `starts[b]` on; `block_of_chunk[c]` is the block
    /// of chunk `c` ([`CHUNK`] agents).
    pub(crate) fn new(
        parts: [&'a [[f64; D]]; MAX_TEAM],
        starts: &'a [usize],
        block_of_chunk: &'a [u8],
    ) -> Self {
        Self {
            parts,
            starts,
            block_of_chunk,
        }
    }
}

impl<const D: usize> StateView<D> for Blocks<'_, D> {
    #[inline(always)]
    fn at(&self, j: usize) -> [f64; D] {
        let b = self.block_of_chunk[j / CHUNK] as usize;
        self.parts[b][j - self.starts[b]]
    }
    fn states(&self, range: Range<usize>) -> impl ExactSizeIterator<Item = [f64; D]> {
        range.map(|i| self.at(i))
    }
    fn copy_into(&self, out: &mut Vec<[f64; D]>) {
        out.clear();
        for part in &self.parts[..self.starts.len()] {
            out.extend_from_slice(part);
        }
    }
}

/// One team thread's block of agents, with its links indexed from the block's first agent.
#[derive(Debug, Clone)]
pub(crate) struct Block {
    /// The block's agents (a run of whole chunks).
    pub(crate) agents: Range<usize>,
    /// The block's chunks.
    pub(crate) chunks: Range<usize>,
    /// CSR offsets of the block's agents, from the block's first link.
    pub(crate) offsets: Vec<u32>,
    /// Each link's neighbour: its index within the block when the agent is interior, else
    /// its index in the whole graph.
    pub(crate) targets: Vec<u32>,
    /// Runs of consecutive agents (indices within the block, never across a chunk
    /// boundary) that are interior (`true`: every neighbour in the block) or not.
    pub(crate) segments: Vec<(Range<usize>, bool)>,
}

impl Block {
    /// The block of `chunks` of a graph with CSR `offsets` and `targets` and `n` agents.
    pub(crate) fn new(offsets: &[u32], targets: &[u32], n: usize, chunks: Range<usize>) -> Self {
        let agents = (chunks.start * CHUNK).min(n)..(chunks.end * CHUNK).min(n);
        let base = offsets[agents.start];
        let inside = |j: u32| agents.contains(&(j as usize));
        let mut local_offsets = Vec::with_capacity(agents.len() + 1);
        let mut local_targets = Vec::with_capacity((offsets[agents.end] - base) as usize);
        let mut segments: Vec<(Range<usize>, bool)> = Vec::new();
        for i in agents.clone() {
            local_offsets.push(offsets[i] - base);
            let links = &targets[offsets[i] as usize..offsets[i + 1] as usize];
            let interior = links.iter().all(|&j| inside(j));
            let shift = if interior { agents.start as u32 } else { 0 };
            local_targets.extend(links.iter().map(|&j| j - shift));
            let r = i - agents.start;
            match segments.last_mut() {
                Some((run, kind)) if *kind == interior && i % CHUNK != 0 => run.end = r + 1,
                _ => segments.push((r..r + 1, interior)),
            }
        }
        local_offsets.push(offsets[agents.end] - base);
        Self {
            agents,
            chunks,
            offsets: local_offsets,
            targets: local_targets,
            segments,
        }
    }
}

/// A barrier for a fixed number of threads that spins, then yields, while it waits.
///
/// If a thread of the team panics, its [`PoisonOnPanic`] guard poisons the barrier, and the
/// threads waiting at it panic too instead of waiting forever.
#[derive(Debug)]
pub(crate) struct SpinBarrier {
    threads: usize,
    arrived: AtomicUsize,
    generation: AtomicUsize,
    poisoned: AtomicBool,
}

impl SpinBarrier {
    pub(crate) fn new(threads: usize) -> Self {
        Self {
            threads,
            arrived: AtomicUsize::new(0),
            generation: AtomicUsize::new(0),
            poisoned: AtomicBool::new(false),
        }
    }

    /// Blocks until all the team's threads have called `wait`; every write a thread made
    /// before its call is visible to every thread after it.
    ///
    /// # Panics
    /// If another thread of the team panicked.
    pub(crate) fn wait(&self) {
        let generation = self.generation.load(Ordering::Acquire);
        if self.arrived.fetch_add(1, Ordering::AcqRel) + 1 == self.threads {
            self.arrived.store(0, Ordering::Relaxed);
            self.generation.fetch_add(1, Ordering::Release);
            return;
        }
        let backoff = Backoff::new();
        while self.generation.load(Ordering::Acquire) == generation {
            assert!(
                !self.poisoned.load(Ordering::Relaxed),
                "another thread of the team panicked"
            );
            backoff.snooze();
        }
    }
}

/// Poisons a [`SpinBarrier`] when dropped during a panic.
pub(crate) struct PoisonOnPanic<'a>(pub(crate) &'a SpinBarrier);

impl Drop for PoisonOnPanic<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.0.poisoned.store(true, Ordering::Relaxed);
        }
    }
}

/// Splits the chunks of `n` agents ([`CHUNK`] each) into `threads` runs of consecutive
/// chunks with about the same number of links each (`offsets` is the CSR offset array).
///
/// A thread updates the same run at every step, so its agents stay in its own cache.
pub(crate) fn split_chunks(offsets: &[u32], threads: usize) -> Vec<Range<usize>> {
    let n = offsets.len() - 1;
    let chunks = n.div_ceil(CHUNK);
    // The work before chunk boundary `c`: links plus agents, so that graphs with few links
    // still split evenly.
    let work = |c: usize| {
        let agents = (c * CHUNK).min(n);
        offsets[agents] as usize + agents
    };
    let total = work(chunks);
    let mut runs = Vec::with_capacity(threads);
    let mut start = 0;
    for t in 1..threads {
        let target = total * t / threads;
        // The first boundary at or past this thread's share, or the one before if closer.
        let mut end = (start..=chunks)
            .find(|&b| work(b) >= target)
            .unwrap_or(chunks);
        if end > start && target - work(end - 1) < work(end) - target {
            end -= 1;
        }
        runs.push(start..end);
        start = end;
    }
    runs.push(start..chunks);
    runs
}

/// How the leader of a team runs a step's update.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Split {
    /// The leader updates every block, the other threads parked or not yet started.
    Alone,
    /// Each thread updates its own block.
    Team,
}

/// Steps timed each way in one comparison.
const PROBE: usize = 5;
/// A comparison every this many steps, while the team is faster (the machine's load may
/// change during a long trial).
const REPROBE: usize = 100;

/// Chooses each step's [`Split`] from the measured times of both: in every [`REPROBE`]
/// steps the first [`PROBE`] run alone and the next [`PROBE`] as a team; when the median
/// team step is not faster than the median step alone, every later step runs alone.
#[derive(Debug, Clone, Default)]
pub(crate) struct SplitChooser {
    k: usize,
    alone_for_good: bool,
    alone: Vec<f64>,
    team: Vec<f64>,
}

impl SplitChooser {
    /// The split of the next step.
    pub(crate) fn split(&self) -> Split {
        if self.alone_for_good || self.k % REPROBE < PROBE {
            Split::Alone
        } else {
            Split::Team
        }
    }

    /// Whether every later step runs alone (the team's threads may stop).
    pub(crate) fn alone_for_good(&self) -> bool {
        self.alone_for_good
    }

    /// Records that the step just run with `split` took `seconds`.
    pub(crate) fn record(&mut self, split: Split, seconds: f64) {
        let phase = self.k % REPROBE;
        if !self.alone_for_good && phase < 2 * PROBE {
            match split {
                Split::Alone => self.alone.push(seconds),
                Split::Team => self.team.push(seconds),
            }
            if phase == 2 * PROBE - 1 {
                self.alone_for_good = median(&mut self.alone) <= median(&mut self.team);
                self.alone.clear();
                self.team.clear();
            }
        }
        self.k += 1;
    }
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::INFINITY)
}

#[cfg(test)]
mod tests {
    use std::sync::atomic::AtomicU64;

    use super::*;

    fn offsets(n: usize, degree: u32) -> Vec<u32> {
        (0..=n as u32).map(|i| i * degree).collect()
    }

    #[test]
    fn runs_cover_every_chunk_once_in_order() {
        for n in [1, 100, CHUNK, CHUNK + 1, 10 * CHUNK + 7, 100_000] {
            for threads in 1..=5 {
                let runs = split_chunks(&offsets(n, 10), threads);
                assert_eq!(runs.len(), threads);
                assert_eq!(runs[0].start, 0);
                assert_eq!(runs[threads - 1].end, n.div_ceil(CHUNK));
                for w in runs.windows(2) {
                    assert_eq!(w[0].end, w[1].start, "n = {n}, {threads} threads");
                }
            }
        }
    }

    #[test]
    fn runs_balance_links_to_within_a_chunk() {
        // 10⁵ agents of degree 10: 24 full chunks and one of 1696 agents.
        let n = 100_000;
        let runs = split_chunks(&offsets(n, 10), 2);
        let agents = |r: &Range<usize>| (r.end * CHUNK).min(n) - r.start * CHUNK;
        assert_eq!(runs, vec![0..12, 12..25]);
        assert!(agents(&runs[1]) - agents(&runs[0]) <= CHUNK);
        // Links concentrated in the first chunk: it gets a thread of its own.
        let mut skewed: Vec<u32> = vec![0];
        for i in 0..4 * CHUNK {
            let d = if i < CHUNK { 100 } else { 1 };
            skewed.push(skewed[i] + d);
        }
        assert_eq!(split_chunks(&skewed, 2), vec![0..1, 1..4]);
    }

    /// Runs a chooser over `steps` steps whose time is `alone` or `team` seconds (per the
    /// step index and split); returns the splits taken.
    fn choose(steps: usize, time: impl Fn(usize, Split) -> f64) -> Vec<Split> {
        let mut c = SplitChooser::default();
        (0..steps)
            .map(|k| {
                let split = c.split();
                c.record(split, time(k, split));
                split
            })
            .collect()
    }

    #[test]
    fn a_slower_team_is_dropped_after_one_comparison() {
        let splits = choose(300, |_, s| if s == Split::Team { 2.0 } else { 1.0 });
        assert!(splits[..PROBE].iter().all(|&s| s == Split::Alone));
        assert!(splits[PROBE..2 * PROBE].iter().all(|&s| s == Split::Team));
        assert!(splits[2 * PROBE..].iter().all(|&s| s == Split::Alone));
    }

    #[test]
    fn a_faster_team_keeps_running_and_is_checked_again() {
        let splits = choose(300, |_, s| if s == Split::Team { 0.6 } else { 1.0 });
        let alone = splits.iter().filter(|&&s| s == Split::Alone).count();
        // PROBE steps alone in each of the three comparisons, the rest as a team.
        assert_eq!(alone, 3 * PROBE);
        assert_eq!(
            splits[2 * PROBE..REPROBE],
            [Split::Team; REPROBE - 2 * PROBE]
        );
        // Load arriving later: the second comparison drops the team for good.
        let splits = choose(300, |k, s| match s {
            Split::Team if k >= REPROBE => 3.0,
            Split::Team => 0.6,
            Split::Alone => 1.0,
        });
        assert!(
            splits[REPROBE + 2 * PROBE..]
                .iter()
                .all(|&s| s == Split::Alone)
        );
        assert_eq!(splits[2 * PROBE], Split::Team);
    }

    #[test]
    fn one_slow_step_does_not_decide() {
        // The median of each probe: one outlier (a page fault, a preemption) is ignored.
        let splits = choose(50, |k, s| match s {
            Split::Team if k == PROBE => 50.0,
            Split::Team => 0.5,
            Split::Alone => 1.0,
        });
        assert_eq!(splits[2 * PROBE], Split::Team);
    }

    #[test]
    fn barrier_orders_writes_before_reads() {
        let threads = 3;
        let barrier = SpinBarrier::new(threads);
        let cells: Vec<AtomicU64> = (0..threads).map(|_| AtomicU64::new(0)).collect();
        std::thread::scope(|s| {
            for t in 0..threads {
                let (barrier, cells) = (&barrier, &cells);
                s.spawn(move || {
                    for round in 1..=200u64 {
                        cells[t].store(round, Ordering::Relaxed);
                        barrier.wait();
                        for c in cells {
                            assert_eq!(c.load(Ordering::Relaxed), round);
                        }
                        barrier.wait();
                    }
                });
            }
        });
    }

    #[test]
    fn a_panicking_thread_releases_the_others() {
        let barrier = SpinBarrier::new(2);
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            std::thread::scope(|s| {
                s.spawn(|| {
                    let _guard = PoisonOnPanic(&barrier);
                    panic!("worker fails");
                });
                barrier.wait();
            })
        }));
        assert!(result.is_err());
    }
}
