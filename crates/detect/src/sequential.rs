//! Per-link residual detectors behind one trait: the paper's κσ test and sequential tests
//! (CUSUM, windowed χ², EWMA, an adaptive threshold) that accumulate evidence over steps.
//!
//! Every detector watches one directed link `(i, j)`. Each step it is given the link
//! residual `r_ij[k]` (eq. residual) together with the link's calibration statistics `r̄`
//! and `σ` ([`Stats`], from attack-free runs, "Threshold Selection") and says whether the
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
//! [`DetectError`] naming the parameter and its allowed range. [`Calibrate`] exposes each
//! detector's threshold parameter so that
//! [`calibrate_false_alarm`](crate::calibrate_false_alarm) can set it to a target attack-free
//! false-alarm rate.

use crate::error::DetectError;
use crate::threshold::Stats;

/// Gain applied to `r − r̄` when a link's attack-free spread is `σ = 0`: any excess is then
/// `10¹²` standard deviations per unit, as in the agent rule of [`Detector`](crate::Detector).
pub const ZERO_SPREAD_GAIN: f64 = 1e12;

/// Longest window of [`WindowedChiSquare`].
pub const MAX_CHI_SQUARE_WINDOW: usize = 1 << 16;

/// Normalised residual of a link.
///
/// ```text
/// z = (r − r̄) / σ        if σ > 0
/// z = (r − r̄) · 10¹²     if σ = 0
/// ```
pub fn normalise(residual: f64, stats: &Stats) -> f64 {
    let e = residual - stats.mean;
    if stats.std > 0.0 {
        e / stats.std
    } else {
        e * ZERO_SPREAD_GAIN
    }
}

/// A detector of one directed link, fed one residual per step.
///
/// Implementations keep the per-link state (accumulated statistic, window, online
/// estimates); build one per link and reuse it with [`ResidualDetector::reset`].
pub trait ResidualDetector {
    /// Name used in configs and tables (`kappa_sigma`, `cusum`, `chi_square`, `ewma`,
    /// `adaptive`).
    fn name(&self) -> &'static str;

    /// Feeds the residual `r_ij[k]` of this step, with the link's calibration statistics,
    /// and returns whether the link is flagged.
    fn step(&mut self, residual: f64, stats: &Stats) -> bool;

    /// A step on which no message arrived: the state is kept unchanged.
    fn skip(&mut self) {}

    /// Back to the state before the first step.
    fn reset(&mut self);

    /// The statistic compared with the threshold at the last step (`0` before any step).
    fn statistic(&self) -> f64;

    /// [`ResidualDetector::step`] when a residual arrived, [`ResidualDetector::skip`]
    /// (not flagged) when it did not.
    fn observe(&mut self, residual: Option<f64>, stats: &Stats) -> bool {
        match residual {
            Some(r) => self.step(r, stats),
            None => {
                self.skip();
                false
            }
        }
    }
}

/// A detector whose alarm level is set by one threshold parameter (`κ`, `h`, the χ²
/// threshold, `L`), for calibration to a false-alarm rate.
pub trait Calibrate: ResidualDetector + Clone {
    /// The parameter's name (`kappa`, `h`, `threshold`, `l`).
    fn threshold_name(&self) -> &'static str;

    /// The parameter's value.
    fn threshold_value(&self) -> f64;

    /// The same detector (reset) with another parameter value, checked.
    fn with_threshold(&self, value: f64) -> Result<Self, DetectError>;

    /// Smallest allowed parameter value.
    fn threshold_min(&self) -> f64;

    /// When the statistic's path does not depend on the parameter and the link is flagged
    /// exactly when the statistic exceeds a level, the parameter value whose level is
    /// `level` (on unit statistics, `r̄ = 0`, `σ = 1`); `None` when the path depends on
    /// past decisions (the adaptive threshold), which is then calibrated by bisection.
    fn threshold_for_level(&self, level: f64) -> Option<f64>;
}

fn finite(name: &'static str, value: f64) -> Result<f64, DetectError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(DetectError::out_of_range(name, "finite", value))
    }
}

fn non_negative(name: &'static str, value: f64) -> Result<f64, DetectError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(DetectError::out_of_range(name, "finite and ≥ 0", value))
    }
}

/// The paper's test on the instantaneous residual (eq. residual_detect, per link): flags
/// when
///
/// ```text
/// r_ij[k] > δ_ij = max(r̄_ij + κ σ_ij, floor)
/// ```
///
/// exactly the decision of [`Detector`](crate::Detector) with
/// [`FlagRule::Link`](crate::FlagRule::Link) at the same `κ` and floor. It is memoryless:
/// [`ResidualDetector::skip`] and [`ResidualDetector::reset`] change nothing but the
/// reported statistic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KappaSigma {
    kappa: f64,
    floor: f64,
    last: f64,
}

impl KappaSigma {
    /// `κ` finite, `floor` finite and `≥ 0`.
    pub fn new(kappa: f64, floor: f64) -> Result<Self, DetectError> {
        Ok(Self {
            kappa: finite("kappa", kappa)?,
            floor: non_negative("floor", floor)?,
            last: 0.0,
        })
    }

