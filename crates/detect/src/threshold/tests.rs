//! Tests of the calibration: running statistics, thresholds and kept tails against every
//! sample.

use std::sync::Arc;

use sosh_graph::Graph;

use super::*;

#[test]
fn running_stats_match_the_textbook_sample() {
    let xs = [2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0];
    let mut s = RunningStats::default();
    xs.iter().for_each(|&x| s.push(x));
    let st = s.stats();
    assert_eq!(st.count, 8);
    assert!((st.mean - 5.0).abs() < 1e-15);
    // Σ(x − 5)² = 32, sample variance 32/7.
    assert!((st.std - (32.0f64 / 7.0).sqrt()).abs() < 1e-14);
    assert!((st.threshold(3.0, 0.0) - (5.0 + 3.0 * (32.0f64 / 7.0).sqrt())).abs() < 1e-13);
    assert_eq!(st.threshold(-100.0, 0.25), 0.25);
}

#[test]
fn merging_equals_pushing_everything() {
    let (mut a, mut b, mut all) = (
        RunningStats::default(),
        RunningStats::default(),
        RunningStats::default(),
    );
    for i in 0..50 {
        let x = (i as f64 * 0.37).sin() * 3.0 + i as f64 * 0.01;
        if i < 17 {
            a.push(x)
        } else {
            b.push(x)
        }
        all.push(x);
    }
    a.merge(&b);
    let (m, w) = (a.stats(), all.stats());
    assert_eq!(m.count, w.count);
    assert!((m.mean - w.mean).abs() < 1e-13 && (m.std - w.std).abs() < 1e-13);
}

#[test]
fn thresholds_are_per_link_and_per_agent() {
    // Path 0 – 1 – 2: agent 1 watches 0 and 2.
    let g = Graph::path(3).unwrap();
    let mut c = Calibrator::new(&g);
    for k in 0..4 {
        let k = k as f64;
        c.record(0, &[Some(1.0 + k)]); // 1, 2, 3, 4
        c.record(1, &[Some(10.0), Some(2.0 * k)]); // 10 always; 0, 2, 4, 6
        c.record(2, &[Some(0.5)]);
    }
    c.record(1, &[Some(100.0), None]); // skipped: not all links predicted
    let cal = c.finish("nominal", 3);
    let th = &cal.thresholds;
    assert!(th.check_graph(&g).is_ok());
    let l10 = th.link(1, 0).unwrap();
    assert_eq!((l10.count, l10.mean, l10.std), (4, 10.0, 0.0));
    let l12 = th.link(1, 2).unwrap();
    assert!((l12.mean - 3.0).abs() < 1e-15);
    assert!((l12.std - (20.0f64 / 3.0).sqrt()).abs() < 1e-14);
    let l01 = th.link(0, 1).unwrap();
    assert!((l01.mean - 2.5).abs() < 1e-15);
    assert!(th.link(0, 2).is_none());
    // Agent 1's sum: 10, 12, 14, 16.
    assert!((th.agents[1].mean - 13.0).abs() < 1e-15);
    // κ = 0: link (0,1) exceeds its mean 2.5 at 3 and 4; (1,2) at 4 and 6; others never.
    let r = cal.false_alarm_rates(0.0, 0.0);
    assert_eq!((r.link_steps, r.agent_steps), (16, 12));
    assert!((r.per_link_step - 4.0 / 16.0).abs() < 1e-15);
    assert!((r.per_agent_step - 4.0 / 12.0).abs() < 1e-15);
    assert!(th.check_graph(&Graph::complete(3).unwrap()).is_err());
}

/// Rows of a path of 4 agents (degrees 1, 2, 2, 1), a cheap deterministic stream with a
/// drift (so early statistics are off) and ties.
fn rows(steps: usize, seed: u64) -> Vec<(usize, Vec<Option<f64>>)> {
    let mut x = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut next = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut out = Vec::new();
    for k in 0..steps {
        for (i, deg) in [(0, 1), (1, 2), (2, 2), (3, 1)] {
            let row = (0..deg)
                .map(|_| {
                    let u = next();
                    Some(if u < 0.05 {
                        0.5
                    } else {
                        u * u * 2.0 + k as f64 * 1e-4
                    })
                })
                .collect();
            out.push((i, row));
        }
    }
    out
}

struct Rows(Vec<Vec<(usize, Vec<Option<f64>>)>>);

impl Replay for Rows {
    fn replay(&self, exceedance: &Exceedance) -> Tally {
        let mut t = Tally::default();
        for (i, row) in self.0.iter().flatten() {
            exceedance.count(&mut t, *i, row);
        }
        t
    }
}

#[test]
fn a_kept_tail_counts_as_every_sample() {
    let g = Graph::path(4).unwrap();
    let trials: Vec<_> = (0..6).map(|t| rows(400, t + 1)).collect();
    let mut kept = Calibrator::new(&g);
    for budget in [600, 4000, 40_000, 150_000, 400_000] {
        let mut all = Calibrator::tail(&g, budget, 1.0);
        for trial in &trials {
            let mut part = all.empty_like(budget / 2);
            let mut k = Calibrator::new(&g);
            for (i, row) in trial {
                part.record(*i, row);
                k.record(*i, row);
            }
            all.merge(&part);
            if budget == 600 {
                kept.merge(&k);
            }
        }
        let kept = kept.clone().finish("nominal", 0);
        let cal = all.finish_replayed("nominal", 0, Arc::new(Rows(trials.clone())));
        assert_eq!(cal.thresholds, kept.thresholds);
        let mut answered = 0;
        for kappa in [0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 5.0] {
            for floor in [0.0, 1.0, 2.5] {
                let r = kept.false_alarm_rates(kappa, floor);
                assert_eq!(cal.false_alarm_rates(kappa, floor), r, "{budget} {kappa}");
                answered += usize::from(cal.tail_counts(kappa, floor));
            }
        }
        if budget >= 150_000 {
            assert!(answered >= 3, "{budget}: {answered}");
        }
    }
}
