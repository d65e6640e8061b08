//! Predictors `x̂_j[k]` of a neighbour's next broadcast (the `x̂_j` of eq. residual).
//!
//! - [`nominal_predict`]: `j`'s nominal consensus update computed from the values agent `i`
//!   holds for `j` and for `j`'s neighbours. On a sparse graph `i` does not see all of `j`'s
//!   neighbours; their terms are taken as zero, i.e. as if they were already in formation
//!   with `j` — exact once the formation has formed, a model error during transients (which
//!   the calibration absorbs into `σ`).
//! - [`TaylorFit`]: polynomial (Taylor) extrapolation of order `p` from `j`'s last `W`
//!   values, by least squares; order 1 is constant velocity, order 2 constant acceleration
//!   (the introduction's second-order prediction). With `W = p + 1` it is the backward
//!   finite-difference formula (`x̂ = 2y₁ − y₂` and `x̂ = 3y₁ − 3y₂ + y₃`). It is exact on
//!   polynomials of degree `≤ p` and, because its weights sum to one, translation-equivariant.

use crate::error::DetectError;

/// The last `capacity` vectors of a signal, oldest first.
#[derive(Debug, Clone, PartialEq)]
pub struct History {
    dim: usize,
    capacity: usize,
    data: Vec<f64>,
}

impl History {
    /// An empty history of `dim`-vectors keeping at most `capacity ≥ 1` of them.
    pub fn new(dim: usize, capacity: usize) -> Self {
        Self {
            dim,
            capacity: capacity.max(1),
            data: Vec::with_capacity(dim * capacity.max(1)),
        }
    }

    /// Appends `v`, dropping the oldest vector when full.
    ///
    /// # Panics
    /// If `v.len() != dim`.
    pub fn push(&mut self, v: &[f64]) {
        assert_eq!(v.len(), self.dim, "history dimension");
        if self.len() == self.capacity {
            self.data.drain(..self.dim);
        }
        self.data.extend_from_slice(v);
    }

    /// Number of vectors held.
    pub fn len(&self) -> usize {
        self.data.len() / self.dim.max(1)
    }

    /// Whether nothing is held.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Vector dimension.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The vector `age` steps back (`0` = newest).
    ///
    /// # Panics
    /// If `age >= self.len()`.
    pub fn back(&self, age: usize) -> &[f64] {
        let i = self.len() - 1 - age;
        &self.data[i * self.dim..(i + 1) * self.dim]
    }

    /// The newest `w` vectors, oldest first, flattened; `None` when fewer are held.
    pub fn window(&self, w: usize) -> Option<&[f64]> {
        let len = self.len();
        (w <= len).then(|| &self.data[(len - w) * self.dim..])
    }

    /// Forgets everything.
    pub fn clear(&mut self) {
        self.data.clear();
    }
}

/// Nominal-model prediction of `j`'s next value (paper, Simulation Setup dynamics):
/// `x̂_j = b_j − Δt Σ_{l∈N_j} (b_j − b_l − d_jl)`, where `b` are the values agent `i` holds
/// (received broadcasts, its own state, or hallucinated values) and `seen` yields
/// `(b_l, d_jl)` for the neighbours `l` of `j` that `i` can see. Unseen neighbours contribute
/// zero (assumed in formation with `j`).
pub fn nominal_predict<'a>(
    prev_j: &[f64],
    seen: impl IntoIterator<Item = (&'a [f64], &'a [f64])>,
    dt: f64,
    out: &mut [f64],
) {
    // The input sum is accumulated in `out` itself: no allocation per link and step.
    out.iter_mut().for_each(|o| *o = 0.0);
    for (b_l, d_jl) in seen {
        for c in 0..prev_j.len() {
            out[c] += prev_j[c] - b_l[c] - d_jl[c];
        }
    }
    for c in 0..prev_j.len() {
        out[c] = prev_j[c] - dt * out[c];
    }
}

