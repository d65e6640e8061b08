//! Networks that switch among listed graphs (`[network.switching]`): a schedule of one graph
//! is the static run, the links outside the current graph are absent at exactly the steps
//! the schedule says, Markov switching follows the trial's own stream on any thread count,
//! the union warnings, the key checks and the dotted sweep paths.

use sosh_sim::Validate;
use std::sync::{Arc, Mutex};

use rand::Rng;
use sosh_config::sweep::{Plan, SweepFile};
use sosh_mitigate::{AgentContext, AgentRule, AgentView, Arrival, LocalRule, Mitigation};
use sosh_sim::config::GraphSpec;
use sosh_sim::config::SwitchingSpec;
use sosh_sim::topology::switching_rng;
use sosh_sim::{
    Experiment, ExperimentBuilder, ExperimentConfig, TrialOutcome, run_all, run_trial,
    run_trial_rules,
};

/// The five-agent ring 0-1-2-3-4 and the pentagram 0-2-4-1-3: spanning, edge-disjoint, and
/// their union is K5.
const RING: &str = "{ kind = \"cycle\", n = 5 }";
const STAR: &str = "{ kind = \"edges\", n = 5, edges = [[0, 2], [2, 4], [4, 1], [1, 3], [3, 0]] }";

fn in_ring(i: usize, j: usize) -> bool {
    let d = (i + 5 - j) % 5;
    d == 1 || d == 4
}

fn text(graph: &str, network: &str, methods: &str) -> String {
    format!(
        r#"
name = "switching"
seed = 33
trials = 3
steps = 60
dt = 0.05
[graph]
{graph}
[formation]
kind = "polygon"
[initial]
low = -0.5
high = 1.5
[attack]
agents = [2]
kind = "bias"
vector = [0.5, 0.5]
start = 20
[metrics]
v_at = 40
steady_window = [50, 59]
auc_end = 40
bootstrap = 10
{network}
{methods}
"#
    )
}

const K5: &str = "kind = \"complete\"\nn = 5";

fn config(text: &str) -> ExperimentConfig {
    ExperimentConfig::from_toml_str(text).unwrap()
}

fn error(text: &str) -> String {
    config(text)
        .validate()
        .err()
        .unwrap_or_else(|| panic!("accepted:\n{text}"))
        .to_string()
}

fn paper(trials: usize) -> ExperimentConfig {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/paper.toml");
    let mut c = ExperimentConfig::load(path.as_ref()).unwrap();
    c.trials = trials;
    c.trajectories = None;
    c
}

fn one_graph(graph: GraphSpec) -> Vec<SwitchingSpec> {
    let spec = |period, at, markov| SwitchingSpec {
        graphs: vec![graph.clone()],
        period,
        at,
        markov,
        initial: None,
    };
    vec![
        spec(Some(7), None, None),
        spec(None, Some(vec![3, 50]), None),
        spec(None, None, Some(vec![vec![1.0]])),
    ]
}

/// The static run of every method and trial as a switching trial runs it: through the local
/// kernels for no mitigation, Huber and W-MSR (which take switching networks), through the
/// per-agent rules for the rest (the kernels agree with the rules to rounding, not to the
/// bit).
fn static_rules(exp: &Experiment) -> Vec<TrialOutcome> {
    use sosh_mitigate::Kernel;
    (0..exp.methods.len())
        .flat_map(|m| (0..exp.config.trials).map(move |t| (m, t)))
        .map(|(m, t)| match exp.methods[m].kernel() {
            Some(Kernel::None | Kernel::Huber { .. } | Kernel::Wmsr { .. }) => run_trial(exp, m, t),
            _ => run_trial_rules(exp, m, t),
        })
        .collect()
}

#[test]
fn a_schedule_of_the_static_graph_gives_the_static_bits_for_every_paper_method() {
    let base = paper(4).validate().unwrap();
    let expected = static_rules(&base);
    for sw in one_graph(GraphSpec::Complete { n: 5 }) {
        let mut c = paper(4);
        c.network.switching = Some(sw.clone());
        let exp = c.validate().unwrap();
        assert_eq!(exp.warnings, base.warnings);
        assert_eq!(run_all(&exp, &|| {}), expected, "{sw:?}");
    }
}

