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

/// Scratch reused across agents and steps so that no kernel allocates in the loop.
#[derive(Debug, Clone, Default)]
pub struct KernelScratch {
    low: Vec<(f64, usize)>,
    high: Vec<(f64, usize)>,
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
}

/// W-MSR by selection (not sorting) of the `F` extreme values, as [`crate::Wmsr`].
#[derive(Debug, Clone, Copy)]
pub struct WmsrKernel {
    /// Values trimmed per side, `≥ 1`.
    pub f: usize,
    /// Trimming variant.
    pub variant: WmsrVariant,
}

/// Whether `(a, sa)` orders before `(b, sb)`: by value, ties by slot (the trait rule's order).
#[inline]
fn before(a: f64, sa: usize, b: f64, sb: usize) -> bool {
    a.total_cmp(&b).then(sa.cmp(&sb)).is_lt()
}

/// Keeps in `kept` the `f` pairs ranked first by `first` among the `(key, slot)` pairs
/// offered, best first, by insertion: `O(deg · f)`, which beats sorting for the small `F`
/// W-MSR is used with.
#[inline]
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

/// The `f` smallest pairs.
#[inline]
fn offer_low(low: &mut Vec<(f64, usize)>, f: usize, key: f64, s: usize) {
    offer(low, f, key, s, |a, b| before(a.0, a.1, b.0, b.1));
}

/// The `f` largest pairs.
#[inline]
fn offer_high(high: &mut Vec<(f64, usize)>, f: usize, key: f64, s: usize) {
    offer(high, f, key, s, |a, b| before(b.0, b.1, a.0, a.1));
}

/// `Σ term(s)` over the slots `s < deg` except `a` and `b` (`a ≤ b`; `usize::MAX` skips
/// nothing), added in slot order from `0.0`: the same operations as testing every slot, in
/// straight runs between the two dropped ones.
#[inline(always)]
fn sum_skipping(deg: usize, a: usize, b: usize, term: impl Fn(usize) -> f64) -> f64 {
    let mut acc = 0.0;
    let mut s = 0;
    for skip in [a, b] {
        while s < skip.min(deg) {
            acc += term(s);
            s += 1;
        }
        // `a == b` drops one slot.
        s += usize::from(s == skip);
    }
    while s < deg {
        acc += term(s);
        s += 1;
    }
    acc
}

/// [`WmsrVariant`]s as constants for [`WmsrKernel::control_f1`].
const STANDARD: u8 = 0;
const TRIMMED: u8 = 1;
const DISTANCE: u8 = 2;
const RESIDUAL: u8 = 3;

impl WmsrKernel {
    /// `F = 1`, the common case: one pass finds the extremes (per coordinate, or by rank),
    /// a second sums the kept link errors in slot order.
    ///
    /// `V` is the variant (`STANDARD`, `TRIMMED`, `DISTANCE` or `RESIDUAL`), a constant so
    /// that each variant's loop is compiled without the others' branches.
    #[inline]
    fn control_f1<const V: u8, const D: usize, R: Received<D>>(
        z: &[f64; D],
        p: &[f64; D],
        received: &R,
    ) -> [f64; D] {
        const NONE: usize = usize::MAX;
        let deg = received.degree();
        let mut u = [0.0; D];
        match V {
            STANDARD | TRIMMED => {
                let standard = V == STANDARD;
                if !standard && deg <= 2 {
                    return u;
                }
                // Standard: only values strictly beyond the own value may go, so the search
                // starts at it; trimmed: anything may go. Strict `<` keeps the lowest slot
                // among equal minima, `>=` (once one is held) the highest among equal maxima:
                // the rules' (value, slot) order.
                let (mut lo, mut hi) = if standard {
                    (*z, *z)
                } else {
                    ([f64::INFINITY; D], [f64::NEG_INFINITY; D])
                };
                let (mut lo_s, mut hi_s) = ([NONE; D], [NONE; D]);
                for s in 0..deg {
                    let y = received.get(s);
                    for c in 0..D {
                        let v = y[c];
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
                    u[c] = sum_skipping(deg, a, b, |s| z[c] - received.get(s)[c]);
                }
            }
            _ => {
                if deg <= 2 {
                    return u;
                }
                let distance = V == DISTANCE;
                let (mut lo, mut lo_s) = (f64::INFINITY, NONE);
                let (mut hi, mut hi_s) = (f64::NEG_INFINITY, NONE);
                for s in 0..deg {
                    let y = received.get(s);
                    let q = if distance { received.position(s) } else { *p };
                    let mut sq = 0.0;
                    for c in 0..D {
                        let v = z[c] - y[c] + (p[c] - q[c]);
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
                        let y = received.get(s);
                        for c in 0..D {
                            u[c] += z[c] - y[c];
                        }
                    }
                }
            }
        }
        u
    }

    /// Marks in `scratch.dropped` the `F` smallest and `F` largest of `scratch.keys` (all
    /// slots when `deg ≤ 2F`), restricted to keys below / above `pivot` when given.
    fn mark_extremes(&self, scratch: &mut KernelScratch, pivot: Option<f64>) {
        let KernelScratch {
            low,
            high,
            dropped,
            keys,
        } = scratch;
        let deg = keys.len();
        dropped.clear();
        if pivot.is_none() && deg <= 2 * self.f {
            dropped.resize(deg, true);
            return;
        }
        dropped.resize(deg, false);
        low.clear();
        high.clear();
        for (s, &key) in keys.iter().enumerate() {
            match pivot {
                Some(own) if key < own => offer_low(low, self.f, key, s),
                Some(own) if key > own => offer_high(high, self.f, key, s),
                Some(_) => {}
                None => {
                    offer_low(low, self.f, key, s);
                    offer_high(high, self.f, key, s);
                }
            }
        }
        for &(_, s) in low.iter().chain(high.iter()) {
            dropped[s] = true;
        }
    }
}

impl LocalKernel for WmsrKernel {
    fn control<const D: usize, R: Received<D>>(
        &self,
        z: &[f64; D],
        p: &[f64; D],
        received: &R,
        scratch: &mut KernelScratch,
    ) -> [f64; D] {
        if self.f == 1 {
            return match self.variant {
                WmsrVariant::Standard => Self::control_f1::<STANDARD, D, R>(z, p, received),
                WmsrVariant::Trimmed => Self::control_f1::<TRIMMED, D, R>(z, p, received),
                WmsrVariant::Distance => Self::control_f1::<DISTANCE, D, R>(z, p, received),
                WmsrVariant::Residual => Self::control_f1::<RESIDUAL, D, R>(z, p, received),
            };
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
                        if !scratch.dropped[s] {
                            u[c] += z[c] - received.get(s)[c];
                        }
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
                    if !scratch.dropped[s] {
                        let y = received.get(s);
                        for c in 0..D {
                            u[c] += z[c] - y[c];
                        }
                    }
                }
            }
        }
        u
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
