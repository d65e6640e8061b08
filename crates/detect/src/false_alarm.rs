//! Calibration of a detector's threshold parameter to a target attack-free false-alarm rate,
//! so that detectors are compared at equal false alarms.
//!
//! The input is attack-free *normalised* residual sequences `z[k] = (r_ij[k] − r̄_ij)/σ_ij`
//! ([`normalise`](crate::normalise)), one per link and trial, each a run of consecutive
//! received steps. Every sequence is fed to a fresh (reset) copy of the detector on unit
//! statistics (`r̄ = 0`, `σ = 1`), and the false-alarm rate is the fraction of link-steps
//! flagged:
//!
//! ```text
//! rate(θ) = #{(sequence, k) : flagged at k with parameter θ} / #{(sequence, k)}
//! ```
//!
//! [`calibrate_false_alarm`] chooses the smallest parameter `θ` with `rate(θ) ≤ target`,
//! which makes the rate as close to the target as the sample allows. When the statistic's
//! path does not depend on `θ` (κσ, CUSUM, χ², EWMA; see
//! [`Calibrate::threshold_for_level`]) this is an order statistic of the pooled path: with
//! `N` link-steps and `m = ⌊target·N⌋`, the level is the `(m+1)`-th largest statistic, so at
//! most `m` link-steps lie strictly above it. Otherwise (the adaptive threshold, whose
//! estimates depend on its own decisions) `θ` is found by bisection. Both are deterministic;
//! the achieved rate is measured by running the detector with the chosen parameter.
//!
//! A parameter chosen on normalised sequences applies unchanged to raw residuals: κσ,
//! CUSUM, χ² and EWMA see only `z`, and the adaptive threshold's estimates move affinely
//! with `r̄` and `σ` (up to round-off and the threshold floor, which is in residual units
//! and is best left at `0` when calibrating).
//!
//! The rate counts flagged link-steps, not alarm episodes: a sequential statistic that
//! crosses its threshold stays above it for several steps, so at the same per-link-step rate
//! CUSUM, χ² and EWMA raise fewer, longer alarms than κσ. A receiver that disconnects at the
//! first flag sees the time to the first alarm instead ([`first_alarm`]).

use crate::error::DetectError;
use crate::sequential::{Calibrate, ResidualDetector};
use crate::threshold::Stats;

/// The calibration statistics under which normalised residuals are fed: `r̄ = 0`, `σ = 1`.
pub const UNIT_STATS: Stats = Stats {
    count: 0,
    mean: 0.0,
    std: 1.0,
};

/// Bisection steps of [`calibrate_false_alarm`] for detectors without a level map.
const BISECTION_STEPS: usize = 64;

/// Link-steps flagged on attack-free sequences.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FalseAlarmCount {
    /// Flagged link-steps.
    pub alarms: u64,
    /// Link-steps fed.
    pub link_steps: u64,
}

impl FalseAlarmCount {
    /// `alarms / link_steps` (`0` when empty).
    pub fn rate(&self) -> f64 {
        if self.link_steps == 0 {
            0.0
        } else {
            self.alarms as f64 / self.link_steps as f64
        }
    }
}

/// A detector calibrated to a false-alarm rate.
#[derive(Debug, Clone, PartialEq)]
pub struct FalseAlarmFit<D> {
    /// The detector with the chosen parameter (reset).
    pub detector: D,
    /// The parameter's name ([`Calibrate::threshold_name`]).
    pub parameter: &'static str,
    /// The chosen value.
    pub value: f64,
    /// The requested rate.
    pub target: f64,
    /// The achieved in-sample count; `count.rate() ≤ target`.
    pub count: FalseAlarmCount,
}

impl<D> FalseAlarmFit<D> {
    /// The achieved per-link-step false-alarm rate.
    pub fn rate(&self) -> f64 {
        self.count.rate()
    }
}

/// Counts the link-steps `detector` flags on normalised `sequences`, each fed to a reset
/// copy on [`UNIT_STATS`].
pub fn count_false_alarms<D, S>(detector: &D, sequences: &[S]) -> FalseAlarmCount
where
    D: ResidualDetector + Clone,
    S: AsRef<[f64]>,
{
    let mut count = FalseAlarmCount::default();
    let mut d = detector.clone();
    for seq in sequences {
        d.reset();
        for &z in seq.as_ref() {
            count.alarms += u64::from(d.step(z, &UNIT_STATS));
        }
        count.link_steps += seq.as_ref().len() as u64;
    }
    count
}

