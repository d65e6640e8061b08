//! The monomorphised kernels against the per-agent rules of the same methods, and the
//! independence of the output from thread count and agent-parallel splitting.

use sosh_sim::Validate;
use sosh_sim::{
    Experiment, ExperimentConfig, Parallelism, TrialOutcome, run_all, run_trial_rules,
    run_trial_with,
};

const METHODS: &str = r#"
[[method]]
kind = "none"
[[method]]
kind = "huber"
c = 0.5
[[method]]
kind = "wmsr"
f = 1
variant = "standard"
[[method]]
kind = "wmsr"
f = 2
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
kind = "sosh_oracle"
gamma = 0.3
m = 0.5
"#;

fn experiment(graph: &str, attack: &str, noise: &str, steps: usize) -> Experiment {
    experiment_with_step(graph, attack, noise, steps, "dt = 0.05")
}

/// [`experiment`] with its own `dt` line (and optionally a `divergence_bound`).
fn experiment_with_step(
    graph: &str,
    attack: &str,
    noise: &str,
    steps: usize,
    step: &str,
) -> Experiment {
    let text = format!(
        r#"
name = "kernels"
seed = 11
trials = 2
steps = {steps}
{step}
[graph]
{graph}
[formation]
kind = "polygon"
[initial]
low = -0.5
high = 1.5
[attack]
{attack}
[metrics]
v_at = 10
steady_window = [{a}, {b}]
auc_end = 10
bootstrap = 10
{noise}
{METHODS}
"#,
        a = steps - 5,
        b = steps - 1,
    );
    ExperimentConfig::from_toml_str(&text)
        .unwrap()
        .validate()
        .and_then(Experiment::calibrate)
        .unwrap()
}

/// Curves agree to rounding: the kernels work in deviation coordinates, the rules in
/// absolute ones.
fn assert_close(a: &TrialOutcome, b: &TrialOutcome, what: &str) {
    assert_eq!(a.diverged_at, b.diverged_at, "{what}");
    assert_eq!(a.curve.len(), b.curve.len(), "{what}");
    for (k, (x, y)) in a.curve.iter().zip(&b.curve).enumerate() {
        let tol = 1e-9 * x.abs().max(y.abs()) + 1e-13;
        assert!((x - y).abs() <= tol, "{what}: V[{k}] = {x} vs {y}");
    }
}

#[test]
fn kernels_match_the_rules_for_every_attack_kind_and_graph() {
    let graphs = [
        "kind = \"complete\"\nn = 5",
        "kind = \"circulant\"\nn = 12\nk = 3",
        "kind = \"random_geometric\"\nn = 15\nradius = 0.5\nseed = 3",
    ];
    let attacks = [
        "agents = [2]\nkind = \"bias\"\nvector = [3.0, 3.0]",
        "agents = [1]\nkind = \"ramp\"\nvector = [0.1, -0.05]\nstart = 3",
        "agents = [2]\nkind = \"two_faced\"\nvector = [1.0, 2.0]\nstart = 2\nend = 20",
        "agents = [0]\nkind = \"noise\"\nscale = 0.5",
        "agents = [3]\nkind = \"replay\"\nwindow = [0, 4]\nstart = 6",
        "agents = [3]\nkind = \"frozen\"\nstart = 5",
    ];
    let noises = [
        "",
        "[noise.process]\nkind = \"gaussian\"\nscale = 0.01\n[noise.broadcast]\nkind = \"gaussian\"\nscale = 0.02",
    ];
    for g in graphs {
        for a in attacks {
            for noise in noises {
                let exp = experiment(g, a, noise, 40);
                for m in 0..exp.methods.len() {
                    for t in 0..exp.config.trials {
                        let fast = run_trial_with(&exp, m, t, Parallelism::Serial);
                        let slow = run_trial_rules(&exp, m, t);
                        let what = format!(
                            "{} / {g} / {a} / noise {}",
                            exp.methods[m].name(),
                            !noise.is_empty()
                        );
                        assert_close(&fast, &slow, &what);
                    }
                }
            }
        }
    }
}