    /// `κ`.
    pub fn kappa(&self) -> f64 {
        self.kappa
    }

    /// The threshold floor.
    pub fn floor(&self) -> f64 {
        self.floor
    }
}

impl ResidualDetector for KappaSigma {
    fn name(&self) -> &'static str {
        "kappa_sigma"
    }

    fn step(&mut self, residual: f64, stats: &Stats) -> bool {
        self.last = normalise(residual, stats);
        residual > stats.threshold(self.kappa, self.floor)
    }

    fn reset(&mut self) {
        self.last = 0.0;
    }

    /// The last normalised residual `z` (the flag itself compares the raw residual with
    /// `δ`, so that the decision is bit-for-bit the [`Detector`](crate::Detector)'s).
    fn statistic(&self) -> f64 {
        self.last
    }
}

impl Calibrate for KappaSigma {
    fn threshold_name(&self) -> &'static str {
        "kappa"
    }

    fn threshold_value(&self) -> f64 {
        self.kappa
    }

    fn with_threshold(&self, value: f64) -> Result<Self, DetectError> {
        Self::new(value, self.floor)
    }

    fn threshold_min(&self) -> f64 {
        f64::MIN
    }

    fn threshold_for_level(&self, level: f64) -> Option<f64> {
        Some(level)
    }
}

/// One-sided CUSUM on normalised residuals (Page's test for an upward shift of the
/// residual's mean):
///
/// ```text
/// S[0] = 0,   S[k] = max(0, S[k−1] + z[k] − drift),   flagged when S[k] > h
/// ```
///
/// `drift` is the slack per step (about half the shift to detect, in units of `σ`), `h` the
/// threshold. With `drift = 0` and `h = κ ≥ 0` the first step after a reset is the κσ test
/// on one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cusum {
    drift: f64,
    h: f64,
    s: f64,
}

impl Cusum {
    /// `drift` and `h` finite and `≥ 0`.
    pub fn new(drift: f64, h: f64) -> Result<Self, DetectError> {
        Ok(Self {
            drift: non_negative("drift", drift)?,
            h: non_negative("h", h)?,
            s: 0.0,
        })
    }

    /// The drift (slack) per step.
    pub fn drift(&self) -> f64 {
        self.drift
    }

    /// The threshold `h`.
    pub fn h(&self) -> f64 {
        self.h
    }
}

impl ResidualDetector for Cusum {
    fn name(&self) -> &'static str {
        "cusum"
    }

    fn step(&mut self, residual: f64, stats: &Stats) -> bool {
        self.s = (self.s + normalise(residual, stats) - self.drift).max(0.0);
        self.s > self.h
    }

    fn reset(&mut self) {
        self.s = 0.0;
    }

    /// `S[k]`.
    fn statistic(&self) -> f64 {
        self.s
    }
}

impl Calibrate for Cusum {
    fn threshold_name(&self) -> &'static str {
        "h"
    }

    fn threshold_value(&self) -> f64 {
        self.h
    }

    fn with_threshold(&self, value: f64) -> Result<Self, DetectError> {
        Self::new(self.drift, value)
    }

    fn threshold_min(&self) -> f64 {
        0.0
    }

    fn threshold_for_level(&self, level: f64) -> Option<f64> {
        Some(level)
    }
}

/// Windowed χ²: the sum of squared normalised residuals over the last `w` steps on which a
/// residual arrived,
///
/// ```text
/// Q[k] = Σ_{t = k−w+1..k} z[t]²,   flagged when Q[k] > threshold
/// ```
///
/// Under attack-free Gaussian residuals `Q` is χ² with `w` degrees of freedom. While the
/// window fills (the first `w − 1` steps after a reset) `Q` sums the steps seen so far and
/// is compared with the same threshold, so a gross deviation is flagged at once and the
/// early steps raise fewer false alarms than later ones. Skipped steps do not enter the
/// window. With `w = 1` the test is `z² > threshold`, the squared κσ test (for `z ≥ 0`:
/// flags `z > sqrt(threshold)`; unlike κσ it also flags residuals far *below* `r̄`).
#[derive(Debug, Clone, PartialEq)]
pub struct WindowedChiSquare {
    window: usize,
    threshold: f64,
    squares: Vec<f64>,
    /// Oldest entry once the window is full.
    next: usize,
    sum: f64,
}

impl WindowedChiSquare {
    /// `window` in `1..=MAX_CHI_SQUARE_WINDOW`, `threshold` finite and `≥ 0`.
    pub fn new(window: usize, threshold: f64) -> Result<Self, DetectError> {
        if !(1..=MAX_CHI_SQUARE_WINDOW).contains(&window) {
            return Err(DetectError::out_of_range(
                "window",
                format!("in 1..={MAX_CHI_SQUARE_WINDOW}"),
                window as f64,
            ));
        }
        Ok(Self {
            window,
            threshold: non_negative("threshold", threshold)?,
            squares: Vec::with_capacity(window),
            next: 0,
            sum: 0.0,
        })
    }

    /// The window `w`.
    pub fn window(&self) -> usize {
        self.window
    }