/// The step (counted from 1) at which a reset copy of `detector` first flags `sequence`
/// of normalised residuals on [`UNIT_STATS`], `None` if it never does: the detection delay
/// under an attack present from the first step, or the run length to a false alarm on an
/// attack-free sequence.
pub fn first_alarm<D>(detector: &D, sequence: &[f64]) -> Option<usize>
where
    D: ResidualDetector + Clone,
{
    let mut d = detector.clone();
    d.reset();
    sequence
        .iter()
        .position(|&z| d.step(z, &UNIT_STATS))
        .map(|k| k + 1)
}

/// Chooses `detector`'s threshold parameter so that its per-link-step false-alarm rate on
/// the attack-free normalised `sequences` is at most `target` and as close to it as
/// possible; the other parameters (drift, window, `λ`, forgetting) are kept.
///
/// `target` must be in `[0, 1]` and the sequences must hold at least one link-step. When
/// the parameter's smallest allowed value already gives a rate below the target (e.g. a
/// CUSUM with `h = 0` that rarely leaves zero), that value is returned with its rate.
pub fn calibrate_false_alarm<D, S>(
    detector: &D,
    sequences: &[S],
    target: f64,
) -> Result<FalseAlarmFit<D>, DetectError>
where
    D: Calibrate,
    S: AsRef<[f64]>,
{
    if !(0.0..=1.0).contains(&target) {
        return Err(DetectError::out_of_range("target", "in [0, 1]", target));
    }
    let n: u64 = sequences.iter().map(|s| s.as_ref().len() as u64).sum();
    if n == 0 {
        return Err(DetectError::NoSamples { name: "sequences" });
    }
    // Largest alarm count allowed.
    let mut m = ((target * n as f64).floor() as u64).min(n);
    while m > 0 && m as f64 / n as f64 > target {
        m -= 1;
    }
    let min = detector.threshold_min();
    let fit = |value: f64| -> Result<(D, FalseAlarmCount), DetectError> {
        let d = detector.with_threshold(value)?;
        let c = count_false_alarms(&d, sequences);
        Ok((d, c))
    };
    let (d, count) = if detector.threshold_for_level(0.0).is_some() {
        by_order_statistic(detector, sequences, n, m, min, &fit)?
    } else {
        by_bisection(m, min, &fit)?
    };
    Ok(FalseAlarmFit {
        parameter: d.threshold_name(),
        value: d.threshold_value(),
        detector: d,
        target,
        count,
    })
}

type Fit<'a, D> = dyn Fn(f64) -> Result<(D, FalseAlarmCount), DetectError> + 'a;

fn by_order_statistic<D, S>(
    detector: &D,
    sequences: &[S],
    n: u64,
    m: u64,
    min: f64,
    fit: &Fit<'_, D>,
) -> Result<(D, FalseAlarmCount), DetectError>
where
    D: Calibrate,
    S: AsRef<[f64]>,
{
    let mut path = Vec::with_capacity(n as usize);
    let mut d = detector.clone();
    for seq in sequences {
        d.reset();
        for &z in seq.as_ref() {
            d.step(z, &UNIT_STATS);
            path.push(d.statistic());
        }
    }
    let value = if m >= n {
        // Everything may be flagged: a level just below the smallest statistic.
        let lowest = path.iter().copied().fold(f64::INFINITY, f64::min);
        detector
            .threshold_for_level(lowest.next_down())
            .expect("checked by the caller")
            .max(min)
    } else {
        // The (m+1)-th largest: at most m values lie strictly above it.
        let (_, level, _) = path.select_nth_unstable_by(m as usize, |a, b| b.total_cmp(a));
        let level = *level;
        detector
            .threshold_for_level(level)
            .expect("checked by the caller")
            .max(min)
    };
    let (mut d, mut count) = fit(value)?;
    // The level map (e.g. EWMA's L = level / sqrt(λ/(2 − λ))) may round the alarm level a
    // few ulps below the order statistic; step up until the count is met.
    let mut v = value;
    let mut step = f64::EPSILON * value.abs().max(f64::MIN_POSITIVE);
    for _ in 0..128 {
        if count.alarms <= m {
            break;
        }
        v += step;
        step *= 2.0;
        (d, count) = fit(v)?;
    }
    Ok((d, count))
}

