//! Validation of configs beyond their types: sizes, silent acceptances, warnings, and how
//! summaries report survivors.

use sosh_sim::{ConfigError, ExperimentConfig, run_all, summarize};

const BASE: &str = r#"
name = "v"
seed = 3
trials = 4
steps = 40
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
v_at = 20
steady_window = [30, 39]
auc_end = 20
bootstrap = 50
[[method]]
kind = "none"
[[method]]
kind = "wmsr"
f = 1
"#;

fn err(text: &str) -> ConfigError {
    match ExperimentConfig::from_toml_str(text).and_then(|c| c.check()) {
        Ok(w) => panic!("accepted (warnings {w:?}):\n{text}"),
        Err(e) => e,
    }
}

fn warnings(text: &str) -> Vec<String> {
    ExperimentConfig::from_toml_str(text)
        .and_then(|c| c.check())
        .unwrap()
}

fn with(from: &str, to: &str) -> String {
    assert!(BASE.contains(from), "{from}");
    BASE.replacen(from, to, 1)
}

#[test]
fn the_base_config_is_valid_without_warnings() {
    assert_eq!(warnings(BASE), Vec::<String>::new());
}

#[test]
fn silent_acceptances_are_errors() {
    let e = err(&with("kind = \"none\"", "kind = \"none\"\nbogus_key = 1"));
    assert_eq!(e.key, "method[0].bogus_key", "{e}");
    let sosh = "[detection]\ncalibration_trials = 2\n[[method]]\nkind = \"sosh\"\nhallucination = \"nominal\"\nname = \"\"\n[[method]]\nkind = \"none\"";
    let e = err(&with("[[method]]\nkind = \"none\"", sosh));
    assert_eq!(e.key, "method[0].name", "{e}");
    let e = err(&with(
        "vector = [3.0, 3.0]",
        "vector = [3.0, 3.0]\nstart = 40",
    ));
    assert_eq!(e.key, "attack.start", "{e}");
    assert!(e.message().contains("never act"), "{e}");
    // The last step that still acts is accepted.
    warnings(&with(
        "vector = [3.0, 3.0]",
        "vector = [3.0, 3.0]\nstart = 39",
    ));
    let e = err(&with("agents = [2]", "agents = [2, 2]"));
    assert_eq!(e.key, "attack.agents", "{e}");
    assert!(e.message().contains("twice"), "{e}");
    let e = err(&with(
        "[[method]]",
        "[noise]\nprocess = { scale = 0.1 }\n[[method]]",
    ));
    assert_eq!(e.key, "noise.process.scale", "{e}");
    let e = err(&with("v_at = 20", "v_at = 41"));
    assert_eq!(e.key, "metrics.v_at", "{e}");
    let e = err(&with("dt = 0.05", "dt = 0.05\ndivergence_bound = 1e308"));
    assert_eq!(e.key, "divergence_bound", "{e}");
    // A large but safe bound is fine.
    warnings(&with("dt = 0.05", "dt = 0.05\ndivergence_bound = 1e100"));
    let e = err(&with("steps = 40", "steps = 0"));
    assert_eq!(e.key, "steps", "{e}");
    let e = err(&with("bootstrap = 50", "bootstrap = 50\nmin_survivors = 5"));
    assert_eq!(e.key, "metrics.min_survivors", "{e}");
}

#[test]
fn sizes_beyond_the_limits_name_key_value_and_estimate() {
    for (from, to, key) in [
        ("n = 5", "n = 1000000", "graph.n"),
        ("trials = 4", "trials = 4611686018427387904", "trials"),
        ("steps = 40", "steps = 1099511627776", "steps"),
        ("steps = 40", "steps = 9223372036854775807", "steps"),
        (
            "bootstrap = 50",
            "bootstrap = 1000000000000",
            "metrics.bootstrap",
        ),
    ] {
        let e = err(&with(from, to));
        assert_eq!(e.key, key, "{to}: {e}");
        // The value is quoted exactly, not rounded through a float.
        let value = to.split(" = ").nth(1).unwrap();
        assert!(
            e.message().starts_with(value) || e.message().contains("too large"),
            "{e}"
        );
        assert!(
            e.message().contains("estimated") || e.message().contains("too large"),
            "{e}"
        );
    }
    let e = err(&with(
        "[[method]]",
        "[detection]\ncalibration_trials = 4611686018427387904\n[[method]]",
    ));
    assert_eq!(e.key, "detection.calibration_trials", "{e}");
    assert!(e.message().contains("--max-work"), "{e}");
    let e = err(&with(
        "kind = \"polygon\"",
        "kind = \"line\"\ndim = 1099511627776",
    ));
    assert!(e.message().contains("memory"), "{e}");
}

#[test]
fn syntax_errors_give_line_and_column() {
    let e = err(&with("trials = 4", "trials = 4\ntrials = 5"));
    assert_eq!(e.key, "toml");
    assert_eq!(e.message(), "line 5, column 1: duplicate key at \"trials\"");
    assert!(!e.to_string().contains('\n'));
}

