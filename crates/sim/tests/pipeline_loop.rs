//! The linear loop of the SOSH pipeline with the nominal hallucination
//! (`sosh_stability::PipelineLoop`) against the simulator: its map predicts one step of the
//! pipeline's true states and beliefs once the flags have settled, and its radius ρ(R) is the
//! decay rate of the simulated formation error after detection.

use sosh_sim::Validate;
use sosh_sim::theory::{Case, Theory};
use sosh_sim::{Experiment, ExperimentConfig, record_trajectory, run_trial};
use sosh_stability::{Network, PipelineLoop};

/// A noise-free `sosh_nominal` experiment on `graph` with `attacked` biased by [3, 3] from
/// `start`: thresholds are the floor `floor` (κ = 0), flags latch.
fn experiment(
    graph: &str,
    attacked: usize,
    dt: f64,
    steps: usize,
    start: usize,
    floor: f64,
) -> Experiment {
    let text = format!(
        r#"
name = "pipeline_loop"
seed = 3
trials = 1
steps = {steps}
dt = {dt}
divergence_bound = 1e6
[graph]
{graph}
[formation]
kind = "polygon"
[initial]
low = -0.5
high = 1.5
[attack]
agents = [{attacked}]
kind = "bias"
vector = [3.0, 3.0]
start = {start}
[metrics]
v_at = 10
steady_window = [{a}, {b}]
auc_end = 10
bootstrap = 10
[detection]
predictor = "nominal"
kappa = 0.0
floor = {floor}
thresholds = "inline"
calibration_trials = 1
warm_up = 1
[[method]]
kind = "sosh"
hallucination = "nominal"
"#,
        a = steps - 5,
        b = steps - 1,
    );
    ExperimentConfig::from_toml_str(&text)
        .unwrap()
        .validate()
        .and_then(Experiment::calibrate)
        .unwrap()
}

fn network(exp: &Experiment) -> Network {
    Network::from_graph(&exp.graph, exp.formation.dim()).unwrap()
}

/// The links (receiver, sender) into the attacked agent.
fn links_into(exp: &Experiment, a: usize) -> Vec<(usize, usize)> {
    let mut l: Vec<(usize, usize)> = exp.graph.neighbors(a).iter().map(|&i| (i, a)).collect();
    l.sort_unstable();
    l
}

/// Per-step contraction of √V between the middle and the end of `curve[from..]`, the end cut
/// where V falls below 1e-20 V[0]: the states' common offset is O(1), so V has a round-off
/// floor near 1e-30.
fn decay_rate(curve: &[f64], from: usize) -> f64 {
    let end = curve
        .iter()
        .position(|&v| v < 1e-20 * curve[0])
        .unwrap_or(curve.len())
        - 1;
    let mid = from + (end - from) / 2;
    (curve[end] / curve[mid]).powf(1.0 / (2.0 * (end - mid) as f64))
}

