//! Validation of configs beyond their types: sizes, silent acceptances, warnings, and how
//! summaries report survivors.

use sosh_sim::{ConfigError, ExperimentConfig, Metric, run_all};
use sosh_sim::{Resources, Validate};
use sosh_study::summarize;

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
    assert_eq!(s[0].missing(Metric::T1), Some("never_reached"));
    assert_eq!(s[0].missing(Metric::V100), None);
    assert_eq!(s[1].survivors_label(), "0/4");
    assert_eq!(s[1].missing(Metric::V100), Some("no_data"));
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

/// Limits far beyond any machine: only what cannot be allocated at all is refused.
const RAISED: sosh_sim::config::Limits = sosh_sim::config::Limits {
    memory_bytes: 1e30,
    work: 1e30,
};

fn parse(text: &str) -> ExperimentConfig {
    ExperimentConfig::from_toml_str(text).unwrap()
}

/// Asserts that `e` prints as one line of fewer than 400 characters.
fn assert_short_line(e: &impl std::fmt::Display) -> String {
    let m = e.to_string();
    assert!(!m.contains(['\n', '\r']), "{m:?}");
    assert!(m.chars().count() < 400, "{} chars: {m}", m.chars().count());
    m
}

#[test]
fn trials_beyond_any_allocation_are_refused_whatever_the_limits() {
    // 2^62 trials: every (method, trial) outcome alone is beyond any address space.
    for methods in [0, 100] {
        let extra = "[[method]]\nkind = \"huber\"\nc = 1.0\n".repeat(methods);
        let text = with("trials = 4", "trials = 4611686018427387904").replace(
            "[[method]]\nkind = \"none\"",
            &format!("{extra}[[method]]\nkind = \"none\""),
        );
        let cfg = parse(&text);
        let est = cfg.estimate();
        assert!(
            est.memory_bytes.is_finite() && est.work.is_finite(),
            "{est:?}"
        );
        let e = cfg.check_resources(&RAISED).unwrap_err();
        assert_eq!(e.key, "trials", "{e}");
        assert!(
            e.message()
                .starts_with("4611686018427387904 needs an estimated"),
            "{e}"
        );
        assert!(e.message().contains("cannot be allocated"), "{e}");
        assert_short_line(&e);
    }
    // Huge steps, a huge graph and a huge dimension alike, each naming its key.
    for (from, to, key) in [
        ("steps = 40", "steps = 4611686018427387904", "steps"),
        ("n = 5", "n = 4611686018427387904", "graph.n"),
        (
            "kind = \"polygon\"",
            "kind = \"line\"\ndim = 4611686018427387904",
            "formation.dim",
        ),
        (
            "bootstrap = 50",
            "bootstrap = 4611686018427387904",
            "metrics.bootstrap",
        ),
    ] {
        let e = parse(&with(from, to)).check_resources(&RAISED).unwrap_err();
        assert_eq!(e.key, key, "{to}: {e}");
        assert_short_line(&e);
    }
    // What does fit a machine passes raised limits (a long run, but allocatable).
    parse(&with("trials = 4", "trials = 100000000"))
        .check_resources(&RAISED)
        .unwrap();
}

/// `[detection]` with `scenarios` attack scenarios and a κ sweep of `kappas` values.
fn with_detection(scenarios: usize, kappas: usize) -> String {
    let sweep: Vec<String> = (0..kappas).map(|k| format!("{}.0", 1 + k % 7)).collect();
    let mut det = format!(
        "[detection]\ncalibration_trials = 2\nkappa_sweep = [{}]\n",
        sweep.join(", ")
    );
    for s in 0..scenarios {
        det.push_str(&format!(
            "[[detection.scenario]]\nlabel = \"s{s}\"\nattack = {{ agents = [1], kind = \"bias\", vector = [1.0, 1.0], start = 5 }}\n"
        ));
    }
    with(
        "[[method]]\nkind = \"none\"",
        &format!(
            "{det}[[method]]\nkind = \"sosh\"\nhallucination = \"nominal\"\n[[method]]\nkind = \"none\""
        ),
    )
}

#[test]
fn kappa_sweeps_and_scenarios_enter_the_estimate() {
    let small = parse(&with_detection(6, 8)).estimate();
    let large = parse(&with_detection(6, 10_000)).estimate();
    // Each κ is a validated experiment and a run per attack: memory and work grow with it.
    assert!(
        large.memory_bytes > small.memory_bytes + 10_000.0 * 8.0 * 8192.0,
        "{small:?} {large:?}"
    );
    assert!(large.work > 500.0 * small.work, "{small:?} {large:?}");
    let e = err(&with_detection(6, 10_000));
    assert_eq!(e.key, "detection.kappa_sweep", "{e}");
    assert!(
        e.message()
            .starts_with("a list of 10000 entries needs an estimated"),
        "{e}"
    );
    // Beyond the longest list: refused by its length.
    let e = err(&with_detection(0, 10_001));
    assert_eq!(e.key, "detection.kappa_sweep", "{e}");
    assert!(e.message().contains("at most 10000"), "{e}");
    // Scenarios: every one is a run whose outcomes are kept.
    let few = parse(&with_detection(1, 0)).estimate();
    let many = parse(&with_detection(1000, 0)).estimate();
    assert!(
        many.memory_bytes > 100.0 * few.memory_bytes,
        "{few:?} {many:?}"
    );
    assert!(many.work > 100.0 * few.work, "{few:?} {many:?}");
}

