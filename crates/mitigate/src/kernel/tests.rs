//! Tests of the kernels: selection against sorting and insertion, lanes against one agent,
//! closed forms, same bits.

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