/// Recorded step by step (the per-agent rules), the pipeline's true states and the beliefs it
/// uses on flagged links are the linear loop's prediction from the step before, on graphs
/// where the receivers see all, some or none of the flagged agent's other neighbours.
#[test]
fn the_linear_map_predicts_one_step_of_the_pipeline() {
    let graphs = [
        ("kind = \"complete\"\nn = 5", 2),
        ("kind = \"cycle\"\nn = 8", 2),
        ("kind = \"circulant\"\nn = 12\nk = 3", 5),
        (
            "kind = \"random_geometric\"\nn = 8\nradius = 0.6\nseed = 7",
            0,
        ),
    ];
    for (graph, a) in graphs {
        let exp = experiment(graph, a, 0.1, 120, 30, 1.0);
        let net = network(&exp);
        let p = exp.formation.positions().to_vec();
        let tr = record_trajectory(&exp, 0, 0, 1);
        let flagged = |f: &sosh_sim::TrajectoryFrame| -> Vec<(usize, usize)> {
            let mut out = Vec::new();
            for i in 0..tr.n {
                for l in tr.offsets[i]..tr.offsets[i + 1] {
                    if f.flagged[l] {
                        out.push((i, tr.targets[l]));
                    }
                }
            }
            out
        };
        let beliefs = |f: &sosh_sim::TrajectoryFrame, links: &[(usize, usize)]| -> Vec<f64> {
            let d = tr.dim;
            links
                .iter()
                .flat_map(|&(i, j)| {
                    let l = tr.offsets[i]
                        + tr.targets[tr.offsets[i]..tr.offsets[i + 1]]
                            .iter()
                            .position(|&t| t == j)
                            .unwrap();
                    f.used[l * d..(l + 1) * d].to_vec()
                })
                .collect()
        };
        let mut checked = 0;
        for w in tr.frames.windows(2) {
            let (now, next) = (&w[0], &w[1]);
            let links = flagged(now);
            if links.is_empty() || links != flagged(next) {
                continue;
            }
            assert_eq!(links, links_into(&exp, a), "{graph}: k = {}", now.k);
            let lp = PipelineLoop::new(&net, exp.config.dt, &links).unwrap();
            let (x, h) = (&now.states, beliefs(now, &links));
            let (xn, hn) = lp.step(x, &h, &p);
            let want_h = beliefs(next, &links);
            for (got, want) in xn.iter().chain(&hn).zip(next.states.iter().chain(&want_h)) {
                assert!(
                    (got - want).abs() < 1e-12,
                    "{graph}: k = {}: {got} vs {want}",
                    now.k
                );
            }
            // The same through the matrix, in deviation coordinates.
            let pred = lp.apply(&lp.deviation(x, &h, &p));
            let want = lp.deviation(&next.states, &want_h, &p);
            for (g, w) in pred.iter().zip(&want) {
                assert!((g - w).abs() < 1e-12, "{graph}: k = {}", now.k);
            }
            checked += 1;
        }
        assert!(checked > 80, "{graph}: {checked} steps checked");
    }
}

/// Noise-free runs through the simulator's kernel: after detection the formation error decays
/// at ρ(R) of the loop built from the links the run flagged (all links into the attacked agent
/// and no others).
#[test]
fn the_pipeline_loops_radius_is_the_simulated_decay_rate() {
    let cases = [
        ("kind = \"cycle\"\nn = 8", 2, 0.2, 1500),
        ("kind = \"circulant\"\nn = 12\nk = 3", 5, 0.1, 800),
        (
            "kind = \"random_geometric\"\nn = 8\nradius = 0.6\nseed = 7",
            0,
            0.1,
            1500,
        ),
        ("kind = \"path\"\nn = 6", 0, 0.3, 2500),
        ("kind = \"star\"\nn = 6", 1, 0.1, 1500),
        ("kind = \"grid\"\nrows = 3\ncols = 4", 5, 0.1, 1500),
    ];
    for (graph, a, dt, steps) in cases {
        let exp = experiment(graph, a, dt, steps, 30, 1.0);
        let o = run_trial(&exp, 0, 0);
        assert!(!o.diverged(), "{graph}");
        let mut links: Vec<(usize, usize)> =
            o.flags.iter().map(|f| (f.agent, f.neighbor)).collect();
        links.sort_unstable();
        assert_eq!(links, links_into(&exp, a), "{graph}: flags");
        let detected = o.flags.iter().map(|f| f.step).max().unwrap();
        assert_eq!(detected, 30, "{graph}: detected at the onset");
        let lp = PipelineLoop::new(&network(&exp), dt, &links).unwrap();
        let rho = lp.rho().unwrap();
        let rate = decay_rate(&o.curve, detected + 1);
        assert!(
            rho < 1.0 && (rate - rho).abs() < 1e-3,
            "{graph} dt {dt}: simulated {rate}, loop {rho}"
        );
    }
}

