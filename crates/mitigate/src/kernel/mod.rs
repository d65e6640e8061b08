//! Per-method kernels: the built-in local rules written over fixed-size deviation coordinates,
//! monomorphised for the simulator's hot loop.
//!
//! In deviation coordinates `z_i = x_i − p_i` the link error of paper eq.
//! formationerror_individual is `e_ij = x_i − y_j − d_ij = z_i − ζ_j` with `ζ_j = y_j − p_j`
//! the received broadcast minus `j`'s desired position, so no `d_ij` has to be stored per
//! link. A kernel sees exactly what a [`LocalRule`](crate::LocalRule) sees (its own state, the
//! received values of its neighbours and the public formation), only laid out for speed; the
//! per-agent trait stays the way to write a new method, and every kernel is checked against
//! the trait implementation of the same method in the simulator's tests.

use std::sync::Arc;

use crate::pipeline::DetectionSetup;
use crate::wmsr::WmsrVariant;

/// The fast kernel of a built-in method, returned by
/// [`Mitigation::kernel`](crate::Mitigation::kernel).
#[derive(Debug, Clone, PartialEq)]
pub enum Kernel {
    /// No mitigation: `u_i = Σ_j (z_i − ζ_j)`.
    None,
    /// Huber weights `min(1, c/‖e_ij‖)`.
    Huber {
        /// Threshold `c`.
        c: f64,
    },
    /// W-MSR trimming `f` values per side.
    Wmsr {
        /// Values trimmed per side.
        f: usize,
        /// Trimming variant.
        variant: WmsrVariant,
    },
    /// The paper's SOSH oracle: attacked neighbours replaced by `f(x_j) = γx_j + Δ(x_j)` on
    /// their true state (eq. fsecond), the others used as received. An oracle.
    SoshOracle {
        /// Gain γ.
        gamma: f64,
        /// Curvature bound M.
        m: f64,
    },
    /// The SOSH pipeline with the nominal predictor and a nominal or oracle hallucination
    /// (other predictors and the Taylor hallucinations run as per-agent rules).
    Pipeline {
        /// Detection settings (predictor, thresholds, κ, flag rule, reconnection).
        detection: Arc<DetectionSetup>,
        /// `None`: nominal rollout; `Some((γ, M))`: the oracle `f(x_j)` on true states.
        oracle: Option<(f64, f64)>,
    },
}

/// The received values `ζ_s = y_s − p_s` of one agent's neighbour slots, with the
/// neighbours' desired positions `p_s` (public, part of the formation).
pub trait Received<const D: usize> {
    /// Number of neighbour slots.
    fn degree(&self) -> usize;
    /// `ζ_s` of slot `s`.
    fn get(&self, s: usize) -> [f64; D];
    /// Desired position `p_s` of slot `s`'s neighbour.
    fn position(&self, s: usize) -> [f64; D];
}

/// The received values of `L` agents side by side, lane `l` being one agent: what each would
/// see through [`Received`], slot by slot. A kernel's [`LocalKernel::control_lanes`] does in
/// each lane the operations of its `control` in the same order, so the same bits.
pub trait ReceivedLanes<const D: usize, const L: usize> {
    /// Whether the lanes' degrees may differ: slots past a lane's degree are then padding,
    /// which a kernel must leave out (`false`: every lane has [`Self::slots`] slots).
    const PADDED: bool;
    /// Slots to visit: the largest degree of the lanes.
    fn slots(&self) -> usize;
    /// Each lane's degree.
    fn degrees(&self) -> [usize; L];
    /// `ζ_s` of slot `s` in every lane (any value in a lane's padding).
    fn get(&self, s: usize) -> [[f64; D]; L];
    /// Desired positions `p_s` of slot `s`'s neighbours in every lane.
    fn position(&self, s: usize) -> [[f64; D]; L];
}

/// Scratch reused across agents and steps so that no kernel allocates in the loop.
#[derive(Debug, Clone, Default)]
pub struct KernelScratch {
    low: Vec<i128>,
    high: Vec<i128>,
    dropped: Vec<bool>,
    keys: Vec<f64>,
}

/// A local rule in deviation coordinates: `u_i` from `z_i`, `p_i` and the received values.
pub trait LocalKernel: Sync {
    /// The consensus input `u_i` (the simulator applies `z_i ← z_i − Δt u_i`).
    fn control<const D: usize, R: Received<D>>(
        &self,
        z: &[f64; D],
        p: &[f64; D],
        received: &R,
        scratch: &mut KernelScratch,
    ) -> [f64; D];

    /// Whether [`Self::control_lanes`] is implemented for this kernel's parameters (else
    /// the simulator calls [`Self::control`] agent by agent).
    fn has_lanes(&self) -> bool {
        false
    }

    /// Whether the kernel reads its neighbours' desired positions
    /// ([`Received::position`]); a simulator may then leave them out of its layout.
    fn reads_positions(&self) -> bool {
        true
    }