#[test]
fn agent_parallel_steps_equal_serial_ones_bit_for_bit() {
    // More agents than one chunk, so the split and the chunked V[k] reduction are exercised.
    // With broadcast noise the spoofed values are written into the broadcast array, without
    // it the links out of attacked agents are patched (also checked against the rules);
    // attacked agents on both sides of a chunk boundary. On 2 and 3 threads the agents at
    // the ends of a thread's block (the ring wraps around) read other threads' blocks.
    let noisy = "[noise.process]\nkind = \"gaussian\"\nscale = 0.01\n\
                 [noise.broadcast]\nkind = \"gaussian\"\nscale = 0.01";
    for noise in [noisy, ""] {
        let exp = experiment(
            "kind = \"circulant\"\nn = 9000\nk = 2",
            "agents = [2, 4000, 4096]\nkind = \"bias\"\nvector = [3.0, 3.0]",
            noise,
            12,
        );
        for m in 0..exp.methods.len() {
            let serial = run_trial_with(&exp, m, 1, Parallelism::Serial);
            if noise.is_empty() {
                let what = format!("{} at 9000 agents", exp.methods[m].name());
                assert_close(&serial, &run_trial_rules(&exp, m, 1), &what);
            }
            for threads in [1, 2, 3] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                let par = pool.install(|| run_trial_with(&exp, m, 1, Parallelism::Agents));
                assert_eq!(
                    serial,
                    par,
                    "{} with {threads} threads, noise {}",
                    exp.methods[m].name(),
                    !noise.is_empty()
                );
            }
        }
    }
}

#[test]
fn a_diverging_agent_parallel_trial_stops_where_the_serial_one_does() {
    // Δt far above 2/λ_max(L) = 0.25: every method's update grows until the states leave the
    // bound, at a step the team's threads must agree on with the serial loop.
    let exp = experiment_with_step(
        "kind = \"circulant\"\nn = 9000\nk = 2",
        "agents = [2, 4000, 4096]\nkind = \"bias\"\nvector = [3.0, 3.0]",
        "",
        30,
        "dt = 1.0\ndivergence_bound = 1e6",
    );
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let mut diverged = 0;
    for m in 0..exp.methods.len() {
        let serial = run_trial_with(&exp, m, 0, Parallelism::Serial);
        let par = pool.install(|| run_trial_with(&exp, m, 0, Parallelism::Agents));
        assert_eq!(serial, par, "{}", exp.methods[m].name());
        diverged += usize::from(serial.diverged_at.is_some_and(|k| k < 30));
    }
    // At least the no-mitigation method diverges; the check above covered a stopped trial.
    assert!(diverged >= 1, "no method diverged");
}

#[test]
fn run_all_is_identical_for_any_thread_count() {
    let exp = experiment(
        "kind = \"circulant\"\nn = 30\nk = 2",
        "agents = [2]\nkind = \"bias\"\nvector = [3.0, 3.0]",
        "[noise.process]\nkind = \"gaussian\"\nscale = 0.01",
        30,
    );
    let runs: Vec<Vec<TrialOutcome>> = [1, 2, 4]
        .iter()
        .map(|&t| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .unwrap()
                .install(|| run_all(&exp, &|| {}))
        })
        .collect();
    assert_eq!(runs[0], runs[1]);
    assert_eq!(runs[0], runs[2]);
}

fn pipeline_experiment(graph: &str, attack: &str, flag_rule: &str, reconnect: &str) -> Experiment {
    ExperimentConfig::from_toml_str(&pipeline_text(graph, attack, flag_rule, reconnect))
        .unwrap()
        .validate()
        .and_then(Experiment::calibrate)
        .unwrap()
}

fn pipeline_text(graph: &str, attack: &str, flag_rule: &str, reconnect: &str) -> String {
    format!(
        r#"
name = "pipeline"
seed = 5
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
[attack]
{attack}
[metrics]
v_at = 10
steady_window = [70, 79]
auc_end = 10
bootstrap = 10
[detection]
predictor = "nominal"
kappa = 2.5
thresholds = "inline"
calibration_trials = 4
warm_up = 3
flag_rule = "{flag_rule}"
{reconnect}
[[method]]
kind = "sosh"
hallucination = "nominal"
[[method]]
kind = "sosh"
hallucination = "oracle"
gamma = 0.3
m = 0.5
"#
    )
}

