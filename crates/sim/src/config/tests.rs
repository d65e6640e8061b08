//! Unit tests of config reading, validation and the resource estimate.

use super::*;

const PAPER: &str = r#"
name = "t"
seed = 1
trials = 2
steps = 10
dt = 0.05
[graph]
kind = "complete"
n = 5
[formation]
kind = "polygon"
[initial]
low = -0.5
high = 1.5
[attack]
agents = [2]
kind = "bias"
vector = [3.0, 3.0]
[metrics]
v_at = 5
steady_window = [6, 9]
auc_end = 5
[[method]]
kind = "none"
[[method]]
kind = "wmsr"
f = 1
"#;

#[test]
fn parses_and_validates() {
    let e = ExperimentConfig::from_toml_str(PAPER)
        .unwrap()
        .validate()
        .unwrap();
    assert_eq!(e.graph.n_nodes(), 5);
    assert_eq!(e.methods.len(), 2);
    assert_eq!(e.attacked_agents(), &[2]);
}

fn err_of(text: &str) -> ConfigError {
    match ExperimentConfig::from_toml_str(text).and_then(|c| c.validate()) {
        Ok(_) => panic!("expected an error"),
        Err(e) => e,
    }
}

#[test]
fn recorded_trajectories_name_the_larger_of_their_factors() {
    // Agents × kept steps: a huge grid names its side, a long horizon the stride.
    let with_trajectories = |graph: &str, steps: usize| {
        let text = PAPER
            .replace("kind = \"complete\"\nn = 5", graph)
            .replace("steps = 10", &format!("steps = {steps}"))
            .replace(
                "[graph]",
                "[trajectories]\nstride = 1\ntrials = [0, 1]\n[graph]",
            );
        let e = ExperimentConfig::from_toml_str(&text)
            .unwrap()
            .check_resources(&Limits::default())
            .unwrap_err();
        (e.key.clone(), e.message())
    };
    let (key, message) = with_trajectories("kind = \"grid\"\nrows = 4294967296\ncols = 2", 10);
    assert_eq!(key, "graph.rows", "{message}");
    let (key, message) = with_trajectories("kind = \"cycle\"\nn = 3", 100_000_000);
    assert_eq!(key, "trajectories.stride", "{message}");
}

#[test]
fn unknown_graph_kind_names_key_and_choices() {
    let e = err_of(&PAPER.replace("\"complete\"", "\"ring\""));
    assert_eq!(e.key, "graph.kind");
    assert!(
        e.message().contains("cycle") && e.message().contains("ring"),
        "{e}"
    );
}

#[test]
fn unknown_field_is_rejected_with_its_table() {
    let e = err_of(&PAPER.replace("trials = 2", "trials = 2\ntrails = 3"));
    assert!(e.to_string().contains("trails"), "{e}");
    let e = err_of(&PAPER.replace("f = 1", "f = 1\nfoo = 2"));
    assert!(e.key.starts_with("method"), "{e}");
}

#[test]
fn bad_values_name_their_key() {
    assert_eq!(err_of(&PAPER.replace("dt = 0.05", "dt = -1.0")).key, "dt");
    assert_eq!(err_of(&PAPER.replace("f = 1", "f = 0")).key, "method[1].f");
    assert_eq!(
        err_of(&PAPER.replace("agents = [2]", "agents = [7]")).key,
        "attack.agents"
    );
    assert_eq!(
        err_of(&PAPER.replace("steady_window = [6, 9]", "steady_window = [6, 11]")).key,
        "metrics.steady_window"
    );
    let e = err_of(&PAPER.replace("f = 1", "f = 1\nvariant = \"odd\""));
    assert_eq!(e.key, "method[1].variant");
    assert!(e.message().contains("trimmed"));
    let e = err_of(&PAPER.replace("kind = \"bias\"", "kind = \"zigzag\""));
    assert!(
        e.key == "attack.kind" && e.message().contains("two_faced"),
        "{e}"
    );
    let e = err_of(&PAPER.replace("agents = [2]", "random = { model = \"odd\", count = 1 }"));
    assert!(
        e.key == "attack.random.model" && e.message().contains("local"),
        "{e}"
    );
}

