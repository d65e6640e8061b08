//! Directed graphs in the simulator: a digraph with both arcs of every edge runs as the
//! undirected graph, bit for bit; every method reads only in-neighbours; W-MSR's
//! (2F+1)-robustness warning and safety property on digraphs; the pipeline's nominal
//! predictor over the in-neighbours its agent hears; and the graph kinds' one-line errors.

use sosh_graph::{Digraph, Graph};
use sosh_sim::Validate;
use sosh_sim::theory::{Case, Theory};
use sosh_sim::{
    Experiment, ExperimentConfig, TrialOutcome, record_trajectory, run_all, run_trial_rules,
    simulate_with, trial_setup,
};

/// Every method of `configs/paper.toml`, and the pipeline (nominal and Taylor
/// hallucination) with an inline calibration, on `graph` (a `[graph]` table's lines) and a
/// polygon of `n` agents, agent 2 spoofed from step 30.
fn text(graph: &str, attack: &str) -> String {
    format!(
        r#"
name = "directed"
seed = 7
trials = 3
steps = 120
dt = 0.05
[graph]
{graph}
[formation]
kind = "polygon"
[initial]
low = -0.5
high = 1.5
{attack}
[metrics]
v_at = 100
steady_window = [110, 119]
auc_end = 100
bootstrap = 10
[detection]
kappa = 3.0
calibration_trials = 4
floor = 0.01
[[method]]
kind = "none"
[[method]]
kind = "sosh_oracle"
gamma = 0.3
m = 0.5
[[method]]
kind = "wmsr"
f = 1
variant = "standard"
[[method]]
kind = "wmsr"
f = 1
variant = "trimmed"
[[method]]
kind = "wmsr"
f = 1
variant = "distance"
[[method]]
kind = "wmsr"
f = 1
variant = "residual"
[[method]]
kind = "huber"
c = 1.0
[[method]]
kind = "sosh"
hallucination = "nominal"
[[method]]
kind = "sosh"
hallucination = "taylor2"
"#
    )
}

const BIAS: &str = "[attack]\nagents = [2]\nkind = \"bias\"\nvector = [3.0, 3.0]\nstart = 30";

fn build(text: &str) -> Experiment {
    ExperimentConfig::from_toml_str(text)
        .unwrap()
        .validate()
        .and_then(Experiment::calibrate)
        .unwrap()
}

/// `kind = "directed_edges"` listing the arcs of `d`.
fn arcs_table(d: &Digraph) -> String {
    let arcs: Vec<String> = d
        .arcs()
        .iter()
        .map(|&(a, b)| format!("[{a}, {b}]"))
        .collect();
    format!(
        "kind = \"directed_edges\"\nn = {}\narcs = [{}]",
        d.n_nodes(),
        arcs.join(", ")
    )
}

/// Curves bit for bit, and everything else of the outcomes (flags, detections, alarms).
fn assert_same(a: &[TrialOutcome], b: &[TrialOutcome], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}");
    for (x, y) in a.iter().zip(b) {
        let bits = |o: &TrialOutcome| o.curve.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(
            bits(x),
            bits(y),
            "{what}: method {} trial {}",
            x.method,
            x.trial
        );
        assert_eq!(x, y, "{what}: method {} trial {}", x.method, x.trial);
    }
}

fn rules(exp: &Experiment) -> Vec<TrialOutcome> {
    (0..exp.methods.len())
        .flat_map(|m| (0..exp.config.trials).map(move |t| (m, t)))
        .map(|(m, t)| run_trial_rules(exp, m, t))
        .collect()
}

#[test]
fn a_digraph_with_both_arcs_of_every_edge_gives_the_undirected_bits() {
    let k5 = Graph::complete(5).unwrap();
    let ring = Graph::cycle(6).unwrap();
    // Both arcs of K5 written out, and `Digraph::from_graph` of a ring.
    let both_k5: Vec<String> = (0..5)
        .flat_map(|i| {
            (0..5)
                .filter(move |&j| j != i)
                .map(move |j| format!("[{i}, {j}]"))
        })
        .collect();
    let cases = [
        (
            "kind = \"complete\"\nn = 5".to_string(),
            format!(
                "kind = \"directed_edges\"\nn = 5\narcs = [{}]",
                both_k5.join(", ")
            ),
        ),
        (
            "kind = \"cycle\"\nn = 6".to_string(),
            arcs_table(&Digraph::from_graph(&ring)),
        ),
        (
            "kind = \"complete\"\nn = 5".to_string(),
            "kind = \"directed_complete\"\nn = 5".to_string(),
        ),
    ];
    assert_eq!(Digraph::from_graph(&k5).n_arcs(), both_k5.len());
    for (undirected, directed) in cases {
        let u = build(&text(&undirected, BIAS));
        let d = build(&text(&directed, BIAS));
        assert!(d.directed.as_ref().is_some_and(|d| d.is_symmetric()));
        assert_eq!(u.graph.csr(), d.graph.csr(), "{directed}");
        let runs = run_all(&u, &|| {});
        // The pipelines flag the attacker: the comparison covers flags and detections.
        assert!(runs.iter().any(|o| !o.flags.is_empty()), "{undirected}");
        assert_same(&runs, &run_all(&d, &|| {}), &directed);
        assert_same(&rules(&u), &rules(&d), &directed);
    }
}

