//! A sweep file with its base config, as texts (what shards carry) and as the expanded plan;
//! the text of swept values as tables and titles show them.

use std::ops::Range;

use sosh_config::sweep::{Axis, Plan, Point, SweepFile};
use sosh_sim::Experiment;

use crate::shard::{Shard, split_work, trial_work};

use crate::StudyError;

/// A sweep file with its base config, as texts and parsed.
#[derive(Debug, Clone)]
pub struct Source {
    /// Name used in titles (the sweep file's `name` or its stem).
    pub name: String,
    /// Sweep file text.
    pub sweep_text: String,
    /// Base config text.
    pub base_text: String,
    /// The plan.
    pub plan: Plan,
}

impl Source {
    /// Parses the texts and expands the plan. Errors name the sweep file's key, or `base`
    /// and the base config's key.
    pub fn from_texts(name: &str, sweep_text: &str, base_text: &str) -> Result<Self, StudyError> {
        let file = SweepFile::parse(sweep_text)?;
        let base = sosh_sim::config::parse_table(base_text)
            .map_err(|e| sosh_sim::ConfigError::with_kind("base", e.kind))?;
        let plan = Plan::new(&file, &base)?;
        Ok(Self {
            name: name.to_string(),
            sweep_text: sweep_text.to_string(),
            base_text: base_text.to_string(),
            plan,
        })
    }

    /// Validates every point, calling `progress` once per point.
    pub fn validate(
        &self,
        progress: &(dyn Fn() + Sync),
    ) -> Result<Vec<Experiment>, sosh_config::SweepError> {
        crate::validate_plan(&self.plan, progress)
    }

    /// The `(point, trials)` slices of `shard`, for the points' experiments `exps`: the work
    /// split of `crate::shard::split_work`, balanced by [`trial_work`].
    pub fn slices(&self, exps: &[Experiment], shard: Shard) -> Vec<(usize, Range<usize>)> {
        split_work(&work(exps), &self.plan.trials(), shard)
    }

    /// The values of point `p`, one text per axis, joined by ` | `.
    pub fn point_text(&self, p: usize) -> String {
        let point = &self.plan.points[p];
        self.plan
            .axes
            .iter()
            .enumerate()
            .map(|(a, axis)| value_text(axis, point.picks[a]))
            .collect::<Vec<_>>()
            .join(" | ")
    }
}

/// The work of each point (`trial_work`), what the split balances.
pub fn work(exps: &[Experiment]) -> Vec<u64> {
    exps.iter().map(trial_work).collect()
}

/// The text of value `j` of `axis`: its label, the value once when zipped paths share it, or
/// the zipped values separated by `, `; a string as it is, anything else as compact TOML.
pub fn value_text(axis: &Axis, j: usize) -> String {
    if let Some(l) = &axis.labels {
        return l[j].clone();
    }
    let values = &axis.values[j];
    // Zipped paths set to one value (a range or a scalar) show it once.
    let shown = if values.windows(2).all(|w| w[0] == w[1]) {
        &values[..1]
    } else {
        &values[..]
    };
    shown
        .iter()
        .map(|v| match v.as_str() {
            Some(s) => s.to_string(),
            None => v.to_string().replace('\n', " "),
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The assignments of `point` as `path = value` texts (values as in [`value_text`]).
pub fn assignment_texts(point: &Point) -> Vec<String> {
    point
        .assignments
        .iter()
        .map(|(k, v)| match v.as_str() {
            Some(s) => format!("{k} = {s}"),
            None => format!("{k} = {}", v.to_string().replace('\n', " ")),
        })
        .collect()
}