fn by_bisection<D: Calibrate>(
    m: u64,
    min: f64,
    fit: &Fit<'_, D>,
) -> Result<(D, FalseAlarmCount), DetectError> {
    let lo_fit = fit(min)?;
    if lo_fit.1.alarms <= m {
        return Ok(lo_fit);
    }
    let mut lo = min;
    let mut hi = min.max(0.0) + 1.0;
    let mut hi_fit = fit(hi)?;
    for _ in 0..BISECTION_STEPS {
        if hi_fit.1.alarms <= m {
            break;
        }
        lo = hi;
        hi = 2.0 * hi + 1.0;
        hi_fit = fit(hi)?;
    }
    for _ in 0..BISECTION_STEPS {
        let mid = 0.5 * (lo + hi);
        if !(mid > lo && mid < hi) {
            break;
        }
        let f = fit(mid)?;
        if f.1.alarms <= m {
            hi = mid;
            hi_fit = f;
        } else {
            lo = mid;
        }
    }
    Ok(hi_fit)
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::noise::Noise;
    use crate::sequential::WindowedChiSquare;
    use crate::sequential::{AdaptiveThreshold, AnyDetector, Cusum, Ewma, KappaSigma};

    /// `trials` sequences of `steps` i.i.d. `N(0, 1)` normalised residuals.
    fn gaussian(seed: u64, trials: usize, steps: usize) -> Vec<Vec<f64>> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let g = Noise::gaussian(1.0).unwrap();
        (0..trials)
            .map(|_| (0..steps).map(|_| g.sample(&mut rng)).collect())
            .collect()
    }

    fn detectors() -> Vec<AnyDetector> {
        vec![
            KappaSigma::new(3.0, 0.0).unwrap().into(),
            Cusum::new(0.25, 5.0).unwrap().into(),
            WindowedChiSquare::new(1, 9.0).unwrap().into(),
            WindowedChiSquare::new(8, 20.0).unwrap().into(),
            Ewma::new(0.2, 3.0).unwrap().into(),
            AdaptiveThreshold::new(3.0, 0.02, 50, 0.0).unwrap().into(),
        ]
    }

    #[test]
    fn calibration_meets_the_target_as_closely_as_the_sample_allows() {
        let seqs = gaussian(1, 50, 2000);
        let n = 100_000u64;
        for target in [1e-3, 1e-2] {
            let m = (target * n as f64).round() as u64;
            for d in detectors() {
                let fit = calibrate_false_alarm(&d, &seqs, target).unwrap();
                assert_eq!(fit.count.link_steps, n);
                assert!(fit.rate() <= target, "{}: {}", d.name(), fit.rate());
                assert_eq!(fit.parameter, d.threshold_name());
                assert_eq!(fit.detector.threshold_value(), fit.value);
                assert_eq!(count_false_alarms(&fit.detector, &seqs), fit.count);
                if d.threshold_for_level(0.0).is_some() {
                    // A continuous statistic: exactly ⌊target·N⌋ alarms.
                    assert_eq!(fit.count.alarms, m, "{}", d.name());
                } else {
                    assert!(fit.count.alarms as f64 >= 0.8 * m as f64, "{:?}", fit.count);
                }
                // Any smaller parameter exceeds the target (up to the search's resolution).
                let below = d.with_threshold(fit.value - 1e-6).unwrap();
                assert!(count_false_alarms(&below, &seqs).alarms > fit.count.alarms);
            }
        }
        // κσ on N(0, 1) at 10⁻³: κ near the Gaussian quantile 3.09.
        let fit = calibrate_false_alarm(&detectors()[0], &seqs, 1e-3).unwrap();
        assert!((fit.value - 3.09).abs() < 0.1, "κ = {}", fit.value);
        // χ² with w = 1 is two-sided: its threshold is near 3.29², the χ²(1) quantile.
        let chi = calibrate_false_alarm(&detectors()[2], &seqs, 1e-3).unwrap();
        assert!(
            (chi.value.sqrt() - 3.29).abs() < 0.1,
            "threshold {}",
            chi.value
        );
    }

    #[test]
    fn calibration_is_deterministic_and_handles_the_extremes() {
        let seqs = gaussian(2, 10, 500);
        for d in detectors() {
            let a = calibrate_false_alarm(&d, &seqs, 5e-3).unwrap();
            let b = calibrate_false_alarm(&d, &seqs, 5e-3).unwrap();
            assert_eq!(a, b);
            let zero = calibrate_false_alarm(&d, &seqs, 0.0).unwrap();
            assert_eq!(zero.count.alarms, 0, "{}", d.name());
            let one = calibrate_false_alarm(&d, &seqs, 1.0).unwrap();
            assert!(one.rate() <= 1.0 && one.value >= d.threshold_min());
        }
        // Asked for rate 1, χ² flags every step, κσ every step above its floor 0.
        let one = calibrate_false_alarm(&detectors()[2], &seqs, 1.0).unwrap();
        assert_eq!(one.count.alarms, one.count.link_steps);
        let one = calibrate_false_alarm(&detectors()[0], &seqs, 1.0).unwrap();
        let positive = seqs.iter().flatten().filter(|&&z| z > 0.0).count() as u64;
        assert_eq!(one.count.alarms, positive);
        let d = Cusum::new(0.5, 1.0).unwrap();
        assert_eq!(
            calibrate_false_alarm(&d, &seqs, 1.5).unwrap_err().name(),
            "target"
        );
        let empty: Vec<Vec<f64>> = vec![vec![]];
        assert_eq!(
            calibrate_false_alarm(&d, &empty, 0.01)
                .unwrap_err()
                .to_string(),
            "invalid parameter sequences: must hold at least one link-step, got none"
        );
    }

    #[test]
    fn first_alarm_counts_steps_from_one() {
        let c = Cusum::new(0.5, 2.0).unwrap();
        assert_eq!(first_alarm(&c, &[1.0; 10]), Some(5));
        assert_eq!(first_alarm(&c, &[0.5; 10]), None);
        assert_eq!(
            first_alarm(&KappaSigma::new(3.0, 0.0).unwrap(), &[0.0, 4.0]),
            Some(2)
        );
    }

    #[test]
    fn calibrated_kappa_sigma_holds_its_rate_out_of_sample() {
        // Calibrate on one draw, count on another: the count is binomial(N, p) with p within
        // the calibration's own sampling error of the target; allow 4 standard deviations of
        // both.
        let target = 1e-3;
        let fit = calibrate_false_alarm(
            &KappaSigma::new(3.0, 0.0).unwrap(),
            &gaussian(3, 100, 1000),
            target,
        )
        .unwrap();
        let fresh = count_false_alarms(&fit.detector, &gaussian(4, 100, 1000));
        let n = fresh.link_steps as f64;
        let sd = (2.0 * target * (1.0 - target) / n).sqrt();
        assert!(
            (fresh.rate() - target).abs() <= 4.0 * sd,
            "rate {} vs target {target} ± {}",
            fresh.rate(),
            4.0 * sd
        );
    }

    /// Mean first-alarm step over `trials` sequences of `z + bias`, censored at `steps`.
    fn mean_delay<D: ResidualDetector + Clone>(d: &D, bias: f64, seed: u64) -> f64 {
        let (trials, steps) = (200, 2000);
        let mut total = 0usize;
        for seq in gaussian(seed, trials, steps) {
            let biased: Vec<f64> = seq.iter().map(|z| z + bias).collect();
            total += first_alarm(d, &biased).unwrap_or(steps);
        }
        total as f64 / trials as f64
    }

    #[test]
    fn at_equal_false_alarms_cusum_finds_a_small_bias_sooner_than_kappa_sigma() {
        // A persistent bias of 0.5 σ: κσ sees each step alone (P(z + 0.5 > 3.09) ≈ 0.5 %),
        // CUSUM with drift 0.25 accumulates 0.25 σ per step.
        let calibration = gaussian(5, 100, 1000);
        let target = 1e-3;
        let ks = calibrate_false_alarm(&KappaSigma::new(3.0, 0.0).unwrap(), &calibration, target)
            .unwrap();
        let cu =
            calibrate_false_alarm(&Cusum::new(0.25, 5.0).unwrap(), &calibration, target).unwrap();
        let ew =
            calibrate_false_alarm(&Ewma::new(0.1, 3.0).unwrap(), &calibration, target).unwrap();
        let chi = calibrate_false_alarm(
            &WindowedChiSquare::new(20, 40.0).unwrap(),
            &calibration,
            target,
        )
        .unwrap();
        let delay_ks = mean_delay(&ks.detector, 0.5, 6);
        let delay_cu = mean_delay(&cu.detector, 0.5, 6);
        let delay_ew = mean_delay(&ew.detector, 0.5, 6);
        let delay_chi = mean_delay(&chi.detector, 0.5, 6);
        eprintln!(
            "rate {target}: κ = {:.3} delay {delay_ks:.1}; CUSUM h = {:.3} delay {delay_cu:.1}; \
             EWMA L = {:.3} delay {delay_ew:.1}; χ²(20) threshold {:.2} delay {delay_chi:.1}",
            ks.value, cu.value, ew.value, chi.value
        );
        assert!(ks.rate() <= target && cu.rate() <= target);
        assert!(delay_cu < 0.5 * delay_ks, "CUSUM {delay_cu}, κσ {delay_ks}");
        assert!(delay_ew < delay_ks, "EWMA {delay_ew}, κσ {delay_ks}");
        // A large bias is the instantaneous test's case: at 4 σ κσ flags within a step or
        // two, while CUSUM must first climb to its (large) h.
        for bias in [0.25, 1.0, 2.0, 4.0] {
            let (k, c, e) = (
                mean_delay(&ks.detector, bias, 7),
                mean_delay(&cu.detector, bias, 7),
                mean_delay(&ew.detector, bias, 7),
            );
            eprintln!("bias {bias} σ: delay κσ {k:.2}, CUSUM {c:.2}, EWMA {e:.2}");
            if bias == 4.0 {
                assert!(k < c, "κσ {k}, CUSUM {c}");
            }
        }
    }
}
