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

/// Names of the curve metrics in [`Metric::CURVE`] order (the names of those variants).
pub const METRIC_NAMES: [&str; 4] = [
    Metric::V100.name(),
    Metric::Vinf.name(),
    Metric::Auc.name(),
    Metric::T1.name(),
];

/// One metric of a summary: the paper's four curve metrics, the diverged fraction and the
/// detection metrics. The order of [`Metric::ALL`] is the order of the tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Metric {
    /// `V_100` of the trial-mean curve.
    V100,
    /// `V_∞` of the trial-mean curve.
    Vinf,
    /// `AUC_0–100` of the trial-mean curve.
    Auc,
    /// `T_1%` (steps) of the trial-mean curve.
    T1,
    /// Fraction of trials diverged.
    Diverged,
    /// Fraction of attacker links detected (detecting methods).
    Detected,
    /// Mean detection delay in steps (detecting methods).
    Delay,
    /// False alarms per agent-step (detecting methods).
    FalseAlarms,
}

impl Metric {
    /// Every metric in table order.
    pub const ALL: [Metric; 8] = [
        Metric::V100,
        Metric::Vinf,
        Metric::Auc,
        Metric::T1,
        Metric::Diverged,
        Metric::Detected,
        Metric::Delay,
        Metric::FalseAlarms,
    ];

    /// The paper's metrics of a curve, in the order of sosh-sim's `CurveMetrics::values` (and of the
    /// summaries' bootstrap and spread arrays).
    pub const CURVE: [Metric; 4] = [Metric::V100, Metric::Vinf, Metric::Auc, Metric::T1];

    /// The detection metrics, in table order.
    pub const DETECTION: [Metric; 3] = [Metric::Detected, Metric::Delay, Metric::FalseAlarms];

    /// Position in table order.
    pub fn index(self) -> usize {
        self as usize
    }

    /// Position in [`Metric::CURVE`] (the arrays of sosh-sim's `CurveMetrics::values`, bootstrap
    /// intervals and spreads), `None` for a metric that is not of a curve.
    pub fn curve_index(self) -> Option<usize> {
        Metric::CURVE.iter().position(|&m| m == self)
    }

    /// Column and heading name (`V100`, `diverged`, `false_alarms`, …).
    pub const fn name(self) -> &'static str {
        match self {
            Metric::V100 => "V100",
            Metric::Vinf => "Vinf",
            Metric::Auc => "AUC",
            Metric::T1 => "T1",
            Metric::Diverged => "diverged",
            Metric::Detected => "detected",
            Metric::Delay => "delay",
            Metric::FalseAlarms => "false_alarms",
        }
    }

    /// What the value is, as an axis label or a sentence's subject.
    pub fn label(self) -> &'static str {
        match self {
            Metric::V100 => "V100 of the trial-mean curve",
            Metric::Vinf => "Vinf of the trial-mean curve",
            Metric::Auc => "AUC of the trial-mean curve",
            Metric::T1 => "T1 (steps) of the trial-mean curve",
            Metric::Diverged => "fraction of trials diverged",
            Metric::Detected => "fraction of attacker links detected",
            Metric::Delay => "mean detection delay (steps)",
            Metric::FalseAlarms => "false alarms per agent-step",
        }
    }

    /// Whether it is a metric of the trial-mean curve (taken over the trials that did not
    /// diverge).
    pub fn is_curve(self) -> bool {
        matches!(self, Metric::V100 | Metric::Vinf | Metric::Auc | Metric::T1)
    }

    /// Whether summary.md names the best method of a point for it (the curve metrics and the
    /// diverged fraction).
    pub fn ranks_methods(self) -> bool {
        self.is_curve() || self == Metric::Diverged
    }

    /// The values the metric can take: `[0, 1]` for fractions and rates, `[0, ∞)` for the
    /// formation error, its sums, times and delays. Confidence intervals are clipped to it
    /// (a Student-t interval of a mean near a bound otherwise leaves it).
    pub fn feasible(self) -> (f64, f64) {
        match self {
            Metric::Diverged | Metric::Detected | Metric::FalseAlarms => (0.0, 1.0),
            Metric::V100 | Metric::Vinf | Metric::Auc | Metric::T1 | Metric::Delay => {
                (0.0, f64::INFINITY)
            }
        }
    }

    /// Whether a higher value is better (only the detected fraction).
    pub fn higher_is_better(self) -> bool {
        self == Metric::Detected
    }
}

impl std::fmt::Display for Metric {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
