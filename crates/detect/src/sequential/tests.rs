//! Tests of the residual detectors: closed forms, equivalences between them and the κσ
//! decision of [`Detector`](crate::Detector).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::detector::{Detector, FlagRule};
use crate::error::DetectError;
use crate::noise::Noise;
use crate::threshold::Stats;
use crate::threshold::{LinkStats, Thresholds};

const UNIT: Stats = Stats {
    count: 0,
    mean: 0.0,
    std: 1.0,
};

fn st(mean: f64, std: f64) -> Stats {
    Stats {
        count: 100,
        mean,
        std,
    }
}

#[test]
fn kappa_sigma_makes_the_detectors_decision() {
    let links = [st(1.0, 0.1), st(2.0, 1.0), st(0.0, 0.0), st(1e-3, 1e-4)];
    let thresholds = Thresholds {
        predictor: "nominal".into(),
        warm_up: 1,
        links: links
            .iter()
            .enumerate()
            .map(|(s, &stats)| LinkStats {
                agent: 0,
                neighbor: s + 1,
                stats,
            })
            .collect(),
        agents: vec![st(3.0, 1.0); 5],
    };
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for (kappa, floor) in [(3.0, 0.0), (0.0, 0.0), (4.5, 1e-9), (-1.0, 0.5), (3.0, 2.5)] {
        let det =
            Detector::new(&thresholds, 0, &[1, 2, 3, 4], kappa, floor, FlagRule::Link).unwrap();
        let mut ks = [KappaSigma::new(kappa, floor).unwrap(); 4];
        let mut alarm = [false; 4];
        for _ in 0..2000 {
            let r: Vec<Option<f64>> = links
                .iter()
                .map(|l| Some((l.mean + 4.0 * l.std + 1e-9) * rng.random::<f64>() * 1.5))
                .collect();
            det.alarms(&r, &mut alarm);
            for s in 0..4 {
                assert_eq!(ks[s].step(r[s].unwrap(), &links[s]), alarm[s]);
            }
        }
        // Exactly at the threshold: not flagged, as `r > δ` is strict.
        let delta = det.link_threshold(1);
        assert!(!ks[1].step(delta, &links[1]));
        assert!(ks[1].step(delta.next_up(), &links[1]));
    }
}

#[test]
fn cusum_on_a_constant_sequence_alarms_at_the_computed_step() {
    // z = 1, drift 0.5: S[k] = 0.5 k, first above h = 2 at k = 5 (S[4] = 2 is not).
    let mut c = Cusum::new(0.5, 2.0).unwrap();
    let flags: Vec<bool> = (0..6).map(|_| c.step(1.0, &UNIT)).collect();
    assert_eq!(flags, [false, false, false, false, true, true]);
    assert_eq!(c.statistic(), 3.0);
    // Raw residuals: r̄ = 2, σ = 0.5, r = 2.5 is z = 1 again; gaps keep the sum.
    c.reset();
    let stats = st(2.0, 0.5);
    let mut first = None;
    for k in 1..=10 {
        if k % 2 == 0 {
            c.skip();
            continue;
        }
        if c.step(2.5, &stats) {
            first = Some(k);
            break;
        }
    }
    // Received steps 1, 3, 5, 7, 9: the fifth, k = 9, alarms.
    assert_eq!(first, Some(9));
    // Below the mean the sum stays at zero.
    c.reset();
    assert!((0..100).all(|_| !c.step(1.0, &stats)) && c.statistic() == 0.0);
    // h and drift: zero drift, z = 0.3 accumulates to above h = 1 at k = 4.
    let mut c = Cusum::new(0.0, 1.0).unwrap();
    let k = (1..100).find(|_| c.step(0.3, &UNIT));
    assert_eq!(k, Some(4));
}

#[test]
fn cusum_with_zero_drift_on_one_sample_is_the_kappa_sigma_test() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let g = Noise::gaussian(2.0).unwrap();
    for kappa in [0.0, 1.0, 3.0] {
        let mut c = Cusum::new(0.0, kappa).unwrap();
        let mut k = KappaSigma::new(kappa, 0.0).unwrap();
        for _ in 0..5000 {
            let z = g.sample(&mut rng);
            c.reset();
            assert_eq!(c.step(z, &UNIT), k.step(z, &UNIT), "z = {z}, κ = {kappa}");
        }
    }
}

