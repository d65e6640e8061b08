//! `hallucinate_missing`: the pipeline controls a link on which nothing arrived on its
//! hallucination instead of the held value.

use sosh_sim::Validate;
use sosh_sim::{Experiment, ExperimentConfig, Parallelism, run_trial_rules, run_trial_with};

fn build(network: &str, attack: &str) -> Experiment {
    let text = format!(
        r#"
name = "hallucinate_missing"
seed = 5
trials = 2
steps = 120
dt = 0.05
[graph]
kind = "complete"
n = 5
[formation]
kind = "polygon"
[initial]
low = -0.5
high = 1.5
{network}
{attack}
[metrics]
v_at = 100
steady_window = [110, 119]
auc_end = 100
bootstrap = 10
[detection]
kappa = 3.0
calibration_trials = 4
floor = 0.01
[[method]]
kind = "sosh"
hallucination = "nominal"
[[method]]
kind = "sosh"
hallucination = "nominal"
hallucinate_missing = true
[[method]]
kind = "sosh"
hallucination = "taylor1"
hallucinate_missing = true
"#
    );
    ExperimentConfig::from_toml_str(&text)
        .unwrap()
        .validate()
        .and_then(Experiment::calibrate)
        .unwrap()
}

fn max_gap(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn a_nominal_hallucination_of_a_silenced_honest_agent_is_its_true_state() {
    // Without noise, agent 0's messages to agent 1 are dropped from step 5 to 60. Agent 0
    // follows the protocol and agent 1 hears all of 0's neighbours, so the nominal model
    // predicts 0's state exactly: the run equals the attack-free one up to rounding, while
    // holding 0's last message pulls agent 1 towards a stale value.
    let dos = "[attack]\nagents = [0]\nkind = \"dos\"\nreceivers = [1]\nstart = 5\nend = 60";
    let free = "[attack]\nagents = [0]\nkind = \"dos\"\nreceivers = []\nstart = 5";
    let (attacked, clean) = (build("", dos), build("", free));
    for t in 0..2 {
        let base = run_trial_with(&clean, 0, t, Parallelism::Serial).curve;
        let hold = run_trial_with(&attacked, 0, t, Parallelism::Serial).curve;
        let nominal = run_trial_with(&attacked, 1, t, Parallelism::Serial).curve;
        let scale = base.iter().copied().fold(0.0, f64::max);
        assert!(max_gap(&nominal, &base) < 1e-12 * scale, "trial {t}");
        assert!(max_gap(&hold, &base) > 1e-4 * scale, "trial {t}");
        // Agent 1's own motion then departs from what its neighbours predict, and they
        // disconnect it: holding turns a silenced link into false alarms.
        let held = run_trial_with(&attacked, 0, t, Parallelism::Serial);
        assert!(
            held.flags.iter().any(|f| f.neighbor == 1),
            "{:?}",
            held.flags
        );
        let predicted = run_trial_with(&attacked, 1, t, Parallelism::Serial);
        assert!(predicted.flags.is_empty(), "{:?}", predicted.flags);
    }
}

#[test]
fn without_held_links_the_switch_changes_nothing_and_says_so() {
    let reliable = build(
        "",
        "[attack]\nagents = [0]\nkind = \"bias\"\nvector = [0.5, 0.0]\nstart = 20",
    );
    for t in 0..2 {
        // Both through the rules (the switch has no kernel).
        let a = run_trial_rules(&reliable, 0, t);
        let b = run_trial_rules(&reliable, 1, t);
        assert_eq!(a.curve, b.curve);
        assert_eq!(a.flags, b.flags);
    }
    let w = &reliable.warnings;
    assert!(
        w.iter().any(|w| w
            == "method[1].hallucinate_missing has no effect: every message arrives (no loss, delay or denial of service)"),
        "{w:?}"
    );
    let absent = build(
        "[network]\nloss = 0.2\nmissing = \"absent\"",
        "[attack]\nagents = [0]\nkind = \"bias\"\nvector = [0.5, 0.0]\nstart = 20",
    );
    assert!(absent.warnings.iter().any(|w| {
        w.starts_with("method[2].hallucinate_missing has no effect: network.missing = \"absent\"")
    }));
    assert_eq!(absent.methods[1].name(), "sosh_nominal_hallucinate_missing");
}