#[test]
fn a_schedule_of_the_static_graph_gives_the_static_bits_of_the_pipeline_and_its_flags() {
    let methods = r#"
[noise]
broadcast = { kind = "gaussian", scale = 0.01 }
[detection]
kappa = 3.0
calibration_trials = 4
[[method]]
kind = "sosh"
hallucination = "nominal"
[[method]]
kind = "sosh"
hallucination = "taylor2"
[[method]]
kind = "wmsr"
f = 1
variant = "residual"
"#;
    let build = |net: &str| {
        config(&text(K5, net, methods))
            .validate()
            .and_then(Experiment::calibrate)
            .unwrap()
    };
    let exp = build("[network.switching]\ngraphs = [{ kind = \"complete\", n = 5 }]\nperiod = 4");
    let thresholds = exp.detection.as_ref().unwrap().setup.thresholds.clone();
    // The static calibration (through the pipeline kernel) agrees to rounding.
    let own = build("")
        .detection
        .unwrap()
        .setup
        .thresholds
        .clone()
        .unwrap();
    for (a, b) in own.links.iter().zip(&thresholds.as_ref().unwrap().links) {
        assert_eq!(
            (a.agent, a.neighbor, a.stats.count),
            (b.agent, b.neighbor, b.stats.count)
        );
        assert!((a.stats.mean - b.stats.mean).abs() <= 1e-9 * a.stats.mean.abs());
    }
    // On the same thresholds the static rules give the switching run's bits, flags included.
    let base = config(&text(K5, "", methods))
        .validate_with_thresholds(thresholds.map(|t| (*t).clone()))
        .unwrap();
    let expected = static_rules(&base);
    assert!(expected.iter().any(|o| !o.flags.is_empty()));
    assert_eq!(run_all(&exp, &|| {}), expected);
}

/// What one agent's rule saw at one step: `(k, agent, neighbours, arrivals, received)`.
type Seen = (usize, usize, Vec<usize>, Vec<Arrival>, Vec<f64>);

/// Plain consensus on the links in use, recording what every view carried.
#[derive(Clone, Default)]
struct Recorder(Arc<Mutex<Vec<Seen>>>);

impl LocalRule for Recorder {
    fn control(&mut self, view: &AgentView<'_>, u: &mut [f64]) {
        let d = view.dim();
        for s in (0..view.degree()).filter(|&s| view.in_use(s)) {
            for c in 0..d {
                u[c] += view.own[c] - view.received[s * d + c] - view.desired[s * d + c];
            }
        }
        self.0.lock().unwrap().push((
            view.k,
            view.agent,
            view.neighbors.to_vec(),
            view.arrivals.to_vec(),
            view.received.to_vec(),
        ));
    }
}

impl Mitigation for Recorder {
    fn name(&self) -> String {
        "recorder".into()
    }
    fn is_oracle(&self) -> bool {
        false
    }
    fn agent_rule(&self, _: &AgentContext<'_>) -> AgentRule {
        AgentRule::Local(Box::new(self.clone()))
    }
}

/// Trial `trial` of the recorder on `network`: every view it saw, in order.
fn seen(network: &str, trial: usize) -> (Vec<Seen>, TrialOutcome) {
    let rec = Recorder::default();
    let c = config(&text(K5, network, "[[method]]\nkind = \"none\""));
    let exp = ExperimentBuilder::from_config(c)
        .custom_method(rec.clone())
        .build()
        .unwrap();
    assert!(exp.warnings.is_empty(), "{:?}", exp.warnings);
    let out = run_trial(&exp, 1, trial);
    let log = rec.0.lock().unwrap().clone();
    (log, out)
}

/// Checks that exactly the links outside graph `graph_at(k)` (0 ring, 1 pentagram) are
/// absent at each step, and the others are `present(arrival)`.
fn check_marks(log: &[Seen], graph_at: impl Fn(usize) -> usize, present: impl Fn(Arrival) -> bool) {
    assert_eq!(log.len(), 60 * 5);
    // Per link, the last value that arrived: what the view holds where nothing did.
    let mut last = std::collections::HashMap::new();
    for (k, i, nbrs, arrivals, received) in log {
        for (s, (&j, &a)) in nbrs.iter().zip(arrivals).enumerate() {
            let got = &received[2 * s..2 * s + 2];
            if a == Arrival::Fresh || *k == 0 {
                last.insert((*i, j), got.to_vec());
            } else {
                assert_eq!(got, &last[&(*i, j)][..], "k = {k}, link {i} <- {j}: {a:?}");
            }
        }
        assert_eq!(nbrs.len(), 4, "the slots are the universe's");
        assert_eq!(arrivals.len(), 4);
        let ring = graph_at(*k) == 0;
        for (&j, &a) in nbrs.iter().zip(arrivals) {
            if in_ring(*i, j) == ring {
                assert!(present(a), "k = {k}, link {i} <- {j}: {a:?}");
            } else {
                assert_eq!(a, Arrival::Absent, "k = {k}, link {i} <- {j}");
            }
        }
    }
}