    /// The χ² threshold.
    pub fn threshold(&self) -> f64 {
        self.threshold
    }
}

impl ResidualDetector for WindowedChiSquare {
    fn name(&self) -> &'static str {
        "chi_square"
    }

    fn step(&mut self, residual: f64, stats: &Stats) -> bool {
        let z = normalise(residual, stats);
        let q = z * z;
        if self.squares.len() < self.window {
            self.squares.push(q);
            self.sum += q;
        } else {
            self.sum += q - self.squares[self.next];
            self.squares[self.next] = q;
            self.next += 1;
            if self.next == self.window {
                // Once per window, drop the round-off of the running sum.
                self.next = 0;
                self.sum = self.squares.iter().sum();
            }
        }
        self.sum = self.sum.max(0.0);
        self.sum > self.threshold
    }

    fn reset(&mut self) {
        self.squares.clear();
        self.next = 0;
        self.sum = 0.0;
    }

    /// `Q[k]`.
    fn statistic(&self) -> f64 {
        self.sum
    }
}

impl Calibrate for WindowedChiSquare {
    fn threshold_name(&self) -> &'static str {
        "threshold"
    }

    fn threshold_value(&self) -> f64 {
        self.threshold
    }

    fn with_threshold(&self, value: f64) -> Result<Self, DetectError> {
        Self::new(self.window, value)
    }

    fn threshold_min(&self) -> f64 {
        0.0
    }

    fn threshold_for_level(&self, level: f64) -> Option<f64> {
        Some(level)
    }
}

/// Exponentially weighted moving average of normalised residuals (one-sided, upward):
///
/// ```text
/// e[0] = 0,   e[k] = λ z[k] + (1 − λ) e[k−1],   flagged when e[k] > L · sqrt(λ / (2 − λ))
/// ```
///
/// `sqrt(λ/(2 − λ))` is the steady-state standard deviation of `e` under i.i.d. unit-variance
/// `z`, so `L` is a threshold in standard deviations of the average. On a constant `z = c`,
/// `e[k] = c (1 − (1 − λ)^k) → c`. `λ = 1` is the κσ test on `z` with `κ = L`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ewma {
    lambda: f64,
    l: f64,
    /// `L · sqrt(λ/(2 − λ))`.
    level: f64,
    e: f64,
}

impl Ewma {
    /// `lambda` in `(0, 1]`, `l` finite and `≥ 0`.
    pub fn new(lambda: f64, l: f64) -> Result<Self, DetectError> {
        if !(lambda > 0.0 && lambda <= 1.0) {
            return Err(DetectError::out_of_range("lambda", "in (0, 1]", lambda));
        }
        let l = non_negative("l", l)?;
        Ok(Self {
            lambda,
            l,
            level: l * Self::spread(lambda),
            e: 0.0,
        })
    }

    /// `sqrt(λ/(2 − λ))`.
    fn spread(lambda: f64) -> f64 {
        (lambda / (2.0 - lambda)).sqrt()
    }

    /// The smoothing weight `λ`.
    pub fn lambda(&self) -> f64 {
        self.lambda
    }

    /// The threshold `L` (in steady-state standard deviations of the average).
    pub fn l(&self) -> f64 {
        self.l
    }

    /// The alarm level `L · sqrt(λ/(2 − λ))` the average is compared with.
    pub fn level(&self) -> f64 {
        self.level
    }
}

impl ResidualDetector for Ewma {
    fn name(&self) -> &'static str {
        "ewma"
    }

    fn step(&mut self, residual: f64, stats: &Stats) -> bool {
        self.e = self.lambda * normalise(residual, stats) + (1.0 - self.lambda) * self.e;
        self.e > self.level
    }

    fn reset(&mut self) {
        self.e = 0.0;
    }

    /// `e[k]`.
    fn statistic(&self) -> f64 {
        self.e
    }
}

impl Calibrate for Ewma {
    fn threshold_name(&self) -> &'static str {
        "l"
    }

    fn threshold_value(&self) -> f64 {
        self.l
    }

    fn with_threshold(&self, value: f64) -> Result<Self, DetectError> {
        Self::new(self.lambda, value)
    }

    fn threshold_min(&self) -> f64 {
        0.0
    }

    fn threshold_for_level(&self, level: f64) -> Option<f64> {
        Some(level / Self::spread(self.lambda))
    }
}

/// An adaptive threshold (the paper's future work, "adaptive thresholding methods for
/// noise-resilient detection"): the residual's mean and spread are re-estimated online,
/// with exponential forgetting, from the residuals the detector has *not* flagged.
///
/// The estimates start at the calibration statistics, `m = r̄`, `v = σ²`. Each step the
/// link is flagged when
///
/// ```text
/// r[k] > max(m + κ·sqrt(v), floor)
/// ```
///
/// and, only when it is not, the estimates absorb the residual (forgetting factor
/// `α ∈ [0, 1]`, West's exponentially weighted mean and variance):
///
/// ```text
/// d = r[k] − m,   m ← m + α d,   v ← (1 − α)(v + α d²)
/// ```
///
/// Warm-up: for the first `warm_up` received steps after a reset the decision uses the
/// calibration threshold `max(r̄ + κσ, floor)` (the κσ test) while the estimates already
/// learn; afterwards it uses the estimates. `α = 0` (or an endless warm-up) is exactly the
/// κσ test; `1/α` is the memory in steps. Flagged residuals never enter the estimates, so
/// an attack cannot raise the threshold with residuals it is caught with, but one that stays
/// under the threshold can drag the estimates upward slowly; the forgetting factor trades
/// that against tracking a real change of the noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdaptiveThreshold {
    kappa: f64,
    forgetting: f64,
    warm_up: u64,
    floor: f64,
    mean: f64,
    var: f64,
    seen: u64,
    last: f64,
}

