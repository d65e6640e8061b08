//! Studies as typed result tables: what a sweep command prints and writes is computed here
//! and returned as data, never printed or written.
//!
//! - [`RunResults`]: one experiment's run, computed: outcomes, summaries, the
//!   [`DetectionStudy`] (scenarios, κ sweep) and the recorded trajectories.
//! - [`Source`]: a sweep file and its base config, as texts and as the expanded plan
//!   (`sosh_config::sweep::Plan`), its validation into experiments and its work split
//!   ([`Source::slices`]).
//! - [`run_records`], [`run_summaries`], [`summarize_all`]: the `(point, trials)` slices run
//!   in parallel on the rayon pool (progress through a callback), the records of a shard,
//!   and per point its [`MetricRow`]s and per trial its [`TrialRow`]s ([`SweepResults`]).
//! - [`PlanEstimate`], [`ShardEstimate`]: what a plan or a shard costs before it runs.
//! - [`Metric`]: the metrics of a sweep summary as an enum, in table order.
//! - [`best_of`]: the best method of a point for one metric, with the methods whose interval
//!   overlaps its interval as ties ([`Best`]).
//! - [`Findings`]: per metric and method along the first axis, values at the ends, range,
//!   [`Trend`], [`Threshold`]s of change, and the best methods per point ([`BestRun`]).
//!
//! - [`StabilityPoint`], [`analyse_systems`], [`stability_rows`]: a stability sweep's points
//!   analysed once per distinct system and evaluated in parallel, one [`StabilityRow`] each
//!   (radii, [`Certificate`]s by [`Coordinates`], verdicts); [`boundaries`] per (case, Δt)
//!   ([`Boundary`]) and what they support ([`BoundaryFindings`]).
//!
//! Rendering these tables (Markdown, parquet, figures) is sosh-report's business, printing
//! them the command line's.
//!
//! ```
//! use sosh_study::{Findings, Metric, Source, best_of, run_summaries};
//!
//! let base = r#"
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
//!     [[method]]
//!     kind = "huber"
//!     c = 1.0
//! "#;
//! let sweep = r#"
//!     base = "base.toml"
//!     [[axis]]
//!     path = "dt"
//!     values = [0.05, 0.1]
//! "#;
//! let src = Source::from_texts("demo", sweep, base).unwrap();
//! let exps = src.validate(&|| {}).unwrap();
//! let slices = src.slices(&exps, sosh_study::Shard::ALL);
//! let results = run_summaries(&exps, &slices, &|| {}).unwrap();
//! assert_eq!(results.rows.len(), 2);
//! assert_eq!(results.trials.len(), 2 * 2 * 3);
//! // The best method at the first point for V∞, and the findings along `dt`.
//! let best = best_of(&exps[0], &results.rows[0], Metric::Vinf).unwrap();
//! assert!(best.set().contains(&best.best));
//! let findings = Findings::new(&src, &exps, &results.rows, 100);
//! assert_eq!(findings.groups[0].xs, ["0.05", "0.1"]);
//! assert_eq!(findings.metrics[0].metric, Metric::V100);
//! ```

mod best;
pub mod density;
pub mod detection;
mod error;
mod estimate;
mod experiment;
mod findings;
mod metric;
mod records;
mod run;
mod shard;
mod source;
mod stability;
pub mod stats;
mod summary;
mod validate;

pub use best::{Best, best_of};
pub use detection::DetectionStudy;
pub use error::StudyError;
pub use estimate::{PlanEstimate, ShardEstimate, Span, points_with};
pub use experiment::RunResults;
pub use findings::{
    BestRun, Findings, Group, GroupFindings, MethodFindings, MetricFindings, Threshold, Trend,
    from_on, groups, thresholds,
};
pub use metric::Metric;
pub use records::{DetectionCounts, TrialRecord, run_trials, summarize_point};
pub use run::{
    MetricRow, SweepResults, TrialRow, run_records, run_summaries, summarize_all,
    summarize_records, threads,
};
pub use shard::{Shard, edge_updates, peak_memory_bytes, split_work, trial_work};
/// The engine's types that study results carry, for the crates above (sosh-report reads
/// them without depending on the engine).
pub use sosh_sim::{Experiment, Trajectory, TrajectoryFrame, TrajectorySpec, TrialOutcome};
pub use sosh_stability::Coordinates;
pub use source::{Source, assignment_texts, value_text, work};
pub use stability::{
    Boundary, BoundaryFindings, Certificate, FirstGamma, PointError, StabilityPoint, StabilityRow,
    Systems, analyse_systems, boundaries, stability_rows,
};
pub use summary::{MethodSummary, summarize};
pub use validate::validate_plan;