#[test]
fn chi_square_sums_the_window() {
    // z = 1, 2, 3, 4, 5 with w = 3: Q = 1, 5, 14, 29, 50.
    let mut q = WindowedChiSquare::new(3, 20.0).unwrap();
    let mut sums = Vec::new();
    let mut flags = Vec::new();
    for z in 1..=5 {
        flags.push(q.step(z as f64, &UNIT));
        sums.push(q.statistic());
    }
    assert_eq!(sums, [1.0, 5.0, 14.0, 29.0, 50.0]);
    assert_eq!(flags, [false, false, false, true, true]);
    // A skipped step does not enter the window: 4, 5, then 6 → 16 + 25 + 36 = 77.
    q.skip();
    assert_eq!(q.statistic(), 50.0);
    q.step(6.0, &UNIT);
    assert_eq!(q.statistic(), 77.0);
    // Negative z count too (two-sided): 25 + 36 + 9.
    q.step(-3.0, &UNIT);
    assert_eq!(q.statistic(), 70.0);
    q.reset();
    assert!(!q.step(2.0, &UNIT) && q.statistic() == 4.0);
    // The running sum does not drift over many windows.
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut q = WindowedChiSquare::new(7, 1e9).unwrap();
    let mut zs = Vec::new();
    for _ in 0..10_001 {
        let z = 100.0 * (rng.random::<f64>() - 0.5);
        zs.push(z);
        q.step(z, &UNIT);
    }
    let exact: f64 = zs[zs.len() - 7..].iter().map(|z| z * z).sum();
    assert!((q.statistic() - exact).abs() <= 1e-9 * exact);
}

#[test]
fn chi_square_with_one_step_is_the_squared_kappa_sigma_test() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut q = WindowedChiSquare::new(1, 9.0).unwrap();
    let mut k = KappaSigma::new(3.0, 0.0).unwrap();
    for _ in 0..5000 {
        let z = 6.0 * rng.random::<f64>(); // z ≥ 0
        assert_eq!(q.step(z, &UNIT), k.step(z, &UNIT));
        assert_eq!(q.statistic(), z * z);
    }
}

#[test]
fn ewma_reaches_its_steady_state_and_alarms_when_computed() {
    // λ = 1/4, z = 2: e[k] = 2 (1 − (3/4)^k).
    let mut e = Ewma::new(0.25, 3.0).unwrap();
    // Level 3 · sqrt(0.25/1.75) = 3/√7 ≈ 1.134: e[2] = 0.875, e[3] = 1.15625.
    assert!((e.level() - 3.0 / 7f64.sqrt()).abs() < 1e-15);
    let mut flags = Vec::new();
    for k in 1..=200 {
        flags.push(e.step(2.0, &UNIT));
        let want = 2.0 * (1.0 - 0.75f64.powi(k));
        assert!((e.statistic() - want).abs() < 1e-12, "k = {k}");
    }
    assert_eq!(&flags[..4], [false, false, true, true]);
    assert!((e.statistic() - 2.0).abs() < 1e-15);
    // Skips keep the average; reset clears it.
    e.skip();
    assert!((e.statistic() - 2.0).abs() < 1e-15);
    e.reset();
    assert_eq!(e.statistic(), 0.0);
    // λ = 1 is the κσ test on z with κ = L.
    let mut e = Ewma::new(1.0, 2.0).unwrap();
    assert!(!e.step(2.0, &UNIT) && e.step(2.0f64.next_up(), &UNIT));
    // Under i.i.d. unit z the average's variance approaches λ/(2 − λ).
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let g = Noise::gaussian(1.0).unwrap();
    let mut e = Ewma::new(0.2, 3.0).unwrap();
    let mut m2 = 0.0;
    let n = 200_000;
    for k in 0..n + 100 {
        e.step(g.sample(&mut rng), &UNIT);
        if k >= 100 {
            m2 += e.statistic() * e.statistic();
        }
    }
    let var = m2 / n as f64;
    assert!((var / (0.2 / 1.8) - 1.0).abs() < 0.05, "variance {var}");
}

