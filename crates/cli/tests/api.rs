//! The programmatic API end to end: an experiment built in Rust with a method of its own,
//! written by the same writers as the command line, against a `sosh run` of the same
//! experiment from TOML.

use sosh_sim::Validate;
use std::path::{Path, PathBuf};
use std::process::Command;

use polars::prelude::*;
use sosh_mitigate::{AgentContext, AgentRule, AgentView, LocalRule, Mitigation};
use sosh_report::export::read_parquet;
use sosh_sim::config::{
    AttackSpec, FormationSpec, GraphSpec, InitialSpec, MethodSpec, MetricsSpec, TrajectoriesSpec,
    WmsrVariantSpec,
};
use sosh_sim::{Experiment, ExperimentConfig};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sosh-api-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// No mitigation written as a user would, through the per-agent rule (no kernel).
struct Plain;

impl LocalRule for Plain {
    fn control(&mut self, view: &AgentView<'_>, u: &mut [f64]) {
        let d = view.dim();
        for s in 0..view.degree() {
            for c in 0..d {
                u[c] += view.own[c] - view.received[s * d + c] - view.desired[s * d + c];
            }
        }
    }
}

impl Mitigation for Plain {
    fn name(&self) -> String {
        "plain".into()
    }
    fn is_oracle(&self) -> bool {
        false
    }
    fn agent_rule(&self, _ctx: &AgentContext<'_>) -> AgentRule {
        AgentRule::Local(Box::new(Plain))
    }
}

/// configs/paper.toml, value by value.
fn paper_builder() -> sosh_sim::ExperimentBuilder {
    let mut b = Experiment::builder("paper")
        .seed(20250101)
        .trials(30)
        .steps(200)
        .dt(0.05)
        .divergence_bound(1e6)
        .graph(GraphSpec::Complete { n: 5 })
        .formation(FormationSpec::Polygon { radius: 1.0 })
        .initial(InitialSpec::uniform(-0.5, 1.5))
        .attack(AttackSpec::bias(vec![2], vec![3.0, 3.0]))
        .metrics(MetricsSpec::paper())
        .trajectories(TrajectoriesSpec {
            stride: 1,
            trials: vec![0],
        })
        .method(MethodSpec::None)
        .method(MethodSpec::SoshOracle { gamma: 0.3, m: 0.5 });
    for variant in [
        WmsrVariantSpec::Standard,
        WmsrVariantSpec::Trimmed,
        WmsrVariantSpec::Distance,
        WmsrVariantSpec::Residual,
    ] {
        b = b.method(MethodSpec::Wmsr { f: 1, variant });
    }
    b.method(MethodSpec::Huber { c: 1.0 })
}

fn rows_of(df: &DataFrame, method: &str) -> DataFrame {
    let mask = df.column("method").unwrap().str().unwrap().equal(method);
    df.filter(&mask).unwrap().drop("method").unwrap()
}

#[test]
fn builder_fills_exactly_the_toml_config() {
    let from_toml = ExperimentConfig::load(&root().join("configs/paper.toml")).unwrap();
    assert_eq!(paper_builder().config(), &from_toml);
    // A config naming a custom method cannot supply its code.
    let mut with_custom = from_toml.clone();
    with_custom.method.push(MethodSpec::Custom {
        name: "plain".into(),
    });
    let text = toml::to_string(&with_custom).unwrap();
    let e = ExperimentConfig::from_toml_str(&text)
        .unwrap()
        .validate()
        .unwrap_err();
    assert_eq!(e.key, "method[7].kind");
    // Names become file names and table rows: they are checked like a config's.
    struct Bad;
    impl Mitigation for Bad {
        fn name(&self) -> String {
            "../escape".into()
        }
        fn is_oracle(&self) -> bool {
            false
        }
        fn agent_rule(&self, _: &AgentContext<'_>) -> AgentRule {
            AgentRule::Local(Box::new(Plain))
        }
    }
    let e = paper_builder().custom_method(Bad).build().unwrap_err();
    assert_eq!(e.key, "method[7].name");
    let e = paper_builder()
        .custom_method(Plain)
        .custom_method(Plain)
        .build();
    assert_eq!(e.unwrap_err().key, "method");
}

