//! The benchmark's workloads and measurements: graphs, method tables, experiments, thread
//! pools, medians of repeated runs, and how rows are labelled.

use super::*;
use sosh_sim::Validate;

pub(super) fn method_table(name: &str) -> &'static str {
    match name {
        "none" => "[[method]]\nkind = \"none\"\n",
        "huber" => "[[method]]\nkind = \"huber\"\nc = 1.0\n",
        "wmsr_standard" => "[[method]]\nkind = \"wmsr\"\nf = 1\nvariant = \"standard\"\n",
        "wmsr_standard_f2" => "[[method]]\nkind = \"wmsr\"\nf = 2\nvariant = \"standard\"\n",
        "sosh_nominal" => {
            "[detection]\npredictor = \"nominal\"\nkappa = 3.0\nthresholds = \"inline\"\n\
             calibration_trials = 1\nwarm_up = 5\n\
             [[method]]\nkind = \"sosh\"\nhallucination = \"nominal\"\n"
        }
        other => panic!("no bench method {other}"),
    }
}

/// The sections a method's `+model` suffix adds to a workload on `graph`: `loss` (10%
/// packet loss per link and step, held values), `double` (double integrators, k_v = 2) or
/// `switch` (a ring lattice `graph` of k = 5 switching every 10 steps between itself and its
/// k = 3 sublattice).
pub(super) fn model_section(model: &str, graph: &str) -> Result<String> {
    Ok(match model {
        "loss" => "[network]\nloss = 0.1\n".into(),
        "double" => "[dynamics]\nkind = \"double\"\nk_v = 2.0\n".into(),
        "switch" => {
            let inline = |g: &str| format!("{{ {} }}", g.replace('\n', ", "));
            let sub = graph.replace("k = 5", "k = 3");
            if sub == graph {
                bail!("the switch model needs a ring lattice of k = 5");
            }
            format!(
                "[network.switching]\nperiod = 10\ngraphs = [{}, {}]\n",
                inline(graph),
                inline(&sub)
            )
        }
        other => bail!("no bench model {other} (loss, double or switch)"),
    })
}

pub(super) fn experiment(
    graph: &str,
    steps: usize,
    trials: usize,
    methods: &[&str],
) -> Result<Experiment> {
    let mut m = String::new();
    for spec in methods {
        let mut parts = spec.split('+');
        m.push_str(method_table(parts.next().unwrap_or_default()));
        for model in parts {
            m.push_str(&model_section(model, graph)?);
        }
    }
    Ok(
        ExperimentConfig::from_toml_str(&workload_toml(graph, steps, trials, &m))?
            .validate()?
            .calibrate()?,
    )
}

pub(super) fn ring(n: usize, k: usize) -> String {
    format!("kind = \"circulant\"\nn = {n}\nk = {k}")
}

/// A random geometric graph of mean degree about 10 away from the border.
pub(super) fn rgg(n: usize) -> String {
    let radius = (10.0 / (std::f64::consts::PI * n as f64)).sqrt();
    format!("kind = \"random_geometric\"\nn = {n}\nradius = {radius}\nseed = 7")
}

pub(super) fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool")
}

/// Edge-updates actually simulated (diverged trials count the steps they ran; on a
/// switching network, the links of each step's graph).
pub(super) fn edge_updates(exp: &Experiment, outcomes: &[sosh_sim::TrialOutcome]) -> f64 {
    let links = 2.0 * exp.graph.n_edges() as f64;
    outcomes
        .iter()
        .map(|o| {
            let steps = o.curve.len() - 1;
            match &exp.switching {
                None => steps as f64 * links,
                Some(model) => {
                    let e = exp.graph.csr().1.len();
                    let per_graph: Vec<usize> = (0..model.len())
                        .map(|g| (0..e).filter(|&l| model.present(g, l)).count())
                        .collect();
                    let mut state = model.trial(exp.config.seed, o.trial);
                    (0..steps).map(|k| per_graph[state.advance(k)] as f64).sum()
                }
            }
        })
        .sum()
}

/// Median of `reps` wall times of `f`.
pub(super) fn median_time(reps: usize, mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..reps)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

/// Times `one` and `many` (the same work on 1 and on `threads` threads) `reps` times each,
/// alternately so that both see the same drift of a shared machine, and prints a row of the
/// efficiency table: the median times, their speed-up and efficiency, and the range of the
/// speed-ups of the individual pairs.
pub(super) fn efficiency_row(
    label: &str,
    reps: usize,
    threads: usize,
    mut one: impl FnMut(),
    mut many: impl FnMut(),
) {
    let time = |f: &mut dyn FnMut()| {
        let s = Instant::now();
        f();
        s.elapsed().as_secs_f64()
    };
    // One untimed pair first, so the pool's threads (and an idle vCPU) are awake.
    one();
    many();
    let (mut t1, mut tn): (Vec<f64>, Vec<f64>) =
        (0..reps).map(|_| (time(&mut one), time(&mut many))).unzip();
    let mut pairs: Vec<f64> = t1.iter().zip(&tn).map(|(a, b)| a / b).collect();
    for v in [&mut t1, &mut tn, &mut pairs] {
        v.sort_by(f64::total_cmp);
    }
    let (m1, mn) = (t1[reps / 2], tn[reps / 2]);
    sosh_cli::say!(
        "| {label} | {m1:.3} | {mn:.3} | {:.2} | {:.0}% | {:.2}–{:.2} |",
        m1 / mn,
        100.0 * m1 / mn / threads as f64,
        pairs[0],
        pairs[reps - 1]
    );
}

/// Bytes a no-mitigation edge-update streams on a ring lattice of degree 10 in the present
/// layout (see the limit section of the run).
pub(super) const BYTES_PER_EDGE_UPDATE: f64 = 7.6;

/// How the kernel of `method` runs on `graph` (the bench's per-core rows).
pub(super) fn kernel_shape(graph: &str, method: &str) -> &'static str {
    match (graph, method) {
        ("ring", "none" | "huber" | "wmsr_standard") => "4 agents side by side",
        (_, "none" | "huber" | "wmsr_standard") => {
            "4 side by side where their degrees agree, else one by one"
        }
        (_, "wmsr_standard_f2") => "one agent at a time, selection networks",
        _ => "per link (pipeline)",
    }
}

pub(super) fn rate(x: f64) -> String {
    format!("{x:.2e}")
}

pub(super) fn header(title: &str) {
    sosh_cli::say!("\n## {title}\n");
}
