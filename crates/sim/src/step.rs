//! What the kernels' trial loops share ([`crate::kernel`] and [`crate::kernel::pipeline`]):
//! how a step uses the thread pool, its fixed chunks, the chunked formation error `V[k]`,
//! the attack memory's record of honest broadcasts, the read-only view of states
//! ([`StateView`]) and flat-to-array conversion.

use std::ops::Range;

use rayon::prelude::*;

use crate::attack::AttackMemory;

/// How one trial's steps use the thread pool.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Parallelism {
    /// Every step on the calling thread.
    Serial,
    /// The agents split across the threads of the current rayon pool: in the built-in
    /// kernels a team of that many threads that stays together for the whole trial, each
    /// updating its own block of chunks at every step; in the pipeline each step's chunks
    /// handed to the pool.
    Agents,
}

/// Read-only access to agents' states `z_i`, plain or held in a team's blocks.
pub(crate) trait StateView<const D: usize>: Sync {
    /// Agent `i`'s state.
    fn at(&self, i: usize) -> [f64; D];
    /// The states of agents `range`, in order.
    fn states(&self, range: Range<usize>) -> impl ExactSizeIterator<Item = [f64; D]>;
    /// Replaces `out` by a copy of every state.
    fn copy_into(&self, out: &mut Vec<[f64; D]>);
    /// The states as one array, when they are held as one.
    fn as_slice(&self) -> Option<&[[f64; D]]> {
        None
    }
}

impl<const D: usize> StateView<D> for [[f64; D]] {
    #[inline(always)]
    fn at(&self, i: usize) -> [f64; D] {
        self[i]
    }
    #[inline(always)]
    fn states(&self, range: Range<usize>) -> impl ExactSizeIterator<Item = [f64; D]> {
        self[range].iter().copied()
    }
    fn copy_into(&self, out: &mut Vec<[f64; D]>) {
        out.clear();
        out.extend_from_slice(self);
    }
    #[inline(always)]
    fn as_slice(&self) -> Option<&[[f64; D]]> {
        Some(self)
    }
}

/// Agents per chunk: the unit of the agent-parallel split and of the `V[k]` reduction. Fixed,
/// so sums are taken in the same order for any thread count.
pub const CHUNK: usize = 4096;

/// Keeps step `k`'s honest broadcasts (absolute coordinates) of the attacked agents when the
/// attack's memory wants them; `buf` holds one value per attacked agent.
pub(crate) fn record_memory<const D: usize, H: StateView<D> + ?Sized>(
    memory: &mut AttackMemory,
    k: usize,
    attacked: &[usize],
    honest: &H,
    p: &[[f64; D]],
    buf: &mut [[f64; D]],
) {
    if !memory.wants(k) {
        return;
    }
    for (b, &a) in buf.iter_mut().zip(attacked) {
        let h = honest.at(a);
        *b = std::array::from_fn(|c| h[c] + p[a][c]);
    }
    memory.record(k, |a| {
        &buf[attacked.binary_search(&a).expect("attacked agent")][..]
    });
}

pub(crate) fn to_arrays<const D: usize>(flat: &[f64]) -> Vec<[f64; D]> {
    flat.chunks_exact(D)
        .map(|c| std::array::from_fn(|k| c[k]))
        .collect()
}

/// `V[k] = ½ N Σ_i ‖z_i − z̄‖²` (the paper's formation error, as
/// [`crate::formation_error`]), reduced over fixed chunks in order.
pub(crate) fn formation_error_chunked<const D: usize>(
    z: &[[f64; D]],
    sums: &mut [[f64; D]],
    partial: &mut [f64],
    par: Parallelism,
) -> f64 {
    let n = z.len();
    if n <= CHUNK {
        return formation_error_one_chunk(z);
    }
    match par {
        Parallelism::Serial => {
            for (s, c) in sums.iter_mut().zip(z.chunks(CHUNK)) {
                *s = chunk_sum(c);
            }
        }
        Parallelism::Agents => sums
            .par_iter_mut()
            .zip(z.par_chunks(CHUNK))
            .for_each(|(s, c)| *s = chunk_sum(c)),
    }
    formation_error_from_sums(z, sums, partial, par)
}

/// `Σ_i z_i` over one chunk, in agent order from `0.0`: the first pass of `V[k]`.
pub(crate) fn chunk_sum<const D: usize>(c: &[[f64; D]]) -> [f64; D] {
    let mut s = [0.0; D];
    for zi in c {
        for k in 0..D {
            s[k] += zi[k];
        }
    }
    s
}

/// [`formation_error_chunked`] given its first pass, the [`chunk_sum`] of every chunk of `z`
/// (a kernel adds up the states as it writes them, which saves a pass over memory).
pub(crate) fn formation_error_from_sums<const D: usize>(
    z: &[[f64; D]],
    sums: &[[f64; D]],
    partial: &mut [f64],
    par: Parallelism,
) -> f64 {
    let mean = mean_from_sums(sums, z.len());
    match par {
        Parallelism::Agents if sums.len() > 1 => partial
            .par_iter_mut()
            .zip(z.par_chunks(CHUNK))
            .for_each(|(s, c)| *s = chunk_sq(c.iter().copied(), &mean)),
        _ => {
            for (s, c) in partial.iter_mut().zip(z.chunks(CHUNK)) {
                *s = chunk_sq(c.iter().copied(), &mean);
            }
        }
    }
    formation_error_from_partials(z.len(), partial)
}

/// The mean state `z̄` of `n` agents from their [`chunk_sum`]s, added in chunk order.
pub(crate) fn mean_from_sums<const D: usize>(sums: &[[f64; D]], n: usize) -> [f64; D] {
    let mut mean = [0.0; D];
    for s in sums.iter() {
        for k in 0..D {
            mean[k] += s[k];
        }
    }
    for m in mean.iter_mut() {
        *m /= n as f64;
    }
    mean
}

/// `Σ_i ‖z_i − z̄‖²` over one chunk, in agent order from `0.0`: the second pass of `V[k]`.
#[inline]
pub(crate) fn chunk_sq<const D: usize>(
    c: impl IntoIterator<Item = [f64; D]>,
    mean: &[f64; D],
) -> f64 {
    let mut s = 0.0;
    for zi in c {
        for k in 0..D {
            let w = zi[k] - mean[k];
            s += w * w;
        }
    }
    s
}

/// `V[k] = ½ N Σ` of the per-chunk [`chunk_sq`]s, added in chunk order.
pub(crate) fn formation_error_from_partials(n: usize, partial: &[f64]) -> f64 {
    0.5 * n as f64 * partial.iter().sum::<f64>()
}

/// [`formation_error_chunked`] of at most one chunk, with the same operations in the same
/// order (so the same bits) but none of the per-chunk bookkeeping: small graphs compute it
/// every step.
#[inline]
fn formation_error_one_chunk<const D: usize>(z: &[[f64; D]]) -> f64 {
    let n = z.len();
    let mut s = [0.0; D];
    for zi in z {
        for k in 0..D {
            s[k] += zi[k];
        }
    }
    let mut mean = [0.0; D];
    for k in 0..D {
        mean[k] += s[k];
        mean[k] /= n as f64;
    }
    let mut sq = 0.0;
    for zi in z {
        for k in 0..D {
            let w = zi[k] - mean[k];
            sq += w * w;
        }
    }
    0.5 * n as f64 * [sq].iter().sum::<f64>()
}