impl AdaptiveThreshold {
    /// `κ` finite and `≥ 0`, `forgetting` (α) in `[0, 1]`, any `warm_up`, `floor` finite
    /// and `≥ 0`.
    pub fn new(kappa: f64, forgetting: f64, warm_up: u64, floor: f64) -> Result<Self, DetectError> {
        if !(0.0..=1.0).contains(&forgetting) {
            return Err(DetectError::out_of_range(
                "forgetting",
                "in [0, 1]",
                forgetting,
            ));
        }
        Ok(Self {
            kappa: non_negative("kappa", kappa)?,
            forgetting,
            warm_up,
            floor: non_negative("floor", floor)?,
            mean: 0.0,
            var: 0.0,
            seen: 0,
            last: 0.0,
        })
    }

    /// `κ`.
    pub fn kappa(&self) -> f64 {
        self.kappa
    }

    /// The forgetting factor `α`.
    pub fn forgetting(&self) -> f64 {
        self.forgetting
    }

    /// Received steps decided on the calibration statistics.
    pub fn warm_up(&self) -> u64 {
        self.warm_up
    }

    /// The threshold floor.
    pub fn floor(&self) -> f64 {
        self.floor
    }

    /// The online estimates `(m, sqrt(v))`; `None` before the first step (the first step
    /// starts them at the calibration statistics `(r̄, σ)`).
    pub fn estimates(&self) -> Option<(f64, f64)> {
        (self.seen > 0).then(|| (self.mean, self.var.sqrt()))
    }

    /// The threshold the next residual will be compared with.
    pub fn current_threshold(&self, stats: &Stats) -> f64 {
        if self.seen < self.warm_up || self.seen == 0 {
            stats.threshold(self.kappa, self.floor)
        } else {
            (self.mean + self.kappa * self.var.sqrt()).max(self.floor)
        }
    }
}

impl ResidualDetector for AdaptiveThreshold {
    fn name(&self) -> &'static str {
        "adaptive"
    }

    fn step(&mut self, residual: f64, stats: &Stats) -> bool {
        if self.seen == 0 {
            self.mean = stats.mean;
            self.var = stats.std * stats.std;
        }
        let delta = self.current_threshold(stats);
        let (m, s) = if self.seen < self.warm_up {
            (stats.mean, stats.std)
        } else {
            (self.mean, self.var.sqrt())
        };
        self.last = normalise(
            residual,
            &Stats {
                count: 0,
                mean: m,
                std: s,
            },
        );
        let flagged = residual > delta;
        if !flagged {
            let a = self.forgetting;
            let d = residual - self.mean;
            self.mean += a * d;
            self.var = (1.0 - a) * (self.var + a * d * d);
        }
        self.seen += 1;
        flagged
    }

    fn reset(&mut self) {
        self.mean = 0.0;
        self.var = 0.0;
        self.seen = 0;
        self.last = 0.0;
    }

    /// The last residual normalised by the statistics it was tested against.
    fn statistic(&self) -> f64 {
        self.last
    }
}

impl Calibrate for AdaptiveThreshold {
    fn threshold_name(&self) -> &'static str {
        "kappa"
    }

    fn threshold_value(&self) -> f64 {
        self.kappa
    }

    fn with_threshold(&self, value: f64) -> Result<Self, DetectError> {
        Self::new(value, self.forgetting, self.warm_up, self.floor)
    }

    fn threshold_min(&self) -> f64 {
        0.0
    }

    fn threshold_for_level(&self, _level: f64) -> Option<f64> {
        None
    }
}

/// Any of the crate's residual detectors, for holding one kind chosen at run time per link
/// without boxing.
#[derive(Debug, Clone, PartialEq)]
pub enum AnyDetector {
    /// [`KappaSigma`].
    KappaSigma(KappaSigma),
    /// [`Cusum`].
    Cusum(Cusum),
    /// [`WindowedChiSquare`].
    ChiSquare(WindowedChiSquare),
    /// [`Ewma`].
    Ewma(Ewma),
    /// [`AdaptiveThreshold`].
    Adaptive(AdaptiveThreshold),
}

macro_rules! dispatch {
    ($self:expr, $d:ident => $body:expr) => {
        match $self {
            AnyDetector::KappaSigma($d) => $body,
            AnyDetector::Cusum($d) => $body,
            AnyDetector::ChiSquare($d) => $body,
            AnyDetector::Ewma($d) => $body,
            AnyDetector::Adaptive($d) => $body,
        }
    };
}

