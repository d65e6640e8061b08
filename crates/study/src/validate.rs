//! A sweep's points validated into experiments, in parallel, with one inline calibration per
//! distinct calibration scenario.

use rayon::prelude::*;
use sosh_config::SweepError;
use sosh_config::experiment::human_bytes;
use sosh_config::sweep::{Plan, calibration_key, memory_limit, point_config};
use sosh_detect::Thresholds;
use sosh_sim::{Experiment, Resources, Validate};

/// Validates every point of `plan` like a run (inline calibration included), in parallel,
/// calling `progress` once per validated point. The error reported is that of the first
/// failing point in plan order.
///
/// Inline calibration runs once per distinct calibration scenario ([`calibration_key`]):
/// points that differ only in κ, the attack, the methods or the metrics reuse the
/// thresholds of the first such point, which is what their own calibration would give.
pub fn validate_plan(
    plan: &Plan,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<Experiment>, SweepError> {
    // Every point's experiment is held at once: together they must fit the limit.
    let held: f64 = plan.configs.iter().map(|c| c.resident_bytes()).sum();
    let limit = memory_limit();
    if held.is_nan() || held > limit {
        return Err(SweepError::new(
            "axis",
            format!(
                "{} points need an estimated {} of memory for their experiments, above the limit of {} (raise it with --max-memory-gb)",
                plan.configs.len(),
                human_bytes(held),
                human_bytes(limit)
            ),
        ));
    }
    let keys: Vec<Option<String>> = plan.configs.iter().map(calibration_key).collect();
    // The first point of each calibration key, in plan order.
    let mut first: Vec<usize> = Vec::new();
    let mut first_of: std::collections::HashMap<&str, usize> = Default::default();
    for (i, k) in keys.iter().enumerate() {
        if let Some(k) = k
            && !first_of.contains_key(k.as_str())
        {
            first_of.insert(k, first.len());
            first.push(i);
        }
    }
    let is_first: std::collections::HashSet<usize> = first.iter().copied().collect();
    let check = |i: usize, thresholds: Option<Thresholds>| {
        let r = plan.configs[i]
            .clone()
            .validate_with_thresholds(thresholds)
            .map_err(|e| point_config(&plan.points[i], e));
        progress();
        r
    };
    let calibrated: Vec<Result<Experiment, SweepError>> =
        first.par_iter().map(|&i| check(i, None)).collect();
    let thresholds = |i: usize| -> Option<Thresholds> {
        let j = *first_of.get(keys[i].as_deref()?)?;
        let exp = calibrated[j].as_ref().ok()?;
        let th = exp.detection.as_ref()?.setup.thresholds.as_ref()?;
        Some((**th).clone())
    };
    let mut results: Vec<Option<Result<Experiment, SweepError>>> = (0..plan.configs.len())
        .into_par_iter()
        .map(|i| (!is_first.contains(&i)).then(|| check(i, thresholds(i))))
        .collect();
    for (j, r) in first.iter().zip(calibrated) {
        results[*j] = Some(r);
    }
    // The first failing point in plan order is reported.
    results.into_iter().flatten().collect()
}