/// The base config with `len` more methods before its own.
fn huber_methods(len: usize) -> String {
    let extra = "[[method]]\nkind = \"huber\"\nc = 1.0\n".repeat(len);
    with(
        "[[method]]\nkind = \"none\"",
        &format!("{extra}[[method]]\nkind = \"none\""),
    )
}

/// The base config with the list `key` made `len` entries long.
fn long_list(key: &str, len: usize) -> String {
    let rows = || vec!["[0.0, 1.0]"; len].join(", ");
    match key {
        "method" => huber_methods(len),
        "graph.edges" => {
            let edges: Vec<String> = (0..len).map(|i| format!("[{}, 4]", i % 4)).collect();
            with(
                "kind = \"complete\"\nn = 5",
                &format!("kind = \"edges\"\nn = 5\nedges = [{}]", edges.join(", ")),
            )
        }
        "initial.states" => with("low = -0.5\nhigh = 1.5", &format!("states = [{}]", rows())),
        "formation.positions" => with(
            "kind = \"polygon\"",
            &format!("kind = \"positions\"\npositions = [{}]", rows()),
        ),
        "attack.agents" => with(
            "agents = [2]",
            &format!("agents = [{}]", vec!["2"; len].join(", ")),
        ),
        "trajectories.trials" => with(
            "[graph]",
            &format!(
                "[trajectories]\ntrials = [{}]\n[graph]",
                vec!["0"; len].join(", ")
            ),
        ),
        _ => unreachable!("{key}"),
    }
}

#[test]
fn every_list_enters_the_estimate() {
    for key in [
        "method",
        "graph.edges",
        "initial.states",
        "formation.positions",
        "attack.agents",
        "trajectories.trials",
    ] {
        let short = parse(&long_list(key, 1)).estimate();
        let long = parse(&long_list(key, 5000)).estimate();
        assert!(
            long.memory_bytes > short.memory_bytes + 5000.0 * 8.0,
            "{key}: {short:?} {long:?}"
        );
        assert!(long.work > short.work, "{key}: {short:?} {long:?}");
    }
    // A list that no table needs that long is refused by its length, naming it.
    let e = err(&huber_methods(10_001));
    assert_eq!(e.key, "method", "{e}");
    assert!(e.message().contains("10003 entries, at most 10000"), "{e}");
}

#[test]
fn a_million_methods_in_sixteen_mib_are_refused_by_their_count() {
    // 10^6 methods as an inline array fit in 16 MiB; the count is refused, not the memory.
    let methods = vec!["{kind=\"none\"}"; 1_000_000].join(",");
    let text = BASE
        .replace(
            "[[method]]\nkind = \"none\"\n[[method]]\nkind = \"wmsr\"\nf = 1\n",
            "",
        )
        .replace(
            "name = \"v\"",
            &format!("name = \"v\"\nmethod = [{methods}]"),
        );
    assert!(
        text.len() as u64 <= sosh_sim::MAX_INPUT_BYTES,
        "{}",
        text.len()
    );
    let e = err(&text);
    assert_eq!(e.key, "method", "{e}");
    assert!(
        e.message()
            .starts_with("has 1000000 entries, at most 10000"),
        "{e}"
    );
}

#[test]
fn the_estimate_does_not_depend_on_the_thread_count() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs");
    let mut configs: Vec<ExperimentConfig> = ["paper.toml", "detect.toml", "sweep_base.toml"]
        .iter()
        .map(|f| ExperimentConfig::load(std::path::Path::new(&format!("{root}/{f}"))).unwrap())
        .collect();
    // Large graphs, where the per-running-trial buffers are most of the estimate.
    configs.push(parse(&with(
        "kind = \"complete\"\nn = 5",
        "kind = \"circulant\"\nn = 200000\nk = 5",
    )));
    configs.push(parse(&with(
        "kind = \"complete\"\nn = 5",
        "kind = \"complete\"\nn = 20000",
    )));
    let in_pool = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                configs
                    .iter()
                    .map(|c| (c.estimate(), c.check_resources(&Default::default())))
                    .collect::<Vec<_>>()
            })
    };
    let one = in_pool(1);
    // The shipped configs pass the default limits.
    for (estimate, checked) in &one[..3] {
        assert!(checked.is_ok(), "{estimate:?}: {checked:?}");
    }
    for threads in [2, 8, 64] {
        assert_eq!(in_pool(threads), one, "{threads} threads");
    }
}

