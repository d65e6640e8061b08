//! Sequential detectors in the SOSH pipeline: the kernel against the per-agent rules, the
//! paper's test recovered through the sequential path, and calibration to a false-alarm
//! rate.

use sosh_sim::Validate;
use sosh_sim::{Experiment, ExperimentConfig, Parallelism, run_trial_rules, run_trial_with};

fn text(graph: &str, attack: &str, detector: &str, reconnect: &str) -> String {
    format!(
        r#"
name = "detectors"
seed = 9
trials = 3
steps = 80
dt = 0.05
[graph]
{graph}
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
v_at = 10
steady_window = [70, 79]
auc_end = 10
bootstrap = 10
[detection]
predictor = "nominal"
kappa = 3.0
calibration_trials = 6
warm_up = 3
{reconnect}
[[method]]
kind = "sosh"
hallucination = "nominal"
[[method]]
kind = "sosh"
hallucination = "nominal"
detector = {detector}
"#
    )
}

fn build(text: &str) -> Experiment {
    ExperimentConfig::from_toml_str(text)
        .unwrap()
        .validate()
        .and_then(Experiment::calibrate)
        .unwrap()
}

const BIAS: &str = "[attack]\nagents = [2]\nkind = \"bias\"\nvector = [0.3, 0.3]\nstart = 20";

const DETECTORS: [&str; 6] = [
    "{ kind = \"cusum\", drift = 0.5, h = 6.0 }",
    "{ kind = \"cusum\", drift = 0.5, false_alarm_rate = 0.001 }",
    "{ kind = \"chi_square\", window = 5, false_alarm_rate = 0.001 }",
    "{ kind = \"ewma\", lambda = 0.2, false_alarm_rate = 0.001 }",
    "{ kind = \"adaptive\", forgetting = 0.05, warm_up = 10, false_alarm_rate = 0.001 }",
    "{ kind = \"kappa_sigma\", false_alarm_rate = 0.001 }",
];

#[test]
fn the_pipeline_kernel_runs_every_detector_as_the_rules_do() {
    let graphs = [
        "kind = \"complete\"\nn = 6",
        "kind = \"circulant\"\nn = 14\nk = 3",
    ];
    let mut flagged = 0;
    for g in graphs {
        for d in DETECTORS {
            for reconnect in ["reconnect = 3", ""] {
                let exp = build(&text(g, BIAS, d, reconnect));
                for t in 0..exp.config.trials {
                    let fast = run_trial_with(&exp, 1, t, Parallelism::Serial);
                    let slow = run_trial_rules(&exp, 1, t);
                    let what = format!("{d} / {g} / {reconnect}");
                    assert_eq!(fast.flags, slow.flags, "{what}");
                    assert_eq!(fast.detections, slow.detections, "{what}");
                    assert_eq!(fast.alarms, slow.alarms, "{what}");
                    for (a, b) in fast.curve.iter().zip(&slow.curve) {
                        assert!(
                            (a - b).abs() <= 1e-9 * (1.0 + b.abs()),
                            "{what}: {a} vs {b}"
                        );
                    }
                    flagged += fast.flags.len();
                }
            }
        }
    }
    assert!(flagged > 0, "the scenarios must exercise flagging");
}

#[test]
fn kappa_sigma_through_the_sequential_path_is_the_papers_test() {
    for reconnect in ["reconnect = 3", ""] {
        let exp = build(&text(
            "kind = \"complete\"\nn = 5",
            BIAS,
            "{ kind = \"kappa_sigma\", kappa = 3.0 }",
            reconnect,
        ));
        assert_eq!(exp.methods[1].name(), "sosh_nominal_kappa_sigma");
        for t in 0..exp.config.trials {
            let paper = run_trial_with(&exp, 0, t, Parallelism::Serial);
            let seq = run_trial_with(&exp, 1, t, Parallelism::Serial);
            assert!(!paper.flags.is_empty());
            assert_eq!(paper.curve, seq.curve);
            assert_eq!(paper.flags, seq.flags);
            assert_eq!(paper.alarms, seq.alarms);
        }
    }
}

#[test]
fn a_calibrated_detector_meets_its_rate_on_fresh_attack_free_trials() {
    // Attack-free: every alarm is false. Latching, so a link is tested until its first
    // (false) alarm, as a receiver that disconnects sees it.
    for d in DETECTORS.iter().skip(1) {
        let t = text("kind = \"complete\"\nn = 5", "", d, "reconnect = 1")
            .replace("trials = 3", "trials = 40")
            .replace("calibration_trials = 6", "calibration_trials = 60");
        let exp = build(&t);
        let (mut alarms, mut tests) = (0u64, 0u64);
        for trial in 0..exp.config.trials {
            let out = run_trial_with(&exp, 1, trial, Parallelism::Serial);
            alarms += out.alarms.false_alarms;
            tests += out.alarms.link_tests;
        }
        // 40 trials × 20 links × 77 tested steps; the rate is 0.001 per link-step in sample.
        // Alarms of a sequential statistic come in runs, so allow a wide factor rather
        // than a binomial interval.
        let rate = alarms as f64 / tests as f64;
        assert!(tests > 50_000, "{d}: {tests}");
        assert!(rate <= 0.004, "{d}: rate {rate} ({alarms} of {tests})");
        assert!(
            alarms > 0,
            "{d}: a test at a rate of 0.001 must raise some alarm"
        );
    }
}

#[test]
fn detector_keys_are_checked() {
    let bad = [
        (
            "{ kind = \"cusum\", drift = 0.5 }",
            "method[1].detector.h: required unless false_alarm_rate is given",
        ),
        (
            "{ kind = \"cusum\", drift = 0.5, h = 3.0, false_alarm_rate = 0.01 }",
            "method[1].detector.h: give either it or false_alarm_rate, not both",
        ),
        (
            "{ kind = \"ewma\", lambda = 0.2, false_alarm_rate = 2.0 }",
            "method[1].detector.false_alarm_rate: must be in [0, 1], got 2",
        ),
    ];
    for (d, msg) in bad {
        let e = ExperimentConfig::from_toml_str(&text("kind = \"complete\"\nn = 5", BIAS, d, ""))
            .unwrap()
            .validate()
            .err()
            .unwrap_or_else(|| panic!("{d} accepted"));
        assert_eq!(e.to_string(), msg);
    }
    let agent = text(
        "kind = \"complete\"\nn = 5",
        BIAS,
        DETECTORS[0],
        "flag_rule = \"agent\"",
    );
    let e = ExperimentConfig::from_toml_str(&agent)
        .unwrap()
        .validate()
        .err()
        .unwrap();
    assert!(
        e.to_string()
            .starts_with("detection.flag_rule: must be \"link\""),
        "{e}"
    );
}
