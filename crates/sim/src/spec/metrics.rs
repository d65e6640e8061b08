//! `[metrics]`: the steps at which the paper's metrics are read, defaults following `steps`.

use super::*;

/// `[metrics]`: metric definitions (paper, Simulation Setup: Trials & Metrics), all on the
/// formation error `V[k]`; every step named is at most `steps`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct MetricsSpec {
    /// Step of the transient error `V_100 = V[v_at]`; absent, `steps / 2` (the paper's 100
    /// of 200).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schemars(extend("x-symbol" = "V_100", "x-unit" = "step", "x-default" = "steps / 2"))]
    pub v_at: Option<usize>,
    /// Inclusive step window `[start, end]` (`start <= end`) averaged for the steady-state
    /// error `V_∞`; absent, the last quarter of the run, `[steps − max(steps / 4, 1),
    /// steps − 1]` (the paper's `[150, 199]` of 200).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schemars(extend(
        "x-symbol" = "V_∞",
        "x-unit" = "steps",
        "x-default" = "the last quarter of the run"
    ))]
    pub steady_window: Option<[usize; 2]>,
    /// Last step of the transient area `AUC = Σ_{k=0}^{auc_end} V[k] Δt`; absent, `steps / 2`
    /// (the paper's 100 of 200).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schemars(extend("x-symbol" = "AUC_{0–100}", "x-unit" = "step", "x-default" = "steps / 2"))]
    pub auc_end: Option<usize>,
    /// Settling fraction of `T_1% = min{k : V[k] <= settle_fraction · V[0]}`.
    #[schemars(extend("exclusiveMinimum" = 0, "exclusiveMaximum" = 1, "x-symbol" = "T_1%"))]
    pub settle_fraction: f64,
    /// Bootstrap resamples for the Monte Carlo spread of the trial-mean metrics.
    #[schemars(range(min = 2), extend("x-unit" = "resamples"))]
    pub bootstrap: usize,
    /// Fewest surviving (not diverged) trials a method's metrics are reported from without
    /// a mark, at most `trials`; absent means all trials.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schemars(range(min = 1), extend("x-default" = "trials", "x-unit" = "trials"))]
    pub min_survivors: Option<usize>,
}

impl Default for MetricsSpec {
    fn default() -> Self {
        Self {
            v_at: None,
            steady_window: None,
            auc_end: None,
            settle_fraction: 0.01,
            bootstrap: 2000,
            min_survivors: None,
        }
    }
}

impl MetricsSpec {
    /// The metric steps of a run of `steps` updates: the configured ones, and where absent
    /// the defaults that follow `steps` (the paper's 100, `[150, 199]` and 100 at 200 steps).
    pub fn resolved(&self, steps: usize) -> MetricsSpec {
        MetricsSpec {
            v_at: Some(self.v_at.unwrap_or(steps / 2)),
            steady_window: Some(self.steady_window.unwrap_or([
                steps.saturating_sub((steps / 4).max(1)),
                steps.saturating_sub(1),
            ])),
            auc_end: Some(self.auc_end.unwrap_or(steps / 2)),
            ..self.clone()
        }
    }

    /// The paper's metric steps for its 200-step runs, written out.
    pub fn paper() -> MetricsSpec {
        MetricsSpec::default().resolved(200)
    }
}
