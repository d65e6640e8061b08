//! The text side of sosh, below the engine: the experiment config's schema and its parsing
//! with key paths, sweep files expanded into plans of experiment configs, dotted-path
//! overrides, the generated config reference and JSON Schemas, the project's own file
//! layouts, and the benchmarks' workload configs. It is the only library crate that knows
//! serde and TOML; sosh-sim validates its configs into experiments.
//!
//! - [`spec`]: the config types as written in TOML ([`ExperimentConfig`] and its tables,
//!   the `[theory]` table, the thresholds file), [`ConfigError`], and the checks each spec
//!   makes of itself.
//! - [`experiment`]: TOML text into an [`ExperimentConfig`], the sizes it implies and the
//!   terms of its resource estimate, and the limits an estimate is checked against.
//! - [`sweep`]: a [`SweepFile`] (a base config and `[[axis]]` tables), its axes expanded
//!   into [`Point`]s, each point's config written by [`set_dotted`] overrides into the
//!   base, and the [`Plan`] of parsed experiment configs (their validation into
//!   experiments, with inline calibrations shared, is sosh-study's `validate_plan`).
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
//! ```

pub mod experiment;
pub mod files;
pub mod reference;
pub mod spec;
pub mod sweep;
mod workload;

pub use spec::{ConfigError, ConfigErrorKind, ExperimentConfig, MAX_INPUT_BYTES, read_input};

pub use sweep::{Plan, Point, SweepError, SweepErrorKind, SweepFile, SweptValue, set_dotted};
pub use workload::workload_toml;