    /// [`Self::control`] of `L` agents at once, each lane with the operations of `control`
    /// in the same order. Called only when [`Self::has_lanes`].
    fn control_lanes<const D: usize, const L: usize, R: ReceivedLanes<D, L>>(
        &self,
        z: &[[f64; D]; L],
        p: &[[f64; D]; L],
        received: &R,
    ) -> [[f64; D]; L] {
        let _ = (z, p, received);
        unreachable!("control_lanes without has_lanes")
    }
}

/// `u_i = Σ_j (z_i − ζ_j)`.
#[derive(Debug, Clone, Copy)]
pub struct NoneKernel;

impl LocalKernel for NoneKernel {
    #[inline]
    fn control<const D: usize, R: Received<D>>(
        &self,
        z: &[f64; D],
        _p: &[f64; D],
        received: &R,
        _scratch: &mut KernelScratch,
    ) -> [f64; D] {
        // deg·z_i − Σ_j ζ_j: one add per coordinate and link.
        let deg = received.degree();
        let mut sum = [0.0; D];
        for s in 0..deg {
            let y = received.get(s);
            for c in 0..D {
                sum[c] += y[c];
            }
        }
        std::array::from_fn(|c| deg as f64 * z[c] - sum[c])
    }

    fn has_lanes(&self) -> bool {
        true
    }

    fn reads_positions(&self) -> bool {
        false
    }

    #[inline(always)]
    fn control_lanes<const D: usize, const L: usize, R: ReceivedLanes<D, L>>(
        &self,
        z: &[[f64; D]; L],
        _p: &[[f64; D]; L],
        received: &R,
    ) -> [[f64; D]; L] {
        // One running sum per lane: `L` independent chains of additions instead of one.
        // Padding adds `+0.0`, which leaves a sum started at `+0.0` unchanged.
        let deg = received.degrees();
        let mut sum = [[0.0; D]; L];
        for s in 0..received.slots() {
            let y = received.get(s);
            for l in 0..L {
                let ok = !R::PADDED || s < deg[l];
                for c in 0..D {
                    sum[l][c] += sel(ok, y[l][c], 0.0);
                }
            }
        }
        std::array::from_fn(|l| std::array::from_fn(|c| deg[l] as f64 * z[l][c] - sum[l][c]))
    }
}

/// Huber weights `w = min(1, c/‖e‖)`, as [`crate::Huber`].
#[derive(Debug, Clone, Copy)]
pub struct HuberKernel {
    /// Threshold `c > 0`.
    pub c: f64,
}

impl LocalKernel for HuberKernel {
    #[inline]
    fn control<const D: usize, R: Received<D>>(
        &self,
        z: &[f64; D],
        _p: &[f64; D],
        received: &R,
        _scratch: &mut KernelScratch,
    ) -> [f64; D] {
        let mut u = [0.0; D];
        for s in 0..received.degree() {
            let y = received.get(s);
            let mut e = [0.0; D];
            let mut sq = 0.0;
            for c in 0..D {
                e[c] = z[c] - y[c];
                sq += e[c] * e[c];
            }
            // Inside the threshold the weight is 1 and no square root is needed.
            let w = if sq > self.c * self.c {
                self.c / sq.sqrt()
            } else {
                1.0
            };
            for c in 0..D {
                u[c] += w * e[c];
            }
        }
        u
    }

    fn has_lanes(&self) -> bool {
        true
    }

    fn reads_positions(&self) -> bool {
        false
    }

    #[inline(always)]
    fn control_lanes<const D: usize, const L: usize, R: ReceivedLanes<D, L>>(
        &self,
        z: &[[f64; D]; L],
        _p: &[[f64; D]; L],
        received: &R,
    ) -> [[f64; D]; L] {
        let deg = received.degrees();
        let c2 = self.c * self.c;
        let mut u = [[0.0; D]; L];
        for s in 0..received.slots() {
            let y = received.get(s);
            let mut e = [[0.0; D]; L];
            let mut sq = [0.0; L];
            for l in 0..L {
                // Padding: a zero link error, weight 1, adds `+0.0`.
                let ok = !R::PADDED || s < deg[l];
                for c in 0..D {
                    e[l][c] = sel(ok, z[l][c] - y[l][c], 0.0);
                    sq[l] += e[l][c] * e[l][c];
                }
            }
            // `w · e` with `w = 1` is `e`, so the weights are computed only when a lane is
            // beyond the threshold (rare once the formation has settled).
            let far = sq.map(|q| q > c2);
            let w = if far.iter().any(|&f| f) {
                std::array::from_fn(|l| sel(far[l], self.c / sq[l].sqrt(), 1.0))
            } else {
                [1.0; L]
            };
            for l in 0..L {
                for c in 0..D {
                    u[l][c] += w[l] * e[l][c];
                }
            }
        }
        u
    }
}

/// W-MSR by selection (not sorting) of the `F` extreme values, as [`crate::Wmsr`].
#[derive(Debug, Clone, Copy)]
pub struct WmsrKernel {
    /// Values trimmed per side, `≥ 1`.
    pub f: usize,
    /// Trimming variant.
    pub variant: WmsrVariant,
}

