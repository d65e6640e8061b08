//! The Euclidean norm, shared by the rules that measure link errors and states.

/// `‖v‖₂`.
#[inline]
pub(crate) fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}