/// On the complete graph the belief mode 1 − (N − 1)Δt is there but is only excited when a
/// belief starts wrong: flagged at the onset (after warm-up), beliefs equal the true state and
/// V decays at ρ(Γ_e) = 1 − NΔt; attacked from k = 0, the neighbours use one spoofed broadcast
/// before the first test, the beliefs carry its bias and V decays at ρ(R) = 1 − (N − 1)Δt.
#[test]
fn on_the_complete_graph_exact_beliefs_stay_exact() {
    let (n, dt) = (5.0, 0.05);
    let lp = PipelineLoop::disconnecting(
        &network(&experiment("kind = \"complete\"\nn = 5", 2, dt, 10, 5, 1.0)),
        dt,
        &[2],
    )
    .unwrap();
    let r = lp.report(1.0).unwrap();
    assert!((r.rho - (1.0 - (n - 1.0) * dt)).abs() < 1e-12);
    assert!((r.rho_nominal - (1.0 - n * dt)).abs() < 1e-12);
    for (start, want) in [(20, 1.0 - n * dt), (0, 1.0 - (n - 1.0) * dt)] {
        // From k = 0 the first residual is Δt (N − 1)‖b‖ = 0.85: a floor of 0.5 flags it.
        let exp = experiment("kind = \"complete\"\nn = 5", 2, dt, 300, start, 0.5);
        let o = run_trial(&exp, 0, 0);
        let detected = o.flags.iter().map(|f| f.step).max().unwrap();
        assert_eq!(o.flags.len(), 4);
        let rate = decay_rate(&o.curve, detected + 1);
        assert!(
            (rate - want).abs() < 2e-3,
            "start {start}: simulated {rate}, expected {want}"
        );
    }
}

/// Where the attacked agent is a cut vertex (hub of a star, middle of a path), each piece of
/// the graph agrees on its own with its beliefs: R has (c − 1) n eigenvalues 1 and the
/// simulated formation error settles at a positive value instead of decaying.
#[test]
fn a_cut_vertex_freezes_the_formation_error() {
    for (graph, a, pieces) in [
        ("kind = \"star\"\nn = 6", 0, 5),
        ("kind = \"path\"\nn = 6", 2, 2),
    ] {
        let exp = experiment(graph, a, 0.1, 1500, 30, 1.0);
        let lp = PipelineLoop::disconnecting(&network(&exp), 0.1, &[a]).unwrap();
        let r = lp.report(1.0).unwrap();
        assert_eq!(r.marginal_modes, (pieces - 1) * 2, "{graph}");
        assert!(r.lyapunov.is_none());
        let o = run_trial(&exp, 0, 0);
        assert!(!o.diverged());
        let (v_mid, v_end) = (o.curve[750], o.curve[1500]);
        assert!(
            v_end > 1e-3 && (v_end / v_mid - 1.0).abs() < 1e-9,
            "{graph}: V[750] = {v_mid}, V[1500] = {v_end}"
        );
    }
}

/// The paper's setup (K5, Δt = 0.05, agent 2) and its Δt = 0.38 variant through
/// `Case::pipeline_loop`: ρ(R) = 1 − (N − 1)Δt = 0.8, resp. |1 − NΔt| = 0.9; R₀ is
/// block-diagonal there, so the paper-form bound is √(1 − ρ(R)²)/Δt (12 at Δt = 0.05), and
/// the proven bound certifies the loop at Δt = 0.05 (gain 1 below it).
#[test]
fn the_paper_setup_in_closed_form() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/paper.toml"
    ))
    .unwrap();
    for (dt, rho) in [(0.05, 0.8), (0.38, 0.9)] {
        let mut cfg = ExperimentConfig::from_toml_str(&text).unwrap();
        cfg.dt = dt;
        let case = Case::from_config(&cfg, &Theory::from_config(&cfg)).unwrap();
        let r = case.pipeline_loop(1.0).unwrap();
        assert!((r.rho - rho).abs() < 1e-12, "{dt}: {}", r.rho);
        let paper = (1.0 - r.rho_nominal.max(r.rho_beliefs).powi(2)).sqrt() / dt;
        assert!((r.gain_cert_paper_form.unwrap() - paper).abs() < 1e-9);
        assert_eq!(r.certified_cross_term(), Some(dt < 0.1));
    }
}

