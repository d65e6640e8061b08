//! Branch-free selects and the insertion network that W-MSR's kernel selects extremes with.

/// `if b { x } else { y }` on the bits, so that no data-dependent branch is taken.
#[inline(always)]
pub(super) fn sel(b: bool, x: f64, y: f64) -> f64 {
    let m = 0u64.wrapping_sub(u64::from(b));
    f64::from_bits((x.to_bits() & m) | (y.to_bits() & !m))
}

/// `if b { x } else { y }` for slots, without a branch.
#[inline(always)]
fn sel_slot(b: bool, x: usize, y: usize) -> usize {
    let m = 0usize.wrapping_sub(usize::from(b));
    (x & m) | (y & !m)
}

/// `f64::total_cmp` as an integer order: `total_key(a) < total_key(b)` iff `a` orders
/// before `b`.
#[inline(always)]
fn total_key(x: f64) -> i64 {
    let b = x.to_bits() as i64;
    b ^ (((b >> 63) as u64) >> 1) as i64
}

/// A slot that is not in a selection network: orders after every offered `(key, slot)`.
pub(super) const EMPTY: i128 = i128::MAX;

/// `(key, slot)` as one integer in the (value, slot) order of the trait rules (ties by slot),
/// for the `F` smallest; `slot < 2³²`, so no offered pair reaches [`EMPTY`].
#[inline(always)]
pub(super) fn low_rank(key: f64, s: usize) -> i128 {
    (i128::from(total_key(key)) << 64) | (s as i128)
}

/// The same reversed, for the `F` largest: the larger `(key, slot)`, the smaller the integer.
#[inline(always)]
pub(super) fn high_rank(key: f64, s: usize) -> i128 {
    (i128::from(!total_key(key)) << 64) | (i128::from(u32::MAX) - s as i128)
}

/// Inserts `x` into `kept` (ascending, `F` entries) by one compare-exchange per entry: the
/// `F` smallest offered stay, in order, whatever the data (a min/max network, no branch).
#[inline(always)]
pub(super) fn insert_network(kept: &mut [i128], mut x: i128) {
    for k in kept.iter_mut() {
        let (lo, hi) = ((*k).min(x), (*k).max(x));
        *k = lo;
        x = hi;
    }
}

/// The slot a [`low_rank`] entry holds, or `none` for [`EMPTY`].
#[inline(always)]
pub(super) fn low_slot(r: i128, none: usize) -> usize {
    sel_slot(r == EMPTY, none, (r as u64 & u64::from(u32::MAX)) as usize)
}

/// The slot a [`high_rank`] entry holds, or `none` for [`EMPTY`].
#[inline(always)]
pub(super) fn high_slot(r: i128, none: usize) -> usize {
    let s = u64::from(u32::MAX).wrapping_sub(r as u64 & u64::from(u32::MAX)) as usize;
    sel_slot(r == EMPTY, none, s)
}
