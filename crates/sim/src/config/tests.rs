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
