//! docs/sweeps.md: its sizes, folders, bases and the γ/M, κ and attack-count claims.

use crate::data::*;

#[test]
fn sweeps_throughput_sizes_are_the_bench_sweep_config() {
    let file = sosh_config::sweep::SweepFile::parse(&read("configs/bench_sweep.toml")).unwrap();
    assert_eq!(file.base, "paper.toml");
    let base = toml_file("configs/paper.toml");
    let plan = sosh_config::sweep::Plan::new(&file, &base).unwrap();
    // 10⁴ points: bias magnitude × Δt, 100 values each.
    assert_eq!(plan.points.len(), 10_000);
    assert_eq!(plan.axes.len(), 2);
    assert_eq!(plan.axes[0].paths, ["attack.vector.0", "attack.vector.1"]);
    assert_eq!(plan.axes[1].paths, ["dt"]);
    assert!(plan.axes.iter().all(|a| a.values.len() == 100));
    // 30 trials of the paper's setup with its seven methods, 200 steps: 2.1 million trials.
    let trials = num(at(&base, "trials")) as usize;
    let methods = at(&base, "method").as_array().unwrap().len();
    assert_eq!((trials, methods, num(at(&base, "steps"))), (30, 7, 200.0));
    assert_eq!(plan.points.len() * trials * methods, 2_100_000);
    assert!(
        plan.configs
            .iter()
            .all(|c| c.trials == 30 && c.steps == 200)
    );
    // 200 bootstrap resamples; the paper config has 2000.
    assert_eq!(num(&file.set["metrics.bootstrap"]), 200.0);
    assert_eq!(num(at(&base, "metrics.bootstrap")), 2000.0);
}

#[test]
fn sweeps_ci_and_folder_claims_hold() {
    let ci = read(".ci/run");
    // CI compares the parquet files and summary.md of the committed sweeps, and shards and
    // merges configs/sweep_kappa.toml.
    assert!(ci.contains("for f in summary.parquet trials.parquet summary.md"));
    assert!(ci.contains("sweep configs/sweep_kappa.toml --shard"));
    assert!(ci.contains("merge --quiet --out \"$scratch/kappa_merged\""));
    // The Slurm script is a job array of 8 tasks.
    assert!(read("scripts/slurm_sweep.sh").contains("#SBATCH --array=0-7"));
    for name in ["sweep_gamma_m", "sweep_kappa", "sweep_attack_n"] {
        // run.json records how long the run took.
        let run: serde_json::Value =
            serde_json::from_str(&read(&format!("results/{name}/run.json"))).unwrap();
        assert!(
            run["timings_s"]["simulate"].as_f64().unwrap() > 0.0,
            "{name}"
        );
        // The committed base is configs/sweep_base.toml as read.
        assert_eq!(
            read(&format!("results/{name}/base.toml")),
            read("configs/sweep_base.toml"),
            "{name}"
        );
    }
}

#[test]
fn committed_sweeps_use_the_base_they_are_said_to() {
    let base = toml_file("configs/sweep_base.toml");
    let detect = toml_file("configs/detect.toml");
    // The paper's pentagon (K5, Δt = 0.05) with the noise of configs/detect.toml.
    assert_eq!(at(&base, "graph.kind").as_str(), Some("complete"));
    assert_eq!(num(at(&base, "graph.n")), 5.0);
    assert_eq!(at(&base, "formation.kind").as_str(), Some("polygon"));
    assert_eq!(num(at(&base, "dt")), 0.05);
    assert_eq!(at(&base, "noise"), at(&detect, "noise"));
    // Agent 2 spoofed with a [3, 3] bias from k = 50; 30 trials.
    assert_eq!(nums(at(&base, "attack.agents")), [2.0]);
    assert_eq!(at(&base, "attack.kind").as_str(), Some("bias"));
    assert_eq!(nums(at(&base, "attack.vector")), [3.0, 3.0]);
    assert_eq!(num(at(&base, "attack.start")), 50.0);
    assert_eq!(num(at(&base, "trials")), 30.0);
    // Seven methods: none, W-MSR, Huber, the oracle SOSH, the pipeline with nominal and
    // bounded second-order hallucination, and the pipeline hallucinating f(x_j).
    let methods = at(&base, "method").as_array().unwrap();
    let kinds: Vec<(&str, &str)> = methods
        .iter()
        .map(|m| {
            (
                m["kind"].as_str().unwrap(),
                m.get("hallucination")
                    .and_then(|h| h.as_str())
                    .unwrap_or(""),
            )
        })
        .collect();
    assert_eq!(
        kinds,
        [
            ("none", ""),
            ("wmsr", ""),
            ("huber", ""),
            ("sosh_oracle", ""),
            ("sosh", "nominal"),
            ("sosh", "taylor2"),
            ("sosh", "oracle"),
        ]
    );
    assert_eq!(
        (num(&methods[5]["window"]), num(&methods[5]["horizon"])),
        (10.0, 10.0)
    );
    for s in [Sweep::gamma_m(), Sweep::kappa(), Sweep::attack_n()] {
        assert_eq!(
            s.methods(),
            [
                "none",
                "wmsr_standard",
                "huber",
                "sosh_oracle",
                "sosh_nominal",
                "sosh_taylor2_w10_h10",
                "sosh_detect_oracle"
            ],
            "{}",
            s.name
        );
        for r in &s.rows {
            assert_eq!(
                r.oracle,
                r.method == "sosh_oracle" || r.method == "sosh_detect_oracle",
                "{}: {}",
                s.name,
                r.method
            );
        }
    }
}