impl ResidualDetector for AnyDetector {
    fn name(&self) -> &'static str {
        dispatch!(self, d => d.name())
    }

    fn step(&mut self, residual: f64, stats: &Stats) -> bool {
        dispatch!(self, d => d.step(residual, stats))
    }

    fn skip(&mut self) {
        dispatch!(self, d => d.skip())
    }

    fn reset(&mut self) {
        dispatch!(self, d => d.reset())
    }

    fn statistic(&self) -> f64 {
        dispatch!(self, d => d.statistic())
    }
}

impl Calibrate for AnyDetector {
    fn threshold_name(&self) -> &'static str {
        dispatch!(self, d => d.threshold_name())
    }

    fn threshold_value(&self) -> f64 {
        dispatch!(self, d => d.threshold_value())
    }

    fn with_threshold(&self, value: f64) -> Result<Self, DetectError> {
        Ok(match self {
            AnyDetector::KappaSigma(d) => AnyDetector::KappaSigma(d.with_threshold(value)?),
            AnyDetector::Cusum(d) => AnyDetector::Cusum(d.with_threshold(value)?),
            AnyDetector::ChiSquare(d) => AnyDetector::ChiSquare(d.with_threshold(value)?),
            AnyDetector::Ewma(d) => AnyDetector::Ewma(d.with_threshold(value)?),
            AnyDetector::Adaptive(d) => AnyDetector::Adaptive(d.with_threshold(value)?),
        })
    }

    fn threshold_min(&self) -> f64 {
        dispatch!(self, d => d.threshold_min())
    }

    fn threshold_for_level(&self, level: f64) -> Option<f64> {
        dispatch!(self, d => d.threshold_for_level(level))
    }
}

impl From<KappaSigma> for AnyDetector {
    fn from(d: KappaSigma) -> Self {
        AnyDetector::KappaSigma(d)
    }
}

impl From<Cusum> for AnyDetector {
    fn from(d: Cusum) -> Self {
        AnyDetector::Cusum(d)
    }
}

impl From<WindowedChiSquare> for AnyDetector {
    fn from(d: WindowedChiSquare) -> Self {
        AnyDetector::ChiSquare(d)
    }
}

impl From<Ewma> for AnyDetector {
    fn from(d: Ewma) -> Self {
        AnyDetector::Ewma(d)
    }
}

impl From<AdaptiveThreshold> for AnyDetector {
    fn from(d: AdaptiveThreshold) -> Self {
        AnyDetector::Adaptive(d)
    }
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::detector::{Detector, FlagRule};
    use crate::noise::Noise;
    use crate::threshold::{LinkStats, Thresholds};

    const UNIT: Stats = Stats {
        count: 0,
        mean: 0.0,
        std: 1.0,
    };

    fn st(mean: f64, std: f64) -> Stats {
        Stats {
            count: 100,
            mean,
            std,
        }
    }

    #[test]
    fn kappa_sigma_makes_the_detectors_decision() {
        let links = [st(1.0, 0.1), st(2.0, 1.0), st(0.0, 0.0), st(1e-3, 1e-4)];
        let thresholds = Thresholds {
            predictor: "nominal".into(),
            warm_up: 1,
            links: links
                .iter()
                .enumerate()
                .map(|(s, &stats)| LinkStats {
                    agent: 0,
                    neighbor: s + 1,
                    stats,
                })
                .collect(),
            agents: vec![st(3.0, 1.0); 5],
        };
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for (kappa, floor) in [(3.0, 0.0), (0.0, 0.0), (4.5, 1e-9), (-1.0, 0.5), (3.0, 2.5)] {
            let det =
                Detector::new(&thresholds, 0, &[1, 2, 3, 4], kappa, floor, FlagRule::Link).unwrap();
            let mut ks = [KappaSigma::new(kappa, floor).unwrap(); 4];
            let mut alarm = [false; 4];
            for _ in 0..2000 {
                let r: Vec<Option<f64>> = links
                    .iter()
                    .map(|l| Some((l.mean + 4.0 * l.std + 1e-9) * rng.random::<f64>() * 1.5))
                    .collect();
                det.alarms(&r, &mut alarm);
                for s in 0..4 {
                    assert_eq!(ks[s].step(r[s].unwrap(), &links[s]), alarm[s]);
                }
            }
            // Exactly at the threshold: not flagged, as `r > δ` is strict.
            let delta = det.link_threshold(1);
            assert!(!ks[1].step(delta, &links[1]));
            assert!(ks[1].step(delta.next_up(), &links[1]));
        }
    }

