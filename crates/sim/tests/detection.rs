//! The detection pipeline end to end: calibration consistency, detection at onset, the
//! pipeline holding the formation, translation equivariance and determinism.

use sosh_sim::Validate;
use sosh_sim::config::FormationSpec;
use sosh_sim::{Experiment, ExperimentConfig, ThresholdsFile, run_all, simulate, trial_setup};
use sosh_study::summarize;

/// configs/detect.toml's scenario (pentagon, noise, bias [3, 3] on agent 2) at test size.
fn config(attack: &str, trials: usize, methods: &str) -> ExperimentConfig {
    let text = format!(
        r#"
name = "detect-test"
seed = 11
trials = {trials}
steps = 200
dt = 0.05
[graph]
kind = "complete"
n = 5
[formation]
kind = "polygon"
[initial]
low = -0.5
high = 1.5
[noise]
process = {{ kind = "gaussian", scale = 0.001 }}
broadcast = {{ kind = "gaussian", scale = 0.01 }}
{attack}
[metrics]
bootstrap = 10
[detection]
predictor = "nominal"
kappa = 3.0
thresholds = "inline"
calibration_trials = 60
warm_up = 5
reconnect = 3
{methods}
"#
    );
    ExperimentConfig::from_toml_str(&text).unwrap()
}

const BIAS50: &str = "[attack]\nagents = [2]\nkind = \"bias\"\nvector = [3.0, 3.0]\nstart = 50";

const ALL_METHODS: &str = r#"
[[method]]
kind = "none"
[[method]]
kind = "wmsr"
f = 1
[[method]]
kind = "wmsr"
f = 1
variant = "trimmed"
[[method]]
kind = "wmsr"
f = 1
variant = "distance"
[[method]]
kind = "wmsr"
f = 1
variant = "residual"
[[method]]
kind = "huber"
c = 1.0
[[method]]
kind = "sosh_oracle"
gamma = 0.3
m = 0.5
[[method]]
kind = "sosh"
hallucination = "taylor2"
window = 20
[[method]]
kind = "sosh"
hallucination = "taylor1"
window = 20
[[method]]
kind = "sosh"
hallucination = "taylor2"
name = "sosh_taylor2_fd"
[[method]]
kind = "sosh"
hallucination = "taylor2"
window = 10
horizon = 10
name = "sosh_taylor2_w10_h10"
[[method]]
kind = "sosh"
hallucination = "taylor1"
window = 10
horizon = 10
name = "sosh_taylor1_w10_h10"
[[method]]
kind = "sosh"
hallucination = "taylor1"
name = "sosh_taylor1_fd"
[[method]]
kind = "sosh"
hallucination = "nominal"
[[method]]
kind = "sosh"
hallucination = "oracle"
gamma = 0.3
m = 0.5
name = "sosh_detect_oracle"
"#;

const NOMINAL: &str = "[[method]]\nkind = \"sosh\"\nhallucination = \"nominal\"\n";

/// In attack-free runs at κ = 3 the pipeline's false-alarm rate per tested link-step agrees
/// with the in-sample exceedance rate of the calibration (an independent sample).
#[test]
fn attack_free_false_alarm_rate_matches_the_calibration() {
    let exp = config("", 20, NOMINAL)
        .validate()
        .and_then(Experiment::calibrate)
        .unwrap();
    let expected = exp
        .detection
        .as_ref()
        .unwrap()
        .in_sample
        .unwrap()
        .per_link_step;
    // Rayleigh-like residuals: P(r > r̄ + 3σ) is about half a percent.
    assert!(expected > 0.002 && expected < 0.01, "{expected}");
    let out = run_all(&exp, &|| {});
    let tests: u64 = out.iter().map(|o| o.alarms.link_tests).sum();
    let alarms: u64 = out.iter().map(|o| o.alarms.false_alarms).sum();
    let rate = alarms as f64 / tests as f64;
    assert!(tests > 70_000, "{tests}");
    assert!(
        (rate - expected).abs() < 0.3 * expected,
        "rate {rate} vs calibration {expected}"
    );
    assert!(
        out.iter()
            .all(|o| o.detections.is_empty() && o.attackers.is_empty())
    );
}