/// `if b { x } else { y }` on the bits, so that no data-dependent branch is taken.
#[inline(always)]
fn sel(b: bool, x: f64, y: f64) -> f64 {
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
const EMPTY: i128 = i128::MAX;

/// `(key, slot)` as one integer in the (value, slot) order of the trait rules (ties by slot),
/// for the `F` smallest; `slot < 2³²`, so no offered pair reaches [`EMPTY`].
#[inline(always)]
fn low_rank(key: f64, s: usize) -> i128 {
    (i128::from(total_key(key)) << 64) | (s as i128)
}

/// The same reversed, for the `F` largest: the larger `(key, slot)`, the smaller the integer.
#[inline(always)]
fn high_rank(key: f64, s: usize) -> i128 {
    (i128::from(!total_key(key)) << 64) | (i128::from(u32::MAX) - s as i128)
}

/// Inserts `x` into `kept` (ascending, `F` entries) by one compare-exchange per entry: the
/// `F` smallest offered stay, in order, whatever the data (a min/max network, no branch).
#[inline(always)]
fn insert_network(kept: &mut [i128], mut x: i128) {
    for k in kept.iter_mut() {
        let (lo, hi) = ((*k).min(x), (*k).max(x));
        *k = lo;
        x = hi;
    }
}

/// The slot a [`low_rank`] entry holds, or `none` for [`EMPTY`].
#[inline(always)]
fn low_slot(r: i128, none: usize) -> usize {
    sel_slot(r == EMPTY, none, (r as u64 & u64::from(u32::MAX)) as usize)
}

/// The slot a [`high_rank`] entry holds, or `none` for [`EMPTY`].
#[inline(always)]
fn high_slot(r: i128, none: usize) -> usize {
    let s = u64::from(u32::MAX).wrapping_sub(r as u64 & u64::from(u32::MAX)) as usize;
    sel_slot(r == EMPTY, none, s)
}

/// [`WmsrVariant`]s as constants for [`WmsrKernel::control_f1`].
const STANDARD: u8 = 0;
const TRIMMED: u8 = 1;
const DISTANCE: u8 = 2;
const RESIDUAL: u8 = 3;

impl WmsrKernel {
    /// `F = 1`, the common case, for `L` agents side by side: one pass finds each lane's
    /// extremes (per coordinate, or by rank), a second sums the kept link errors in slot
    /// order. Selection by min/max updates on the bits, so no branch depends on the data;
    /// a dropped slot adds `+0.0`, which leaves a sum started at `+0.0` unchanged (it is
    /// never `−0.0`), so the sums are those of skipping it.
    ///
    /// `V` is the variant (`STANDARD`, `TRIMMED`, `DISTANCE` or `RESIDUAL`), a constant so
    /// that each variant's loop is compiled without the others' branches.
    #[inline(always)]
    fn control_f1<const V: u8, const D: usize, const L: usize, R: ReceivedLanes<D, L>>(
        z: &[[f64; D]; L],
        p: &[[f64; D]; L],
        received: &R,
    ) -> [[f64; D]; L] {
        // Slots as `f64` (exact below 2⁵³), `−1` for none held yet: every lane's state is
        // then a row of doubles, updated by compares and selects the compiler turns into
        // vector blends.
        const NONE: f64 = -1.0;
        let deg = received.degrees();
        let slots = received.slots();
        let valid = |s: usize, l: usize| !R::PADDED || s < deg[l];
        let mut u = [[0.0; D]; L];
        match V {
            STANDARD | TRIMMED => {
                let standard = V == STANDARD;
                // Standard: only values strictly beyond the own value may go, so the search
                // starts at it; trimmed: anything may go. Strict `<` keeps the lowest slot
                // among equal minima, `>=` (once one is held) the highest among equal maxima:
                // the rules' (value, slot) order.
                let (mut lo, mut hi) = if standard {
                    (*z, *z)
                } else {
                    ([[f64::INFINITY; D]; L], [[f64::NEG_INFINITY; D]; L])
                };
                let (mut lo_s, mut hi_s) = ([[NONE; D]; L], [[NONE; D]; L]);
                for s in 0..slots {
                    let y = received.get(s);
                    let sf = s as f64;
                    for l in 0..L {
                        let ok = valid(s, l);
                        for c in 0..D {
                            let v = y[l][c];
                            let take_lo = ok & ((v < lo[l][c]) | (!standard & (lo_s[l][c] < 0.0)));
                            let take_hi = ok
                                & ((v > hi[l][c])
                                    | ((v == hi[l][c]) & (hi_s[l][c] >= 0.0))
                                    | (!standard & (hi_s[l][c] < 0.0)));
                            lo[l][c] = if take_lo { v } else { lo[l][c] };
                            lo_s[l][c] = if take_lo { sf } else { lo_s[l][c] };
                            hi[l][c] = if take_hi { v } else { hi[l][c] };
                            hi_s[l][c] = if take_hi { sf } else { hi_s[l][c] };
                        }
                    }
                }
                for s in 0..slots {
                    let y = received.get(s);
                    let sf = s as f64;
                    for l in 0..L {
                        let ok = valid(s, l);
                        for c in 0..D {
                            let keep = ok & (sf != lo_s[l][c]) & (sf != hi_s[l][c]);
                            u[l][c] += if keep { z[l][c] - y[l][c] } else { 0.0 };
                        }
                    }
                }
                if !standard {
                    for l in 0..L {
                        for c in 0..D {
                            u[l][c] = if deg[l] <= 2 { 0.0 } else { u[l][c] };
                        }
                    }
                }
            }
            _ => {
                let distance = V == DISTANCE;
                let (mut lo, mut lo_s) = ([f64::INFINITY; L], [NONE; L]);
                let (mut hi, mut hi_s) = ([f64::NEG_INFINITY; L], [NONE; L]);
                for s in 0..slots {
                    let y = received.get(s);
                    let q = if distance { received.position(s) } else { *p };
                    let sf = s as f64;
                    for l in 0..L {
                        let mut sq = 0.0;
                        for c in 0..D {
                            let v = z[l][c] - y[l][c] + (p[l][c] - q[l][c]);
                            sq += v * v;
                        }
                        let key = sq.sqrt();
                        let ok = valid(s, l);
                        let take_lo = ok & ((key < lo[l]) | (lo_s[l] < 0.0));
                        let take_hi = ok & ((key >= hi[l]) | (hi_s[l] < 0.0));
                        lo[l] = if take_lo { key } else { lo[l] };
                        lo_s[l] = if take_lo { sf } else { lo_s[l] };
                        hi[l] = if take_hi { key } else { hi[l] };
                        hi_s[l] = if take_hi { sf } else { hi_s[l] };
                    }
                }
                for s in 0..slots {
                    let y = received.get(s);
                    let sf = s as f64;
                    for l in 0..L {
                        let keep = valid(s, l) & (sf != lo_s[l]) & (sf != hi_s[l]);
                        for c in 0..D {
                            u[l][c] += if keep { z[l][c] - y[l][c] } else { 0.0 };
                        }
                    }
                }
                for l in 0..L {
                    for c in 0..D {
                        u[l][c] = if deg[l] <= 2 { 0.0 } else { u[l][c] };
                    }
                }
            }
        }
        u
    }

    /// [`Self::control_f1`] of the variant.
    #[inline(always)]
    fn lanes_f1<const D: usize, const L: usize, R: ReceivedLanes<D, L>>(
        &self,
        z: &[[f64; D]; L],
        p: &[[f64; D]; L],
        received: &R,
    ) -> [[f64; D]; L] {
        match self.variant {
            WmsrVariant::Standard => Self::control_f1::<STANDARD, D, L, R>(z, p, received),
            WmsrVariant::Trimmed => Self::control_f1::<TRIMMED, D, L, R>(z, p, received),
            WmsrVariant::Distance => Self::control_f1::<DISTANCE, D, L, R>(z, p, received),
            WmsrVariant::Residual => Self::control_f1::<RESIDUAL, D, L, R>(z, p, received),
        }
    }

    /// Marks in `scratch.dropped` the `F` smallest and `F` largest of `scratch.keys` by
    /// (value, slot) (all slots when `deg ≤ 2F`), restricted to keys below / above `pivot`
    /// when given. Two insertion networks of `F` compare-exchanges per key: `O(deg · F)`
    /// and no branch on the data.
    fn mark_extremes(&self, scratch: &mut KernelScratch, pivot: Option<f64>) {
        let KernelScratch {
            low,
            high,
            dropped,
            keys,
        } = scratch;
        let deg = keys.len();
        debug_assert!(deg <= u32::MAX as usize);
        low.clear();
        low.resize(self.f, EMPTY);
        high.clear();
        high.resize(self.f, EMPTY);
        for (s, &key) in keys.iter().enumerate() {
            let (to_low, to_high) = match pivot {
                Some(own) => (key < own, key > own),
                None => (true, true),
            };
            insert_network(low, if to_low { low_rank(key, s) } else { EMPTY });
            insert_network(high, if to_high { high_rank(key, s) } else { EMPTY });
        }
        // One slot past the end catches the empty entries.
        dropped.clear();
        dropped.resize(deg + 1, false);
        for &r in low.iter() {
            dropped[low_slot(r, deg)] = true;
        }
        for &r in high.iter() {
            dropped[high_slot(r, deg)] = true;
        }
    }
}

impl LocalKernel for WmsrKernel {
    /// Only the distance variant ranks by `‖x_i − y_j‖`, which needs `p_j`.
    fn reads_positions(&self) -> bool {
        self.variant == WmsrVariant::Distance
    }

    fn control<const D: usize, R: Received<D>>(
        &self,
        z: &[f64; D],
        p: &[f64; D],
        received: &R,
        scratch: &mut KernelScratch,
    ) -> [f64; D] {
        if self.f == 1 {
            let [u] = self.lanes_f1::<D, 1, _>(&[*z], &[*p], &OneLane(received));
            return u;
        }
        let deg = received.degree();
        let mut u = [0.0; D];
        match self.variant {
            WmsrVariant::Standard | WmsrVariant::Trimmed => {
                // Per coordinate, on the proposed values v_j = y_j + d_ij, i.e. ζ_j + p_i,
                // compared with the own value x_i = z_i + p_i: the same order as ζ_j vs z_i.
                for c in 0..D {
                    scratch.keys.clear();
                    scratch.keys.extend((0..deg).map(|s| received.get(s)[c]));
                    let pivot = (self.variant == WmsrVariant::Standard).then_some(z[c]);
                    self.mark_extremes(scratch, pivot);
                    for s in 0..deg {
                        let kept = !scratch.dropped[s];
                        u[c] += sel(kept, z[c] - received.get(s)[c], 0.0);
                    }
                }
            }
            WmsrVariant::Distance | WmsrVariant::Residual => {
                scratch.keys.clear();
                for s in 0..deg {
                    let y = received.get(s);
                    let mut sq = 0.0;
                    if self.variant == WmsrVariant::Distance {
                        // ‖x_i − y_j‖ = ‖z_i − ζ_j + p_i − p_j‖.
                        let q = received.position(s);
                        for c in 0..D {
                            let v = z[c] - y[c] + (p[c] - q[c]);
                            sq += v * v;
                        }
                    } else {
                        for c in 0..D {
                            let v = z[c] - y[c];
                            sq += v * v;
                        }
                    }
                    scratch.keys.push(sq.sqrt());
                }
                self.mark_extremes(scratch, None);
                for s in 0..deg {
                    let kept = !scratch.dropped[s];
                    let y = received.get(s);
                    for c in 0..D {
                        u[c] += sel(kept, z[c] - y[c], 0.0);
                    }
                }
            }
        }
        u
    }

    fn has_lanes(&self) -> bool {
        self.f == 1
    }

    #[inline(always)]
    fn control_lanes<const D: usize, const L: usize, R: ReceivedLanes<D, L>>(
        &self,
        z: &[[f64; D]; L],
        p: &[[f64; D]; L],
        received: &R,
    ) -> [[f64; D]; L] {
        assert!(self.f == 1, "W-MSR runs side by side for F = 1 only");
        self.lanes_f1(z, p, received)
    }
}

/// One agent's [`Received`] as a single lane.
struct OneLane<'a, R>(&'a R);

