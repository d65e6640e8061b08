//! Attacks that know the detector or act together: the stealthy attacker against the κσ
//! test it was built for, and coordinated attackers against W-MSR.

use sosh_sim::Validate;
use sosh_sim::{
    Experiment, ExperimentConfig, Parallelism, record_trajectory, run_trial_rules, run_trial_with,
};

fn build(text: &str) -> Experiment {
    ExperimentConfig::from_toml_str(text)
        .unwrap()
        .validate()
        .and_then(Experiment::calibrate)
        .unwrap()
}

/// K5 (the paper's pentagon) with agent 2 attacked from k = 50, the κσ pipeline and no
/// mitigation; `noise` is a `[noise]` section or empty, `attack` the attack's keys.
fn stealthy_text(noise: &str, attack: &str, floor: f64) -> String {
    format!(
        r#"
name = "stealthy"
seed = 3
trials = 4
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
{noise}
[attack]
agents = [2]
start = 50
{attack}
[metrics]
bootstrap = 10
[detection]
kappa = 3.0
calibration_trials = 20
floor = {floor}
[[method]]
kind = "none"
[[method]]
kind = "sosh"
hallucination = "nominal"
"#
    )
}

const NOISE: &str = "[noise]\nprocess = { kind = \"gaussian\", scale = 0.001 }\nbroadcast = { kind = \"gaussian\", scale = 0.01 }";

#[test]
fn a_stealthy_attack_below_the_threshold_is_never_flagged_without_noise() {
    // Noise-free residuals are round-off, so δ is the floor: 0.02.
    let mut v_end = Vec::new();
    for (rho, flagged) in [(0.5, false), (0.99, false), (1.2, true)] {
        let attack = format!("kind = \"stealthy\"\nrho = {rho}\nvector = [1.0, 0.0]");
        let exp = build(&stealthy_text("", &attack, 0.02));
        for t in 0..exp.config.trials {
            let out = run_trial_with(&exp, 1, t, Parallelism::Serial);
            let hit = out.flags.iter().any(|f| f.attacked);
            assert_eq!(hit, flagged, "ρ = {rho}, trial {t}: {:?}", out.flags);
            if !flagged {
                assert!(
                    out.flags.is_empty(),
                    "ρ = {rho}: no false alarm without noise"
                );
                if t == 0 {
                    v_end.push(out.curve[200]);
                }
            }
        }
    }
    // Unflagged, the loop is linear in the injection ρδu, so V grows as ρ²; the consensus
    // pull bounds the lie (ρδ per step against Δt·|N_j| per unit of offset), so V stays
    // small: about 2e-4 at ρ = 0.5 here.
    let ratio = v_end[1] / v_end[0];
    assert!(v_end[0] > 1e-5, "V = {}", v_end[0]);
    assert!(
        (ratio - (0.99f64 / 0.5).powi(2)).abs() < 0.02,
        "ratio {ratio}"
    );
}

#[test]
fn with_noise_a_stealthy_attack_is_flagged_about_as_often_as_an_honest_agent() {
    let attack = "kind = \"stealthy\"\nrho = 0.5\nvector = [1.0, 1.0]";
    let exp = build(&stealthy_text(NOISE, attack, 1e-9));
    let (mut attacked, mut pairs) = (0, 0);
    for t in 0..exp.config.trials {
        let out = run_trial_with(&exp, 1, t, Parallelism::Serial);
        pairs += out.detections.len();
        attacked += out
            .detections
            .iter()
            .filter(|d| d.detected_at.is_some())
            .count();
        // The same bits through the rules (the kernel declines a stealthy attack).
        assert_eq!(out, run_trial_rules(&exp, 1, t));
    }
    // At most a quarter of the (trial, receiver) pairs ever flag it over 150 steps,
    // where a bias of the same size is flagged by all of them at once.
    assert!(pairs == 16 && attacked <= 4, "{attacked} of {pairs}");
    let bias = build(&stealthy_text(
        NOISE,
        "kind = \"bias\"\nvector = [0.3, 0.3]",
        1e-9,
    ));
    for t in 0..bias.config.trials {
        let out = run_trial_with(&bias, 1, t, Parallelism::Serial);
        assert!(out.detections.iter().all(|d| d.detected_at.is_some()));
    }
}

#[test]
fn the_attacker_who_knows_only_the_statistics_stays_hidden_with_a_smaller_kappa() {
    let hidden = "kind = \"stealthy\"\nrho = 0.9\nvector = [0.0, 1.0]\nassumed_kappa = 2.0";
    let exp = build(&stealthy_text("", hidden, 0.02));
    for t in 0..exp.config.trials {
        assert!(
            run_trial_with(&exp, 1, t, Parallelism::Serial)
                .flags
                .is_empty()
        );
    }
}