    #[test]
    fn cusum_on_a_constant_sequence_alarms_at_the_computed_step() {
        // z = 1, drift 0.5: S[k] = 0.5 k, first above h = 2 at k = 5 (S[4] = 2 is not).
        let mut c = Cusum::new(0.5, 2.0).unwrap();
        let flags: Vec<bool> = (0..6).map(|_| c.step(1.0, &UNIT)).collect();
        assert_eq!(flags, [false, false, false, false, true, true]);
        assert_eq!(c.statistic(), 3.0);
        // Raw residuals: r̄ = 2, σ = 0.5, r = 2.5 is z = 1 again; gaps keep the sum.
        c.reset();
        let stats = st(2.0, 0.5);
        let mut first = None;
        for k in 1..=10 {
            if k % 2 == 0 {
                c.skip();
                continue;
            }
            if c.step(2.5, &stats) {
                first = Some(k);
                break;
            }
        }
        // Received steps 1, 3, 5, 7, 9: the fifth, k = 9, alarms.
        assert_eq!(first, Some(9));
        // Below the mean the sum stays at zero.
        c.reset();
        assert!((0..100).all(|_| !c.step(1.0, &stats)) && c.statistic() == 0.0);
        // h and drift: zero drift, z = 0.3 accumulates to above h = 1 at k = 4.
        let mut c = Cusum::new(0.0, 1.0).unwrap();
        let k = (1..100).find(|_| c.step(0.3, &UNIT));
        assert_eq!(k, Some(4));
    }