#[test]
fn detection_keys_are_validated_with_their_allowed_values() {
    let sosh = "[[method]]\nkind = \"sosh\"\nhallucination = \"taylor2\"\n";
    let with = |extra: &str, method: &str| {
        PAPER.replace(
            "[[method]]\nkind = \"none\"",
            &format!("{extra}\n{method}\n[[method]]\nkind = \"none\""),
        )
    };
    let e = err_of(&with("", sosh));
    assert_eq!(e.key, "method[0].kind");
    assert!(e.message().contains("[detection]"), "{e}");
    let det = "[detection]\ncalibration_trials = 2\nwarm_up = 2";
    let e = err_of(&with(det, &sosh.replace("taylor2", "taylor3")));
    assert_eq!(e.key, "method[0].hallucination");
    assert!(
        e.message().contains("nominal") && e.message().contains("oracle"),
        "{e}"
    );
    let e = err_of(&with(
        &det.replace("[detection]", "[detection]\npredictor = \"magic\""),
        sosh,
    ));
    assert_eq!(e.key, "detection.predictor");
    let e = err_of(&with(
        &det.replace("[detection]", "[detection]\nflag_rule = \"any\""),
        sosh,
    ));
    assert_eq!(e.key, "detection.flag_rule");
    let e = err_of(&with(
        det,
        "[[method]]\nkind = \"sosh\"\nhallucination = \"oracle\"\ngamma = 0.3",
    ));
    assert_eq!(e.key, "method[0].m");
    let e = err_of(&with(
        "[noise]\nbroadcast = { kind = \"cauchy\", scale = 1.0 }",
        "",
    ));
    assert_eq!(e.key, "noise.broadcast.kind");
    assert!(e.message().contains("uniform"), "{e}");
    let e = err_of(&with(
        "[noise]\nprocess = { kind = \"gaussian\", scale = -1.0 }",
        "",
    ));
    assert_eq!(e.key, "noise.process.scale");
    let e = err_of(&PAPER.replace("kind = \"bias\"", "kind = \"ramp\"\nscale = 1.0"));
    assert_eq!(e.key, "attack.scale");
    // Valid: two SOSH methods with distinct names, inline calibration.
    let ok = with(
        det,
        &format!("{sosh}[[method]]\nkind = \"sosh\"\nhallucination = \"taylor1\""),
    );
    let exp = ExperimentConfig::from_toml_str(&ok)
        .unwrap()
        .validate()
        .unwrap();
    let names: Vec<String> = exp.methods.iter().map(|m| m.name()).collect();
    assert_eq!(
        names,
        ["sosh_taylor2", "sosh_taylor1", "none", "wmsr_standard"]
    );
    let e = err_of(&with(det, &format!("{sosh}{sosh}")));
    assert!(
        e.message().contains("sosh_taylor2") && e.message().contains("twice"),
        "{e}"
    );
}

#[test]
fn type_errors_inside_tagged_tables_name_the_field() {
    let e = err_of(&PAPER.replace("kind = \"polygon\"", "kind = \"polygon\"\nradius = \"a\""));
    assert_eq!(e.key, "formation.radius", "{e}");
    let e = err_of(&PAPER.replace("f = 1", "f = true"));
    assert_eq!(e.key, "method[1].f", "{e}");
    let e = err_of(&PAPER.replace("seed = 1", "seed = \"x\""));
    assert_eq!(e.key, "seed", "{e}");
}