#[test]
fn sweeps_gamma_m_claims_hold() {
    let plan = plan("sweep_gamma_m");
    let base = toml_file("results/sweep_gamma_m/base.toml");
    // γ from 0.2 to 2.0 (10 values) and M ∈ {0, 0.5, 1, 5}, set together on the two oracles.
    assert_eq!(plan.axes[0].paths, ["method.3.gamma", "method.6.gamma"]);
    assert_eq!(plan.axes[1].paths, ["method.3.m", "method.6.m"]);
    assert_eq!(at(&base, "method.3.kind").as_str(), Some("sosh_oracle"));
    assert_eq!(
        at(&base, "method.6.name").as_str(),
        Some("sosh_detect_oracle")
    );
    let gammas: Vec<f64> = (1..=10).map(|i| 0.2 * i as f64).collect();
    assert_close_all(&axis_values(&plan, 0), &gammas, "γ");
    assert_close_all(&axis_values(&plan, 1), &[0.0, 0.5, 1.0, 5.0], "M");
    let s = Sweep::gamma_m();
    assert_eq!(plan.points.len(), 40);
    // The other methods' values are the same at all 40 points.
    for method in [
        "none",
        "wmsr_standard",
        "huber",
        "sosh_nominal",
        "sosh_taylor2_w10_h10",
    ] {
        let rows: Vec<&Row> = s.rows.iter().filter(|r| r.method == method).collect();
        assert!(rows.len() >= 40 * 5, "{method}");
        for r in &rows {
            let first = rows.iter().find(|q| q.metric == r.metric).unwrap();
            assert!(
                same(r.value, first.value) && same(r.low, first.low) && same(r.high, first.high),
                "{method} {}: {r:?}",
                r.metric
            );
        }
    }
    let oracles = ["sosh_oracle", "sosh_detect_oracle"];
    let ms = ["0.0", "0.5", "1.0", "5.0"];
    // The diverged fraction of both oracle methods never falls as γ or M grows.
    for o in oracles {
        for (mi, m) in ms.iter().enumerate() {
            for (gi, &g) in gammas.iter().enumerate() {
                let d = s.v("diverged", m, o, g);
                if gi > 0 {
                    assert!(d >= s.v("diverged", m, o, gammas[gi - 1]), "{o} {m} {g}");
                }
                if mi > 0 {
                    assert!(d >= s.v("diverged", ms[mi - 1], o, g), "{o} {m} {g}");
                }
            }
        }
    }
    // With the paper's M = 0.5, sosh_oracle has no diverged trial at γ = 0.2 and 0.4, on
    // either side of the paper's γ = 0.3.
    let paper = toml_file("configs/paper.toml");
    assert_eq!(at(&paper, "method.1.kind").as_str(), Some("sosh_oracle"));
    assert_eq!(num(at(&paper, "method.1.gamma")), 0.3);
    assert_eq!(num(at(&paper, "method.1.m")), 0.5);
    assert_eq!(s.v("diverged", "0.5", "sosh_oracle", 0.2), 0.0);
    assert_eq!(s.v("diverged", "0.5", "sosh_oracle", 0.4), 0.0);
    // With M = 0 both oracle methods have their smallest V∞ at γ = 1; only there are they
    // below every non-oracle method; everywhere else sosh_nominal is below both (or they
    // have no value).
    let non_oracle_min = |m: &str, g: f64| {
        s.rows_of("Vinf")
            .filter(|r| r.group == m && close(r.x, g) && !r.oracle)
            .map(|r| r.value)
            .fold(f64::INFINITY, f64::min)
    };
    for o in oracles {
        let at_m0: Vec<f64> = gammas.iter().map(|&g| s.v("Vinf", "0.0", o, g)).collect();
        let argmin = (0..10)
            .min_by(|&a, &b| at_m0[a].total_cmp(&at_m0[b]))
            .unwrap();
        assert!(
            close(gammas[argmin], 1.0),
            "{o}: smallest V∞ at γ = {}",
            gammas[argmin]
        );
        for m in ms {
            for &g in &gammas {
                let v = s.v("Vinf", m, o, g);
                let special = m == "0.0" && close(g, 1.0);
                assert_eq!(v < non_oracle_min(m, g), special, "{o} at M = {m}, γ = {g}");
                if !special {
                    assert!(
                        v.is_nan() || s.v("Vinf", m, "sosh_nominal", g) < v,
                        "{o} at M = {m}, γ = {g}"
                    );
                }
            }
        }
    }
}