/// Largest distance, per coordinate, of a normal agent's `z = x − p` outside the box of the
/// normal agents' initial `z`, over every step of every trial.
fn worst_hull_exit(exp: &Experiment, method: usize, attackers: &[usize]) -> f64 {
    let p = exp.formation.positions();
    let n = exp.graph.n_nodes();
    let mut worst: f64 = 0.0;
    for t in 0..exp.config.trials {
        let tr = record_trajectory(exp, method, t, 1);
        assert_eq!(tr.frames.len(), exp.config.steps, "every step recorded");
        let z =
            |f: &sosh_sim::TrajectoryFrame, i: usize, c: usize| f.states[i * 2 + c] - p[i * 2 + c];
        let normal: Vec<usize> = (0..n).filter(|i| !attackers.contains(i)).collect();
        for c in 0..2 {
            let first = &tr.frames[0];
            let lo = normal
                .iter()
                .map(|&i| z(first, i, c))
                .fold(f64::INFINITY, f64::min);
            let hi = normal
                .iter()
                .map(|&i| z(first, i, c))
                .fold(f64::NEG_INFINITY, f64::max);
            for f in &tr.frames {
                for &i in &normal {
                    let v = z(f, i, c);
                    worst = worst.max(lo - v).max(v - hi);
                }
            }
        }
    }
    worst
}

#[test]
fn wmsr_keeps_normal_agents_in_the_normal_hull_on_a_robust_digraph() {
    // Agent i receives from i − 1, …, i − 6 (mod 8): not from its successor, so every agent
    // has a one-way link, and the digraph is (2F+1) = 3-robust.
    let d = Digraph::circulant(8, 6).unwrap();
    assert!(!d.is_symmetric());
    assert!(sosh_graph::wmsr_check(&d, 1).unwrap().is_robust());
    let attack = "[attack]\nagents = [3]\nkind = \"ramp\"\nvector = [0.4, -0.3]\nstart = 5";
    let exp = build(&text("kind = \"directed_circulant\"\nn = 8\nk = 6", attack));
    assert!(
        exp.warnings.iter().all(|w| !w.starts_with("method")),
        "{:?}",
        exp.warnings
    );
    // The calibration has samples on every arc (an agent's slots without their arc do not
    // keep its rows out).
    let th = exp
        .detection
        .as_ref()
        .unwrap()
        .setup
        .thresholds
        .clone()
        .unwrap();
    for &(j, i) in d.arcs() {
        assert!(th.link(i, j).unwrap().count > 100, "{j} → {i}");
    }
    let name = |m: usize| exp.methods[m].name();
    let standard = (0..exp.methods.len())
        .find(|&m| name(m).starts_with("wmsr_standard"))
        .unwrap();
    assert!(worst_hull_exit(&exp, standard, &[3]) <= 1e-12);
    // Without trimming, the ramp drags the agents that hear agent 3 out of the hull.
    assert!(worst_hull_exit(&exp, 0, &[3]) > 0.1);
}