#[test]
fn pipeline_kernel_matches_the_rules_flags_detections_and_alarms() {
    let graphs = [
        "kind = \"complete\"\nn = 6",
        "kind = \"circulant\"\nn = 14\nk = 3",
    ];
    let attacks = [
        "agents = [2]\nkind = \"bias\"\nvector = [3.0, 3.0]\nstart = 20",
        "agents = [1]\nkind = \"ramp\"\nvector = [0.05, 0.0]\nstart = 10",
        "agents = [3]\nkind = \"frozen\"\nstart = 15",
    ];
    let mut flagged_any = false;
    for g in graphs {
        for a in attacks {
            for (rule, reconnect) in [("link", "reconnect = 3"), ("agent", "")] {
                let exp = pipeline_experiment(g, a, rule, reconnect);
                for m in 0..exp.methods.len() {
                    for t in 0..exp.config.trials {
                        let fast = run_trial_with(&exp, m, t, Parallelism::Serial);
                        let slow = run_trial_rules(&exp, m, t);
                        let what = format!("{} / {g} / {a} / {rule}", exp.methods[m].name());
                        assert_close(&fast, &slow, &what);
                        assert_eq!(fast.flags, slow.flags, "{what}");
                        assert_eq!(fast.detections, slow.detections, "{what}");
                        assert_eq!(fast.alarms, slow.alarms, "{what}");
                        flagged_any |= !fast.flags.is_empty();
                    }
                }
            }
        }
    }
    assert!(flagged_any, "the scenarios must exercise flagging");
}

#[test]
fn pipeline_agent_parallel_steps_equal_serial_ones_bit_for_bit() {
    // Two chunks of agents, a short horizon and one calibration trial keep it fast.
    let text = pipeline_text(
        "kind = \"circulant\"\nn = 4500\nk = 2",
        "agents = [2, 4200]\nkind = \"bias\"\nvector = [3.0, 3.0]\nstart = 10",
        "link",
        "reconnect = 3",
    )
    .replace("steps = 80", "steps = 25")
    .replace("steady_window = [70, 79]", "steady_window = [15, 24]")
    .replace("calibration_trials = 4", "calibration_trials = 1");
    let exp = ExperimentConfig::from_toml_str(&text)
        .unwrap()
        .validate()
        .and_then(Experiment::calibrate)
        .unwrap();
    for m in 0..exp.methods.len() {
        let serial = run_trial_with(&exp, m, 0, Parallelism::Serial);
        assert!(!serial.flags.is_empty());
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let par = pool.install(|| run_trial_with(&exp, m, 0, Parallelism::Agents));
            assert_eq!(
                serial,
                par,
                "{} with {threads} threads",
                exp.methods[m].name()
            );
        }
    }
}

#[test]
fn calibration_through_the_kernel_equals_calibration_through_the_rules() {
    use sosh_detect::{Calibrator, Predictor};
    use sosh_mitigate::{DetectionSetup, Hallucination, SoshPipeline};
    use sosh_sim::{TrialSetup, calibrate, calibration_rng, simulate_with};
    use std::sync::Arc;

    let exp = pipeline_experiment(
        "kind = \"circulant\"\nn = 10\nk = 2",
        "agents = [2]\nkind = \"bias\"\nvector = [3.0, 3.0]",
        "link",
        "",
    );
    let (warm_up, trials) = (3, 3);
    let fast = calibrate(&exp, &Predictor::Nominal, warm_up, trials);
    let monitor = SoshPipeline::new(
        Arc::new(DetectionSetup::monitor(Predictor::Nominal, warm_up)),
        Hallucination::Nominal,
        None,
    )
    .unwrap();
    let none = sosh_sim::Attack::none(exp.graph.n_nodes());
    let mut all = Calibrator::new(&exp.graph);
    for t in 0..trials {
        let setup = TrialSetup::draw(&exp, &none, calibration_rng(exp.config.seed, t));
        let mut cal = Calibrator::new(&exp.graph);
        simulate_with(&exp, &monitor, 0, t, setup, &mut |k, i, links| {
            if k >= warm_up {
                let row: Vec<Option<f64>> = links.iter().map(|l| l.residual).collect();
                cal.record(i, &row);
            }
        });
        all.merge(&cal);
    }
    let slow = all.finish("nominal", warm_up);
    assert_eq!(fast.thresholds.links.len(), slow.thresholds.links.len());
    for (a, b) in fast.thresholds.links.iter().zip(&slow.thresholds.links) {
        assert_eq!(
            (a.agent, a.neighbor, a.stats.count),
            (b.agent, b.neighbor, b.stats.count)
        );
        assert!((a.stats.mean - b.stats.mean).abs() <= 1e-9 * b.stats.mean.abs());
        assert!((a.stats.std - b.stats.std).abs() <= 1e-7 * b.stats.std.abs() + 1e-15);
    }
}

