//! Per-method summaries: the trial-mean curve and its metrics (as the paper reports them),
//! per-trial spreads, and a bootstrap of the trial-mean metrics.

use std::ops::Range;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use sosh_config::spec::Metric;
use sosh_sim::{CurveMetrics, Experiment, MetricSpec, TrialOutcome};

use crate::stats::{Spread, interpolate, quantile, quantile_select, ranks, spread};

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

/// The `picks` of one resample: which trials, in draw order.
fn draw(curves: &[&[f64]], rng: &mut ChaCha8Rng, pick: &mut Vec<usize>) {
    pick.clear();
    for _ in 0..curves.len() {
        pick.push(rng.random_range(0..curves.len()));
    }
}

/// Bootstrap interval of the trial-mean metrics: resample trials with replacement. Each
/// resample's metrics are `spec.evaluate` of its mean curve; this is that computation done
/// in full, kept as the reference of [`bootstrap`] and for curves shorter than the horizon.
fn bootstrap_full(curves: &[&[f64]], spec: &MetricSpec, rng: &mut ChaCha8Rng) -> [(f64, f64); 4] {
    let mut samples: [Vec<f64>; 4] = Default::default();
    let mut idx = Vec::with_capacity(curves.len());
    let mut pick: Vec<&[f64]> = Vec::with_capacity(curves.len());
    for _ in 0..spec.bootstrap {
        draw(curves, rng, &mut idx);
        pick.clear();
        pick.extend(idx.iter().map(|&i| curves[i]));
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

/// The steps every resample's metrics read (`V[0]`, `0..=auc_end`, the window, `v_at`), as
/// disjoint ascending ranges.
fn read_steps(spec: &MetricSpec) -> Vec<Range<usize>> {
    let (a, b) = spec.window;
    let mut r = vec![0..spec.auc_end + 1, a..b + 1, spec.v_at..spec.v_at + 1];
    r.sort_by_key(|r| r.start);
    let mut out: Vec<Range<usize>> = Vec::with_capacity(3);
    for x in r {
        match out.last_mut() {
            Some(last) if x.start <= last.end => last.end = last.end.max(x.end),
            _ => out.push(x),
        }
    }
    out
}

/// Steps per block of [`mean_into`]: 16 accumulators fit the registers of baseline x86-64
/// (8 SSE2 pairs) and are independent chains, so the additions overlap.
const BLOCK: usize = 16;

/// `out[i] = (Σ_p curves[p][start + i]) / n`, summed from `0.0` in pick order: the same
/// operations as [`mean_curve`] on those steps, in blocks kept in registers across picks.
fn mean_into(curves: &[&[f64]], pick: &[usize], start: usize, out: &mut [f64]) {
    let n = pick.len() as f64;
    let mut s = start;
    let mut chunks = out.chunks_exact_mut(BLOCK);
    for o in &mut chunks {
        let mut acc = [0.0f64; BLOCK];
        for &p in pick {
            let row: &[f64; BLOCK] = curves[p][s..s + BLOCK].try_into().expect("block");
            for (a, v) in acc.iter_mut().zip(row) {
                *a += v;
            }
        }
        for (o, a) in o.iter_mut().zip(acc) {
            *o = a / n;
        }
        s += BLOCK;
    }
    let rest = chunks.into_remainder();
    let mut acc = [0.0f64; BLOCK];
    let acc = &mut acc[..rest.len()];
    for &p in pick {
        for (a, v) in acc.iter_mut().zip(&curves[p][s..s + rest.len()]) {
            *a += v;
        }
    }
    for (o, a) in rest.iter_mut().zip(acc.iter()) {
        *o = a / n;
    }
}

/// Bootstrap interval of the trial-mean metrics, bit for bit [`bootstrap_full`] (same draws,
/// same additions in the same order, same order statistics), at a fraction of its cost. Only
/// four order statistics of each metric's resamples are reported, so most resamples need
/// only to be placed below or above them, not computed to the last bit:
///
/// - `V_100` and `V[0]` (the `T_1%` level) are summed exactly for every resample (one step
///   each);
/// - `V_∞` and `AUC` are first bounded: from per-trial sums over the window, a resample's
///   value is known within `(n + K + 8)·2ε` of itself (`K` steps summed; rounding errors of
///   the two orders of summation, both over non-negative terms). Only the resamples whose
///   bounds meet the range where a reported order statistic can lie are summed exactly
///   ([`order_statistic`]);
/// - `T_1%` scans the steps without summing those where every trial lies clearly above the
///   level (no mean can reach it) or clearly below (every mean does); the others are summed
///   as the full curve would be;
/// - quantiles by selection instead of sorts.
///
/// Curves with a negative, infinite or NaN value, or sums near overflow, take
/// [`bootstrap_full`].
fn bootstrap(curves: &[&[f64]], spec: &MetricSpec, rng: &mut ChaCha8Rng) -> [(f64, f64); 4] {
    let len = spec.len;
    let n = curves.len();
    let total: f64 = curves.iter().flat_map(|c| c.iter().take(len)).sum();
    let bounded = curves
        .iter()
        .all(|c| c.len() >= len && c[..len].iter().all(|&v| v >= 0.0 && v.is_finite()))
        && total * (n as f64) < 1e300
        && spec.dt.is_finite()
        && spec.dt > 0.0;
    if !bounded {
        return bootstrap_full(curves, spec, rng);
    }
    let (a, b) = spec.window;
    let e = spec.auc_end;
    let nf = n as f64;
    let cnt = (b - a + 1) as f64;
    let floor: Vec<f64> = (0..len)
        .map(|k| curves.iter().map(|c| c[k]).fold(f64::INFINITY, f64::min))
        .collect();
    let ceil: Vec<f64> = (0..len)
        .map(|k| curves.iter().map(|c| c[k]).fold(0.0, f64::max))
        .collect();
    // A mean of n values each >= f (<= g) is >= f·shrink (<= g·grow) after rounding.
    let shrink = 1.0 - (nf + 2.0) * f64::EPSILON;
    let grow = 1.0 + (nf + 2.0) * f64::EPSILON;
    let window_sums: Vec<f64> = curves.iter().map(|c| c[a..=b].iter().sum()).collect();
    let auc_sums: Vec<f64> = curves.iter().map(|c| c[..=e].iter().sum()).collect();
    let rel = |k: usize| (nf + k as f64 + 8.0) * 2.0 * f64::EPSILON;
    let tiny = |k: usize| (k as f64 + 4.0) * 1e-320 * spec.dt.max(1.0);
    let (rel_v, tiny_v) = (rel(b - a + 1), tiny(b - a + 1));
    let (rel_a, tiny_a) = (rel(e + 1), tiny(e + 1));

    let resamples = spec.bootstrap;
    let mut picks = Vec::with_capacity(resamples * n);
    let mut pick = Vec::with_capacity(n);
    let mut v_at = Vec::with_capacity(resamples);
    let mut t_settle = Vec::with_capacity(resamples);
    let (mut v_lo, mut v_hi) = (Vec::with_capacity(resamples), Vec::with_capacity(resamples));
    let (mut a_lo, mut a_hi) = (Vec::with_capacity(resamples), Vec::with_capacity(resamples));
    let mut one = [0.0];
    let mut m = vec![0.0; len];
    for _ in 0..resamples {
        draw(curves, rng, &mut pick);
        let mut mean_at = |k: usize| {
            mean_into(curves, &pick, k, &mut one);
            one[0]
        };
        v_at.push(mean_at(spec.v_at));
        let level = spec.settle_fraction * mean_at(0);
        // Steps summed exactly are summed a block at a time (independent chains), since the
        // steps that the bounds leave open come in runs.
        let mut summed = 0..0;
        let t = (0..len).position(|k| {
            let (f, g) = (floor[k], ceil[k]);
            if f.is_normal() && f * shrink > level {
                false
            } else if g.is_normal() && g * grow <= level {
                true
            } else {
                if !summed.contains(&k) {
                    summed = k..(k + BLOCK).min(len);
                    mean_into(curves, &pick, k, &mut m[summed.clone()]);
                }
                m[k] <= level
            }
        });
        t_settle.push(t.map_or(f64::INFINITY, |t| t as f64));
        let sv: f64 = pick.iter().map(|&p| window_sums[p]).sum::<f64>() / nf / cnt;
        let sa: f64 = pick.iter().map(|&p| auc_sums[p]).sum::<f64>() / nf * spec.dt;
        let (dv, da) = (sv * rel_v + tiny_v, sa * rel_a + tiny_a);
        v_lo.push(sv - dv);
        v_hi.push(sv + dv);
        a_lo.push(sa - da);
        a_hi.push(sa + da);
        picks.extend_from_slice(&pick);
    }
    let mut exact = ExactResamples {
        curves,
        spec,
        picks: &picks,
        n,
        known: vec![None; resamples],
        m: vec![0.0; len],
    };
    let mut bounded_quantile = |lo: &[f64], hi: &[f64], q: f64, which: usize| {
        let (h, l, u) = ranks(resamples, q);
        let mut get = |r: usize| exact.get(r)[which];
        let at_l = order_statistic(lo, hi, l, &mut get);
        let at_u = if u == l {
            at_l
        } else {
            order_statistic(lo, hi, u, &mut get)
        };
        interpolate(h, l, u, at_l, at_u)
    };
    let vinf = (
        bounded_quantile(&v_lo, &v_hi, 0.025, 0),
        bounded_quantile(&v_lo, &v_hi, 0.975, 0),
    );
    let auc = (
        bounded_quantile(&a_lo, &a_hi, 0.025, 1),
        bounded_quantile(&a_lo, &a_hi, 0.975, 1),
    );
    let [v_at, t_settle] = [v_at, t_settle].map(|mut s| {
        (
            quantile_select(&mut s, 0.025),
            quantile_select(&mut s, 0.975),
        )
    });
    [v_at, vinf, auc, t_settle]
}

/// `V_∞` and `AUC` of single resamples, summed as [`bootstrap_full`] sums them, once each.
struct ExactResamples<'a> {
    curves: &'a [&'a [f64]],
    spec: &'a MetricSpec,
    picks: &'a [usize],
    n: usize,
    known: Vec<Option<[f64; 2]>>,
    m: Vec<f64>,
}

