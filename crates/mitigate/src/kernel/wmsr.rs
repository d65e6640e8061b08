//! [`WmsrKernel`]: W-MSR by selection (not sorting) of the extreme values.

use super::select::{EMPTY, high_rank, high_slot, insert_network, low_rank, low_slot, sel};
use super::traits::{KernelScratch, LocalKernel, Received, ReceivedLanes};
use crate::trimming::WmsrVariant;

/// W-MSR by selection (not sorting) of the `F` extreme values, as [`crate::Wmsr`].
#[derive(Debug, Clone, Copy)]
pub struct WmsrKernel {
    /// Values trimmed per side, `≥ 1`.
    pub f: usize,
    /// Trimming variant.
    pub variant: WmsrVariant,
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
        match V {
            STANDARD | TRIMMED => Self::f1_per_coordinate::<V, D, L, R>(z, received),
            _ => Self::f1_by_rank::<V, D, L, R>(z, p, received),
        }
    }

    /// [`Self::control_f1`] of the standard and trimmed variants: per coordinate, the lowest
    /// and highest values are dropped.
    #[inline(always)]
    fn f1_per_coordinate<const V: u8, const D: usize, const L: usize, R: ReceivedLanes<D, L>>(
        z: &[[f64; D]; L],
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
        u
    }

    /// [`Self::control_f1`] of the distance and residual variants: per neighbour, the slots
    /// of the smallest and largest rank are dropped.
    #[inline(always)]
    fn f1_by_rank<const V: u8, const D: usize, const L: usize, R: ReceivedLanes<D, L>>(
        z: &[[f64; D]; L],
        p: &[[f64; D]; L],
        received: &R,
    ) -> [[f64; D]; L] {
        // Slots as `f64`, `−1` for none held yet, as in [`Self::f1_per_coordinate`].
        const NONE: f64 = -1.0;
        let deg = received.degrees();
        let slots = received.slots();
        let valid = |s: usize, l: usize| !R::PADDED || s < deg[l];
        let mut u = [[0.0; D]; L];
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

    /// Its min/max networks and comparisons run side by side in wide registers.
    fn vectorizes(&self) -> bool {
        true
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
