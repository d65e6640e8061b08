//! The metrics of a sweep summary as a type: [`sosh_sim::Metric`] (the paper's four curve
//! metrics, the diverged fraction and the detection metrics, in table order), re-exported.

pub use sosh_sim::Metric;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_and_names_follow_the_engine() {
        for (i, m) in Metric::ALL.iter().enumerate() {
            assert_eq!(m.index(), i);
        }
        for (m, name) in Metric::CURVE.iter().zip(sosh_sim::METRIC_NAMES) {
            assert_eq!(m.name(), name);
            assert!(m.is_curve() && m.ranks_methods());
        }
        assert!(!Metric::Diverged.is_curve() && Metric::Diverged.ranks_methods());
        assert!(!Metric::Detected.ranks_methods() && Metric::Detected.higher_is_better());
        assert_eq!(Metric::T1.curve_index(), Some(3));
        assert_eq!(Metric::Delay.curve_index(), None);
    }
}