impl ExactResamples<'_> {
    fn get(&mut self, r: usize) -> [f64; 2] {
        if let Some(v) = self.known[r] {
            return v;
        }
        let pick = &self.picks[r * self.n..(r + 1) * self.n];
        let spec = self.spec;
        for range in read_steps(spec) {
            mean_into(self.curves, pick, range.start, &mut self.m[range]);
        }
        // The expressions of `MetricSpec::evaluate`.
        let (a, b) = spec.window;
        let m = &self.m;
        let v = [
            m[a..=b].iter().sum::<f64>() / (b - a + 1) as f64,
            m[..=spec.auc_end].iter().sum::<f64>() * spec.dt,
        ];
        self.known[r] = Some(v);
        v
    }
}

/// The order statistic of rank `rank` (0-based, [`f64::total_cmp`] order) of values known
/// to lie in `[lo[r], hi[r]]`, calling `exact(r)` only where needed. It lies between the
/// statistics of that rank of the lower and of the upper ends; values wholly below that
/// range rank below it, values wholly above rank above, and the rest are computed.
fn order_statistic(
    lo: &[f64],
    hi: &[f64],
    rank: usize,
    exact: &mut dyn FnMut(usize) -> f64,
) -> f64 {
    let mut scratch = lo.to_vec();
    let low = *scratch.select_nth_unstable_by(rank, f64::total_cmp).1;
    scratch.copy_from_slice(hi);
    let high = *scratch.select_nth_unstable_by(rank, f64::total_cmp).1;
    let mut below = 0;
    let mut candidates = Vec::new();
    for (r, (&l, &h)) in lo.iter().zip(hi).enumerate() {
        if h < low {
            below += 1;
        } else if l <= high {
            candidates.push(exact(r));
        }
    }
    *candidates
        .select_nth_unstable_by(rank - below, f64::total_cmp)
        .1
}

