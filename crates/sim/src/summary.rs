//! Per-method summaries: the trial-mean curve and its metrics (as the paper reports them),
//! per-trial spreads, and a bootstrap of the trial-mean metrics.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::experiment::Experiment;
use crate::metrics::{CurveMetrics, Metric, MetricSpec};
use crate::stats::{Spread, quantile, spread};
use crate::trial::TrialOutcome;

/// Everything reported about one method.
#[derive(Debug, Clone, PartialEq)]
pub struct MethodSummary {
    /// Method name.
    pub name: String,
    /// Whether the method reads the ground truth.
    pub oracle: bool,
    /// Trials run.
    pub trials: usize,
    /// Trials that diverged (excluded from the mean curve).
    pub diverged: usize,
    /// Trials that did not diverge: every trial-mean metric is taken over these.
    pub survivors: usize,
    /// Fewest survivors whose metrics are reported without a mark (`metrics.min_survivors`,
    /// default all trials).
    pub min_survivors: usize,
    /// `V̄[k]` over the trials that did not diverge (empty if all diverged).
    pub mean_curve: Vec<f64>,
    /// Metrics of the trial-mean curve (the paper's Table I), if any trial survived.
    pub on_mean: Option<CurveMetrics>,
    /// Bootstrap 95% percentile interval of each trial-mean metric (resampling trials).
    pub bootstrap: Option<[(f64, f64); 4]>,
    /// Per-trial metrics of the trials that did not diverge, in trial order.
    pub per_trial: Vec<(usize, CurveMetrics)>,
    /// Spread of each per-trial metric across trials.
    pub spread: Option<[Spread; 4]>,
}

impl MethodSummary {
    /// Whether enough trials survived for the metrics to stand unmarked.
    pub fn enough_survivors(&self) -> bool {
        self.survivors >= self.min_survivors
    }

    /// `survivors/trials`, e.g. `30/30` or `5/40`.
    pub fn survivors_label(&self) -> String {
        format!("{}/{}", self.survivors, self.trials)
    }

    /// Why a trial-mean metric has no value: `None` if it has one, else `"no_data"` (no
    /// surviving trial) or `"never_reached"` (`T1` of a curve that never settles, or a
    /// metric that is not one of [`Metric::CURVE`]).
    pub fn missing(&self, metric: Metric) -> Option<&'static str> {
        match &self.on_mean {
            None => Some("no_data"),
            Some(m) if !m.get(metric).is_some_and(f64::is_finite) => Some("never_reached"),
            Some(_) => None,
        }
    }
}

fn mean_curve(curves: &[&[f64]], len: usize) -> Vec<f64> {
    let mut m = vec![0.0; len];
    for c in curves {
        for (a, v) in m.iter_mut().zip(c.iter()) {
            *a += v;
        }
    }
    let n = curves.len() as f64;
    m.iter_mut().for_each(|a| *a /= n);
    m
}

/// Bootstrap interval of the trial-mean metrics: resample trials with replacement.
fn bootstrap(curves: &[&[f64]], spec: &MetricSpec, rng: &mut ChaCha8Rng) -> [(f64, f64); 4] {
    let b = spec.bootstrap;
    let mut samples: [Vec<f64>; 4] = Default::default();
    let mut pick: Vec<&[f64]> = Vec::with_capacity(curves.len());
    for _ in 0..b {
        pick.clear();
        for _ in 0..curves.len() {
            pick.push(curves[rng.random_range(0..curves.len())]);
        }
        let v = spec.evaluate(&mean_curve(&pick, spec.len)).values();
        for (s, x) in samples.iter_mut().zip(v) {
            s.push(x);
        }
    }
    samples.map(|mut s| {
        s.sort_by(f64::total_cmp);
        (quantile(&s, 0.025), quantile(&s, 0.975))
    })
}

/// Summarizes the outcomes of [`crate::run_all`] per method.
pub fn summarize(exp: &Experiment, outcomes: &[TrialOutcome]) -> Vec<MethodSummary> {
    let spec = &exp.metrics;
    exp.methods
        .iter()
        .enumerate()
        .map(|(mi, method)| {
            let mine: Vec<&TrialOutcome> = outcomes.iter().filter(|o| o.method == mi).collect();
            let ok: Vec<&TrialOutcome> = mine.iter().copied().filter(|o| !o.diverged()).collect();
            let curves: Vec<&[f64]> = ok.iter().map(|o| o.curve.as_slice()).collect();
            let per_trial: Vec<(usize, CurveMetrics)> = ok
                .iter()
                .map(|o| (o.trial, spec.evaluate(&o.curve)))
                .collect();
            let (mean, on_mean, boot, spreads) = if curves.is_empty() {
                (Vec::new(), None, None, None)
            } else {
                let mean = mean_curve(&curves, spec.len);
                let on_mean = spec.evaluate(&mean);
                // A stream no trial uses, one per method.
                let mut rng = ChaCha8Rng::seed_from_u64(exp.config.seed);
                rng.set_stream((1u64 << 63) + mi as u64);
                let boot = bootstrap(&curves, spec, &mut rng);
                let cols: [Vec<f64>; 4] =
                    std::array::from_fn(|q| per_trial.iter().map(|(_, m)| m.values()[q]).collect());
                let spreads = cols.map(|c| spread(&c).expect("finite or infinite metrics"));
                (mean, Some(on_mean), Some(boot), Some(spreads))
            };
            MethodSummary {
                name: method.name(),
                oracle: method.is_oracle(),
                trials: mine.len(),
                diverged: mine.len() - ok.len(),
                survivors: ok.len(),
                min_survivors: spec.min_survivors.unwrap_or(mine.len()),
                mean_curve: mean,
                on_mean,
                bootstrap: boot,
                per_trial,
                spread: spreads,
            }
        })
        .collect()
}
