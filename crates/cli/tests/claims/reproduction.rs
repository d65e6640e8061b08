//! docs/reproduction.md: the experiment as read, the closed forms and the verdicts.

use polars::prelude::DataFrame;

use crate::data::*;

/// results/paper/summary.parquet by (method, metric).
struct Paper {
    df: DataFrame,
    method: Vec<String>,
    metric: Vec<String>,
}

impl Paper {
    fn load() -> Paper {
        let df = parquet("results/paper/summary.parquet");
        Paper {
            method: strs(&df, "method"),
            metric: strs(&df, "metric"),
            df,
        }
    }

    fn index(&self, method: &str, metric: &str) -> usize {
        (0..self.df.height())
            .find(|&i| self.method[i] == method && self.metric[i] == metric)
            .unwrap_or_else(|| panic!("no {metric} of {method}"))
    }

    /// Column `col` (`value`, `paper`, ...) of a cell; a value never reached (T1) is +∞.
    fn get(&self, method: &str, metric: &str, col: &str) -> f64 {
        f64s(&self.df, col)[self.index(method, metric)].unwrap_or(f64::INFINITY)
    }

    fn consistent(&self, method: &str, metric: &str) -> bool {
        strs(&self.df, "consistent")[self.index(method, metric)] == "true"
    }

    fn methods(&self) -> Vec<String> {
        let mut v: Vec<String> = Vec::new();
        for m in &self.method {
            if !v.contains(m) {
                v.push(m.clone());
            }
        }
        v
    }
}

#[test]
fn reproduction_experiment_as_read_is_the_committed_config() {
    let c = toml_file("results/paper/config.toml");
    // Five agents, complete graph, polygon formation, Δt = 0.05.
    assert_eq!(at(&c, "graph.kind").as_str(), Some("complete"));
    assert_eq!(num(at(&c, "graph.n")), 5.0);
    assert_eq!(at(&c, "formation.kind").as_str(), Some("polygon"));
    assert_eq!(num(at(&c, "dt")), 0.05);
    // Node 2 spoofed with [3, 3] from k = 0 (always).
    assert_eq!(nums(at(&c, "attack.agents")), [2.0]);
    assert_eq!(at(&c, "attack.kind").as_str(), Some("bias"));
    assert_eq!(nums(at(&c, "attack.vector")), [3.0, 3.0]);
    assert_eq!(num(at(&c, "attack.start")), 0.0);
    // 30 trials from U([−0.5, 1.5]²), 200 steps.
    assert_eq!(num(at(&c, "trials")), 30.0);
    assert_eq!(
        (num(at(&c, "initial.low")), num(at(&c, "initial.high"))),
        (-0.5, 1.5)
    );
    assert_eq!(num(at(&c, "steps")), 200.0);
    // V100 = V[100], V∞ over k = 150..199 (50 values, inside 200 steps), AUC up to k = 100,
    // T1% at 0.01 V[0].
    assert_eq!(num(at(&c, "metrics.v_at")), 100.0);
    let w = nums(at(&c, "metrics.steady_window"));
    assert_eq!(w, [150.0, 199.0]);
    assert_eq!(w[1] - w[0] + 1.0, 50.0);
    assert!(w[1] < num(at(&c, "steps")));
    assert_eq!(num(at(&c, "metrics.auc_end")), 100.0);
    assert_eq!(num(at(&c, "metrics.settle_fraction")), 0.01);
    // 10 formation pairs among five agents.
    assert_eq!(5 * 4 / 2, 10);
    // SOSH with γ = 0.3, M = 0.5; four W-MSR readings with F = 1; Huber with c = 1.
    let methods = at(&c, "method").as_array().unwrap();
    let of = |kind: &'static str| {
        methods
            .iter()
            .filter(move |m| m["kind"].as_str() == Some(kind))
    };
    let sosh: Vec<_> = of("sosh_oracle").collect();
    assert_eq!(sosh.len(), 1);
    assert_eq!((num(&sosh[0]["gamma"]), num(&sosh[0]["m"])), (0.3, 0.5));
    let variants: Vec<&str> = of("wmsr").map(|m| m["variant"].as_str().unwrap()).collect();
    assert_eq!(variants, ["standard", "trimmed", "distance", "residual"]);
    assert!(of("wmsr").all(|m| num(&m["f"]) == 1.0));
    assert!(of("huber").all(|m| num(&m["c"]) == 1.0));
    // The test the page names exists; the closed forms' test file exists.
    assert!(read("crates/cli/src/reproduce.rs").contains("fn committed_paper_results_are_current"));
    assert!(
        root()
            .join("crates/sim/tests/paper_closed_forms.rs")
            .exists()
    );
    for f in [
        "curves.parquet",
        "trials.parquet",
        "summary.parquet",
        "table.md",
        "auc_violin.png",
        "error_curves.png",
    ] {
        assert!(root().join("results/paper").join(f).exists(), "{f}");
    }
}

