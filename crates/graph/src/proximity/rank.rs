//! Rows of agent ids put in ascending order branch-free: each value written at its rank,
//! counted over all lanes of a fixed-size block.

/// Writes the lanes of `keys` (distinct values below `i32::MAX`) that `dropped` (a bit per
/// lane) leaves in ascending order to the start of `out` (`M = 2N` values), each at its rank:
/// its count of smaller ones, compared branch-free over all lanes. The dropped lanes count as
/// `i32::MAX`, smaller than none, and are all written just past the others.
#[inline(always)]
pub(super) fn put_ranked<const N: usize, const M: usize>(
    keys: &[u32; N],
    dropped: u64,
    out: &mut [u32; M],
) {
    debug_assert!(N <= 32 && M == 2 * N);
    let mut lanes = [0i32; N];
    for (l, (lane, &k)) in lanes.iter_mut().zip(keys).enumerate() {
        let pad = u32::from(dropped & (1 << l) != 0).wrapping_neg() >> 1;
        *lane = (k | pad) as i32;
    }
    // `(v - k) >> 31` is `-1` when `k > v` and `0` otherwise (no overflow below `i32::MAX`):
    // plain arithmetic, which the compiler keeps in vector registers.
    let mut rank = [0i32; N];
    for &v in &lanes {
        for (r, &k) in rank.iter_mut().zip(&lanes) {
            *r -= (v - k) >> 31;
        }
    }
    for (&r, &k) in rank.iter().zip(&lanes) {
        out[r as usize & (M - 1)] = k as u32;
    }
}

/// Appends `row` (distinct agent ids) to `out` in ascending order: ranked branch-free when
/// it is at most 32 long and `small_ids` (every id below `i32::MAX`), sorted otherwise.
pub(super) fn extend_sorted(out: &mut Vec<u32>, row: &[u32], small_ids: bool) {
    fn ranked<const N: usize, const M: usize>(out: &mut Vec<u32>, row: &[u32]) {
        let mut lanes = [0u32; N];
        lanes[..row.len()].copy_from_slice(row);
        let mut sorted = [0u32; M];
        put_ranked(&lanes, !0u64 << row.len(), &mut sorted);
        out.extend_from_slice(&sorted[..row.len()]);
    }
    match row.len() {
        0..=16 if small_ids => ranked::<16, 32>(out, row),
        17..=32 if small_ids => ranked::<32, 64>(out, row),
        _ => {
            let at = out.len();
            out.extend_from_slice(row);
            out[at..].sort_unstable();
        }
    }
}