/// Summarizes the outcomes of [`sosh_sim::run_all`] per method.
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
                let spreads = std::array::from_fn(|q| {
                    let (low, high) = Metric::CURVE[q].feasible();
                    spread(&cols[q])
                        .expect("finite or infinite metrics")
                        .within(low, high)
                });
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

#[cfg(test)]
mod tests {
    use super::*;
    use sosh_config::spec::MetricsSpec;

    fn spec(steps: usize, v_at: usize, window: [usize; 2], auc_end: usize, b: usize) -> MetricSpec {
        let m = MetricsSpec {
            v_at: Some(v_at),
            steady_window: Some(window),
            auc_end: Some(auc_end),
            settle_fraction: 0.01,
            bootstrap: b,
            min_survivors: None,
        };
        MetricSpec::from_spec(&m, steps, 0.05).unwrap()
    }

    /// Curves of every kind the scan meets: settling inside and outside the summed steps,
    /// never settling, ties at the level to the last ulp, zeros and a NaN.
    fn curves(rng: &mut ChaCha8Rng, n: usize, len: usize, kind: usize) -> Vec<Vec<f64>> {
        (0..n)
            .map(|t| {
                let rate: f64 = rng.random_range(0.7..0.999);
                (0..len)
                    .map(|k| {
                        let decay = 5.0 * rate.powi(k as i32) * rng.random_range(0.9..1.1);
                        match kind {
                            0 => decay,
                            1 => decay + 0.2,
                            // Every trial at 1% of V[0] = 1 from step 60 on, some a few ulps above.
                            2 if k == 0 => 1.0,
                            2 if k >= 60 => {
                                let ulps = [0u64, 1, 2, 40][(t + k) % 4];
                                f64::from_bits(0.01f64.to_bits() + ulps)
                            }
                            2 => 0.5,
                            3 if k % 17 == 0 => 0.0,
                            3 => decay,
                            // The same curve in every trial: every resample's value ties.
                            4 => 5.0 * 0.97f64.powi(k as i32),
                            // Subnormal and near-overflow scales, a NaN, a negative value.
                            5 => decay * 1e-310,
                            6 => decay * 1e300,
                            7 if t == 1 && k == 120 => f64::NAN,
                            8 if t == 0 && k == 3 => -1.0,
                            _ => decay,
                        }
                    })
                    .collect()
            })
            .collect()
    }