#[test]
fn sweeps_kappa_claims_hold() {
    let plan = plan("sweep_kappa");
    // κ from 1.5 to 6 (10 values) against six attack kinds, each from k = 50 but the frozen
    // value (k = 20), as in the scenarios of configs/detect.toml.
    assert_eq!(plan.axes[0].paths, ["detection.kappa"]);
    let kappas: Vec<f64> = (0..10).map(|i| 1.5 + 0.5 * i as f64).collect();
    assert_close_all(&axis_values(&plan, 0), &kappas, "κ");
    assert_eq!(plan.axes[1].paths, ["attack"]);
    let labels = ["bias", "ramp", "noise", "replay", "frozen", "two_faced"];
    assert_eq!(
        plan.axes[1].labels.as_deref(),
        Some(&labels.map(String::from)[..])
    );
    let detect = toml_file("configs/detect.toml");
    let mut detect_attacks = vec![at(&detect, "attack").clone()];
    for sc in at(&detect, "detection.scenario").as_array().unwrap() {
        if let Some(a) = sc.get("attack") {
            detect_attacks.push(a.clone());
        }
    }
    for (label, v) in labels.iter().zip(&plan.axes[1].values) {
        let a = &v[0];
        assert_eq!(a["kind"].as_str(), Some(*label));
        let start = if *label == "frozen" { 20.0 } else { 50.0 };
        assert_eq!(num(&a["start"]), start, "{label}");
        assert!(
            detect_attacks.contains(a),
            "{label}: not an attack of configs/detect.toml"
        );
    }
    // detect.toml's own kappa_sweep list stays.
    assert!(at(&detect, "detection.kappa_sweep").as_array().is_some());
    let s = Sweep::kappa();
    let detecting = ["sosh_nominal", "sosh_taylor2_w10_h10", "sosh_detect_oracle"];
    // Only the detecting methods read κ: every value of the others is the same at every κ.
    for g in labels {
        for method in ["none", "wmsr_standard", "huber", "sosh_oracle"] {
            for r in s.rows.iter().filter(|r| r.group == g && r.method == method) {
                let first = s.row(&r.metric, g, method, 1.5);
                assert!(same(r.value, first.value), "{g} {method} {}", r.metric);
            }
        }
    }
    // For the detecting methods, bias and two-faced give identical rows, with delay 0.
    for method in detecting {
        for r in s
            .rows
            .iter()
            .filter(|r| r.group == "bias" && r.method == method)
        {
            let t = s.row(&r.metric, "two_faced", method, r.x);
            assert!(
                same(r.value, t.value) && same(r.low, t.low) && same(r.high, t.high),
                "{method} {} at κ = {}",
                r.metric,
                r.x
            );
        }
        for &k in &kappas {
            assert_eq!(s.v("delay", "bias", method, k), 0.0, "{method} {k}");
            assert_eq!(s.v("detected", "bias", method, k), 1.0, "{method} {k}");
        }
    }
    // Bounded second-order hallucination needs κ ≥ 2.5 against every attack but the ramp:
    // below, false alarms above 0.09 per agent-step and V∞ above 0.2; from 2.5 on V∞ < 0.002.
    let t2 = "sosh_taylor2_w10_h10";
    for g in labels.iter().filter(|&&g| g != "ramp") {
        for &k in &kappas {
            let (v, fa) = (s.v("Vinf", g, t2, k), s.v("false_alarms", g, t2, k));
            if k < 2.5 {
                assert!(
                    v > 0.2 && fa > 0.09,
                    "{g} κ = {k}: V∞ {v}, false alarms {fa}"
                );
            } else {
                assert!(v < 0.002, "{g} κ = {k}: V∞ {v}");
            }
        }
    }
    // Under the ramp its V∞ exceeds that of no mitigation at every κ.
    for &k in &kappas {
        assert!(
            s.v("Vinf", "ramp", t2, k) > s.v("Vinf", "ramp", "none", k),
            "{k}"
        );
    }
    // The frozen value: detected by the two non-oracle pipelines at κ = 2, no longer from 2.5
    // on; no mitigation ties with the best at every κ, within 10% of the lowest V∞ of all.
    for method in ["sosh_nominal", t2] {
        assert!(s.v("detected", "frozen", method, 2.0) > 0.0, "{method}");
        for &k in kappas.iter().filter(|&&k| k >= 2.5) {
            assert_eq!(s.v("detected", "frozen", method, k), 0.0, "{method} {k}");
        }
    }
    for &k in &kappas {
        assert!(ties_with_best(&s, "Vinf", "frozen", k, "none"), "{k}");
        let lowest = s
            .rows_of("Vinf")
            .filter(|r| r.group == "frozen" && close(r.x, k))
            .map(|r| r.value)
            .fold(f64::INFINITY, f64::min);
        assert!(s.v("Vinf", "frozen", "none", k) <= 1.1 * lowest, "{k}");
    }
}