#[test]
fn a_directed_path_warns_and_a_robust_digraph_does_not() {
    let warnings = |graph: &str| {
        ExperimentConfig::from_toml_str(&text(graph, BIAS))
            .unwrap()
            .check()
            .unwrap()
    };
    // Exact check (n ≤ 20): the witness sets; beyond, the necessary condition.
    for n in [5, 30] {
        let w = warnings(&format!("kind = \"directed_path\"\nn = {n}"));
        let robust: Vec<&String> = w
            .iter()
            .filter(|w| w.contains("not (2F+1) = 3-robust"))
            .collect();
        // One per W-MSR method.
        assert_eq!(robust.len(), 4, "n = {n}: {w:?}");
        assert!(robust[0].starts_with("method[2].f: "), "{}", robust[0]);
        assert!(robust[0].contains("in-neighbours outside its set"));
        assert!(robust.iter().all(|w| !w.contains('\n')));
        if n == 5 {
            assert!(
                robust[0].contains("the digraph is 1-robust"),
                "{}",
                robust[0]
            );
        }
        // Every agent hears at most one: W-MSR may trim all of it.
        assert!(
            w.iter()
                .any(|w| w.contains("every agent receives from at most 2F = 2"))
        );
    }
    assert!(warnings("kind = \"directed_circulant\"\nn = 8\nk = 6").is_empty());
    assert!(warnings("kind = \"complete\"\nn = 5").is_empty());
    // The undirected counterpart: on a cycle every agent has two neighbours.
    let w = warnings("kind = \"cycle\"\nn = 6");
    assert!(
        w.iter()
            .any(|w| w.contains("every agent has at most 2F = 2 neighbours")),
        "{w:?}"
    );
    // On a star only the leaves have that few.
    let w = warnings("kind = \"star\"\nn = 6");
    assert!(
        w.iter()
            .any(|w| w.contains("agents [1, 2, 3, 4, 5] have at most 2F = 2 neighbours")),
        "{w:?}"
    );
}

#[test]
fn the_step_size_warning_uses_the_directed_laplacian() {
    // Directed ring of 3: L = I − P has λ = 3/2 ± i√3/2 besides 0, and
    // |1 − Δt λ|² = 1 − 3Δt + 3Δt², below 1 exactly for Δt < 1.
    let at = |dt: f64| {
        let t =
            text("kind = \"directed_ring\"\nn = 3", "").replace("dt = 0.05", &format!("dt = {dt}"));
        ExperimentConfig::from_toml_str(&t)
            .unwrap()
            .check()
            .unwrap()
    };
    assert!(
        at(0.99).iter().all(|w| !w.starts_with("dt")),
        "{:?}",
        at(0.99)
    );
    let w = at(1.01);
    assert!(
        w.iter()
            .any(|w| w.starts_with("dt:") && w.contains("directed Laplacian")),
        "{w:?}"
    );
}

#[test]
fn the_double_integrator_warning_uses_the_complex_eigenvalues() {
    // Directed ring of 3, k_v = 1: the modes λ = 3/2 ± i√3/2 have spectral radius 0.971 at
    // Δt = 0.99 and 1.031 at Δt = 1.01, where the real part alone (λ = 3/2) gives 0.56 and
    // the modulus (λ = √3) 0.79.
    let at = |dt: f64| {
        let t = text(
            "kind = \"directed_ring\"\nn = 3",
            "[dynamics]\nkind = \"double\"\nk_v = 1.0",
        )
        .replace("dt = 0.05", &format!("dt = {dt}"));
        ExperimentConfig::from_toml_str(&t)
            .unwrap()
            .check()
            .unwrap()
    };
    let unstable = |w: &[String]| {
        w.iter()
            .any(|w| w.starts_with("dynamics:") && w.contains("directed Laplacian"))
    };
    assert!(!unstable(&at(0.99)), "{:?}", at(0.99));
    assert!(unstable(&at(1.01)), "{:?}", at(1.01));
}

#[test]
fn an_agent_without_in_arcs_is_moved_by_no_neighbour() {
    // Agent 3 sends to 0 and 1 and receives from nobody; 0, 1 and 2 talk both ways.
    let graph = "kind = \"directed_edges\"\nn = 4\narcs = [[3, 0], [3, 1], [0, 1], [1, 0], [1, 2], [2, 1], [0, 2], [2, 0]]";
    let attack = "[attack]\nagents = [1]\nkind = \"bias\"\nvector = [2.0, -1.0]\nstart = 10";
    let exp = build(&text(graph, attack));
    for m in 0..exp.methods.len() {
        let tr = record_trajectory(&exp, m, 0, 1);
        let x0 = &tr.frames[0].states[6..8];
        for f in &tr.frames {
            assert_eq!(
                &f.states[6..8],
                x0,
                "{} moved agent 3 at k = {}",
                exp.methods[m].name(),
                f.k
            );
        }
        // The others do move (their neighbours pull them, agent 3 among them).
        let last = tr.frames.last().unwrap();
        assert_ne!(&last.states[0..2], &tr.frames[0].states[0..2]);
    }
}

