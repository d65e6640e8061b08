//! Closed-form steady states of the paper's setup, asserted against the simulator.

use sosh_sim::Validate;
use sosh_sim::{ExperimentConfig, run_all};
use sosh_study::summarize;

fn paper_with(methods: &str, steps: usize, trials: usize) -> sosh_sim::Experiment {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/paper.toml"
    ))
    .unwrap();
    let head = text.split("[[method]]").next().unwrap();
    let head = head
        .replace("steps = 200", &format!("steps = {steps}"))
        .replace("trials = 30", &format!("trials = {trials}"))
        .replace(
            "steady_window = [150, 199]",
            &format!("steady_window = [{}, {}]", steps - 10, steps - 1),
        )
        .replace("bootstrap = 2000", "bootstrap = 10");
    ExperimentConfig::from_toml_str(&format!("{head}{methods}"))
        .unwrap()
        .validate()
        .unwrap()
}

/// No mitigation on K_N with bias b on one agent: the normal agents agree with each other
/// and sit b/N away from the attacked one, so V = ½ (N−1) ‖b/N‖² = 1.44 for N = 5, b = [3, 3].
#[test]
fn no_mitigation_settles_at_half_n_minus_one_times_b_over_n_squared() {
    let exp = paper_with("[[method]]\nkind = \"none\"\n", 300, 4);
    let s = &summarize(&exp, &run_all(&exp, &|| {}))[0];
    let (n, b2) = (5.0f64, 18.0f64);
    let expected = 0.5 * (n - 1.0) * b2 / (n * n);
    assert!((expected - 1.44).abs() < 1e-12);
    for (_, m) in &s.per_trial {
        assert!((m.v_inf - expected).abs() < 1e-9, "{}", m.v_inf);
    }
}

/// Huber with c = 1: each normal agent's pull from the spoofed broadcast saturates at length
/// c, the attacked agent is pulled by its N−1 honest neighbours with a linear weight, so the
/// formation drifts rigidly with offset a = c/(N−1) along b: V = ½ (N−1) a² = 0.125.
#[test]
fn huber_settles_at_half_c_squared_over_n_minus_one() {
    let exp = paper_with("[[method]]\nkind = \"huber\"\nc = 1.0\n", 300, 4);
    let s = &summarize(&exp, &run_all(&exp, &|| {}))[0];
    let (n, c) = (5.0f64, 1.0f64);
    let a = c / (n - 1.0);
    let expected = 0.5 * (n - 1.0) * a * a;
    assert!((expected - 0.125).abs() < 1e-15);
    for (_, m) in &s.per_trial {
        assert!((m.v_inf - expected).abs() < 1e-9, "{}", m.v_inf);
    }
}

/// W-MSR (every variant) removes the spoofed value and converges to the exact formation;
/// the SOSH oracle converges too (to the formation with the attacked agent at the origin).
#[test]
fn wmsr_and_sosh_oracle_converge_to_the_formation() {
    let methods = "[[method]]\nkind = \"sosh_oracle\"\ngamma = 0.3\nm = 0.5\n\
        [[method]]\nkind = \"wmsr\"\nf = 1\nvariant = \"standard\"\n\
        [[method]]\nkind = \"wmsr\"\nf = 1\nvariant = \"trimmed\"\n\
        [[method]]\nkind = \"wmsr\"\nf = 1\nvariant = \"distance\"\n\
        [[method]]\nkind = \"wmsr\"\nf = 1\nvariant = \"residual\"\n";
    let exp = paper_with(methods, 400, 3);
    for s in summarize(&exp, &run_all(&exp, &|| {})) {
        assert_eq!(s.diverged, 0);
        let m = s.on_mean.unwrap();
        assert!(m.v_inf < 1e-8, "{}: {}", s.name, m.v_inf);
        assert!(m.t_settle.is_some());
    }
}

/// The output does not depend on the number of threads.
#[test]
fn bit_identical_across_thread_counts() {
    let exp = paper_with(
        "[[method]]\nkind = \"huber\"\nc = 1.0\n[[method]]\nkind = \"wmsr\"\nf = 1\n",
        120,
        8,
    );
    let run_with = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| run_all(&exp, &|| {}))
    };
    let one = run_with(1);
    let three = run_with(3);
    assert_eq!(one.len(), 16);
    for (a, b) in one.iter().zip(&three) {
        assert_eq!((a.method, a.trial), (b.method, b.trial));
        let bits = |c: &[f64]| c.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a.curve), bits(&b.curve));
    }
    // A trial is the same whether run alone or in the batch (shardable).
    let alone = sosh_sim::run_trial(&exp, 1, 5);
    assert_eq!(alone, one[8 + 5]);
}

/// Δt beyond the step-size bound 2/λ_max(L) = 2/5 makes the loop unstable: every trial is
/// stopped and reported as diverged, and the summary has no curve rather than NaN.
#[test]
fn unstable_step_size_is_reported_as_diverged() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/paper.toml"
    ))
    .unwrap()
    .replace("dt = 0.05", "dt = 0.5")
    .replace("trials = 30", "trials = 3");
    let head = text.split("[[method]]").next().unwrap();
    let exp = ExperimentConfig::from_toml_str(&format!("{head}[[method]]\nkind = \"none\"\n"))
        .unwrap()
        .validate()
        .unwrap();
    let outcomes = run_all(&exp, &|| {});
    assert!(outcomes.iter().all(|o| o.diverged()));
    for o in &outcomes {
        let at = o.diverged_at.unwrap();
        assert!(at > 0 && at <= 200);
        assert_eq!(o.curve.len(), at, "V recorded up to the last finite step");
        assert!(o.curve.iter().all(|v| v.is_finite()));
    }
    for s in summarize(&exp, &outcomes) {
        assert_eq!((s.diverged, s.trials), (3, 3));
        assert!(s.spread.is_none() && s.bootstrap.is_none());
        assert!(s.on_mean.is_none() && s.mean_curve.is_empty());
    }
}
