//! Double integrators: the paper's equilibria under a constant bias, the same bits as
//! single integrators where the model says so, and the step-size warning.

use sosh_sim::Validate;
use sosh_sim::{Experiment, ExperimentConfig, Parallelism, run_trial_with};

fn paper(dynamics: &str, steps: usize) -> String {
    format!(
        r#"
name = "double"
seed = 1
trials = 2
steps = {steps}
dt = 0.05
{dynamics}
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
v_at = 100
steady_window = [{lo}, {hi}]
auc_end = 100
bootstrap = 10
[[method]]
kind = "none"
[[method]]
kind = "huber"
c = 1.0
[[method]]
kind = "wmsr"
f = 1
"#,
        lo = steps - 50,
        hi = steps - 1,
    )
}

fn build(text: &str) -> Experiment {
    ExperimentConfig::from_toml_str(text)
        .unwrap()
        .validate()
        .and_then(Experiment::calibrate)
        .unwrap()
}

#[test]
fn under_a_constant_bias_double_integrators_settle_where_single_ones_do() {
    // At rest the double-integrator update is at equilibrium exactly where u = 0, so the
    // paper's V∞ (1.44 with no mitigation, 0.125 with Huber, c = 1) holds for them too.
    let single = build(&paper("", 2000));
    let double = build(&paper("[dynamics]\nkind = \"double\"\nk_v = 2.0", 2000));
    for m in 0..3 {
        let s = run_trial_with(&single, m, 0, Parallelism::Serial);
        let d = run_trial_with(&double, m, 0, Parallelism::Serial);
        let (vs, vd) = (s.curve[2000], d.curve[2000]);
        assert!((vs - vd).abs() <= 1e-9 * (1.0 + vs), "{m}: {vs} vs {vd}");
        // The transient differs: the double integrator starts at rest and overshoots.
        assert!((s.curve[20] - d.curve[20]).abs() > 1e-3, "{m}");
    }
    let v = |exp: &Experiment, m| run_trial_with(exp, m, 1, Parallelism::Serial).curve[2000];
    assert!(
        (v(&double, 0) - 1.44).abs() < 1e-9,
        "none: {}",
        v(&double, 0)
    );
    assert!(
        (v(&double, 1) - 0.125).abs() < 1e-9,
        "huber: {}",
        v(&double, 1)
    );
}

#[test]
fn an_unstable_double_integrator_step_is_warned() {
    // K5: λ_max = 5. Δt = 0.5, k_v = 2: Δt²λ = 1.25 < 4 − 2 = 2, stable; Δt = 0.8, k_v = 2:
    // Δt k_v = 1.6 < 2 but Δt²λ = 3.2 > 4 − 3.2 = 0.8, unstable.
    let warn = |dt: f64| {
        let text = paper("[dynamics]\nkind = \"double\"\nk_v = 2.0", 200)
            .replace("dt = 0.05", &format!("dt = {dt}"));
        ExperimentConfig::from_toml_str(&text)
            .unwrap()
            .validate()
            .unwrap()
            .warnings
    };
    assert!(
        warn(0.5).iter().all(|w| !w.starts_with("dynamics")),
        "{:?}",
        warn(0.5)
    );
    let w = warn(0.8);
    assert!(
        w.iter().any(
            |w| w.starts_with("dynamics: the attack-free double-integrator update is unstable")
        ),
        "{w:?}"
    );
    // The single-integrator check (Δt ≥ 2/λ_max = 0.4) does not apply to them.
    assert!(w.iter().all(|w| !w.starts_with("dt:")), "{w:?}");
}

#[test]
fn the_stability_analysis_refuses_double_integrators() {
    let cfg =
        ExperimentConfig::from_toml_str(&paper("[dynamics]\nkind = \"double\"\nk_v = 2.0", 200))
            .unwrap();
    let theory = sosh_sim::theory::Theory::from_config(&cfg);
    let e = sosh_sim::theory::Case::from_config(&cfg, &theory)
        .err()
        .unwrap();
    assert_eq!(
        e.to_string(),
        "dynamics.kind: the stability analysis covers single integrators on a network that delivers every message"
    );
}
