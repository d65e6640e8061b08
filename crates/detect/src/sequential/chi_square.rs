//! The windowed χ² test: the sum of squared normalised residuals over a window.

use super::traits::{Calibrate, ResidualDetector, non_negative, normalise};
use crate::error::DetectError;
use crate::threshold::Stats;

/// Longest window of [`WindowedChiSquare`].
pub const MAX_CHI_SQUARE_WINDOW: usize = 1 << 16;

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