#[test]
fn stealthy_and_coordinated_keys_are_checked() {
    let cases = [
        (
            "kind = \"stealthy\"\nvector = [1.0, 0.0]",
            "attack.rho: required for kind \"stealthy\" (ρ > 0)",
        ),
        (
            "kind = \"stealthy\"\nrho = 0.5\nvector = [0.0, 0.0]",
            "attack.vector: the drift direction must be a non-zero vector",
        ),
        (
            "kind = \"bias\"\nrho = 0.5\nvector = [1.0, 0.0]",
            "attack.rho: not used by kind \"bias\"",
        ),
        (
            "kind = \"coordinated\"\npath = [[1, 0.0, 0.0]]",
            "attack.path[0]: needs [step, 2 offsets], finite, steps strictly increasing from 0, got [1.0, 0.0, 0.0]",
        ),
        (
            "kind = \"coordinated\"\npath = [[0, 0.0, 0.0], [0, 1.0, 1.0]]",
            "attack.path[1]: needs [step, 2 offsets], finite, steps strictly increasing from 0, got [0.0, 1.0, 1.0]",
        ),
    ];
    for (attack, msg) in cases {
        let e = ExperimentConfig::from_toml_str(&stealthy_text("", attack, 0.02))
            .unwrap()
            .validate()
            .err()
            .unwrap_or_else(|| panic!("{attack} accepted"));
        assert_eq!(e.to_string(), msg);
    }
    let no_detection = stealthy_text(
        "",
        "kind = \"stealthy\"\nrho = 0.5\nvector = [1.0, 0.0]",
        0.02,
    );
    let cut = no_detection.find("[detection]").unwrap();
    let text = format!("{}[[method]]\nkind = \"none\"\n", &no_detection[..cut]);
    let e = ExperimentConfig::from_toml_str(&text)
        .unwrap()
        .validate()
        .err()
        .unwrap();
    assert_eq!(
        e.to_string(),
        "attack.kind: \"stealthy\" needs a [detection] section (the thresholds it stays under)"
    );
}

/// K9 is 5-robust, so W-MSR with F = 2 tolerates two attackers anywhere.
fn coordinated_text(agents: &str, f: usize) -> String {
    format!(
        r#"
name = "coordinated"
seed = 4
trials = 3
steps = 150
dt = 0.05
[graph]
kind = "complete"
n = 9
[formation]
kind = "polygon"
[initial]
low = -0.5
high = 1.5
[attack]
agents = {agents}
kind = "coordinated"
path = [[0, 0.0, 0.0], [40, 6.0, -4.0], [80, -6.0, 4.0]]
start = 10
[metrics]
v_at = 100
steady_window = [140, 149]
auc_end = 100
bootstrap = 10
[[method]]
kind = "wmsr"
f = {f}
variant = "standard"
[[method]]
kind = "none"
"#
    )
}

/// Largest distance, per coordinate, of a normal agent's `z = x − p` outside the box of the
/// normal agents' initial `z`, over the whole trajectory.
fn worst_hull_exit(exp: &Experiment, method: usize, attackers: &[usize]) -> f64 {
    let p = exp.formation.positions();
    let n = exp.graph.n_nodes();
    let mut worst: f64 = 0.0;
    for t in 0..exp.config.trials {
        let tr = record_trajectory(exp, method, t, 1);
        let z =
            |f: &sosh_sim::TrajectoryFrame, i: usize, c: usize| f.states[i * 2 + c] - p[i * 2 + c];
        for c in 0..2 {
            let first = &tr.frames[0];
            let normal = (0..n).filter(|i| !attackers.contains(i));
            let lo = normal
                .clone()
                .map(|i| z(first, i, c))
                .fold(f64::INFINITY, f64::min);
            let hi = normal
                .clone()
                .map(|i| z(first, i, c))
                .fold(f64::NEG_INFINITY, f64::max);
            for f in &tr.frames {
                for i in normal.clone() {
                    let v = z(f, i, c);
                    worst = worst.max(lo - v).max(v - hi);
                }
            }
        }
    }
    worst
}

#[test]
fn coordinated_attackers_within_f_leave_wmsr_normal_agents_in_the_normal_hull() {
    let exp = build(&coordinated_text("[3, 7]", 2));
    assert!(worst_hull_exit(&exp, 0, &[3, 7]) <= 1e-12);
    // Without trimming the shared lie drags everyone out; with three attackers, more
    // than F = 2, W-MSR is not safe either.
    assert!(worst_hull_exit(&exp, 1, &[3, 7]) > 0.1);
    let three = build(&coordinated_text("[1, 3, 7]", 2));
    assert!(worst_hull_exit(&three, 0, &[1, 3, 7]) > 0.1);
}

#[test]
fn coordinated_attackers_broadcast_one_consistent_offset() {
    let exp = build(&coordinated_text("[3, 7]", 2));
    let tr = record_trajectory(&exp, 1, 0, 1);
    let (offsets, targets) = exp.graph.csr();
    // At k = 10 + 20 the shared offset is halfway to the second waypoint: (3, −2).
    let f = &tr.frames[30];
    for i in [0usize, 5] {
        for l in offsets[i]..offsets[i + 1] {
            let j = targets[l];
            if j == 3 || j == 7 {
                for (c, want) in [3.0, -2.0].into_iter().enumerate() {
                    let got = f.received[l * 2 + c] - f.states[j * 2 + c];
                    assert!((got - want).abs() < 1e-12, "{i} ← {j}: {got} vs {want}");
                }
            }
        }
    }
}