#[test]
fn sweeps_attack_n_claims_hold() {
    let plan = plan("sweep_attack_n");
    let sweep = toml_file("results/sweep_attack_n/sweep.toml");
    // Bias 0.01 to 100 per coordinate, five values a factor 10 apart.
    assert_eq!(plan.axes[0].paths, ["attack.vector.0", "attack.vector.1"]);
    let biases = [0.01, 0.1, 1.0, 10.0, 100.0];
    assert_close_all(&axis_values(&plan, 0), &biases, "bias");
    // Ring lattices (k = 2) and random geometric graphs of 5, 20, 100 and 500 agents.
    let graphs = &plan.axes[1].values;
    let ns: Vec<f64> = graphs.iter().map(|g| num(&g[0]["n"])).collect();
    assert_eq!(ns, [5.0, 20.0, 100.0, 500.0, 5.0, 20.0, 100.0, 500.0]);
    for (i, g) in graphs.iter().enumerate() {
        let kind = if i < 4 {
            "circulant"
        } else {
            "random_geometric"
        };
        assert_eq!(g[0]["kind"].as_str(), Some(kind));
        if i < 4 {
            assert_eq!(num(&g[0]["k"]), 2.0);
        }
    }
    // 6 trials and 150 steps, V∞ over k = 125..149.
    assert_eq!(num(at(&sweep, "set.trials")), 6.0);
    assert_eq!(num(at(&sweep, "set.steps")), 150.0);
    assert_eq!(nums(&sweep["set"]["metrics.steady_window"]), [125.0, 149.0]);
    assert!(plan.configs.iter().all(|c| c.trials == 6 && c.steps == 150));
    // On five agents both families are the complete graph K5, and give identical rows.
    let ring5 = sosh_graph::Graph::circulant(5, 2).unwrap();
    let g = &graphs[4][0];
    let rgg5 =
        sosh_graph::Graph::random_geometric(5, num(&g["radius"]), num(&g["seed"]) as u64).unwrap();
    assert_eq!((ring5.n_edges(), rgg5.n_edges()), (10, 10));
    let s = Sweep::attack_n();
    for r in s.rows.iter().filter(|r| r.group == "ring N=5") {
        let q = s.row(&r.metric, "rgg N=5", &r.method, r.x);
        assert!(
            same(r.value, q.value) && same(r.low, q.low),
            "{} {}",
            r.method,
            r.metric
        );
    }
    // Without mitigation V∞ grows a hundredfold (within 10%) from b = 10 to b = 100 on every
    // graph; at b = 0.01 no mitigation ties with the best method on every graph.
    for g in s.groups() {
        let ratio = s.v("Vinf", &g, "none", 100.0) / s.v("Vinf", &g, "none", 10.0);
        assert!((90.0..=110.0).contains(&ratio), "{g}: {ratio}");
        assert!(ties_with_best(&s, "Vinf", &g, 0.01, "none"), "{g}");
    }
    // The algebraic connectivity of a ring lattice falls as 1/N²: 24 times lower at N = 100
    // than at N = 20.
    let l2 = |n| {
        sosh_graph::Graph::circulant(n, 2)
            .unwrap()
            .algebraic_connectivity()
            .unwrap()
    };
    let ratio = l2(20) / l2(100);
    assert_eq!(ratio.round(), 24.0, "{ratio}");
    assert!((ratio / 25.0 - 1.0).abs() < 0.05, "{ratio}");
    // Every method's V∞ stays above 3000 (N = 100) and 1e5 (N = 500) at every bias.
    for (g, floor) in [("ring N=100", 3000.0), ("ring N=500", 1e5)] {
        let rows: Vec<&Row> = s.rows_of("Vinf").filter(|r| r.group == g).collect();
        assert_eq!(rows.len(), 5 * 7);
        assert!(rows.iter().all(|r| r.value > floor), "{g}");
    }
    // No trial diverged (the generated diverged section says so).
    assert!(s.rows_of("diverged").all(|r| r.value == 0.0));
    assert!(s.rows_of("Vinf").all(|r| r.n == 6.0));
}