#[test]
fn a_period_puts_exactly_the_links_outside_the_current_graph_absent() {
    let net = format!("[network.switching]\ngraphs = [{RING}, {STAR}]\nperiod = 3");
    let (log, out) = seen(&net, 0);
    check_marks(&log, |k| (k / 3) % 2, |a| a == Arrival::Fresh);
    assert!(out.diverged_at.is_none());
    // With packet loss a present link is fresh or held, never absent; an absent one stays
    // absent whatever `missing` says.
    let lossy = format!("[network]\nloss = 0.4\n{net}");
    let (log, _) = seen(&lossy, 1);
    check_marks(&log, |k| (k / 3) % 2, |a| a != Arrival::Absent);
    assert!(log.iter().any(|s| s.3.contains(&Arrival::Held)));
    // `at`: ring before 4, pentagram on 4..9, ring at 9, pentagram from 10 on.
    let at = format!("[network.switching]\ngraphs = [{RING}, {STAR}]\nat = [4, 9, 10]");
    let (log, _) = seen(&at, 0);
    check_marks(
        &log,
        |k| usize::from(!(k < 4 || k == 9)),
        |a| a == Arrival::Fresh,
    );
}

#[test]
fn switching_changes_the_run_and_a_sparser_graph_settles_slower() {
    // Attack-free plain consensus: the ring alone, the union K5 alone, and the two in turn.
    let free = |net: &str| {
        let t = text(K5, net, "[[method]]\nkind = \"none\"").replace(
            "[attack]\nagents = [2]\nkind = \"bias\"\nvector = [0.5, 0.5]\nstart = 20\n",
            "",
        );
        let exp = config(&t).validate().unwrap();
        run_trial_rules(&exp, 0, 0).curve
    };
    let k5 = free("");
    let late = free(&format!(
        "[network.switching]\ngraphs = [{{ kind = \"complete\", n = 5 }}, {RING}]\nat = [1000]"
    ));
    assert_eq!(
        late, k5,
        "a switch after the run leaves the first graph throughout"
    );
    let ring = free(&format!(
        "[network.switching]\ngraphs = [{{ kind = \"complete\", n = 5 }}, {RING}]\nat = [1]"
    ));
    let both = free(&format!(
        "[network.switching]\ngraphs = [{RING}, {STAR}]\nperiod = 5"
    ));
    // Half of K5's links at every step: slower than K5, and still converging.
    for (name, curve) in [("ring", &ring), ("switching", &both)] {
        assert!(curve[30] > k5[30], "{name}: {} vs {}", curve[30], k5[30]);
        assert!(curve[60] < 1e-2 * curve[0], "{name}: {}", curve[60]);
    }
}

#[test]
fn markov_switching_follows_the_trials_own_stream_on_any_thread_count() {
    let markov = |seed: u64| {
        text(
            K5,
            &format!(
                "[network.switching]\ngraphs = [{RING}, {STAR}]\nmarkov = [[0.7, 0.3], [0.4, 0.6]]\ninitial = 1"
            ),
            "[[method]]\nkind = \"none\"\n[[method]]\nkind = \"huber\"\nc = 0.5\n[[method]]\nkind = \"wmsr\"\nf = 1\nvariant = \"distance\"",
        )
        .replace("seed = 33", &format!("seed = {seed}"))
    };
    let exp = config(&markov(33)).validate().unwrap();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let a = one.install(|| run_all(&exp, &|| {}));
    assert_eq!(a, two.install(|| run_all(&exp, &|| {})));
    for o in &a {
        assert_eq!(o, &run_trial(&exp, o.method, o.trial));
    }
    let again = config(&markov(33)).validate().unwrap();
    assert_eq!(a, run_all(&again, &|| {}));
    let other = config(&markov(34)).validate().unwrap();
    assert_ne!(a, run_all(&other, &|| {}));

    // The graphs the recorder sees are the chain drawn from stream 2⁶² + trial of the
    // seed: one uniform draw per step from k = 1, starting at `initial`.
    let p = [[0.7, 0.3], [0.4, 0.6]];
    for trial in 0..3 {
        let mut rng = switching_rng(33, trial);
        let mut chain = vec![1usize];
        for _ in 1..60 {
            let u: f64 = rng.random();
            let from = *chain.last().unwrap();
            chain.push(usize::from(u >= p[from][0]));
        }
        assert!(chain.contains(&0) && chain.contains(&1));
        let net = format!(
            "[network.switching]\ngraphs = [{RING}, {STAR}]\nmarkov = [[0.7, 0.3], [0.4, 0.6]]\ninitial = 1"
        );
        let (log, _) = seen(&net, trial);
        check_marks(&log, |k| chain[k], |a| a == Arrival::Fresh);
    }
}

