//! Monte Carlo statistics: quantiles, spread across trials and bootstrap intervals.

/// Linear-interpolation quantile (type 7) of an ascending slice.
///
/// # Panics
/// If `sorted` is empty or `q` is outside `[0, 1]`.
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    assert!(!sorted.is_empty(), "quantile of an empty sample");
    assert!((0.0..=1.0).contains(&q), "quantile level outside [0, 1]");
    let (h, lo, hi) = ranks(sorted.len(), q);
    interpolate(h, lo, hi, sorted[lo], sorted[hi])
}

/// The fractional rank `h` of level `q` in a sample of `len` and the ranks on either side.
pub(crate) fn ranks(len: usize, q: f64) -> (f64, usize, usize) {
    let h = (len - 1) as f64 * q;
    (h, h.floor() as usize, h.ceil() as usize)
}

/// Type-7 interpolation between the order statistics of ranks `lo` and `hi` (`lo` or `lo + 1`).
pub(crate) fn interpolate(h: f64, lo: usize, hi: usize, at_lo: f64, at_hi: f64) -> f64 {
    if lo == hi || at_lo == at_hi {
        return at_lo;
    }
    at_lo + (h - lo as f64) * (at_hi - at_lo)
}

/// [`quantile`] of `values` in the order of [`f64::total_cmp`] without sorting them: the
/// same bits as `quantile` of the sorted slice, since the order statistics of a total order
/// are unique, found by selection in `O(n)`. Reorders `values`.
///
/// # Panics
/// If `values` is empty or `q` is outside `[0, 1]`.
pub fn quantile_select(values: &mut [f64], q: f64) -> f64 {
    assert!(!values.is_empty(), "quantile of an empty sample");
    assert!((0.0..=1.0).contains(&q), "quantile level outside [0, 1]");
    let (h, lo, hi) = ranks(values.len(), q);
    let (_, &mut at_lo, above) = values.select_nth_unstable_by(lo, f64::total_cmp);
    let at_hi = if hi == lo {
        at_lo
    } else {
        // Rank lo + 1 is the least of the elements above rank lo.
        above
            .iter()
            .copied()
            .min_by(f64::total_cmp)
            .expect("hi < len")
    };
    interpolate(h, lo, hi, at_lo, at_hi)
}

/// Spread of one metric across trials.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spread {
    /// Number of values.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Median.
    pub median: f64,
    /// First quartile.
    pub q1: f64,
    /// Third quartile.
    pub q3: f64,
    /// Lower end of the 95% confidence interval of the mean (Student t).
    pub ci_low: f64,
    /// Upper end of the 95% confidence interval of the mean.
    pub ci_high: f64,
}

impl Spread {
    /// The same spread with its confidence interval clipped to `[low, high]`, the values the
    /// quantity can take (the mean and quantiles of values inside it are inside already).
    pub fn within(self, low: f64, high: f64) -> Spread {
        Spread {
            ci_low: self.ci_low.clamp(low, high),
            ci_high: self.ci_high.clamp(low, high),
            ..self
        }
    }
}

/// Two-sided 97.5% Student-t quantile for `df` degrees of freedom.
fn t975(df: usize) -> f64 {
    const TABLE: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    match df {
        0 => f64::INFINITY,
        1..=30 => TABLE[df - 1],
        _ => 1.96 + 2.4 / df as f64,
    }
}