/// Least-squares polynomial extrapolation of order `p` over a window of `W` samples.
///
/// Samples are taken at times `t = −(W−1), …, −1, 0` (newest at `0`); the fitted polynomial
/// `Σ_c a_c t^c` is then evaluated ahead, at `t = h`.
#[derive(Debug, Clone, PartialEq)]
pub struct TaylorFit {
    order: usize,
    window: usize,
    /// Pseudo-inverse `(VᵀV)⁻¹Vᵀ`, `(order+1) × window`, row-major.
    pinv: Vec<f64>,
    /// Weights of the one-step-ahead prediction, oldest sample first.
    ahead1: Vec<f64>,
}

/// Largest supported order.
pub const MAX_ORDER: usize = 3;
/// Largest supported window.
pub const MAX_WINDOW: usize = 64;

impl TaylorFit {
    /// Order `1 ≤ p ≤ 3` over a window `p + 1 ≤ W ≤ 64`.
    pub fn new(order: usize, window: usize) -> Result<Self, DetectError> {
        if !(1..=MAX_ORDER).contains(&order) {
            return Err(DetectError::out_of_range(
                "order",
                format!("in 1..={MAX_ORDER}"),
                order as f64,
            ));
        }
        if window < order + 1 || window > MAX_WINDOW {
            return Err(DetectError::out_of_range(
                "window",
                format!("in {}..={MAX_WINDOW} for order {order}", order + 1),
                window as f64,
            ));
        }
        let q = order + 1;
        let t = |s: usize| s as f64 - (window - 1) as f64;
        // Normal matrix M = VᵀV, with V[s][c] = t_s^c.
        let mut m = vec![0.0; q * q];
        for s in 0..window {
            for a in 0..q {
                for b in 0..q {
                    m[a * q + b] += t(s).powi((a + b) as i32);
                }
            }
        }
        let inv = invert(&m, q);
        let mut pinv = vec![0.0; q * window];
        for c in 0..q {
            for s in 0..window {
                pinv[c * window + s] = (0..q).map(|b| inv[c * q + b] * t(s).powi(b as i32)).sum();
            }
        }
        let mut fit = Self {
            order,
            window,
            pinv,
            ahead1: Vec::new(),
        };
        fit.ahead1 = fit.weights(1.0);
        Ok(fit)
    }

    /// Polynomial order `p`.
    pub fn order(&self) -> usize {
        self.order
    }

    /// Window `W`.
    pub fn window(&self) -> usize {
        self.window
    }

    /// Weights `w_s` such that the value `h` steps ahead is `Σ_s w_s y_s` (oldest first).
    /// They sum to one (up to round-off) for every `h`.
    pub fn weights(&self, h: f64) -> Vec<f64> {
        (0..self.window)
            .map(|s| {
                (0..=self.order)
                    .map(|c| h.powi(c as i32) * self.pinv[c * self.window + s])
                    .sum()
            })
            .collect()
    }

    /// One-step-ahead prediction from the newest `W` values of `history`; `false` (and `out`
    /// untouched) when the history is shorter than the window.
    pub fn predict(&self, history: &History, out: &mut [f64]) -> bool {
        let Some(win) = history.window(self.window) else {
            return false;
        };
        combine(&self.ahead1, win, out);
        true
    }

    /// Polynomial coefficients `a_c` (coefficient-major, `(p+1)·dim` values) fitted to the
    /// newest `W` values of `history`, time `0` at the newest; `None` when too short.
    pub fn coefficients(&self, history: &History) -> Option<Vec<f64>> {
        let win = history.window(self.window)?;
        let dim = history.dim();
        let mut coef = vec![0.0; (self.order + 1) * dim];
        for c in 0..=self.order {
            combine(
                &self.pinv[c * self.window..(c + 1) * self.window],
                win,
                &mut coef[c * dim..(c + 1) * dim],
            );
        }
        Some(coef)
    }