fn switching_warnings(graph: &str, network: &str) -> Vec<String> {
    let exp = config(&text(graph, network, "[[method]]\nkind = \"none\""))
        .validate()
        .unwrap();
    exp.warnings
        .into_iter()
        .filter(|w| w.starts_with("network.switching"))
        .collect()
}

#[test]
fn a_disconnected_union_warns_and_disconnected_graphs_with_a_connected_union_do_not() {
    // Two disconnected graphs whose union is the path 0-1-2-3-4.
    let path = "kind = \"path\"\nn = 5";
    let halves = "graphs = [{ kind = \"edges\", n = 5, edges = [[0, 1], [2, 3]] }, { kind = \"edges\", n = 5, edges = [[1, 2], [3, 4]] }]";
    for schedule in [
        "period = 10",
        "at = [5, 20]",
        "markov = [[0.5, 0.5], [0.5, 0.5]]",
    ] {
        let net = format!("[network.switching]\n{halves}\n{schedule}");
        assert_eq!(
            switching_warnings(path, &net),
            Vec::<String>::new(),
            "{schedule}"
        );
    }
    // A schedule that never leaves the first half within the run (60 steps).
    for schedule in ["period = 60", "at = [60]"] {
        let net = format!("[network.switching]\n{halves}\n{schedule}");
        let w = switching_warnings(path, &net);
        assert_eq!(w.len(), 1, "{schedule}: {w:?}");
        assert!(
            w[0].contains("[0]") && w[0].contains("not connected"),
            "{}",
            w[0]
        );
    }
    // Agent 4 is in no listed graph's edge: the union is disconnected.
    let short = "kind = \"edges\"\nn = 5\nedges = [[0, 1], [1, 2], [2, 3]]";
    let net = "[network.switching]\ngraphs = [{ kind = \"edges\", n = 5, edges = [[0, 1], [1, 2]] }, { kind = \"edges\", n = 5, edges = [[2, 3]] }]\nperiod = 3";
    let w = switching_warnings(short, net);
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(w[0].starts_with("network.switching.period: the union of the graphs [0, 1]"));
    // A Markov chain absorbed in the second half: its recurrent class {1} is disconnected.
    let absorbed = format!("[network.switching]\n{halves}\nmarkov = [[0.5, 0.5], [0.0, 1.0]]");
    let w = switching_warnings(path, &absorbed);
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(w[0].starts_with("network.switching.markov: the union of the graphs [1]"));
    // Started in the absorbing graph 1 of a chain whose graph 0 is transient: the same.
    let from =
        format!("[network.switching]\n{halves}\nmarkov = [[1.0, 0.0], [0.0, 1.0]]\ninitial = 1");
    let w = switching_warnings(path, &from);
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(w[0].contains("[1]") && w[0].contains("reachable from graph 1"));
}

