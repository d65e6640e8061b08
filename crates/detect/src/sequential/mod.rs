//! Per-link residual detectors behind one trait: the paper's κσ test and sequential tests
//! (CUSUM, windowed χ², EWMA, an adaptive threshold) that accumulate evidence over steps.
//!
//! Every detector watches one directed link `(i, j)`. Each step it is given the link
//! residual `r_ij[k]` (eq. residual) together with the link's calibration statistics `r̄`
//! and `σ` ([`Stats`](crate::Stats), from attack-free runs, "Threshold Selection") and says whether the
//! link is flagged. The sequential tests work on the normalised residual
//!
//! ```text
//! z[k] = (r_ij[k] − r̄_ij) / σ_ij
//! ```
//!
//! ([`normalise`]), so one parameter set serves links of very different noise levels. A link
//! with no attack-free spread (`σ = 0`, the noise-free case) normalises its excess with the
//! gain [`ZERO_SPREAD_GAIN`], as [`FlagRule::Agent`](crate::FlagRule::Agent) does.
//!
//! | detector | statistic after step `k` | flags when |
//! |---|---|---|
//! | [`KappaSigma`] | `z[k]` (the flag compares `r_ij[k]` itself) | `r > max(r̄ + κσ, floor)` (the paper's threshold `δ`) |
//! | [`Cusum`] | `S[k] = max(0, S[k−1] + z[k] − drift)` | `S > h` |
//! | [`WindowedChiSquare`] | `Q[k] = Σ z²` over the last `w` steps | `Q > threshold` |
//! | [`Ewma`] | `e[k] = λ z[k] + (1 − λ) e[k−1]` | `e > L·sqrt(λ/(2 − λ))` |
//! | [`AdaptiveThreshold`] | online `m`, `s` from unflagged residuals | `r > max(m + κs, floor)` |
//!
//! A step on which no message arrived is passed to [`ResidualDetector::skip`] (or
//! [`ResidualDetector::observe`] with `None`): the state is kept as it is, so the test
//! continues across the gap. No detector resets itself after an alarm; the caller decides
//! (the paper disconnects the link) and calls [`ResidualDetector::reset`] to start over.
//!
//! Parameters are checked once, when a detector is built; each constructor returns a
//! [`DetectError`](crate::DetectError) naming the parameter and its allowed range. [`Calibrate`] exposes each
//! detector's threshold parameter so that
//! [`calibrate_false_alarm`](crate::calibrate_false_alarm) can set it to a target attack-free
//! false-alarm rate.

mod adaptive;
mod any;
mod chi_square;
mod cusum;
mod ewma;
mod kappa_sigma;
#[cfg(test)]
mod tests;
mod traits;

pub use adaptive::AdaptiveThreshold;
pub use any::AnyDetector;
pub use chi_square::{MAX_CHI_SQUARE_WINDOW, WindowedChiSquare};
pub use cusum::Cusum;
pub use ewma::Ewma;
pub use kappa_sigma::KappaSigma;
pub use traits::{Calibrate, ResidualDetector, ZERO_SPREAD_GAIN, normalise};
