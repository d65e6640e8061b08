//! The text side of sosh above the engine: sweep files expanded into plans of experiment
//! configs, dotted-path overrides, the generated config reference and JSON Schemas, and the
//! benchmarks' workload configs.
//!
//! - [`sweep`]: a [`SweepFile`] (a base config and `[[axis]]` tables), its axes expanded
//!   into [`Point`]s, each point's config written by [`set_dotted`] overrides into the
//!   base, and the [`Plan`] of parsed experiment configs validated into
//!   [`sosh_sim::Experiment`]s (inline calibration shared by points that calibrate alike).
//! - [`reference`](mod@reference): `docs/config.md` and `docs/schema/*.schema.json`, generated from the
//!   serde types of the experiment config, the sweep file and the thresholds file.
//! - [`files`]: the project's own files besides configs (`run.json`, output and shard
//!   manifests, the paper's reference table), typed, with their (de)serialization.
//! - [`workload_toml`]: the synthetic workload the benchmarks time.
//!
//! Running the points and summarising them is sosh-study's business.
//!
//! ```
//! use sosh_config::{Plan, SweepFile};
//!
//! let base: toml::Table = toml::from_str(r#"
//!     name = "demo"
//!     seed = 7
//!     trials = 2
//!     steps = 50
//!     dt = 0.05
//!     [graph]
//!     kind = "complete"
//!     n = 5
//!     [formation]
//!     kind = "polygon"
//!     [initial]
//!     low = -0.5
//!     high = 1.5
//!     [[method]]
//!     kind = "none"
//! "#).unwrap();
//! let file = SweepFile::parse(r#"
//!     base = "base.toml"
//!     [[axis]]
//!     path = "dt"
//!     values = [0.05, 0.1, 0.2]
//! "#).unwrap();
//! let plan = Plan::new(&file, &base).unwrap();
//! assert_eq!(plan.points.len(), 3);
//! assert_eq!(plan.configs[2].dt, 0.2);
//! let experiments = plan.validate().unwrap();
//! assert_eq!(experiments[1].config.dt, 0.1);
//! ```

pub mod files;
pub mod reference;
pub mod sweep;
mod workload;

pub use sweep::{Plan, Point, SweepError, SweepErrorKind, SweepFile, SweptValue, set_dotted};
pub use workload::workload_toml;