#[test]
fn adaptive_threshold_updates_from_unflagged_residuals() {
    // r̄ = 0, σ = 1, α = 1/2. r = 1: d = 1, m = 1/2, v = (1/2)(1 + 1/2) = 3/4.
    let mut a = AdaptiveThreshold::new(3.0, 0.5, 0, 0.0).unwrap();
    assert_eq!(a.estimates(), None);
    assert!(!a.step(1.0, &UNIT));
    assert_eq!(a.estimates(), Some((0.5, 0.75f64.sqrt())));
    // r = 1 again: d = 1/2, m = 3/4, v = (1/2)(3/4 + 1/8) = 7/16.
    assert!(!a.step(1.0, &UNIT));
    assert_eq!(a.estimates(), Some((0.75, 0.4375f64.sqrt())));
    // The threshold is now 3/4 + 3·sqrt(7/16) ≈ 2.73: r = 2.8 is flagged and not learnt.
    let delta = a.current_threshold(&UNIT);
    assert!((delta - (0.75 + 3.0 * 0.4375f64.sqrt())).abs() < 1e-15);
    assert!(a.step(2.8, &UNIT));
    assert_eq!(a.estimates(), Some((0.75, 0.4375f64.sqrt())));
    a.skip();
    assert_eq!(a.estimates(), Some((0.75, 0.4375f64.sqrt())));
    a.reset();
    assert_eq!(a.estimates(), None);
    // During warm-up the calibration threshold decides: r = 2.8 < 3 passes.
    let mut a = AdaptiveThreshold::new(3.0, 0.5, 3, 0.0).unwrap();
    assert!(!a.step(1.0, &UNIT) && !a.step(1.0, &UNIT) && !a.step(2.8, &UNIT));
    // ... and was learnt: d = 2.05, m = 1.775, v = (1/2)(7/16 + 2.05²/2).
    let (m, sd) = a.estimates().unwrap();
    let v: f64 = 0.5 * (0.4375 + 0.5 * 2.05 * 2.05);
    assert!((m - 1.775).abs() < 1e-14 && (sd - v.sqrt()).abs() < 1e-14);
    assert!((a.current_threshold(&UNIT) - (m + 3.0 * sd)).abs() < 1e-14);
}

#[test]
fn adaptive_threshold_without_forgetting_is_the_kappa_sigma_test() {
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let stats = st(1.0, 0.3);
    let mut k = KappaSigma::new(3.0, 0.1).unwrap();
    let mut frozen = AdaptiveThreshold::new(3.0, 0.0, 0, 0.1).unwrap();
    let mut warm = AdaptiveThreshold::new(3.0, 0.1, u64::MAX, 0.1).unwrap();
    for _ in 0..5000 {
        let r = 3.0 * rng.random::<f64>();
        let want = k.step(r, &stats);
        assert_eq!(frozen.step(r, &stats), want);
        assert_eq!(warm.step(r, &stats), want);
    }
}

#[test]
fn adaptive_threshold_tracks_noise_that_grew_after_calibration() {
    // Calibrated at σ = 1, the noise is now σ = 1.5: κσ at κ = 3 flags P(N > 2) ≈ 2.3 %
    // of the steps; the adaptive threshold learns the new spread.
    let mut rng = ChaCha8Rng::seed_from_u64(19);
    let g = Noise::gaussian(1.5).unwrap();
    let mut k = KappaSigma::new(3.0, 0.0).unwrap();
    let mut a = AdaptiveThreshold::new(3.0, 0.01, 0, 0.0).unwrap();
    let (mut fk, mut fa) = (0, 0);
    let n = 100_000;
    for step in 0..n {
        let z = g.sample(&mut rng);
        let (x, y) = (k.step(z, &UNIT), a.step(z, &UNIT));
        if step >= 1000 {
            fk += usize::from(x);
            fa += usize::from(y);
        }
    }
    let (rk, ra) = (fk as f64 / n as f64, fa as f64 / n as f64);
    assert!(rk > 0.015 && ra < rk / 3.0, "κσ {rk}, adaptive {ra}");
}

#[test]
fn decisions_on_raw_residuals_equal_those_on_normalised_ones() {
    // r = r̄ + σz with r̄ = 1, σ = 0.25: every detector decides as on z with unit
    // statistics, so parameters calibrated on z apply to raw residuals.
    let stats = st(1.0, 0.25);
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    let g = Noise::gaussian(1.0).unwrap();
    let zs: Vec<f64> = (0..5000)
        .map(|k| g.sample(&mut rng) + (k / 1000) as f64 * 0.3)
        .collect();
    let detectors: Vec<AnyDetector> = vec![
        KappaSigma::new(2.5, 0.0).unwrap().into(),
        Cusum::new(0.25, 6.0).unwrap().into(),
        WindowedChiSquare::new(10, 25.0).unwrap().into(),
        Ewma::new(0.1, 3.0).unwrap().into(),
        AdaptiveThreshold::new(3.0, 0.02, 20, 0.0).unwrap().into(),
    ];
    for d in detectors {
        let (mut a, mut b) = (d.clone(), d.clone());
        let mut fired = 0;
        for &z in &zs {
            let x = a.step(z, &UNIT);
            assert_eq!(b.step(1.0 + 0.25 * z, &stats), x, "{}", d.name());
            fired += usize::from(x);
        }
        assert!(fired > 0, "{}", d.name());
    }
}