/// The pipeline loop on the γ sweep's graph families and step sizes (`configs/gamma_sweep.toml`,
/// its first two axes; the loop has no γ and no M), as the markdown table of the
/// `pipeline-loop` block of docs/theory.md.
fn pipeline_table() -> String {
    use sosh_config::sweep::{SweepFile, expand_axes, point_document, product};
    use std::fmt::Write as _;
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../");
    let text = std::fs::read_to_string(format!("{root}configs/gamma_sweep.toml")).unwrap();
    let file = SweepFile::parse(&text).unwrap();
    let base = std::fs::read_to_string(format!("{root}configs/{}", file.base)).unwrap();
    let mut doc: toml::Value = toml::from_str(&base).unwrap();
    let theory_table = file.theory.clone().unwrap();
    doc.as_table_mut()
        .unwrap()
        .insert("theory".into(), toml::Value::Table(theory_table));
    let axes = expand_axes(file.axis).unwrap();
    let mut s = String::new();
    s.push_str("| case | Δt | Δt/(2/λ_max) | ρ(Γ_e) | ρ(E) | ρ(R) | eigenvalues 1 of R | paper-form gain bound | proven gain bound |\n");
    s.push_str("|---|---|---|---|---|---|---|---|---|\n");
    let (mut n, mut slower, mut cut, mut cut_points, mut proven, mut paper, mut paper_cut) =
        (0, 0, Vec::new(), 0, 0, 0, 0);
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for point in product(&axes[..2]) {
        let v = point_document(&doc, &point).unwrap();
        let mut table = v.as_table().unwrap().clone();
        let theory: Theory = table.remove("theory").unwrap().try_into().unwrap();
        let cfg = ExperimentConfig::from_value(toml::Value::Table(table)).unwrap();
        let case = Case::from_config(&cfg, &theory).unwrap();
        let r = case.pipeline_loop(theory.alpha).unwrap();
        let fraction = case.dt / case.network.step_size_limit().unwrap();
        let bound = |b: Option<f64>| b.map_or("none".to_string(), |b| format!("{b:.3}"));
        let label = point.labels.join("_");
        writeln!(
            s,
            "| {label} | {:.4} | {fraction:.3} | {:.6} | {:.6} | {:.6} | {} | {} | {} |",
            case.dt,
            r.rho_nominal,
            r.rho_beliefs,
            r.rho,
            r.marginal_modes,
            bound(r.gain_cert_paper_form),
            bound(r.gain_cert_cross_term),
        )
        .unwrap();
        n += 1;
        if r.marginal_modes > 0 {
            cut_points += 1;
            if !cut.contains(&label) {
                cut.push(label.clone());
            }
        } else {
            lo = lo.min(r.rho);
            hi = hi.max(r.rho);
            if r.rho > r.rho_nominal + 1e-9 {
                slower += 1;
            }
        }
        if r.certified_cross_term() == Some(true) {
            proven += 1;
        }
        if r.certified_paper_form() == Some(true) {
            paper += 1;
            if r.marginal_modes > 0 {
                paper_cut += 1;
            }
        }
    }
    writeln!(s).unwrap();
    writeln!(
        s,
        "- Undamped formation modes (ρ(R) = 1) in {cut_points} of {n} cases ({}).",
        cut.join(", ")
    )
    .unwrap();
    writeln!(
        s,
        "- In the other {}: ρ(R) from {lo:.6} to {hi:.6}, above the nominal ρ(Γ_e) in {slower} of them.",
        n - cut_points
    )
    .unwrap();
    writeln!(
        s,
        "- The proven bound certifies gain 1 in {proven} of {n} cases; the paper-form bound in {paper}, {paper_cut} of them with undamped modes."
    )
    .unwrap();
    s
}

/// docs/theory.md's `pipeline-loop` block is [`pipeline_table`]; `SOSH_WRITE_DOCS=1` rewrites
/// it instead of failing.
#[test]
fn theory_doc_pipeline_block_is_current() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/theory.md");
    let doc = std::fs::read_to_string(path).unwrap();
    let begin = "<!-- begin generated: pipeline-loop -->\n";
    let end = "<!-- end generated: pipeline-loop -->";
    let b = doc.find(begin).expect("begin marker") + begin.len();
    let e = doc.find(end).expect("end marker");
    let table = pipeline_table();
    if std::env::var_os("SOSH_WRITE_DOCS").is_some() {
        std::fs::write(path, format!("{}{table}{}", &doc[..b], &doc[e..])).unwrap();
        return;
    }
    assert_eq!(
        &doc[b..e],
        table,
        "docs/theory.md is stale: run `SOSH_WRITE_DOCS=1 cargo test -p sosh-sim --test pipeline_loop`"
    );
}