#[test]
fn bad_switching_keys_give_one_line_errors_naming_the_key() {
    let two = format!("graphs = [{RING}, {STAR}]");
    let cases = [
        (
            format!("{two}\nperiod = 0"),
            "network.switching.period: must be >= 1 step, got 0",
        ),
        (
            format!("{two}\nmarkov = [[0.5, 0.6], [0.5, 0.5]]"),
            "network.switching.markov[0]: must sum to 1 (a row-stochastic matrix), got 1.1",
        ),
        (
            format!("{two}\nmarkov = [[1.5, -0.5], [0.5, 0.5]]"),
            "network.switching.markov[0][1]: must be a probability >= 0, got -0.5",
        ),
        (
            format!("{two}\nmarkov = [[1.0, 0.0]]"),
            "network.switching.markov: must have one row per listed graph (2), got 1",
        ),
        (
            format!("graphs = [{RING}, {{ kind = \"complete\", n = 6 }}]\nperiod = 3"),
            "network.switching.graphs[1]: every listed graph must have the agents of [graph], N = 5, got 6",
        ),
        (
            format!("{two}\nperiod = 3\nat = [5]"),
            "network.switching.at: give exactly one of period, at or markov",
        ),
        (
            two.clone(),
            "network.switching.period: give exactly one of period, at or markov",
        ),
        (
            format!("{two}\nat = [5, 5]"),
            "network.switching.at[1]: switch steps must be strictly ascending, got 5 after 5",
        ),
        (
            format!("{two}\nperiod = 2\ninitial = 1"),
            "network.switching.initial: only with markov (a period or at schedule starts at graph 0)",
        ),
        (
            format!("{two}\nmarkov = [[1.0, 0.0], [0.0, 1.0]]\ninitial = 2"),
            "network.switching.initial: must be a graph index in 0..=1, got 2",
        ),
        (
            format!("graphs = [{RING}]\nperiod = 3"),
            "network.switching.graphs: no listed graph has the edge (0, 2) of [graph]: [graph] must be the union of the listed graphs",
        ),
        (
            format!("graphs = [{RING}, {{ kind = \"circulant\", n = 5, k = 3 }}]\nperiod = 3"),
            "network.switching.graphs[1].k",
        ),
    ];
    for (body, msg) in &cases {
        let e = error(&text(
            K5,
            &format!("[network.switching]\n{body}"),
            "[[method]]\nkind = \"none\"",
        ));
        assert!(e.starts_with(msg), "{body}:\n{e}\nnot\n{msg}");
        assert!(!e.contains('\n'), "{e}");
    }
    // A listed graph with an edge the universe lacks.
    let e = error(&text(
        "kind = \"cycle\"\nn = 5",
        &format!("[network.switching]\n{two}\nperiod = 3"),
        "[[method]]\nkind = \"none\"",
    ));
    assert_eq!(
        e,
        "network.switching.graphs[1]: has the edge (0, 2), which [graph] lacks: [graph] must be the union of the listed graphs"
    );
    // An unknown key.
    let e = ExperimentConfig::from_toml_str(&text(
        K5,
        &format!("[network.switching]\n{two}\nperiod = 3\nevery = 2"),
        "[[method]]\nkind = \"none\"",
    ))
    .unwrap_err()
    .to_string();
    assert!(e.contains("every"), "{e}");
}

#[test]
fn the_period_and_the_markov_matrix_are_sweepable_by_dotted_paths() {
    let base = |schedule: &str| -> toml::Table {
        text(
            K5,
            &format!("[network.switching]\ngraphs = [{RING}, {STAR}]\n{schedule}"),
            "[[method]]\nkind = \"none\"",
        )
        .parse()
        .unwrap()
    };
    let sweep = SweepFile::parse(
        "base = \"b.toml\"\n[[axis]]\npath = \"network.switching.period\"\nvalues = [1, 4, 16]",
    )
    .unwrap();
    let plan = Plan::new(&sweep, &base("period = 2")).unwrap();
    let periods: Vec<_> = plan
        .configs
        .iter()
        .map(|c| c.network.switching.as_ref().unwrap().period)
        .collect();
    assert_eq!(periods, [Some(1), Some(4), Some(16)]);
    let sweep = SweepFile::parse(
        "base = \"b.toml\"\n[[axis]]\npath = \"network.switching.markov\"\nvalues = [[[0.9, 0.1], [0.1, 0.9]], [[0.5, 0.5], [0.5, 0.5]]]",
    )
    .unwrap();
    let plan = Plan::new(&sweep, &base("markov = [[1.0, 0.0], [0.0, 1.0]]")).unwrap();
    let stays: Vec<f64> = plan
        .configs
        .iter()
        .map(|c| {
            c.network
                .switching
                .as_ref()
                .unwrap()
                .markov
                .as_ref()
                .unwrap()[0][0]
        })
        .collect();
    assert_eq!(stays, [0.9, 0.5]);
    for c in &plan.configs {
        c.clone().validate().unwrap();
    }
    // A non-stochastic point is rejected, naming the key.
    let sweep = SweepFile::parse(
        "base = \"b.toml\"\n[[axis]]\npath = \"network.switching.markov\"\nvalues = [[[0.9, 0.2], [0.1, 0.9]]]",
    )
    .unwrap();
    let plan = Plan::new(&sweep, &base("markov = [[1.0, 0.0], [0.0, 1.0]]")).unwrap();
    let e = plan.configs[0]
        .clone()
        .validate()
        .err()
        .map(|e| e.to_string());
    assert!(
        e.as_deref()
            .is_some_and(|e| e.contains("network.switching.markov[0]")),
        "{e:?}"
    );
}