#[test]
fn wmsr_beyond_the_graph_and_unstable_steps_warn() {
    let w = warnings(&with("f = 1", "f = 2"));
    assert_eq!(w.len(), 2, "{w:?}");
    assert!(
        w[0].contains("every agent") && w[0].contains("never move"),
        "{w:?}"
    );
    assert!(
        w[1].contains("3-robust, not (2F+1) = 5-robust")
            && w[1].contains("largest F it supports is 1"),
        "{w:?}"
    );
    // A path is 1-robust: W-MSR with F = 1 is not guaranteed; the witness sets are named.
    let w = warnings(&with("kind = \"complete\"", "kind = \"path\""));
    assert!(
        w.iter().any(|w| w.contains("1-robust") && w.contains("[")),
        "{w:?}"
    );
    // K_5: λ_max = 5, so Δt = 0.4 is at the stability limit 2/λ_max.
    let w = warnings(&with("dt = 0.05", "dt = 0.4"));
    assert!(
        w.iter()
            .any(|w| w.starts_with("dt:") && w.contains("0.400000")),
        "{w:?}"
    );
    assert!(warnings(&with("dt = 0.05", "dt = 0.39")).is_empty());
}

#[test]
fn summaries_report_survivors_and_why_a_value_is_missing() {
    let text = with("bootstrap = 50", "bootstrap = 50\nmin_survivors = 3");
    let exp = ExperimentConfig::from_toml_str(&text)
        .unwrap()
        .validate()
        .unwrap();
    let mut outcomes = run_all(&exp, &|| {});
    // Two of none's four trials and all of W-MSR's diverge.
    for o in outcomes.iter_mut() {
        if o.method == 1 || o.trial < 2 {
            o.diverged_at = Some(5);
            o.curve.truncate(5);
        }
    }
    let s = summarize(&exp, &outcomes);
    assert_eq!((s[0].survivors, s[0].trials), (2, 4));
    assert_eq!(s[0].survivors_label(), "2/4");
    assert!(!s[0].enough_survivors());
    assert_eq!(s[0].min_survivors, 3);
    // The bias keeps the formation off by b/N for good: T1 is never reached.
    assert_eq!(s[0].missing(3), Some("never_reached"));
    assert_eq!(s[0].missing(0), None);
    assert_eq!(s[1].survivors_label(), "0/4");
    assert_eq!(s[1].missing(0), Some("no_data"));
    // Default minimum: all trials.
    let exp = ExperimentConfig::from_toml_str(BASE)
        .unwrap()
        .validate()
        .unwrap();
    let s = summarize(&exp, &run_all(&exp, &|| {}));
    assert!(
        s.iter()
            .all(|m| m.min_survivors == 4 && m.enough_survivors())
    );
}

/// The resolved config written beside results (`config.toml`) reads back as the same config.
#[test]
fn resolved_configs_round_trip() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs");
    for f in ["paper.toml", "detect.toml"] {
        let cfg = ExperimentConfig::load(std::path::Path::new(&format!("{root}/{f}"))).unwrap();
        let text = toml::to_string(&cfg).unwrap();
        assert_eq!(ExperimentConfig::from_toml_str(&text).unwrap(), cfg, "{f}");
    }
}

#[test]
fn errors_are_typed_and_keep_their_source() {
    use sosh_sim::ConfigErrorKind;
    use std::error::Error;

    // A library crate's error is the source, the message names the key once.
    let e = err(&with(
        "kind = \"complete\"\nn = 5",
        "kind = \"edges\"\nn = 5\nedges = [[0, 1], [1, 1]]",
    ));
    assert_eq!(e.key, "graph");
    assert!(
        matches!(
            e.kind(),
            ConfigErrorKind::Graph(sosh_graph::GraphError::SelfLoop { node: 1 })
        ),
        "{e:?}"
    );
    let source = e.source().expect("graph error as source").to_string();
    assert_eq!(e.to_string(), format!("graph: {source}"));

    let e = err(&with(
        "kind = \"wmsr\"\nf = 1",
        "kind = \"huber\"\nc = -1.0",
    ));
    assert_eq!(e.key, "method[1].c");
    assert!(
        matches!(
            e.kind(),
            ConfigErrorKind::Mitigation(sosh_mitigate::MitigationError::OutOfRange { name: "c", value, .. })
                if *value == -1.0
        ),
        "{e:?}"
    );
    assert_eq!(e.to_string(), "method[1].c: must be finite and > 0, got -1");

    // Syntax errors carry their position; a missing file its I/O error.
    let e = ExperimentConfig::from_toml_str("name = \"a\"\nname = \"b\"\n").unwrap_err();
    assert!(
        matches!(e.kind(), ConfigErrorKind::Syntax { line: Some(2), .. }),
        "{e:?}"
    );
    let e = ExperimentConfig::load(std::path::Path::new("no/such/config.toml")).unwrap_err();
    let io = e
        .source()
        .and_then(|s| s.downcast_ref::<std::io::Error>())
        .expect("io error as source");
    assert_eq!(io.kind(), std::io::ErrorKind::NotFound);
    assert!(matches!(e.kind(), ConfigErrorKind::Read(_)));
}