    #[test]
    fn cusum_with_zero_drift_on_one_sample_is_the_kappa_sigma_test() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let g = Noise::gaussian(2.0).unwrap();
        for kappa in [0.0, 1.0, 3.0] {
            let mut c = Cusum::new(0.0, kappa).unwrap();
            let mut k = KappaSigma::new(kappa, 0.0).unwrap();
            for _ in 0..5000 {
                let z = g.sample(&mut rng);
                c.reset();
                assert_eq!(c.step(z, &UNIT), k.step(z, &UNIT), "z = {z}, κ = {kappa}");
            }
        }
    }

    #[test]
    fn chi_square_sums_the_window() {
        // z = 1, 2, 3, 4, 5 with w = 3: Q = 1, 5, 14, 29, 50.
        let mut q = WindowedChiSquare::new(3, 20.0).unwrap();
        let mut sums = Vec::new();
        let mut flags = Vec::new();
        for z in 1..=5 {
            flags.push(q.step(z as f64, &UNIT));
            sums.push(q.statistic());
        }
        assert_eq!(sums, [1.0, 5.0, 14.0, 29.0, 50.0]);
        assert_eq!(flags, [false, false, false, true, true]);
        // A skipped step does not enter the window: 4, 5, then 6 → 16 + 25 + 36 = 77.
        q.skip();
        assert_eq!(q.statistic(), 50.0);
        q.step(6.0, &UNIT);
        assert_eq!(q.statistic(), 77.0);
        // Negative z count too (two-sided): 25 + 36 + 9.
        q.step(-3.0, &UNIT);
        assert_eq!(q.statistic(), 70.0);
        q.reset();
        assert!(!q.step(2.0, &UNIT) && q.statistic() == 4.0);
        // The running sum does not drift over many windows.
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut q = WindowedChiSquare::new(7, 1e9).unwrap();
        let mut zs = Vec::new();
        for _ in 0..10_001 {
            let z = 100.0 * (rng.random::<f64>() - 0.5);
            zs.push(z);
            q.step(z, &UNIT);
        }
        let exact: f64 = zs[zs.len() - 7..].iter().map(|z| z * z).sum();
        assert!((q.statistic() - exact).abs() <= 1e-9 * exact);
    }

    #[test]
    fn chi_square_with_one_step_is_the_squared_kappa_sigma_test() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut q = WindowedChiSquare::new(1, 9.0).unwrap();
        let mut k = KappaSigma::new(3.0, 0.0).unwrap();
        for _ in 0..5000 {
            let z = 6.0 * rng.random::<f64>(); // z ≥ 0
            assert_eq!(q.step(z, &UNIT), k.step(z, &UNIT));
            assert_eq!(q.statistic(), z * z);
        }
    }

    #[test]
    fn ewma_reaches_its_steady_state_and_alarms_when_computed() {
        // λ = 1/4, z = 2: e[k] = 2 (1 − (3/4)^k).
        let mut e = Ewma::new(0.25, 3.0).unwrap();
        // Level 3 · sqrt(0.25/1.75) = 3/√7 ≈ 1.134: e[2] = 0.875, e[3] = 1.15625.
        assert!((e.level() - 3.0 / 7f64.sqrt()).abs() < 1e-15);
        let mut flags = Vec::new();
        for k in 1..=200 {
            flags.push(e.step(2.0, &UNIT));
            let want = 2.0 * (1.0 - 0.75f64.powi(k));
            assert!((e.statistic() - want).abs() < 1e-12, "k = {k}");
        }
        assert_eq!(&flags[..4], [false, false, true, true]);
        assert!((e.statistic() - 2.0).abs() < 1e-15);
        // Skips keep the average; reset clears it.
        e.skip();
        assert!((e.statistic() - 2.0).abs() < 1e-15);
        e.reset();
        assert_eq!(e.statistic(), 0.0);
        // λ = 1 is the κσ test on z with κ = L.
        let mut e = Ewma::new(1.0, 2.0).unwrap();
        assert!(!e.step(2.0, &UNIT) && e.step(2.0f64.next_up(), &UNIT));
        // Under i.i.d. unit z the average's variance approaches λ/(2 − λ).
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        let g = Noise::gaussian(1.0).unwrap();
        let mut e = Ewma::new(0.2, 3.0).unwrap();
        let mut m2 = 0.0;
        let n = 200_000;
        for k in 0..n + 100 {
            e.step(g.sample(&mut rng), &UNIT);
            if k >= 100 {
                m2 += e.statistic() * e.statistic();
            }
        }
        let var = m2 / n as f64;
        assert!((var / (0.2 / 1.8) - 1.0).abs() < 0.05, "variance {var}");
    }

    #[test]
    fn adaptive_threshold_updates_from_unflagged_residuals() {
        // r̄ = 0, σ = 1, α = 1/2. r = 1: d = 1, m = 1/2, v = (1/2)(1 + 1/2) = 3/4.
        let mut a = AdaptiveThreshold::new(3.0, 0.5, 0, 0.0).unwrap();
        assert_eq!(a.estimates(), None);
        assert!(!a.step(1.0, &UNIT));
        assert_eq!(a.estimates(), Some((0.5, 0.75f64.sqrt())));
        // r = 1 again: d = 1/2, m = 3/4, v = (1/2)(3/4 + 1/8) = 7/16.
        assert!(!a.step(1.0, &UNIT));
        assert_eq!(a.estimates(), Some((0.75, 0.4375f64.sqrt())));
        // The threshold is now 3/4 + 3·sqrt(7/16) ≈ 2.73: r = 2.8 is flagged and not learnt.
        let delta = a.current_threshold(&UNIT);
        assert!((delta - (0.75 + 3.0 * 0.4375f64.sqrt())).abs() < 1e-15);
        assert!(a.step(2.8, &UNIT));
        assert_eq!(a.estimates(), Some((0.75, 0.4375f64.sqrt())));
        a.skip();
        assert_eq!(a.estimates(), Some((0.75, 0.4375f64.sqrt())));
        a.reset();
        assert_eq!(a.estimates(), None);
        // During warm-up the calibration threshold decides: r = 2.8 < 3 passes.
        let mut a = AdaptiveThreshold::new(3.0, 0.5, 3, 0.0).unwrap();
        assert!(!a.step(1.0, &UNIT) && !a.step(1.0, &UNIT) && !a.step(2.8, &UNIT));
        // ... and was learnt: d = 2.05, m = 1.775, v = (1/2)(7/16 + 2.05²/2).
        let (m, sd) = a.estimates().unwrap();
        let v: f64 = 0.5 * (0.4375 + 0.5 * 2.05 * 2.05);
        assert!((m - 1.775).abs() < 1e-14 && (sd - v.sqrt()).abs() < 1e-14);
        assert!((a.current_threshold(&UNIT) - (m + 3.0 * sd)).abs() < 1e-14);
    }

    #[test]
    fn adaptive_threshold_without_forgetting_is_the_kappa_sigma_test() {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let stats = st(1.0, 0.3);
        let mut k = KappaSigma::new(3.0, 0.1).unwrap();
        let mut frozen = AdaptiveThreshold::new(3.0, 0.0, 0, 0.1).unwrap();
        let mut warm = AdaptiveThreshold::new(3.0, 0.1, u64::MAX, 0.1).unwrap();
        for _ in 0..5000 {
            let r = 3.0 * rng.random::<f64>();
            let want = k.step(r, &stats);
            assert_eq!(frozen.step(r, &stats), want);
            assert_eq!(warm.step(r, &stats), want);
        }
    }

    #[test]
    fn adaptive_threshold_tracks_noise_that_grew_after_calibration() {
        // Calibrated at σ = 1, the noise is now σ = 1.5: κσ at κ = 3 flags P(N > 2) ≈ 2.3 %
        // of the steps; the adaptive threshold learns the new spread.
        let mut rng = ChaCha8Rng::seed_from_u64(19);
        let g = Noise::gaussian(1.5).unwrap();
        let mut k = KappaSigma::new(3.0, 0.0).unwrap();
        let mut a = AdaptiveThreshold::new(3.0, 0.01, 0, 0.0).unwrap();
        let (mut fk, mut fa) = (0, 0);
        let n = 100_000;
        for step in 0..n {
            let z = g.sample(&mut rng);
            let (x, y) = (k.step(z, &UNIT), a.step(z, &UNIT));
            if step >= 1000 {
                fk += usize::from(x);
                fa += usize::from(y);
            }
        }
        let (rk, ra) = (fk as f64 / n as f64, fa as f64 / n as f64);
        assert!(rk > 0.015 && ra < rk / 3.0, "κσ {rk}, adaptive {ra}");
    }

    #[test]
    fn decisions_on_raw_residuals_equal_those_on_normalised_ones() {
        // r = r̄ + σz with r̄ = 1, σ = 0.25: every detector decides as on z with unit
        // statistics, so parameters calibrated on z apply to raw residuals.
        let stats = st(1.0, 0.25);
        let mut rng = ChaCha8Rng::seed_from_u64(31);
        let g = Noise::gaussian(1.0).unwrap();
        let zs: Vec<f64> = (0..5000)
            .map(|k| g.sample(&mut rng) + (k / 1000) as f64 * 0.3)
            .collect();
        let detectors: Vec<AnyDetector> = vec![
            KappaSigma::new(2.5, 0.0).unwrap().into(),
            Cusum::new(0.25, 6.0).unwrap().into(),
            WindowedChiSquare::new(10, 25.0).unwrap().into(),
            Ewma::new(0.1, 3.0).unwrap().into(),
            AdaptiveThreshold::new(3.0, 0.02, 20, 0.0).unwrap().into(),
        ];
        for d in detectors {
            let (mut a, mut b) = (d.clone(), d.clone());
            let mut fired = 0;
            for &z in &zs {
                let x = a.step(z, &UNIT);
                assert_eq!(b.step(1.0 + 0.25 * z, &stats), x, "{}", d.name());
                fired += usize::from(x);
            }
            assert!(fired > 0, "{}", d.name());
        }
    }

    #[test]
    fn zero_spread_links_normalise_with_the_gain() {
        assert_eq!(normalise(1.5, &st(1.0, 0.5)), 1.0);
        assert_eq!(normalise(1.0, &st(1.0, 0.0)), 0.0);
        assert_eq!(
            normalise(1.0 + 1e-12, &st(1.0, 0.0)),
            (1e-12f64 + 1.0 - 1.0) * 1e12
        );
    }

    #[test]
    fn parameters_are_checked_once_with_their_names() {
        let name = |e: DetectError| e.name();
        assert_eq!(name(KappaSigma::new(f64::NAN, 0.0).unwrap_err()), "kappa");
        assert_eq!(name(KappaSigma::new(3.0, -1.0).unwrap_err()), "floor");
        assert_eq!(name(Cusum::new(-0.1, 1.0).unwrap_err()), "drift");
        assert_eq!(name(Cusum::new(0.1, f64::INFINITY).unwrap_err()), "h");
        assert_eq!(name(WindowedChiSquare::new(0, 1.0).unwrap_err()), "window");
        assert_eq!(
            WindowedChiSquare::new(MAX_CHI_SQUARE_WINDOW + 1, 1.0)
                .unwrap_err()
                .to_string(),
            "invalid parameter window: must be in 1..=65536, got 65537"
        );
        assert_eq!(
            name(WindowedChiSquare::new(4, -1.0).unwrap_err()),
            "threshold"
        );
        assert_eq!(
            Ewma::new(0.0, 3.0).unwrap_err().to_string(),
            "invalid parameter lambda: must be in (0, 1], got 0"
        );
        assert_eq!(name(Ewma::new(1.5, 3.0).unwrap_err()), "lambda");
        assert_eq!(name(Ewma::new(0.5, -3.0).unwrap_err()), "l");
        assert_eq!(
            name(AdaptiveThreshold::new(3.0, 1.5, 0, 0.0).unwrap_err()),
            "forgetting"
        );
        assert_eq!(
            name(AdaptiveThreshold::new(-3.0, 0.5, 0, 0.0).unwrap_err()),
            "kappa"
        );
        assert!(Cusum::new(0.0, 0.0).is_ok() && Ewma::new(1.0, 0.0).is_ok());
    }

    #[test]
    fn any_detector_dispatches_to_the_detector_it_holds() {
        let detectors: Vec<AnyDetector> = vec![
            KappaSigma::new(2.0, 0.0).unwrap().into(),
            Cusum::new(0.5, 4.0).unwrap().into(),
            WindowedChiSquare::new(5, 12.0).unwrap().into(),
            Ewma::new(0.3, 2.5).unwrap().into(),
            AdaptiveThreshold::new(3.0, 0.05, 10, 0.0).unwrap().into(),
        ];
        let names: Vec<_> = detectors.iter().map(|d| d.name()).collect();
        assert_eq!(
            names,
            ["kappa_sigma", "cusum", "chi_square", "ewma", "adaptive"]
        );
        let mut rng = ChaCha8Rng::seed_from_u64(23);
        let g = Noise::gaussian(1.0).unwrap();
        let zs: Vec<Option<f64>> = (0..3000)
            .map(|k| (k % 7 != 3).then(|| g.sample(&mut rng) + 0.3))
            .collect();
        for any in detectors {
            let mut a = any.clone();
            let flags = |d: &mut dyn ResidualDetector| -> Vec<(bool, f64)> {
                zs.iter()
                    .map(|z| (d.observe(*z, &UNIT), d.statistic()))
                    .collect()
            };
            let want = match any {
                AnyDetector::KappaSigma(mut d) => flags(&mut d),
                AnyDetector::Cusum(mut d) => flags(&mut d),
                AnyDetector::ChiSquare(mut d) => flags(&mut d),
                AnyDetector::Ewma(mut d) => flags(&mut d),
                AnyDetector::Adaptive(mut d) => flags(&mut d),
            };
            assert_eq!(flags(&mut a), want);
            assert!(want.iter().any(|f| f.0), "{} never fired", a.name());
            let b = a.with_threshold(a.threshold_value() + 1.0).unwrap();
            assert_eq!(b.threshold_value(), a.threshold_value() + 1.0);
            assert_eq!(b.name(), a.name());
        }
    }
}