/// Mean, median, IQR and 95% CI of the mean. Infinite values (a `T_1%` never reached)
/// order above every finite one; the mean and CI are then infinite too.
///
/// Returns `None` for an empty sample or one containing NaN.
pub fn spread(values: &[f64]) -> Option<Spread> {
    if values.is_empty() || values.iter().any(|v| v.is_nan()) {
        return None;
    }
    let mut s = values.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    let mean = s.iter().sum::<f64>() / n as f64;
    let half = if n > 1 && mean.is_finite() {
        let var = s.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1) as f64;
        t975(n - 1) * (var / n as f64).sqrt()
    } else if mean.is_finite() {
        0.0
    } else {
        f64::INFINITY
    };
    Some(Spread {
        n,
        mean,
        median: quantile(&s, 0.5),
        q1: quantile(&s, 0.25),
        q3: quantile(&s, 0.75),
        ci_low: if mean.is_finite() { mean - half } else { mean },
        ci_high: if mean.is_finite() { mean + half } else { mean },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_of_a_known_sample() {
        let s = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(quantile(&s, 0.5), 3.0);
        assert_eq!(quantile(&s, 0.25), 2.0);
        assert_eq!(quantile(&[1.0, 2.0, 3.0, 4.0], 0.5), 2.5);
        assert_eq!(quantile(&[7.0], 0.9), 7.0);
    }

    #[test]
    fn spread_of_a_known_sample() {
        let sp = spread(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]).unwrap();
        assert_eq!(sp.mean, 5.0);
        assert_eq!(sp.median, 4.5);
        // sample sd = sqrt(32/7); half-width = t(7) sd/sqrt(8)
        let half = 2.365 * (32.0f64 / 7.0).sqrt() / 8f64.sqrt();
        assert!((sp.ci_high - 5.0 - half).abs() < 1e-12);
        assert!(spread(&[]).is_none());
        assert!(spread(&[1.0, f64::NAN]).is_none());
    }

    /// A fraction detected in one trial of four: the t interval of the mean 0.25 reaches below
    /// 0 (half-width 3.182 · 0.5/2 = 0.796); clipped to [0, 1] it starts at 0 and keeps its
    /// upper end, the rest of the spread untouched.
    #[test]
    fn intervals_are_clipped_to_the_feasible_range() {
        let raw = spread(&[0.0, 0.0, 0.0, 1.0]).unwrap();
        let half = 3.182 * 0.5 / 2.0;
        assert!((raw.ci_low - (0.25 - half)).abs() < 1e-12 && raw.ci_low < 0.0);
        let sp = raw.within(0.0, 1.0);
        assert_eq!(sp.ci_low, 0.0);
        assert_eq!(sp.ci_high.to_bits(), raw.ci_high.min(1.0).to_bits());
        assert_eq!(
            (sp.mean, sp.median, sp.q1, sp.q3),
            (raw.mean, raw.median, raw.q1, raw.q3)
        );
        let high = spread(&[1.0, 1.0, 1.0, 0.0]).unwrap().within(0.0, 1.0);
        assert_eq!(high.ci_high, 1.0);
    }

    #[test]
    fn selection_gives_the_sorted_quantiles_bit_for_bit() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let specials = [
            f64::NAN,
            -f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            0.0,
            -0.0,
            1.0,
            f64::MIN_POSITIVE / 4.0,
        ];
        let levels = [0.0, 0.025, 0.25, 0.5, 0.75, 0.975, 1.0, 0.1234];
        for len in [1, 2, 3, 7, 40, 200, 2001] {
            for case in 0..20 {
                // Few distinct values for heavy ties; specials in some cases only.
                let distinct = [2, 5, 1000][case % 3];
                let v: Vec<f64> = (0..len)
                    .map(|_| {
                        if case % 4 == 3 && rng.random_bool(0.2) {
                            specials[rng.random_range(0..specials.len())]
                        } else {
                            rng.random_range(0..distinct) as f64 * 0.37 - 1.0
                        }
                    })
                    .collect();
                let mut sorted = v.clone();
                sorted.sort_by(f64::total_cmp);
                for q in levels {
                    let mut w = v.clone();
                    let got = quantile_select(&mut w, q);
                    let want = quantile(&sorted, q);
                    assert_eq!(got.to_bits(), want.to_bits(), "len {len} case {case} q {q}");
                }
            }
        }
        // Interpolation across the two ranks and across a NaN at the top.
        assert_eq!(quantile_select(&mut [4.0, 1.0, 3.0, 2.0], 0.5), 2.5);
        assert!(quantile_select(&mut [f64::NAN, 1.0], 0.9).is_nan());
        assert_eq!(quantile_select(&mut [f64::NAN, 1.0], 0.0), 1.0);
    }

    #[test]
    fn never_reached_orders_last() {
        let sp = spread(&[3.0, f64::INFINITY, 5.0]).unwrap();
        assert_eq!(sp.median, 5.0);
        assert!(sp.mean.is_infinite() && !sp.ci_low.is_nan());
    }
}