#[test]
fn names_that_become_paths_are_checked() {
    let e = err_of(&PAPER.replace("name = \"t\"", "name = \"../x\""));
    assert_eq!(e.key, "name", "{e}");
    assert!(check_file_stem("k", "bias_k20.v2-a").is_ok());
    assert!(check_file_stem("k", &"a".repeat(MAX_LABEL_CHARS)).is_ok());
    let e = check_file_stem("k", &"a".repeat(MAX_LABEL_CHARS + 1)).unwrap_err();
    assert!(e.message().starts_with("is 101 characters long"), "{e}");
    for bad in ["", ".hidden", "a/b", "..", "a b"] {
        assert!(check_file_stem("k", bad).is_err(), "{bad:?}");
    }
    let e = err_of(&PAPER.replace("[metrics]", "[metrics]\nbootstrap = 1"));
    assert_eq!(e.key, "metrics.bootstrap", "{e}");
}

#[test]
fn messages_are_one_line() {
    let e = err_of("name = \n");
    assert!(!e.to_string().contains('\n'), "{e}");
}

#[test]
fn replayed_rates_equal_the_rates_of_the_kept_samples() {
    let exp = ExperimentConfig::from_toml_str(
        r#"
name = "replay"
seed = 3
trials = 1
steps = 40
dt = 0.05
[graph]
kind = "circulant"
n = 12
k = 2
[formation]
kind = "polygon"
[initial]
low = -0.5
high = 1.5
[noise]
process = { kind = "gaussian", scale = 0.001 }
broadcast = { kind = "gaussian", scale = 0.01 }
[metrics]
v_at = 10
steady_window = [30, 39]
auc_end = 10
bootstrap = 10
[[method]]
kind = "none"
"#,
    )
    .unwrap()
    .validate()
    .unwrap();
    let (warm_up, trials) = (4, 40);
    let kept = crate::calibrate::calibrate_within(
        &exp,
        &sosh_detect::Predictor::Nominal,
        warm_up,
        trials,
        usize::MAX,
    );
    let replayed = crate::calibrate::calibrate_within(
        &exp,
        &sosh_detect::Predictor::Nominal,
        warm_up,
        trials,
        0,
    );
    assert_eq!(kept.thresholds, replayed.thresholds);
    assert!(format!("{replayed:?}").contains("Replay"), "{replayed:?}");
    // 69120 samples: budgets that keep a tail (the cuts raised from the statistics of
    // more or fewer trials), and smaller ones that give it up.
    let tails: Vec<sosh_detect::Calibration> = [60_000, 40_000, 20_000, 5000, 1000]
        .iter()
        .map(|&b| {
            crate::calibrate::calibrate_within(
                &exp,
                &sosh_detect::Predictor::Nominal,
                warm_up,
                trials,
                b,
            )
        })
        .collect();
    for t in &tails[..2] {
        assert!(format!("{t:?}").contains("samples: Tail"), "{t:?}");
    }
    for kappa in [0.0, 1.0, 2.0, 2.5, 3.0, 4.0] {
        for floor in [0.0, 0.02] {
            let a = kept.false_alarm_rates(kappa, floor);
            assert_eq!(a, replayed.false_alarm_rates(kappa, floor), "kappa {kappa}");
            assert!(a.link_steps > 0);
            if floor == 0.0 && kappa <= 3.0 {
                assert!(a.per_link_step > 0.0);
            }
            for (b, t) in tails.iter().enumerate() {
                assert_eq!(t.thresholds, kept.thresholds);
                assert_eq!(a, t.false_alarm_rates(kappa, floor), "kappa {kappa}");
                // The kept tails answer κ = 3 and 4 themselves (the cuts aim at 2σ
                // without a [detection] κ), the replay the thresholds below their cuts.
                if b < 2 && kappa >= 3.0 {
                    assert!(t.tail_counts(kappa, floor), "{b} {kappa} {floor}");
                }
                if kappa == 0.0 {
                    assert!(!t.tail_counts(kappa, floor));
                }
            }
        }
    }
}