#[test]
fn zero_spread_links_normalise_with_the_gain() {
    assert_eq!(normalise(1.5, &st(1.0, 0.5)), 1.0);
    assert_eq!(normalise(1.0, &st(1.0, 0.0)), 0.0);
    assert_eq!(
        normalise(1.0 + 1e-12, &st(1.0, 0.0)),
        (1e-12f64 + 1.0 - 1.0) * 1e12
    );
}

#[test]
fn parameters_are_checked_once_with_their_names() {
    let name = |e: DetectError| e.name();
    assert_eq!(name(KappaSigma::new(f64::NAN, 0.0).unwrap_err()), "kappa");
    assert_eq!(name(KappaSigma::new(3.0, -1.0).unwrap_err()), "floor");
    assert_eq!(name(Cusum::new(-0.1, 1.0).unwrap_err()), "drift");
    assert_eq!(name(Cusum::new(0.1, f64::INFINITY).unwrap_err()), "h");
    assert_eq!(name(WindowedChiSquare::new(0, 1.0).unwrap_err()), "window");
    assert_eq!(
        WindowedChiSquare::new(MAX_CHI_SQUARE_WINDOW + 1, 1.0)
            .unwrap_err()
            .to_string(),
        "invalid parameter window: must be in 1..=65536, got 65537"
    );
    assert_eq!(
        name(WindowedChiSquare::new(4, -1.0).unwrap_err()),
        "threshold"
    );
    assert_eq!(
        Ewma::new(0.0, 3.0).unwrap_err().to_string(),
        "invalid parameter lambda: must be in (0, 1], got 0"
    );
    assert_eq!(name(Ewma::new(1.5, 3.0).unwrap_err()), "lambda");
    assert_eq!(name(Ewma::new(0.5, -3.0).unwrap_err()), "l");
    assert_eq!(
        name(AdaptiveThreshold::new(3.0, 1.5, 0, 0.0).unwrap_err()),
        "forgetting"
    );
    assert_eq!(
        name(AdaptiveThreshold::new(-3.0, 0.5, 0, 0.0).unwrap_err()),
        "kappa"
    );
    assert!(Cusum::new(0.0, 0.0).is_ok() && Ewma::new(1.0, 0.0).is_ok());
}

#[test]
fn any_detector_dispatches_to_the_detector_it_holds() {
    let detectors: Vec<AnyDetector> = vec![
        KappaSigma::new(2.0, 0.0).unwrap().into(),
        Cusum::new(0.5, 4.0).unwrap().into(),
        WindowedChiSquare::new(5, 12.0).unwrap().into(),
        Ewma::new(0.3, 2.5).unwrap().into(),
        AdaptiveThreshold::new(3.0, 0.05, 10, 0.0).unwrap().into(),
    ];
    let names: Vec<_> = detectors.iter().map(|d| d.name()).collect();
    assert_eq!(
        names,
        ["kappa_sigma", "cusum", "chi_square", "ewma", "adaptive"]
    );
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    let g = Noise::gaussian(1.0).unwrap();
    let zs: Vec<Option<f64>> = (0..3000)
        .map(|k| (k % 7 != 3).then(|| g.sample(&mut rng) + 0.3))
        .collect();
    for any in detectors {
        let mut a = any.clone();
        let flags = |d: &mut dyn ResidualDetector| -> Vec<(bool, f64)> {
            zs.iter()
                .map(|z| (d.observe(*z, &UNIT), d.statistic()))
                .collect()
        };
        let want = match any {
            AnyDetector::KappaSigma(mut d) => flags(&mut d),
            AnyDetector::Cusum(mut d) => flags(&mut d),
            AnyDetector::ChiSquare(mut d) => flags(&mut d),
            AnyDetector::Ewma(mut d) => flags(&mut d),
            AnyDetector::Adaptive(mut d) => flags(&mut d),
        };
        assert_eq!(flags(&mut a), want);
        assert!(want.iter().any(|f| f.0), "{} never fired", a.name());
        let b = a.with_threshold(a.threshold_value() + 1.0).unwrap();
        assert_eq!(b.threshold_value(), a.threshold_value() + 1.0);
        assert_eq!(b.name(), a.name());
    }
}
