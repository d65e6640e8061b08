//! `sosh-detect`: residual-based attack detection for formation control (paper section
//! "Attack Detection via Residual Threshold").
//!
//! Agent `i` predicts each neighbour's next broadcast, `x̂_j[k]`, compares it with what it
//! receives, `y_j[k]`, and flags `j` when the residual is too large:
//!
//! - [`Noise`]: process and broadcast noise (Gaussian or uniform, scale = standard deviation),
//!   so that thresholds mean something.
//! - [`Predictor`]: the nominal model ([`nominal_predict`]) or Taylor extrapolation of order
//!   1 or 2 ([`TaylorFit`]) from a [`History`] of trusted values.
//! - [`link_residual`] `r_ij = ‖y_j − x̂_j‖` and [`agent_residual`] `r_i = Σ_j r_ij`
//!   (eq. residual).
//! - [`Calibrator`] → [`Thresholds`]: `δ = r̄ + κσ` per link and per agent from attack-free
//!   runs ("Threshold Selection"), with in-sample false-alarm rates ([`Calibration`]).
//! - [`Detector`] with a [`FlagRule`]: eq. residual_detect, resolved per link by default.
//! - [`ResidualDetector`]: one link's detector fed one residual per step (or a skipped step
//!   when no message arrived), with the link's calibration statistics to normalise
//!   `z = (r − r̄)/σ` ([`normalise`]): the paper's κσ test ([`KappaSigma`], the same decision
//!   as [`Detector`]), [`Cusum`], a windowed χ² ([`WindowedChiSquare`]), [`Ewma`] and an
//!   [`AdaptiveThreshold`] that re-estimates `r̄` and `σ` online from unflagged residuals
//!   (the paper's future work); [`AnyDetector`] holds any of them.
//! - [`calibrate_false_alarm`]: sets a detector's threshold parameter ([`Calibrate`]: `κ`,
//!   `h`, the χ² threshold, `L`) to a target attack-free per-link-step false-alarm rate, so
//!   detectors compare at equal false alarms ([`FalseAlarmFit`]).
//! - [`StealthyAttack`]: the attacker who knows the predictor and the threshold `δ` and
//!   broadcasts `y = x̂_j + ρδu`, the largest deviation along `u` with residual `ρδ`.
//!
//! The crate is pure: no simulation, no files. The simulator drives it and the command line
//! reads and writes threshold files.
//!
//! ```
//! use sosh_detect::{History, TaylorFit, link_residual};
//!
//! // A neighbour moving with constant acceleration: x(t) = t², seen at t = 0, 1, 2.
//! let mut h = History::new(1, 3);
//! for t in 0..3 {
//!     h.push(&[(t * t) as f64]);
//! }
//! let (first, second) = (TaylorFit::new(1, 2).unwrap(), TaylorFit::new(2, 3).unwrap());
//! let (mut p1, mut p2) = ([0.0], [0.0]);
//! first.predict(&h, &mut p1);
//! second.predict(&h, &mut p2);
//! // The broadcast at t = 3 is 9: second order is exact, first order misses by 2.
//! assert!(link_residual(&[9.0], &p2) < 1e-9);
//! assert!((link_residual(&[9.0], &p1) - 2.0).abs() < 1e-9);
//! ```
//!
//! A persistent bias of half a standard deviation stays under the κσ threshold at `κ = 3`,
//! while CUSUM accumulates it:
//!
//! ```
//! use sosh_detect::{Cusum, KappaSigma, ResidualDetector, Stats};
//!
//! let stats = Stats { count: 1000, mean: 1.0, std: 0.25 }; // r̄ = 1, σ = 0.25
//! let mut kappa_sigma = KappaSigma::new(3.0, 0.0).unwrap();
//! let mut cusum = Cusum::new(0.25, 5.0).unwrap(); // drift 0.25, h = 5
//! let biased = 1.125; // z = (1.125 − 1)/0.25 = 0.5 every step
//! let first = (1..=100).find(|_| {
//!     assert!(!kappa_sigma.step(biased, &stats));
//!     cusum.step(biased, &stats)
//! });
//! // S[k] = 0.25 k exceeds h = 5 at k = 21.
//! assert_eq!(first, Some(21));
//! ```

mod detector;
mod error;
mod false_alarm;
mod noise;
mod predictor;
mod residual;
mod sequential;
mod stealth;
mod threshold;

pub use detector::{Detector, FlagRule};
pub use error::DetectError;
pub use false_alarm::{
    FalseAlarmCount, FalseAlarmFit, UNIT_STATS, calibrate_false_alarm, count_false_alarms,
    first_alarm,
};
pub use noise::Noise;
pub use predictor::{History, MAX_ORDER, MAX_WINDOW, Predictor, TaylorFit, nominal_predict};
pub use residual::{agent_residual, link_residual};
pub use sequential::{
    AdaptiveThreshold, AnyDetector, Calibrate, Cusum, Ewma, KappaSigma, MAX_CHI_SQUARE_WINDOW,
    ResidualDetector, WindowedChiSquare, ZERO_SPREAD_GAIN, normalise,
};
pub use stealth::{StealthyAttack, UNIT_TOLERANCE};
pub use threshold::{
    Calibration, Calibrator, Exceedance, FalseAlarmRates, LinkStats, Replay, RunningStats, Stats,
    Tally, Thresholds,
};