    /// Evaluates fitted coefficients at time `h` (steps after the newest sample).
    pub fn evaluate(coef: &[f64], h: f64, out: &mut [f64]) {
        let dim = out.len();
        out.iter_mut().for_each(|o| *o = 0.0);
        let mut p = 1.0;
        for c in 0..coef.len() / dim {
            for (d, o) in out.iter_mut().enumerate() {
                *o += p * coef[c * dim + d];
            }
            p *= h;
        }
    }
}

/// `out = Σ_s w_s · win[s]` for a flattened window of `out.len()`-vectors.
fn combine(w: &[f64], win: &[f64], out: &mut [f64]) {
    let dim = out.len();
    out.iter_mut().for_each(|o| *o = 0.0);
    for (s, ws) in w.iter().enumerate() {
        for (d, o) in out.iter_mut().enumerate() {
            *o += ws * win[s * dim + d];
        }
    }
}

/// Gauss–Jordan inverse of a small symmetric positive-definite `q × q` matrix.
fn invert(m: &[f64], q: usize) -> Vec<f64> {
    let mut a = m.to_vec();
    let mut inv = vec![0.0; q * q];
    for i in 0..q {
        inv[i * q + i] = 1.0;
    }
    for col in 0..q {
        let piv = (col..q)
            .max_by(|&x, &y| a[x * q + col].abs().total_cmp(&a[y * q + col].abs()))
            .unwrap_or(col);
        for c in 0..q {
            a.swap(col * q + c, piv * q + c);
            inv.swap(col * q + c, piv * q + c);
        }
        let p = a[col * q + col];
        for c in 0..q {
            a[col * q + c] /= p;
            inv[col * q + c] /= p;
        }
        for r in 0..q {
            if r != col {
                let f = a[r * q + col];
                for c in 0..q {
                    a[r * q + c] -= f * a[col * q + c];
                    inv[r * q + c] -= f * inv[col * q + c];
                }
            }
        }
    }
    inv
}

/// Which predictor an agent uses for its residuals.
#[derive(Debug, Clone, PartialEq)]
pub enum Predictor {
    /// The nominal consensus model ([`nominal_predict`]).
    Nominal,
    /// Taylor extrapolation ([`TaylorFit`]).
    Taylor(TaylorFit),
}

impl Predictor {
    /// Values of `j` needed before the first prediction (1 for nominal, `W` for Taylor).
    pub fn min_history(&self) -> usize {
        match self {
            Predictor::Nominal => 1,
            Predictor::Taylor(t) => t.window(),
        }
    }