    #[test]
    fn bootstrap_equals_the_full_computation_bit_for_bit() {
        let mut data_rng = ChaCha8Rng::seed_from_u64(11);
        let specs = [
            spec(200, 100, [150, 199], 100, 300),
            spec(200, 10, [20, 30], 5, 300),
            spec(200, 200, [0, 200], 200, 50),
            spec(200, 3, [3, 3], 0, 300),
            spec(40, 17, [1, 40], 39, 300),
        ];
        for sp in specs {
            for n in [1, 2, 5, 30] {
                for kind in 0..9 {
                    let owned = curves(&mut data_rng, n, sp.len, kind);
                    let cs: Vec<&[f64]> = owned.iter().map(|c| c.as_slice()).collect();
                    let mut r1 = ChaCha8Rng::seed_from_u64(5);
                    let mut r2 = r1.clone();
                    let fast = bootstrap(&cs, &sp, &mut r1);
                    let full = bootstrap_full(&cs, &sp, &mut r2);
                    let bits = |b: [(f64, f64); 4]| b.map(|(l, h)| (l.to_bits(), h.to_bits()));
                    assert_eq!(bits(fast), bits(full), "n {n} kind {kind} spec {sp:?}");
                    // Both consumed the same draws.
                    assert_eq!(r1.random::<u64>(), r2.random::<u64>());
                }
            }
        }
    }

    #[test]
    fn order_statistics_from_bounds_equal_the_sorted_ones() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for len in [1, 2, 3, 10, 200] {
            for case in 0..30 {
                // Exact values with ties, bounds of random widths around them (some exact).
                let exact: Vec<f64> = (0..len)
                    .map(|_| rng.random_range(0..[3, 50, 1000][case % 3]) as f64 * 0.1)
                    .collect();
                let width = |rng: &mut ChaCha8Rng| match case % 4 {
                    0 => 0.0,
                    1 => 1e-9,
                    _ => rng.random_range(0.0..0.5),
                };
                let lo: Vec<f64> = exact.iter().map(|v| v - width(&mut rng)).collect();
                let hi: Vec<f64> = exact.iter().map(|v| v + width(&mut rng)).collect();
                let mut sorted = exact.clone();
                sorted.sort_by(f64::total_cmp);
                for rank in 0..len {
                    let mut calls = 0;
                    let got = order_statistic(&lo, &hi, rank, &mut |r| {
                        calls += 1;
                        exact[r]
                    });
                    assert_eq!(
                        got.to_bits(),
                        sorted[rank].to_bits(),
                        "len {len} rank {rank}"
                    );
                    if case % 4 == 1 && len == 200 {
                        // Narrow bounds: only the values near the statistic are computed.
                        assert!(calls < len / 2, "{calls} of {len} computed");
                    }
                }
            }
        }
    }

    #[test]
    fn short_curves_take_the_full_path() {
        let sp = spec(20, 5, [10, 20], 10, 40);
        let owned: Vec<Vec<f64>> = (0..4).map(|t| vec![1.0 + t as f64; 15]).collect();
        let cs: Vec<&[f64]> = owned.iter().map(|c| c.as_slice()).collect();
        let mut r1 = ChaCha8Rng::seed_from_u64(1);
        let mut r2 = r1.clone();
        assert_eq!(
            bootstrap(&cs, &sp, &mut r1),
            bootstrap_full(&cs, &sp, &mut r2)
        );
    }

    #[test]
    fn read_steps_merge_overlapping_ranges() {
        assert_eq!(
            read_steps(&spec(200, 100, [150, 199], 100, 2)),
            [0..101, 150..200]
        );
        assert_eq!(
            read_steps(&spec(200, 150, [10, 20], 5, 2)),
            [0..6, 10..21, 150..151]
        );
        assert_eq!(read_steps(&spec(200, 6, [7, 9], 5, 2)), vec![(0..10)]);
    }
}