#[test]
fn reproduction_closed_forms_match_the_committed_results() {
    let c = toml_file("results/paper/config.toml");
    let p = Paper::load();
    let n = num(at(&c, "graph.n"));
    let b = nums(at(&c, "attack.vector"));
    let b2: f64 = b.iter().map(|x| x * x).sum();
    // No mitigation: V = ½ (N−1) ‖b/N‖² = ½ · 4 · 18/25 = 1.44, the paper's 1.44.
    let v_none = 0.5 * (n - 1.0) * b2 / (n * n);
    assert_eq!((b2, n), (18.0, 5.0));
    assert!(close(v_none, 1.44));
    // Huber: a = c/(N−1) = 1/4, V = ½ (N−1) a² = 0.125, the paper's 0.125.
    let huber = at(&c, "method")
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["kind"].as_str() == Some("huber"))
        .unwrap();
    let a = num(&huber["c"]) / (n - 1.0);
    assert_eq!(a, 0.25);
    let v_huber = 0.5 * (n - 1.0) * a * a;
    assert!(close(v_huber, 0.125));
    for (method, v) in [("none", v_none), ("huber", v_huber)] {
        for metric in ["V100", "Vinf"] {
            // Exact cells: ours and the paper's are the closed form.
            assert!(
                (p.get(method, metric, "value") - v).abs() < 1e-6,
                "{method} {metric}"
            );
            assert_eq!(p.get(method, metric, "paper"), v, "{method} {metric}");
        }
    }
    // T1% is never reached without mitigation, in ours and in the paper's table.
    let status = strs(&p.df, "status")[p.index("none", "T1")].clone();
    assert_eq!(status, "never_reached");
    assert!(p.get("none", "T1", "paper").is_infinite());
    // The formation drifts rigidly at Δt (N−1) b/N per step without mitigation.
    let dt = num(at(&c, "dt"));
    let df = parquet("results/paper/trajectories.parquet");
    let (method, trial, k) = (strs(&df, "method"), f64s(&df, "trial"), f64s(&df, "k"));
    let (agent, x, y) = (f64s(&df, "agent"), f64s(&df, "x"), f64s(&df, "y"));
    // One row per (step, agent, neighbour): the first row of each agent.
    let centroid = |step: f64| {
        let mut rows: Vec<usize> = Vec::new();
        for i in 0..df.height() {
            if method[i] == "none"
                && trial[i] == Some(0.0)
                && k[i] == Some(step)
                && !rows.iter().any(|&j| agent[j] == agent[i])
            {
                rows.push(i);
            }
        }
        assert_eq!(rows.len(), 5);
        let mean = |c: &[Option<f64>]| rows.iter().map(|&i| c[i].unwrap()).sum::<f64>() / 5.0;
        [mean(&x), mean(&y)]
    };
    let (c0, c1) = (centroid(198.0), centroid(199.0));
    for d in 0..2 {
        let drift = dt * (n - 1.0) * b[d] / n;
        assert!(
            (c1[d] - c0[d] - drift).abs() < 1e-6 * drift,
            "{d}: {}",
            c1[d] - c0[d]
        );
    }
}

#[test]
fn reproduction_verdicts_are_the_committed_ones() {
    let p = Paper::load();
    let metrics = ["V100", "Vinf", "AUC", "T1"];
    let consistent =
        |m: &str| -> Vec<bool> { metrics.iter().map(|q| p.consistent(m, q)).collect() };
    // No mitigation, the SOSH oracle and Huber reproduce in every cell; W-MSR only as the
    // distance-trimmed variant, in all four cells.
    for m in ["none", "sosh_oracle", "huber", "wmsr_distance"] {
        assert_eq!(consistent(m), [true; 4], "{m}");
    }
    // The standard algorithm converges orders of magnitude faster than printed.
    assert_eq!(consistent("wmsr_standard"), [false; 4]);
    for q in ["V100", "Vinf"] {
        let ratio = p.get("wmsr_standard", q, "paper") / p.get("wmsr_standard", q, "value");
        assert!(ratio > 100.0, "{q}: {ratio}");
    }
    // wmsr_trimmed and wmsr_residual match the AUC, wmsr_trimmed also T1%, not the tail.
    assert_eq!(consistent("wmsr_trimmed"), [false, false, true, true]);
    assert_eq!(consistent("wmsr_residual"), [false, false, true, false]);
    // SOSH has the smallest AUC and the fastest T1%, in ours and in the paper's table.
    for col in ["value", "paper"] {
        for q in ["AUC", "T1"] {
            let sosh = p.get("sosh_oracle", q, col);
            for m in p.methods().iter().filter(|m| *m != "sosh_oracle") {
                assert!(sosh < p.get(m, q, col), "{col} {q}: {m}");
            }
        }
    }
    // Its V∞ is about eight orders of magnitude above W-MSR's (distance) in both tables, and
    // fourteen above the standard W-MSR's in ours.
    let decades = |a: f64, b: f64| (a / b).log10().round();
    for col in ["value", "paper"] {
        let d = decades(
            p.get("sosh_oracle", "Vinf", col),
            p.get("wmsr_distance", "Vinf", col),
        );
        assert_eq!(d, 8.0, "{col}");
    }
    assert_eq!(
        decades(
            p.get("sosh_oracle", "Vinf", "value"),
            p.get("wmsr_standard", "Vinf", "value")
        ),
        14.0
    );
    // The verdict rule: within √2 times the interval around ours, plus 5e-7 relative.
    use sosh_report::table::{Verdict, verdict};
    let w = std::f64::consts::SQRT_2 * 0.1;
    assert_eq!(
        verdict(1.0 + 0.999 * w, 1.0, (0.9, 1.1)),
        Verdict::Consistent
    );
    assert_eq!(
        verdict(1.0 + 1.001 * w, 1.0, (0.9, 1.1)),
        Verdict::Inconsistent
    );
    assert_eq!(
        verdict(1.44 * (1.0 + 4e-7), 1.44, (1.44, 1.44)),
        Verdict::Consistent
    );
    assert_eq!(
        verdict(1.44 * (1.0 + 6e-7), 1.44, (1.44, 1.44)),
        Verdict::Inconsistent
    );
}