    /// Name used in configs, files and tables: `nominal`, `taylor1`, `taylor2`, ...
    pub fn name(&self) -> String {
        match self {
            Predictor::Nominal => "nominal".into(),
            Predictor::Taylor(t) => format!("taylor{}", t.order()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// History of `t ↦ poly(t)` in 2-D for t = 0..n, second coordinate scaled by −2.
    fn history_of(poly: impl Fn(f64) -> f64, n: usize, cap: usize) -> History {
        let mut h = History::new(2, cap);
        for t in 0..n {
            let v = poly(t as f64);
            h.push(&[v, -2.0 * v]);
        }
        h
    }

    fn predicts(order: usize, window: usize, poly: impl Fn(f64) -> f64 + Copy) -> f64 {
        let fit = TaylorFit::new(order, window).unwrap();
        let h = history_of(poly, 10, 16);
        let mut out = [0.0; 2];
        assert!(fit.predict(&h, &mut out));
        let want = poly(10.0);
        (out[0] - want).abs().max((out[1] + 2.0 * want).abs())
    }

    #[test]
    fn finite_difference_weights_for_minimal_windows() {
        let w1 = TaylorFit::new(1, 2).unwrap().weights(1.0);
        assert!(
            (w1[0] + 1.0).abs() < 1e-12 && (w1[1] - 2.0).abs() < 1e-12,
            "{w1:?}"
        );
        let w2 = TaylorFit::new(2, 3).unwrap().weights(1.0);
        let want = [1.0, -3.0, 3.0];
        assert!(
            w2.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-10),
            "{w2:?}"
        );
    }

    #[test]
    fn first_order_is_exact_on_lines_only() {
        let line = |t: f64| 0.7 - 0.3 * t;
        let quad = |t: f64| 0.7 - 0.3 * t + 0.05 * t * t;
        for w in [2, 3, 6] {
            assert!(predicts(1, w, line) < 1e-10, "w = {w}");
            assert!(predicts(1, w, quad) > 1e-3, "w = {w}");
        }
    }

    #[test]
    fn second_order_is_exact_on_quadratics_only() {
        let quad = |t: f64| 0.7 - 0.3 * t + 0.05 * t * t;
        let cubic = |t: f64| quad(t) + 0.01 * t * t * t;
        for w in [3, 4, 8] {
            assert!(predicts(2, w, quad) < 1e-9, "w = {w}");
            assert!(predicts(2, w, cubic) > 1e-3, "w = {w}");
        }
        // Second order with W = 3 on the cubic misses by exactly the third difference 6·0.01
        // (times 2 in the second coordinate).
        assert!((predicts(2, 3, cubic) - 0.12).abs() < 1e-9);
    }

    #[test]
    fn coefficients_recover_value_velocity_and_curvature() {
        let fit = TaylorFit::new(2, 5).unwrap();
        let h = history_of(|t| 1.0 + 2.0 * t + 0.5 * t * t, 7, 8);
        let coef = fit.coefficients(&h).unwrap();
        // Time 0 is t = 6: value 1 + 12 + 18 = 31, velocity 2 + 6 = 8, half-acceleration 0.5.
        for (got, want) in [coef[0], coef[2], coef[4]].iter().zip([31.0, 8.0, 0.5]) {
            assert!((got - want).abs() < 1e-8, "{coef:?}");
        }
        let mut out = [0.0; 2];
        TaylorFit::evaluate(&coef, 3.0, &mut out);
        let want = 1.0 + 2.0 * 9.0 + 0.5 * 81.0;
        assert!((out[0] - want).abs() < 1e-8 && (out[1] + 2.0 * want).abs() < 1e-8);
    }

    #[test]
    fn weights_sum_to_one() {
        for (p, w) in [(1, 2), (2, 3), (2, 10), (3, 7)] {
            let fit = TaylorFit::new(p, w).unwrap();
            for h in [1.0, 5.0] {
                let s: f64 = fit.weights(h).iter().sum();
                assert!((s - 1.0).abs() < 1e-9, "p={p} w={w} h={h}: {s}");
            }
        }
    }

    #[test]
    fn nominal_prediction_is_the_consensus_update_and_skips_unseen() {
        let mut out = [0.0; 2];
        let (b1, d1) = ([1.0, 0.0], [0.0, 0.0]);
        let (b2, d2) = ([0.0, 2.0], [0.5, 0.0]);
        nominal_predict(
            &[0.0, 0.0],
            [(&b1[..], &d1[..]), (&b2[..], &d2[..])],
            0.1,
            &mut out,
        );
        // u = (0−1−0, 0−0−0) + (0−0−0.5, 0−2−0) = (−1.5, −2); x̂ = −0.1·u
        assert!((out[0] - 0.15).abs() < 1e-15 && (out[1] - 0.2).abs() < 1e-15);
        nominal_predict(&[3.0, 4.0], std::iter::empty(), 0.1, &mut out);
        assert_eq!(out, [3.0, 4.0]);
    }

    #[test]
    fn history_keeps_the_newest_values() {
        let mut h = History::new(1, 3);
        for v in 0..5 {
            h.push(&[v as f64]);
        }
        assert_eq!(h.len(), 3);
        assert_eq!(h.back(0), &[4.0]);
        assert_eq!(h.window(2).unwrap(), &[3.0, 4.0]);
        assert!(h.window(4).is_none());
    }

    #[test]
    fn rejects_bad_order_and_window() {
        assert_eq!(TaylorFit::new(0, 3).unwrap_err().name(), "order");
        assert_eq!(TaylorFit::new(2, 2).unwrap_err().name(), "window");
    }
}