/// Networks whose links can be silent or late, each with its missing-message rule.
const NETWORKS: [&str; 6] = [
    "[network]\nloss = 0.2",
    "[network]\nloss = 0.3\nmissing = \"absent\"",
    "[network]\nloss = 0.25\nloss_symmetric = true\nmissing = \"absent\"",
    "[network]\ndelay = 2",
    "[network]\ndelay = 1\ndelay_max = 3\nloss = 0.1\nmissing = \"absent\"",
    "[network]\ndelay = 0\ndelay_max = 2\nmissing = \"hold\"",
];

/// Double integrators (stable at Δt = 0.05 on these graphs).
const DOUBLE: &str = "[dynamics]\nkind = \"double\"\nk_v = 2.0";

#[test]
fn kernels_match_the_rules_on_lossy_delayed_and_silenced_links() {
    let graphs = [
        "kind = \"complete\"\nn = 5",
        "kind = \"circulant\"\nn = 12\nk = 3",
        "kind = \"random_geometric\"\nn = 15\nradius = 0.5\nseed = 3",
    ];
    // A spoofed value that ends (so that held values of the attack outlive it), a
    // receiver-dependent one, and links that a denial of service silences.
    let attacks = [
        "agents = [2]\nkind = \"bias\"\nvector = [3.0, 3.0]\nend = 25",
        "agents = [2]\nkind = \"two_faced\"\nvector = [1.0, 2.0]\nstart = 2\nend = 20",
        "agents = [1]\nkind = \"dos\"\nstart = 5\nend = 30",
        "agents = [3]\nkind = \"dos\"\nreceivers = [0, 4]\nstart = 3",
    ];
    let noisy = "[noise.process]\nkind = \"gaussian\"\nscale = 0.01\n[noise.broadcast]\nkind = \"gaussian\"\nscale = 0.02";
    let mut cases = Vec::new();
    for net in NETWORKS {
        for a in &attacks[..2] {
            cases.push((net, *a));
        }
    }
    for a in &attacks[2..] {
        cases.push(("", *a));
        cases.push(("[network]\nmissing = \"absent\"", *a));
        cases.push(("[network]\nloss = 0.2\nmissing = \"absent\"", *a));
    }
    for g in graphs {
        // Every other case with double integrators.
        for (c, &(net, a)) in cases.iter().enumerate() {
            for noise in ["", noisy] {
                for dynamics in [["", DOUBLE][c % 2]] {
                    let step = format!("dt = 0.05\n{net}\n{dynamics}");
                    let exp = experiment_with_step(g, a, noise, 40, &step);
                    for m in 0..exp.methods.len() {
                        for t in 0..exp.config.trials {
                            let fast = run_trial_with(&exp, m, t, Parallelism::Serial);
                            let slow = run_trial_rules(&exp, m, t);
                            let what = format!(
                                "{} / {g} / {net} / {a} / noise {} / {dynamics}",
                                exp.methods[m].name(),
                                !noise.is_empty()
                            );
                            assert_close(&fast, &slow, &what);
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn kernels_match_the_rules_for_double_integrators() {
    let graphs = [
        "kind = \"complete\"\nn = 5",
        "kind = \"random_geometric\"\nn = 15\nradius = 0.5\nseed = 3",
    ];
    let attacks = [
        "agents = [2]\nkind = \"bias\"\nvector = [3.0, 3.0]",
        "agents = [1]\nkind = \"ramp\"\nvector = [0.1, -0.05]\nstart = 3",
        "agents = [3]\nkind = \"replay\"\nwindow = [0, 4]\nstart = 6",
    ];
    for g in graphs {
        for a in attacks {
            let exp = experiment_with_step(g, a, "", 60, &format!("dt = 0.05\n{DOUBLE}"));
            for m in 0..exp.methods.len() {
                let fast = run_trial_with(&exp, m, 0, Parallelism::Serial);
                let slow = run_trial_rules(&exp, m, 0);
                assert_close(
                    &fast,
                    &slow,
                    &format!("{} / {g} / {a}", exp.methods[m].name()),
                );
            }
        }
    }
}

#[test]
fn lossy_and_double_integrator_trials_are_identical_for_one_and_two_threads() {
    // More agents than one chunk, attacked agents on both sides of a chunk boundary.
    let attack = "agents = [2, 4000, 4096]\nkind = \"bias\"\nvector = [3.0, 3.0]\nend = 8";
    let noisy = "[noise.process]\nkind = \"gaussian\"\nscale = 0.01\n\
                 [noise.broadcast]\nkind = \"gaussian\"\nscale = 0.01";
    for (net, dynamics) in [
        ("[network]\nloss = 0.1\nmissing = \"absent\"", ""),
        ("[network]\ndelay = 1\ndelay_max = 2", DOUBLE),
        ("", DOUBLE),
    ] {
        let step = format!("dt = 0.05\n{net}\n{dynamics}");
        let exp = experiment_with_step(
            "kind = \"circulant\"\nn = 4500\nk = 2",
            attack,
            noisy,
            12,
            &step,
        );
        for m in 0..exp.methods.len() {
            let serial = run_trial_with(&exp, m, 1, Parallelism::Serial);
            for threads in [1, 2] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                let par = pool.install(|| run_trial_with(&exp, m, 1, Parallelism::Agents));
                assert_eq!(
                    serial,
                    par,
                    "{} with {threads} threads / {net} / {dynamics}",
                    exp.methods[m].name()
                );
            }
        }
        let small = experiment_with_step(
            "kind = \"circulant\"\nn = 30\nk = 2",
            "agents = [2]\nkind = \"bias\"\nvector = [3.0, 3.0]",
            noisy,
            30,
            &step,
        );
        let runs: Vec<Vec<TrialOutcome>> = [1, 2]
            .iter()
            .map(|&t| {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(t)
                    .build()
                    .unwrap()
                    .install(|| run_all(&small, &|| {}))
            })
            .collect();
        assert_eq!(runs[0], runs[1], "{net} / {dynamics}");
    }
}

#[test]
fn pipeline_kernel_matches_the_rules_for_double_integrators() {
    let mut flagged_any = false;
    for g in [
        "kind = \"complete\"\nn = 6",
        "kind = \"circulant\"\nn = 14\nk = 3",
    ] {
        for a in [
            "agents = [2]\nkind = \"bias\"\nvector = [3.0, 3.0]\nstart = 20",
            "agents = [3]\nkind = \"frozen\"\nstart = 15",
        ] {
            let text = pipeline_text(g, a, "link", "reconnect = 3")
                .replace("[graph]", &format!("{DOUBLE}\n[graph]"));
            let exp = ExperimentConfig::from_toml_str(&text)
                .unwrap()
                .validate()
                .and_then(Experiment::calibrate)
                .unwrap();
            for m in 0..exp.methods.len() {
                for t in 0..exp.config.trials {
                    let fast = run_trial_with(&exp, m, t, Parallelism::Serial);
                    let slow = run_trial_rules(&exp, m, t);
                    let what = format!("{} / {g} / {a} / double", exp.methods[m].name());
                    assert_close(&fast, &slow, &what);
                    assert_eq!(fast.flags, slow.flags, "{what}");
                    assert_eq!(fast.detections, slow.detections, "{what}");
                    assert_eq!(fast.alarms, slow.alarms, "{what}");
                    flagged_any |= !fast.flags.is_empty();
                }
            }
        }
    }
    assert!(flagged_any, "the scenarios must exercise flagging");
}