impl<const D: usize, R: Received<D>> ReceivedLanes<D, 1> for OneLane<'_, R> {
    const PADDED: bool = false;
    #[inline(always)]
    fn slots(&self) -> usize {
        self.0.degree()
    }
    #[inline(always)]
    fn degrees(&self) -> [usize; 1] {
        [self.0.degree()]
    }
    #[inline(always)]
    fn get(&self, s: usize) -> [[f64; D]; 1] {
        [self.0.get(s)]
    }
    #[inline(always)]
    fn position(&self, s: usize) -> [[f64; D]; 1] {
        [self.0.position(s)]
    }
}

/// The SOSH oracle's substitute for an attacked neighbour, in deviation coordinates:
/// `f(x_j) − p_j` with `x_j = z_j + p_j` its *true* state (eq. fsecond). Only the simulator's
/// oracle path calls it, with the ground truth.
#[inline]
pub fn hallucinate_oracle_deviation<const D: usize>(
    gamma: f64,
    m: f64,
    z_true: &[f64; D],
    p: &[f64; D],
) -> [f64; D] {
    let mut x = [0.0; D];
    for c in 0..D {
        x[c] = z_true[c] + p[c];
    }
    let mut y = [0.0; D];
    crate::hallucinate_oracle(gamma, m, &x, &mut y);
    for c in 0..D {
        y[c] -= p[c];
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Slots(Vec<[f64; 1]>);

    impl Received<1> for Slots {
        fn degree(&self) -> usize {
            self.0.len()
        }
        fn get(&self, s: usize) -> [f64; 1] {
            self.0[s]
        }
        fn position(&self, _s: usize) -> [f64; 1] {
            [0.0]
        }
    }

    fn wmsr(variant: WmsrVariant, f: usize, own: f64, values: &[f64]) -> f64 {
        let r = Slots(values.iter().map(|&v| [v]).collect());
        WmsrKernel { f, variant }.control(&[own], &[0.0], &r, &mut KernelScratch::default())[0]
    }

    #[test]
    fn standard_drops_only_values_beyond_the_own_value() {
        // Own 0; values above: 5, 1; below: −2. F = 1 drops 5 and −2, keeps 1 and 0.
        let u = wmsr(WmsrVariant::Standard, 1, 0.0, &[5.0, -2.0, 1.0, 0.0]);
        assert_eq!(u, -1.0);
        // Nothing below: only the largest above is dropped.
        let u = wmsr(WmsrVariant::Standard, 1, -10.0, &[5.0, 1.0, 2.0]);
        assert_eq!(u, (-10.0 - 1.0) + (-10.0 - 2.0));
    }

    #[test]
    fn trimmed_drops_extremes_whatever_the_own_value() {
        let u = wmsr(WmsrVariant::Trimmed, 1, -10.0, &[5.0, 1.0, 2.0]);
        assert_eq!(u, -10.0 - 2.0);
        // deg ≤ 2F: everything is dropped.
        assert_eq!(
            wmsr(WmsrVariant::Trimmed, 2, 0.0, &[1.0, 2.0, 3.0, 4.0]),
            0.0
        );
    }

    #[test]
    fn selection_equals_sorting_on_ties() {
        // Equal values: the trait rule drops by (value, slot); sums agree either way.
        let u = wmsr(
            WmsrVariant::Trimmed,
            2,
            0.0,
            &[1.0, 1.0, 1.0, 3.0, 3.0, 0.5],
        );
        assert_eq!(u, -1.0 - 1.0);
    }

    /// The selection W-MSR used before its branchless form (insertion into sorted lists,
    /// sums in straight runs): the reference the new one must match bit for bit.
    mod insertion {
        use super::*;

        fn before(a: f64, sa: usize, b: f64, sb: usize) -> bool {
            a.total_cmp(&b).then(sa.cmp(&sb)).is_lt()
        }

        fn offer(
            kept: &mut Vec<(f64, usize)>,
            f: usize,
            key: f64,
            s: usize,
            first: impl Fn((f64, usize), (f64, usize)) -> bool,
        ) {
            if kept.len() == f {
                if !first((key, s), kept[f - 1]) {
                    return;
                }
                kept.pop();
            }
            let at = kept
                .iter()
                .position(|&e| first((key, s), e))
                .unwrap_or(kept.len());
            kept.insert(at, (key, s));
        }

        fn dropped(f: usize, keys: &[f64], pivot: Option<f64>) -> Vec<bool> {
            let deg = keys.len();
            if pivot.is_none() && deg <= 2 * f {
                return vec![true; deg];
            }
            let (mut low, mut high) = (Vec::new(), Vec::new());
            for (s, &key) in keys.iter().enumerate() {
                let lo = |a: (f64, usize), b: (f64, usize)| before(a.0, a.1, b.0, b.1);
                let hi = |a: (f64, usize), b: (f64, usize)| before(b.0, b.1, a.0, a.1);
                match pivot {
                    Some(own) if key < own => offer(&mut low, f, key, s, lo),
                    Some(own) if key > own => offer(&mut high, f, key, s, hi),
                    Some(_) => {}
                    None => {
                        offer(&mut low, f, key, s, lo);
                        offer(&mut high, f, key, s, hi);
                    }
                }
            }
            let mut d = vec![false; deg];
            for &(_, s) in low.iter().chain(&high) {
                d[s] = true;
            }
            d
        }

        fn sum_skipping(deg: usize, a: usize, b: usize, term: impl Fn(usize) -> f64) -> f64 {
            let mut acc = 0.0;
            let mut s = 0;
            for skip in [a, b] {
                while s < skip.min(deg) {
                    acc += term(s);
                    s += 1;
                }
                s += usize::from(s == skip);
            }
            while s < deg {
                acc += term(s);
                s += 1;
            }
            acc
        }

        /// `F = 1` by branches on partial comparisons (which differ from the general path's
        /// total order on NaNs).
        fn f1<const D: usize>(
            variant: WmsrVariant,
            z: &[f64; D],
            p: &[f64; D],
            y: &[[f64; D]],
            q: &[[f64; D]],
        ) -> [f64; D] {
            const NONE: usize = usize::MAX;
            let deg = y.len();
            let mut u = [0.0; D];
            match variant {
                WmsrVariant::Standard | WmsrVariant::Trimmed => {
                    let standard = variant == WmsrVariant::Standard;
                    if !standard && deg <= 2 {
                        return u;
                    }
                    let (mut lo, mut hi) = if standard {
                        (*z, *z)
                    } else {
                        ([f64::INFINITY; D], [f64::NEG_INFINITY; D])
                    };
                    let (mut lo_s, mut hi_s) = ([NONE; D], [NONE; D]);
                    for (s, ys) in y.iter().enumerate() {
                        for c in 0..D {
                            let v = ys[c];
                            if v < lo[c] || (!standard && lo_s[c] == NONE) {
                                lo[c] = v;
                                lo_s[c] = s;
                            }
                            if v > hi[c]
                                || (v == hi[c] && hi_s[c] != NONE)
                                || (!standard && hi_s[c] == NONE)
                            {
                                hi[c] = v;
                                hi_s[c] = s;
                            }
                        }
                    }
                    for c in 0..D {
                        let (a, b) = (lo_s[c].min(hi_s[c]), lo_s[c].max(hi_s[c]));
                        u[c] = sum_skipping(deg, a, b, |s| z[c] - y[s][c]);
                    }
                }
                _ => {
                    if deg <= 2 {
                        return u;
                    }
                    let distance = variant == WmsrVariant::Distance;
                    let (mut lo, mut lo_s) = (f64::INFINITY, NONE);
                    let (mut hi, mut hi_s) = (f64::NEG_INFINITY, NONE);
                    for s in 0..deg {
                        let qs = if distance { q[s] } else { *p };
                        let mut sq = 0.0;
                        for c in 0..D {
                            let v = z[c] - y[s][c] + (p[c] - qs[c]);
                            sq += v * v;
                        }
                        let key = sq.sqrt();
                        if key < lo || lo_s == NONE {
                            lo = key;
                            lo_s = s;
                        }
                        if key >= hi || hi_s == NONE {
                            hi = key;
                            hi_s = s;
                        }
                    }
                    for s in 0..deg {
                        if s != lo_s && s != hi_s {
                            for c in 0..D {
                                u[c] += z[c] - y[s][c];
                            }
                        }
                    }
                }
            }
            u
        }

        pub(super) fn control<const D: usize>(
            k: &WmsrKernel,
            z: &[f64; D],
            p: &[f64; D],
            y: &[[f64; D]],
            q: &[[f64; D]],
        ) -> [f64; D] {
            if k.f == 1 {
                return f1(k.variant, z, p, y, q);
            }
            let mut u = [0.0; D];
            match k.variant {
                WmsrVariant::Standard | WmsrVariant::Trimmed => {
                    for c in 0..D {
                        let keys: Vec<f64> = y.iter().map(|v| v[c]).collect();
                        let pivot = (k.variant == WmsrVariant::Standard).then_some(z[c]);
                        for (s, d) in dropped(k.f, &keys, pivot).iter().enumerate() {
                            if !d {
                                u[c] += z[c] - y[s][c];
                            }
                        }
                    }
                }
                _ => {
                    let keys: Vec<f64> = (0..y.len())
                        .map(|s| {
                            let mut sq = 0.0;
                            for c in 0..D {
                                let qc = if k.variant == WmsrVariant::Distance {
                                    q[s][c]
                                } else {
                                    p[c]
                                };
                                let v = z[c] - y[s][c] + (p[c] - qc);
                                sq += v * v;
                            }
                            sq.sqrt()
                        })
                        .collect();
                    for (s, d) in dropped(k.f, &keys, None).iter().enumerate() {
                        if !d {
                            for c in 0..D {
                                u[c] += z[c] - y[s][c];
                            }
                        }
                    }
                }
            }
            u
        }
    }

    /// The bits of `v`, every NaN as one: neither Rust nor LLVM fixes a NaN's sign and
    /// payload, which may differ as soon as the compiler swaps the operands of an addition.
    fn bits<const D: usize>(v: [f64; D]) -> [u64; D] {
        v.map(|x| {
            if x.is_nan() {
                f64::NAN.to_bits()
            } else {
                x.to_bits()
            }
        })
    }

    /// Slots of any dimension with positions.
    struct Full<'a, const D: usize> {
        y: &'a [[f64; D]],
        q: &'a [[f64; D]],
    }

    impl<const D: usize> Received<D> for Full<'_, D> {
        fn degree(&self) -> usize {
            self.y.len()
        }
        fn get(&self, s: usize) -> [f64; D] {
            self.y[s]
        }
        fn position(&self, s: usize) -> [f64; D] {
            self.q[s]
        }
    }

    /// A small deterministic generator: values drawn from a few levels (many ties), with
    /// signed zeros, infinities and NaNs of both signs among them.
    struct Draw(u64);

    impl Draw {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            self.0
        }
        fn value(&mut self) -> f64 {
            const LEVELS: [f64; 10] = [
                -1.5,
                -0.25,
                -0.0,
                0.0,
                0.25,
                1.0,
                3.0,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::NAN,
            ];
            let r = self.next();
            match r % 16 {
                0..=9 => LEVELS[(r >> 8) as usize % 10] * if r >> 20 & 1 == 1 { -1.0 } else { 1.0 },
                _ => ((r >> 11) as f64 / (1u64 << 53) as f64) * 4.0 - 2.0,
            }
        }
    }

    fn compare_with_insertion<const D: usize>(draw: &mut Draw, special: bool) {
        let deg = (draw.next() % 14) as usize;
        let v = |d: &mut Draw| -> [f64; D] {
            std::array::from_fn(|_| {
                if special {
                    d.value()
                } else {
                    d.value().clamp(-2.0, 2.0)
                }
            })
        };
        let y: Vec<[f64; D]> = (0..deg).map(|_| v(draw)).collect();
        let q: Vec<[f64; D]> = (0..deg).map(|_| v(draw)).collect();
        let (z, p) = (v(draw), v(draw));
        let finite = [z, p]
            .iter()
            .chain(&y)
            .chain(&q)
            .all(|a| a.iter().all(|x| x.is_finite()));
        let mut scratch = KernelScratch::default();
        for variant in [
            WmsrVariant::Standard,
            WmsrVariant::Trimmed,
            WmsrVariant::Distance,
            WmsrVariant::Residual,
        ] {
            for f in 1..=4 {
                // A computed NaN key's sign is not fixed by the language, and the total order
                // of the general path ranks NaNs by sign: such keys have no reference order.
                let computed = matches!(variant, WmsrVariant::Distance | WmsrVariant::Residual);
                if computed && f > 1 && !finite {
                    continue;
                }
                let k = WmsrKernel { f, variant };
                let fast = k.control(&z, &p, &Full { y: &y, q: &q }, &mut scratch);
                let slow = insertion::control(&k, &z, &p, &y, &q);
                assert_eq!(
                    bits(fast),
                    bits(slow),
                    "{variant:?} F = {f}, z = {z:?}, p = {p:?}, y = {y:?}, q = {q:?}"
                );
            }
        }
    }

    #[test]
    fn branchless_selection_gives_the_bits_of_insertion() {
        let mut draw = Draw(0x9e37_79b9_7f4a_7c15);
        for round in 0..4000 {
            let special = round % 2 == 0;
            compare_with_insertion::<1>(&mut draw, special);
            compare_with_insertion::<2>(&mut draw, special);
            compare_with_insertion::<3>(&mut draw, special);
        }
    }

    /// `L` agents' slots side by side, padded to the largest degree with a value no lane
    /// must use.
    struct Side<'a, const D: usize, const L: usize> {
        y: [&'a [[f64; D]]; L],
    }

    impl<const D: usize, const L: usize> ReceivedLanes<D, L> for Side<'_, D, L> {
        const PADDED: bool = true;
        fn slots(&self) -> usize {
            self.y.iter().map(|y| y.len()).max().unwrap_or(0)
        }
        fn degrees(&self) -> [usize; L] {
            std::array::from_fn(|l| self.y[l].len())
        }
        fn get(&self, s: usize) -> [[f64; D]; L] {
            std::array::from_fn(|l| self.y[l].get(s).copied().unwrap_or([f64::NAN; D]))
        }
        fn position(&self, s: usize) -> [[f64; D]; L] {
            std::array::from_fn(|l| self.y[l].get(s).map_or([-7.0; D], |_| [0.5; D]))
        }
    }

    fn lanes_against_one_agent<const D: usize>(draw: &mut Draw) {
        let ys: Vec<Vec<[f64; D]>> = (0..4)
            .map(|_| {
                let deg = (draw.next() % 12) as usize;
                (0..deg)
                    .map(|_| std::array::from_fn(|_| draw.value().clamp(-2.0, 2.0)))
                    .collect()
            })
            .collect();
        let z: [[f64; D]; 4] =
            std::array::from_fn(|_| std::array::from_fn(|_| draw.value().clamp(-2.0, 2.0)));
        let p = [[0.5; D]; 4];
        let side = Side::<D, 4> {
            y: std::array::from_fn(|l| &ys[l][..]),
        };
        let mut scratch = KernelScratch::default();
        for l in 0..4 {
            let q = vec![[0.5; D]; ys[l].len()];
            let one = Full { y: &ys[l], q: &q };
            let a = NoneKernel.control_lanes(&z, &p, &side)[l];
            let b = NoneKernel.control(&z[l], &p[l], &one, &mut scratch);
            assert_eq!(bits(a), bits(b), "none");
            for c in [0.05, 1.0] {
                let h = HuberKernel { c };
                let a = h.control_lanes(&z, &p, &side)[l];
                let b = h.control(&z[l], &p[l], &one, &mut scratch);
                assert_eq!(bits(a), bits(b), "huber {c}");
            }
            for variant in [
                WmsrVariant::Standard,
                WmsrVariant::Trimmed,
                WmsrVariant::Distance,
                WmsrVariant::Residual,
            ] {
                let k = WmsrKernel { f: 1, variant };
                let a = k.control_lanes(&z, &p, &side)[l];
                let b = insertion::control(&k, &z[l], &p[l], &ys[l], &q);
                assert_eq!(bits(a), bits(b), "{variant:?}");
            }
        }
    }

    #[test]
    fn padded_lanes_give_the_bits_of_one_agent() {
        let mut draw = Draw(0x2545_f491_4f6c_dd1d);
        for _ in 0..2000 {
            lanes_against_one_agent::<1>(&mut draw);
            lanes_against_one_agent::<2>(&mut draw);
            lanes_against_one_agent::<3>(&mut draw);
        }
    }

    #[test]
    fn huber_scales_long_residuals_to_c() {
        struct Two;
        impl Received<2> for Two {
            fn degree(&self) -> usize {
                1
            }
            fn get(&self, _s: usize) -> [f64; 2] {
                [3.0, 4.0]
            }
            fn position(&self, _s: usize) -> [f64; 2] {
                [0.0, 0.0]
            }
        }
        let u = HuberKernel { c: 1.0 }.control(
            &[0.0, 0.0],
            &[0.0, 0.0],
            &Two,
            &mut KernelScratch::default(),
        );
        assert!((u[0] + 0.6).abs() < 1e-15 && (u[1] + 0.8).abs() < 1e-15);
    }
}