#[test]
fn the_pipeline_predicts_over_the_in_neighbours_its_agent_hears() {
    // Agents 0, 1, 2 talk both ways and all send to 3, which sends to nobody. Every agent
    // hears all the in-neighbours of those it hears, so noise-free and attack-free the
    // nominal predictor is exact; over the undirected neighbourhoods (3 among them) it
    // would not be.
    let graph = "kind = \"directed_edges\"\nn = 4\narcs = [[0, 1], [1, 0], [1, 2], [2, 1], [0, 2], [2, 0], [0, 3], [1, 3], [2, 3]]";
    let exp = build(&text(graph, ""));
    let m = (0..exp.methods.len())
        .find(|&m| exp.methods[m].name() == "sosh_nominal")
        .unwrap();
    let (offsets, targets) = exp.graph.csr();
    let (mut tested, mut worst) = (0usize, 0.0f64);
    simulate_with(
        &exp,
        exp.methods[m].as_ref(),
        m,
        0,
        trial_setup(&exp, 0),
        &mut |k, i, links| {
            for (s, st) in links.iter().enumerate() {
                let j = targets[offsets[i] + s];
                assert_eq!(st.neighbor, j);
                if j == 3 {
                    // Nobody hears agent 3: no residual, never tested, never flagged.
                    assert!(
                        st.residual.is_none() && !st.tested && !st.flagged,
                        "k = {k}"
                    );
                } else if let Some(r) = st.residual {
                    tested += 1;
                    worst = worst.max(r);
                }
            }
        },
    );
    assert!(tested > 100, "{tested}");
    assert!(worst < 1e-12, "residual {worst}");
}

#[test]
fn bad_directed_graphs_give_one_line_errors_naming_the_key() {
    let err = |graph: &str| {
        ExperimentConfig::from_toml_str(&text(graph, ""))
            .and_then(ExperimentConfig::validate)
            .unwrap_err()
    };
    for (graph, key, says) in [
        (
            "kind = \"directed_edges\"\nn = 3\narcs = [[0, 1], [2, 2]]",
            "graph.arcs[1]",
            "self-loop",
        ),
        (
            "kind = \"directed_edges\"\nn = 3\narcs = [[0, 3]]",
            "graph.arcs[0]",
            "agent 3 out of range (allowed 0..=2)",
        ),
        (
            "kind = \"directed_edges\"\nn = 3\narcs = [[0, 1], [1, 0], [0, 1]]",
            "graph.arcs[2]",
            "arc [0, 1] is listed twice",
        ),
        (
            "kind = \"directed_circulant\"\nn = 4\nk = 4",
            "graph.k",
            "1 <= k < n",
        ),
        (
            "kind = \"k_in\"\nn = 4\nk = 4\nseed = 1",
            "graph.k",
            "k < n",
        ),
        ("kind = \"directed_ring\"\nn = 1", "graph.n", "at least 2"),
        (
            "kind = \"directed_erdos_renyi\"\nn = 4\np = 1.5\nseed = 1",
            "graph.p",
            "[0, 1]",
        ),
    ] {
        let e = err(graph);
        let msg = e.to_string();
        assert_eq!(e.key, key, "{graph}: {msg}");
        assert!(msg.contains(says) && !msg.contains('\n'), "{graph}: {msg}");
    }
    // An unknown kind lists the directed ones.
    let e = err("kind = \"directed_star\"\nn = 3");
    assert!(
        e.to_string().contains("directed_ring") && e.to_string().contains("k_in"),
        "{e}"
    );
    // The stealthy attacker models undirected receivers; the stability analysis a
    // symmetric Laplacian.
    let stealthy =
        "[attack]\nagents = [1]\nkind = \"stealthy\"\nrho = 0.5\nvector = [1.0, 0.0]\nstart = 10";
    let e = ExperimentConfig::from_toml_str(&text("kind = \"directed_ring\"\nn = 5", stealthy))
        .and_then(ExperimentConfig::validate)
        .unwrap_err();
    assert_eq!(e.key, "attack.kind", "{e}");
    let cfg =
        ExperimentConfig::from_toml_str(&text("kind = \"directed_ring\"\nn = 5", BIAS)).unwrap();
    match Case::from_config(&cfg, &Theory::from_config(&cfg)) {
        Err(sosh_sim::theory::TheoryError::Config(e)) => {
            assert_eq!(e.key, "graph.kind");
            assert!(e.to_string().contains("undirected"), "{e}");
        }
        other => panic!("expected a config error, got {other:?}"),
    }
}
