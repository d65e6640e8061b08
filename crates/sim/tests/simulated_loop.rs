//! The stability analysis of the loop the simulator runs, checked against the simulator: the
//! theory model's counterexample converges as simulated, γ = 1 is the simulated boundary at
//! Δt = 0.05, and the simulated loop's radius is the decay rate of simulated curves.

use sosh_sim::Validate;
use sosh_sim::theory::{Case, Theory};
use sosh_sim::{ExperimentConfig, run_trial};

/// The paper's setup with `graph`, `dt`, `steps`, one SOSH-oracle method and trials.
fn config(
    graph: &str,
    dt: f64,
    steps: usize,
    gamma: f64,
    m: f64,
    trials: usize,
) -> ExperimentConfig {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/paper.toml"
    ))
    .unwrap();
    let head = text.split("[[method]]").next().unwrap();
    let head = head
        .replace("steps = 200", &format!("steps = {steps}"))
        .replace("trials = 30", &format!("trials = {trials}"))
        .replace("dt = 0.05", &format!("dt = {dt}"))
        .replace("kind = \"complete\"\nn = 5", graph)
        .replace(
            "steady_window = [150, 199]",
            &format!("steady_window = [{}, {}]", steps - 50, steps - 1),
        )
        .replace("auc_end = 100", "auc_end = 10")
        .replace("v_at = 100", "v_at = 10")
        .replace("bootstrap = 2000", "bootstrap = 10");
    let head = head.split("[trajectories]").next().unwrap().to_string()
        + head.split("trials = [0]").nth(1).unwrap_or("");
    ExperimentConfig::from_toml_str(&format!(
        "{head}[[method]]\nkind = \"sosh_oracle\"\ngamma = {gamma}\nm = {m}\n"
    ))
    .unwrap()
}

/// Per-step contraction of the formation error's square root over the second half of the
/// curve above round-off: (V[K]/V[K/2])^{1/(2(K − K/2))}.
fn decay_rate(curve: &[f64]) -> f64 {
    let k = curve
        .iter()
        .position(|&v| v < 1e-22 * curve[0])
        .unwrap_or(curve.len() - 1);
    let k0 = k / 2;
    (curve[k] / curve[k0]).powf(1.0 / (2.0 * (k - k0) as f64))
}

fn theory_of(cfg: &ExperimentConfig) -> Theory {
    Theory::from_config(cfg)
}

/// K5, Δt = 0.38, γ = 0.3, M = 0.5: the theory model z⁺ = Γz − Pf(z) grows at 1.147 per step
/// and the paper's bound certifies it; the simulator converges, at the simulated loop's rate.
#[test]
fn the_theory_models_counterexample_converges_as_simulated() {
    let cfg = config("kind = \"complete\"\nn = 5", 0.38, 400, 0.3, 0.5, 6);
    let theory = theory_of(&cfg);
    let case = Case::from_config(&cfg, &theory).unwrap();
    let model = case.at_gamma(&theory).unwrap();
    assert!(model.rho_linear > 1.14 && !model.stable_sim);
    let cert = case.analyse(1.0).unwrap();
    let gamma_cert = cert
        .coordinate(sosh_stability::Coordinates::Disagreement)
        .certificate
        .as_ref()
        .unwrap()
        .gamma_cert;
    assert!(theory.gamma < gamma_cert, "the paper's bound certifies it");
    let lp = case.oracle_loop(&theory).unwrap();
    assert!((lp.report.rho - 0.9).abs() < 1e-9);
    let exp = cfg.validate().unwrap();
    for trial in 0..6 {
        let o = run_trial(&exp, 0, trial);
        assert!(!o.diverged(), "trial {trial} diverged");
        let tail = o.curve[o.curve.len() - 50..].iter().sum::<f64>() / 50.0;
        assert!(tail < 1e-12, "trial {trial}: V_inf = {tail}");
        let rate = decay_rate(&o.curve);
        assert!((rate - 0.9).abs() < 2e-3, "trial {trial}: rate {rate}");
    }
}

/// Δt = 0.05, M = 0: the simulated loop's boundary is γ = 1 (not the theory model's 1.795),
/// and the simulator agrees: V decays at γ = 0.95 and grows at γ = 1.05.
#[test]
fn gamma_one_is_the_simulated_boundary() {
    let cfg = config("kind = \"complete\"\nn = 5", 0.05, 3000, 1.0, 0.0, 1);
    let theory = theory_of(&cfg);
    let case = Case::from_config(&cfg, &theory).unwrap();
    let star = case
        .oracle_loop(&theory)
        .unwrap()
        .report
        .gamma_star
        .unwrap();
    assert!((star - 1.0).abs() < 1e-6, "{star}");
    let model_star = case.analyse(1.0).unwrap().gamma_star.unwrap();
    assert!((model_star - 1.794872).abs() < 1e-5, "{model_star}");
    for (gamma, grows) in [(0.95, false), (1.05, true)] {
        let exp = config("kind = \"complete\"\nn = 5", 0.05, 3000, gamma, 0.0, 1)
            .validate()
            .unwrap();
        let o = run_trial(&exp, 0, 0);
        let (early, late) = (o.curve[200], o.curve[o.curve.len() - 1]);
        assert_eq!(
            late > early,
            grows,
            "γ = {gamma}: V[200] = {early}, V[end] = {late}"
        );
    }
}

/// On several graphs and step sizes, the decay rate of the simulator's formation error is the
/// simulated loop's spectral radius ρ(J(γ)); the theory model's radius is not.
#[test]
fn the_simulated_loops_radius_is_the_simulated_decay_rate() {
    let graphs = [
        "kind = \"complete\"\nn = 5",
        "kind = \"cycle\"\nn = 8",
        "kind = \"path\"\nn = 6",
        "kind = \"star\"\nn = 6",
    ];
    let mut differs = 0;
    for graph in graphs {
        for (dt, gamma) in [(0.05, 0.3), (0.2, 0.9), (0.1, 0.6)] {
            // M only shapes the region of attraction (Δ′(0) = 0), and the paper's initial
            // spread lies outside it on some of these graphs; M = 0.5 is checked on K5 above.
            let cfg = config(graph, dt, 2500, gamma, 0.0, 1);
            let theory = theory_of(&cfg);
            let case = Case::from_config(&cfg, &theory).unwrap();
            let rho = case.oracle_loop(&theory).unwrap().report.rho;
            let model = case.at_gamma(&theory).unwrap().rho_linear;
            let o = run_trial(&cfg.validate().unwrap(), 0, 0);
            assert!(!o.diverged(), "{graph} dt {dt} γ {gamma} diverged");
            let rate = decay_rate(&o.curve);
            assert!(
                (rate - rho).abs() < 1e-3,
                "{graph} dt {dt} γ {gamma}: simulated {rate}, loop {rho}"
            );
            if (rate - model).abs() > 1e-3 {
                differs += 1;
            }
        }
    }
    assert!(
        differs >= 6,
        "the theory model's radius differs in {differs} of 12 cases"
    );
}