#[test]
fn long_keys_and_values_give_short_one_line_messages() {
    let long_key = "k".repeat(100_000);
    let e = err(&format!("{long_key} = 1\n{BASE}"));
    let m = assert_short_line(&e);
    assert!(m.contains("chars)"), "{m}");
    // A long value, with control characters, in a message.
    let value = format!("a\\n\\t\\u001b{}", "b".repeat(100_000));
    for text in [
        with("name = \"v\"", &format!("name = \"{value}\"")),
        with("kind = \"bias\"", &format!("kind = \"{value}\"")),
        with("f = 1", &format!("f = 1\nvariant = \"{value}\"")),
        with("trials = 4", &format!("trials = 4\n\"{value}\" = 1")),
    ] {
        let e = err(&text);
        let m = assert_short_line(&e);
        assert!(!m.contains('\u{1b}') && !m.contains('\t'), "{m:?}");
    }
    // A number of 309 digits is written in scientific notation.
    let e = err(&with("dt = 0.05", "dt = -1e308"));
    assert_eq!(e.to_string(), "dt: must be finite and > 0, got -1e308");
    let e = err(&with("low = -0.5", "low = 1e308"));
    let m = assert_short_line(&e);
    assert!(m.contains("1e308"), "{m}");
}

#[test]
fn newlines_in_labels_give_one_line_messages() {
    let sosh = "[detection]\ncalibration_trials = 2\n[[method]]\nkind = \"sosh\"\nhallucination = \"nominal\"\nname = \"a\\nb\\r\\nc\"\n[[method]]\nkind = \"none\"";
    let e = err(&with("[[method]]\nkind = \"none\"", sosh));
    assert_eq!(e.key, "method[0].name", "{e}");
    let m = assert_short_line(&e);
    assert!(m.contains("a\\nb\\r\\nc"), "{m}");
    let e = err(&with(
        "[[method]]\nkind = \"none\"",
        "[detection]\ncalibration_trials = 2\n[[detection.scenario]]\nlabel = \"x\\ny\"\n[[method]]\nkind = \"none\"",
    ));
    assert_eq!(e.key, "detection.scenario[0].label", "{e}");
    assert_short_line(&e);
    let e = err(&with(
        "[[method]]\nkind = \"none\"",
        "[[method]]\nkind = \"custom\"\nname = \"x\\u001b[2Jy\"\n[[method]]\nkind = \"none\"",
    ));
    assert!(assert_short_line(&e).contains("\\u{1b}"), "{e}");
}

#[test]
fn a_circulant_with_a_huge_k_names_graph_k() {
    let circulant = |k: &str| {
        with(
            "kind = \"complete\"\nn = 5",
            &format!("kind = \"circulant\"\nn = 10\nk = {k}"),
        )
    };
    for k in ["4611686018427387904", "9223372036854775807"] {
        let e = err(&circulant(k));
        assert_eq!(e.key, "graph.k", "{e}");
        assert!(e.message().starts_with(k), "{e}");
        let e = parse(&circulant(k)).check_resources(&RAISED).unwrap_err();
        assert_eq!(e.key, "graph.k", "{e}");
    }
    // Within the limits but beyond n/2: the graph's own check, naming the same key.
    let e = err(&circulant("5"));
    assert_eq!(e.key, "graph.k", "{e}");
    assert!(e.message().contains("2k < n"), "{e}");
    let e = err(&with(
        "kind = \"complete\"\nn = 5",
        "kind = \"erdos_renyi\"\nn = 5\np = 2.0\nseed = 1",
    ));
    assert_eq!(e.key, "graph.p", "{e}");
}

/// Absent metric steps follow `steps` (half, the last quarter, half: the paper's 100,
/// `[150, 199]` and 100 at 200 steps), and the experiment's config writes them out, with the
/// detector's warm-up and a Taylor window, so that it validates to the same experiment.
#[test]
fn metric_steps_follow_steps_and_the_resolved_config_writes_every_default() {
    let text = BASE
        .replace("v_at = 20\nsteady_window = [30, 39]\nauc_end = 20\n", "")
        .replace("steps = 40", "steps = 81")
        + "[detection]\npredictor = \"taylor2\"\ncalibration_trials = 2\n\
           [[method]]\nkind = \"sosh\"\nhallucination = \"nominal\"\n";
    let exp = ExperimentConfig::from_toml_str(&text)
        .unwrap()
        .validate()
        .unwrap();
    assert_eq!(
        (exp.metrics.v_at, exp.metrics.window, exp.metrics.auc_end),
        (40, (61, 80), 40)
    );
    let written = toml::to_string(&exp.config).unwrap();
    for line in [
        "v_at = 40",
        "steady_window = [61, 80]",
        "auc_end = 40",
        "warm_up = 3",
        "window = 3",
    ] {
        assert!(written.contains(line), "{line} missing from\n{written}");
    }
    let again = ExperimentConfig::from_toml_str(&written)
        .unwrap()
        .validate()
        .unwrap();
    assert_eq!(again.config, exp.config);
    assert_eq!(again.metrics, exp.metrics);
    // At the paper's 200 steps the defaults are the paper's windows.
    let paper = sosh_sim::config::MetricsSpec::paper();
    assert_eq!(
        (paper.v_at, paper.steady_window, paper.auc_end),
        (Some(100), Some([150, 199]), Some(100))
    );
}