/// The residual at the onset step already contains the bias, so every normal neighbour flags
/// agent 2 at the onset step itself (delay 0), once formed (k = 50) and mid-transient (k = 20).
#[test]
fn every_normal_neighbour_flags_the_bias_at_onset() {
    for start in [50, 20] {
        let attack = BIAS50.replace("start = 50", &format!("start = {start}"));
        let exp = config(&attack, 8, NOMINAL)
            .validate()
            .and_then(Experiment::calibrate)
            .unwrap();
        let out = run_all(&exp, &|| {});
        for o in &out {
            assert_eq!(o.detections.len(), 4);
            for d in &o.detections {
                assert_eq!(d.delay(), Some(0), "start {start}: {d:?}");
            }
        }
    }
}

/// Second-order hallucination without oracle access keeps the error far below the
/// unmitigated 1.44; with a bounded horizon it, like the nominal rollout, recovers the noise
/// floor (attack-free V∞ ≈ 6e-5 at this noise).
#[test]
fn sosh_taylor2_holds_the_formation_without_oracle() {
    let exp = config(BIAS50, 8, ALL_METHODS)
        .validate()
        .and_then(Experiment::calibrate)
        .unwrap();
    let s = summarize(&exp, &run_all(&exp, &|| {}));
    let v = |name: &str| {
        let m = s.iter().find(|m| m.name == name).unwrap();
        assert_eq!(m.diverged, 0, "{name}");
        m.on_mean.unwrap().v_inf
    };
    assert!((v("none") - 1.44).abs() < 0.01);
    assert!(v("sosh_taylor2") < 0.1 * v("none"), "{}", v("sosh_taylor2"));
    assert!(v("sosh_nominal") < 1e-3, "{}", v("sosh_nominal"));
    assert!(
        v("sosh_taylor2_w10_h10") < 1e-3,
        "{}",
        v("sosh_taylor2_w10_h10")
    );
    assert!(!s.iter().find(|m| m.name == "sosh_taylor2").unwrap().oracle);
    assert!(
        s.iter()
            .find(|m| m.name == "sosh_detect_oracle")
            .unwrap()
            .oracle
    );
}

/// Shifting the initial states and the formation by a constant vector changes no curve of a
/// non-oracle method beyond round-off; the oracles' f(x) = γx + Δ(x) is anchored at the
/// origin, so their curves change.
#[test]
fn non_oracle_methods_are_translation_equivariant() {
    let base = config(BIAS50, 3, ALL_METHODS);
    let exp = base
        .clone()
        .validate()
        .and_then(Experiment::calibrate)
        .unwrap();
    let th = exp
        .detection
        .as_ref()
        .unwrap()
        .setup
        .thresholds
        .as_deref()
        .unwrap()
        .clone();
    let exp = base
        .clone()
        .validate_with_thresholds(Some(th.clone()))
        .unwrap();
    let c = [7.0, -3.0];
    let mut shifted = base;
    let moved = exp.formation.translated(&c);
    shifted.formation = FormationSpec::Positions {
        positions: (0..5).map(|i| moved.position(i).to_vec()).collect(),
    };
    let shifted = shifted.validate_with_thresholds(Some(th)).unwrap();
    let mut report = Vec::new();
    for (m, method) in exp.methods.iter().enumerate() {
        let mut worst = 0.0f64;
        for t in 0..3 {
            let x0 = trial_setup(&exp, t).x0;
            let x0s: Vec<f64> = x0.iter().enumerate().map(|(q, v)| v + c[q % 2]).collect();
            let a = simulate(&exp, m, t, x0);
            let b = simulate(&shifted, m, t, x0s);
            if a.diverged_at != b.diverged_at {
                assert!(method.is_oracle(), "{} diverged differently", method.name());
                worst = f64::INFINITY;
            }
            for (p, q) in a.curve.iter().zip(&b.curve) {
                worst = worst.max((p - q).abs() / p.abs().max(q.abs()).max(1e-300));
            }
            if !method.is_oracle() {
                assert_eq!(a.flags, b.flags, "{}", method.name());
            }
        }
        report.push(if worst.is_finite() {
            format!("{}: {worst:.1e}", method.name())
        } else {
            format!("{}: diverges", method.name())
        });
        if method.is_oracle() {
            assert!(
                worst > 1e-3,
                "{} is not expected to be equivariant",
                method.name()
            );
        } else {
            assert!(worst < 1e-9, "{}: {worst}", method.name());
        }
    }
    println!(
        "max relative change of V[k] under a shift by {c:?}: {}",
        report.join(", ")
    );
}