#[test]
fn custom_method_goes_through_every_output_like_a_built_in() {
    let dir = scratch("custom");
    let from_toml = dir.join("toml");
    let status = Command::new(env!("CARGO_BIN_EXE_sosh"))
        .args(["run", root().join("configs/paper.toml").to_str().unwrap()])
        .args(["--out", from_toml.to_str().unwrap(), "--no-trajectories"])
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );

    let exp = paper_builder().custom_method(Plain).build().unwrap();
    let results = sosh_study::RunResults::run(&exp, false, &|| {}).unwrap();
    // `write_run` creates its folder and the folders above it.
    let from_api = dir.join("new").join("api");
    assert!(!dir.join("new").exists());
    let report =
        sosh_report::run::write_run(&from_api, &exp, &results, Default::default()).unwrap();

    // Every built-in method's rows are the TOML run's, bit for bit.
    for file in ["curves.parquet", "trials.parquet", "summary.parquet"] {
        let a = read_parquet(&from_toml.join(file)).unwrap();
        let b = read_parquet(&from_api.join(file)).unwrap();
        for m in exp.config.method.iter().take(7).enumerate() {
            let name = exp.methods[m.0].name();
            assert!(
                rows_of(&a, &name).equals_missing(&rows_of(&b, &name)),
                "{file}: {name} differs"
            );
        }
        assert!(rows_of(&b, "plain").height() > 0, "{file} lacks plain");
    }
    // The custom method is no mitigation through the rules: its curves are the built-in
    // kernel's up to rounding.
    let curves = read_parquet(&from_api.join("curves.parquet")).unwrap();
    let v = |m: &str| -> Vec<f64> {
        rows_of(&curves, m)
            .column("V")
            .unwrap()
            .f64()
            .unwrap()
            .into_no_null_iter()
            .collect()
    };
    let (plain, none) = (v("plain"), v("none"));
    assert_eq!(plain.len(), 30 * 201);
    for (p, n) in plain.iter().zip(&none) {
        assert!((p - n).abs() <= 1e-9 * n.abs().max(1e-9), "{p} vs {n}");
    }
    // Tables and figures name it like a built-in; the resolved config names it too.
    assert!(report.table.contains("| plain"), "{}", report.table);
    for f in [
        "error_curves.png",
        "error_curves.svg",
        "auc_violin.png",
        "table.md",
    ] {
        assert!(from_api.join(f).is_file(), "{f}");
    }
    let resolved = toml::to_string(&exp.config).unwrap();
    assert!(resolved.contains("kind = \"custom\"") && resolved.contains("name = \"plain\""));
    std::fs::remove_dir_all(&dir).ok();
}

/// Explicit initial states (API and TOML) are used as given in every trial.
#[test]
fn explicit_initial_states_are_the_first_formation_error() {
    let states = vec![
        vec![0.0, 0.0],
        vec![1.0, 0.0],
        vec![2.0, 0.0],
        vec![3.0, 0.0],
        vec![4.0, 0.0],
    ];
    let exp = paper_builder()
        .initial(InitialSpec::states(states.clone()))
        .trials(2)
        .build()
        .unwrap();
    let x0: Vec<f64> = states.concat();
    let v0 = sosh_sim::formation_error(&x0, &exp.formation);
    for o in sosh_sim::run_all(&exp, &|| {}) {
        assert_eq!(o.curve[0], v0);
    }
    let text = std::fs::read_to_string(root().join("configs/paper.toml"))
        .unwrap()
        .replace(
            "low = -0.5                  # x_i[0] ~ U([-0.5, 1.5]^2)\nhigh = 1.5",
            "states = [[0.0, 0.0], [1.0, 0.0]]",
        );
    let e = ExperimentConfig::from_toml_str(&text)
        .unwrap()
        .validate()
        .unwrap_err();
    assert_eq!(e.key, "initial.states");
}
