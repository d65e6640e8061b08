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

mod detector;
mod error;
mod noise;
mod predictor;
mod residual;
mod threshold;

pub use detector::{Detector, FlagRule};
pub use error::DetectError;
pub use noise::Noise;
pub use predictor::{History, MAX_ORDER, MAX_WINDOW, Predictor, TaylorFit, nominal_predict};
pub use residual::{agent_residual, link_residual};
pub use threshold::{
    Calibration, Calibrator, Exceedance, FalseAlarmRates, LinkStats, Replay, RunningStats, Stats,
    Tally, Thresholds,
};
