//! The trial runner: Monte Carlo experiments of formation control under attack.
//!
//! - [`ExperimentConfig`] is the TOML config (sosh-config's schema); [`Validate::validate`] checks it once
//!   and builds an [`Experiment`] (graph, formation, attack, metric spec, methods).
//! - [`run_trial`] simulates one method on one trial; [`run_all`] runs every method on every
//!   trial in parallel, bit-identically for any thread count.
//! - Noise (`[noise]`), attack kinds (`[attack]`) and residual detection (`[detection]`, with
//!   [`calibrate()`] for `δ = r̄ + κσ` and [`ThresholdsFile`]) extend the paper's setup; the
//!   SOSH pipeline is `kind = "sosh"` and reports flags in [`TrialOutcome`].
//! - [`formation_error`] is the paper's `V[k]`; [`MetricSpec`] reads `V_100`, `V_∞`,
//!   `AUC_0–100` and `T_1%` off a curve; the summaries over trials (the paper's Table I,
//!   spreads, bootstrap intervals) are sosh-study's `summarize`.
//!
//! Dynamics (paper, Simulation Setup): `x_i[k+1] = x_i[k] − Δt Σ_{j∈N_i} w_ij (x_i[k] − y_j[k] − d_ij)`
//! with `y_j` the broadcast `i` receives from `j`; the mitigation picks `y_j` and `w_ij`.
//!
//! ```
//! use sosh_sim::{ExperimentConfig, Validate, run_all};
//!
//! let config = ExperimentConfig::from_toml_str(r#"
//!     name = "demo"
//!     seed = 7
//!     trials = 3
//!     steps = 200
//!     dt = 0.05
//!     [graph]
//!     kind = "complete"
//!     n = 5
//!     [formation]
//!     kind = "polygon"
//!     [initial]
//!     low = -0.5
//!     high = 1.5
//!     [attack]
//!     agents = [2]
//!     kind = "bias"
//!     vector = [3.0, 3.0]
//!     [[method]]
//!     kind = "none"
//! "#).unwrap();
//! let exp = config.validate().unwrap();
//! let outcomes = run_all(&exp, &|| {});
//! // Without mitigation the formation settles with the spoofed agent offset by b/N:
//! // V = ½ (N−1) ‖b/N‖² = 1.44, in every trial.
//! for outcome in &outcomes {
//!     let v = exp.metrics.evaluate(&outcome.curve).v_inf;
//!     assert!((v - 1.44).abs() < 1e-9);
//! }
//! ```

pub mod attack;
mod builder;
pub mod calibrate;
pub mod config;
pub mod directed;
pub mod dynamics;
mod experiment;
mod false_alarm;
mod kernel;
mod metrics;
pub mod network;
mod noise;
pub mod proximity;
mod runner;
mod stealth;
mod step;
mod team;
pub mod theory;
pub mod topology;
mod trajectory;
mod trial;

pub use attack::{Attack, AttackKind};
pub use builder::ExperimentBuilder;
pub use calibrate::{calibrate, calibration_rng};
pub use config::{Resources, Validate};
pub use experiment::Experiment;
pub use metrics::{CurveMetrics, MetricSpec, formation_error};
pub use runner::{
    run_all, run_all_until, run_trial, run_trial_rules, run_trial_with, simulate, simulate_with,
};
pub use sosh_config::spec::ThresholdsFile;
pub use sosh_config::spec::{METRIC_NAMES, Metric};
pub use sosh_config::{
    ConfigError, ConfigErrorKind, ExperimentConfig, MAX_INPUT_BYTES, read_input,
};
// The config schema is sosh-config's; the engine reads its types by these paths.
use sosh_config::spec;
pub use step::Parallelism;
pub use trajectory::{Trajectory, TrajectoryFrame, TrajectorySpec, record_trajectory};
pub use trial::{
    AlarmCounts, Detection, FlagEvent, TrialOutcome, TrialSetup, trial_rng, trial_setup,
};
