//! The metrics of a sweep summary as a type: the paper's four curve metrics, the diverged
//! fraction and the detection metrics, in table order.

use sosh_sim::sweep::SWEEP_METRICS;

/// One metric of a sweep summary. The order of [`Metric::ALL`] is the order of the tables
/// and of `sosh_sim::sweep::SWEEP_METRICS`.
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

    /// The paper's metrics of a curve, in `sosh_sim::METRIC_NAMES` order (the order of
    /// `CurveMetrics::values`).
    pub const CURVE: [Metric; 4] = [Metric::V100, Metric::Vinf, Metric::Auc, Metric::T1];

    /// The detection metrics, in table order.
    pub const DETECTION: [Metric; 3] = [Metric::Detected, Metric::Delay, Metric::FalseAlarms];

    /// Position in table order.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The metric at position `i` of table order (`sosh_sim::sweep::MetricRow::metric`).
    pub fn from_index(i: usize) -> Option<Metric> {
        Metric::ALL.get(i).copied()
    }

    /// Column and heading name (`V100`, `diverged`, `false_alarms`, …).
    pub fn name(self) -> &'static str {
        SWEEP_METRICS[self.index()]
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
        self.index() < Metric::Diverged.index()
    }

    /// Whether summary.md names the best method of a point for it (the curve metrics and the
    /// diverged fraction).
    pub fn ranks_methods(self) -> bool {
        self.index() <= Metric::Diverged.index()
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_and_names_follow_the_engine() {
        for (i, m) in Metric::ALL.iter().enumerate() {
            assert_eq!(m.index(), i);
            assert_eq!(Metric::from_index(i), Some(*m));
            assert_eq!(m.name(), SWEEP_METRICS[i]);
        }
        assert_eq!(Metric::from_index(8), None);
        for (m, name) in Metric::CURVE.iter().zip(sosh_sim::METRIC_NAMES) {
            assert_eq!(m.name(), name);
            assert!(m.is_curve() && m.ranks_methods());
        }
        assert!(!Metric::Diverged.is_curve() && Metric::Diverged.ranks_methods());
        assert!(!Metric::Detected.ranks_methods() && Metric::Detected.higher_is_better());
    }
}