/// With noise, random attacker sets and every method, results are bit-identical for any
/// thread count and a trial is the same alone or in the batch.
#[test]
fn noisy_runs_are_bit_identical_across_thread_counts() {
    let attack = "[attack]\nrandom = { model = \"total\", count = 1 }\nkind = \"noise\"\nscale = 0.2\nstart = 30";
    let exp = config(attack, 6, ALL_METHODS)
        .validate()
        .and_then(Experiment::calibrate)
        .unwrap();
    let run_with = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| run_all(&exp, &|| {}))
    };
    let (one, three) = (run_with(1), run_with(3));
    assert_eq!(one.len(), 6 * exp.methods.len());
    let bits = |c: &[f64]| c.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    for (a, b) in one.iter().zip(&three) {
        assert_eq!(bits(&a.curve), bits(&b.curve));
        assert_eq!(
            (&a.flags, &a.detections, a.alarms),
            (&b.flags, &b.detections, b.alarms)
        );
    }
    // Common random numbers: every method of a trial faces the same attacker.
    for t in 0..6 {
        let sets: Vec<_> = one
            .iter()
            .filter(|o| o.trial == t)
            .map(|o| o.attackers.clone())
            .collect();
        assert!(sets.iter().all(|s| s == &sets[0] && s.len() == 1));
    }
    let alone = sosh_sim::run_trial(&exp, 7, 4);
    assert_eq!(alone, one[7 * 6 + 4]);
}

/// The thresholds file round-trips exactly and a config can name it.
#[test]
fn thresholds_file_round_trips_and_is_used() {
    let exp = config(BIAS50, 2, NOMINAL)
        .validate()
        .and_then(Experiment::calibrate)
        .unwrap();
    let cal = sosh_sim::calibrate(&exp, &sosh_detect::Predictor::Nominal, 5, 20);
    let file = ThresholdsFile::new("detect-test", &cal, 20, 3.0, 1e-9);
    let text = file.to_toml();
    assert!(text.contains("[[link]]") && text.contains("[[agent]]"));
    let dir = std::env::temp_dir().join(format!("sosh-thresholds-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("th.toml");
    std::fs::write(&path, &text).unwrap();
    let back = ThresholdsFile::load(&path).unwrap();
    assert_eq!(back.clone().into_thresholds(), cal.thresholds);
    let mut cfg = config(BIAS50, 2, NOMINAL);
    cfg.detection.as_mut().unwrap().thresholds = path.display().to_string();
    let from_file = cfg.validate().and_then(Experiment::calibrate).unwrap();
    let info = from_file.detection.as_ref().unwrap();
    assert_eq!(info.setup.thresholds.as_deref(), Some(&cal.thresholds));
    assert!(info.in_sample.is_some());
    // A file calibrated for another predictor is refused, naming the key.
    let mut cfg = config(BIAS50, 2, NOMINAL);
    let d = cfg.detection.as_mut().unwrap();
    d.thresholds = path.display().to_string();
    d.predictor = sosh_sim::config::PredictorSpec::Taylor2;
    let e = cfg.validate().and_then(Experiment::calibrate).unwrap_err();
    assert_eq!(e.key, "detection.thresholds");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The paper's config has no noise and no detection, and its outcomes carry no flags.
#[test]
fn paper_config_is_untouched_by_detection() {
    let exp = Experiment::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/paper.toml"
    )))
    .unwrap();
    assert!(
        exp.detection.is_none()
            && !exp.noise.process.is_active()
            && !exp.noise.broadcast.is_active()
    );
    let o = sosh_sim::run_trial(&exp, 0, 0);
    assert!(o.flags.is_empty() && o.detections.is_empty() && o.attackers == vec![2]);
}

/// Validation reads and simulates nothing; calibration is its own step, and an uncalibrated
/// experiment refuses to run instead of reporting that nothing was flagged.
#[test]
fn validation_reads_nothing_and_calibration_is_explicit() {
    let mut cfg = config(BIAS50, 2, NOMINAL);
    cfg.detection.as_mut().unwrap().thresholds = "/nonexistent/thresholds.toml".into();
    let exp = cfg.validate().unwrap();
    assert!(exp.needs_calibration());
    let e = exp.calibrate().unwrap_err();
    assert_eq!(e.key, "detection.thresholds", "{e}");

    let inline = config(BIAS50, 2, NOMINAL).validate().unwrap();
    assert!(inline.needs_calibration());
    let refused =
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run_all(&inline, &|| {})));
    assert!(refused.is_err());
    let ready = inline.calibrate().unwrap();
    assert!(!ready.needs_calibration());
    let o = run_all(&ready, &|| {});
    assert!(o.iter().any(|t| !t.detections.is_empty()));
}
