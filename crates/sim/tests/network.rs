//! Links that deliver nothing: packet loss (`[network]`) and denial of service, with the
//! missing-message rule (`hold` or `absent`).

use sosh_sim::Validate;
use sosh_sim::{
    Experiment, ExperimentConfig, Parallelism, record_trajectory, run_all, run_trial_rules,
    run_trial_with,
};

fn text(network: &str, attack: &str) -> String {
    format!(
        r#"
name = "network"
seed = 21
trials = 3
steps = 150
dt = 0.05
[graph]
kind = "complete"
n = 5
[formation]
kind = "polygon"
[initial]
low = -0.5
high = 1.5
{network}
{attack}
[metrics]
v_at = 100
steady_window = [140, 149]
auc_end = 100
bootstrap = 10
[detection]
kappa = 3.0
calibration_trials = 5
floor = 0.01
[[method]]
kind = "none"
[[method]]
kind = "huber"
c = 0.5
[[method]]
kind = "wmsr"
f = 1
[[method]]
kind = "wmsr"
f = 1
variant = "distance"
[[method]]
kind = "sosh_oracle"
gamma = 0.3
m = 0.5
[[method]]
kind = "sosh"
hallucination = "nominal"
[[method]]
kind = "sosh"
hallucination = "taylor2"
"#
    )
}

fn build(text: &str) -> Experiment {
    ExperimentConfig::from_toml_str(text)
        .unwrap()
        .validate()
        .and_then(Experiment::calibrate)
        .unwrap()
}

fn all(exp: &Experiment) -> Vec<sosh_sim::TrialOutcome> {
    run_all(exp, &|| {})
}

const BIAS: &str = "[attack]\nagents = [2]\nkind = \"bias\"\nvector = [0.5, 0.5]\nstart = 40";

#[test]
fn a_lossless_network_gives_the_static_bits_for_either_rule() {
    let base = all(&build(&text("", BIAS)));
    for net in [
        "[network]\nloss = 0.0",
        "[network]\nmissing = \"absent\"",
        "[network]\nloss = 0.0\nloss_symmetric = true\nmissing = \"hold\"",
        "[network]\ndelay = 0\ndelay_max = 0",
    ] {
        assert_eq!(all(&build(&text(net, BIAS))), base, "{net}");
    }
}

#[test]
fn denial_of_service_on_no_receiver_is_no_attack() {
    // Through the per-agent rules both, bit for bit (the kernels of a static run and of a
    // denial of service differ in layout: crates/sim/tests/kernels.rs compares them with
    // the rules).
    let exp = build(&text("", ""));
    let rules = |exp: &Experiment| -> Vec<_> {
        (0..exp.methods.len())
            .flat_map(|m| (0..3).map(move |t| (m, t)))
            .map(|(m, t)| run_trial_rules(exp, m, t))
            .collect()
    };
    let free = rules(&exp);
    let dos = rules(&build(&text(
        "",
        "[attack]\nagents = [2]\nkind = \"dos\"\nreceivers = []\nstart = 10",
    )));
    assert_eq!(free.len(), dos.len());
    // The oracle substitutes an attacked agent's true state whatever arrives: not this case.
    for (a, b) in free
        .iter()
        .zip(&dos)
        .filter(|(a, _)| !exp.methods[a.method].is_oracle())
    {
        assert_eq!((a.method, a.trial), (b.method, b.trial));
        assert_eq!(a.curve, b.curve);
        assert_eq!(a.flags, b.flags);
        assert_eq!(a.alarms.false_alarms, b.alarms.false_alarms);
    }
}

#[test]
fn when_every_message_is_lost_absent_links_freeze_the_formation() {
    // No noise and nothing arrives after step 0: under `absent` no agent moves after its
    // first update, so V[k] is V[1] from then on; under `hold` agents settle on the
    // broadcasts of step 0.
    let exp = build(&text("[network]\nloss = 1.0\nmissing = \"absent\"", ""));
    for out in all(&exp) {
        let name = exp.methods[out.method].name();
        assert!(out.curve[1] < out.curve[0], "{name}");
        assert!(out.curve[1..].iter().all(|&v| v == out.curve[1]), "{name}");
    }
    let hold = build(&text("[network]\nloss = 1.0", ""));
    for out in all(&hold).iter().filter(|o| o.method == 0) {
        let v = &out.curve;
        assert!(v[150] != v[0] && (v[150] - v[149]).abs() < 1e-9 * (1.0 + v[149]));
    }
}

#[test]
fn packet_loss_is_bit_identical_for_any_thread_count_and_slows_consensus() {
    let lossy = build(&text(
        "[network]\nloss = 0.3\nloss_symmetric = true\nmissing = \"absent\"",
        "",
    ));
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let a = one.install(|| all(&lossy));
    assert_eq!(a, two.install(|| all(&lossy)));
    // Fewer links per step: the attack-free error at k = 40 is larger than on the static
    // network, for the plain consensus (links left out, not held).
    let free = build(&text("", ""));
    for t in 0..3 {
        let s = run_trial_with(&free, 0, t, Parallelism::Serial);
        let l = run_trial_with(&lossy, 0, t, Parallelism::Serial);
        assert!(l.curve[40] > s.curve[40], "trial {t}");
        assert!(l.curve[150] < 1e-6, "still converges: {}", l.curve[150]);
    }
}

#[test]
fn a_silenced_agent_is_never_flagged_and_absent_beats_hold_against_it() {
    let dos = "[attack]\nagents = [2]\nkind = \"dos\"\nstart = 5";
    let hold = build(&text("", dos));
    let absent = build(&text("[network]\nmissing = \"absent\"", dos));
    for t in 0..3 {
        for exp in [&hold, &absent] {
            let out = run_trial_with(exp, 5, t, Parallelism::Serial);
            assert!(out.flags.iter().all(|f| !f.attacked), "{:?}", out.flags);
        }
        // Holding agent 2's message of k = 4 pulls the others towards a stale value; leaving
        // it out lets them form among themselves while 2 follows them.
        let h = run_trial_with(&hold, 0, t, Parallelism::Serial);
        let a = run_trial_with(&absent, 0, t, Parallelism::Serial);
        assert!(
            a.curve[150] < h.curve[150] * 1e-3,
            "{} vs {}",
            a.curve[150],
            h.curve[150]
        );
    }
}

#[test]
fn network_and_dos_keys_are_checked() {
    let cases = [
        (
            "[network]\nloss = 1.5",
            "",
            "network.loss: must be a probability in [0, 1], got 1.5",
        ),
        (
            "",
            "[attack]\nagents = [2]\nkind = \"dos\"\nstart = 0",
            "attack.start: must be >= 1 for kind \"dos\" (every link delivers step 0)",
        ),
        (
            "",
            "[attack]\nagents = [2]\nkind = \"dos\"\nreceivers = [9]\nstart = 3",
            "attack.receivers: agent 9 out of range for 5 agents (allowed 0..=4)",
        ),
        (
            "",
            "[attack]\nagents = [2]\nkind = \"bias\"\nvector = [1.0, 1.0]\nreceivers = [1]",
            "attack.receivers: not used by kind \"bias\"",
        ),
    ];
    for (net, attack, msg) in cases {
        let e = ExperimentConfig::from_toml_str(&text(net, attack))
            .unwrap()
            .validate()
            .err()
            .unwrap_or_else(|| panic!("{net} {attack} accepted"));
        assert_eq!(e.to_string(), msg);
    }
}

/// Noise-free, attack-free: what agent 0 receives from each neighbour against that
/// neighbour's true states, per step, `(received, the states of steps 0..=k)`.
/// Per step: what agent 0 received per neighbour slot, and those neighbours' states at
/// every step up to it.
type ReceivedAndStates = Vec<(Vec<[f64; 2]>, Vec<Vec<[f64; 2]>>)>;

fn received_and_states(net: &str) -> ReceivedAndStates {
    let text = text(net, "").replace("[detection]", "[detection.unused]");
    let cut = text.find("[detection.unused]").unwrap();
    let exp = build(&format!("{}[[method]]\nkind = \"none\"\n", &text[..cut]));
    let tr = record_trajectory(&exp, 0, 0, 1);
    let (offsets, targets) = exp.graph.csr();
    let state = |f: &sosh_sim::TrajectoryFrame, j: usize| [f.states[2 * j], f.states[2 * j + 1]];
    tr.frames
        .iter()
        .enumerate()
        .map(|(k, f)| {
            let got = (offsets[0]..offsets[1])
                .map(|l| [f.received[2 * l], f.received[2 * l + 1]])
                .collect();
            let past = tr.frames[..=k]
                .iter()
                .map(|g| {
                    (offsets[0]..offsets[1])
                        .map(|l| state(g, targets[l]))
                        .collect()
                })
                .collect();
            (got, past)
        })
        .collect()
}

#[test]
fn a_constant_delay_delivers_the_broadcast_of_tau_steps_before() {
    for (k, (got, past)) in received_and_states("[network]\ndelay = 3")
        .iter()
        .enumerate()
    {
        // Receivers know the broadcasts of step 0 from the start.
        let sent = k.saturating_sub(3);
        assert_eq!(got, &past[sent], "k = {k}");
    }
}

#[test]
fn random_delays_deliver_the_newest_message_within_the_window() {
    let steps = received_and_states("[network]\ndelay = 1\ndelay_max = 4");
    let mut newest = [0usize; 4];
    let mut lagged = 0;
    // While the states still move (later they repeat to the last bit and a value no longer
    // names its step).
    for (k, (got, past)) in steps.iter().enumerate().take(40) {
        for (s, value) in got.iter().enumerate() {
            // The message of some step within the window (or step 0 early on), never older
            // than the one delivered before.
            let from = (0..=k)
                .rev()
                .find(|&t| past[t][s] == *value)
                .expect("a sent value");
            assert!(
                k < 4 || (k > from && k <= from + 4) || from == newest[s],
                "k = {k}, sent {from}"
            );
            assert!(
                from >= newest[s],
                "k = {k}: {from} older than {}",
                newest[s]
            );
            lagged += usize::from(from + 1 < k);
            newest[s] = from;
        }
    }
    assert!(lagged > 0, "some messages must wait more than the minimum");
    // Bit-identical for any thread count.
    let exp = build(&text("[network]\ndelay = 1\ndelay_max = 4", BIAS));
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    assert_eq!(one.install(|| all(&exp)), two.install(|| all(&exp)));
}

#[test]
fn messages_arrive_again_after_a_denial_of_service_ends() {
    let text = text(
        "",
        "[attack]\nagents = [1]\nkind = \"dos\"\nstart = 5\nend = 20",
    );
    let exp = build(&text);
    let tr = record_trajectory(&exp, 0, 0, 1);
    let (offsets, targets) = exp.graph.csr();
    let l = (offsets[0]..offsets[1]).find(|&l| targets[l] == 1).unwrap();
    let got = |k: usize| tr.frames[k].received[2 * l];
    let state = |k: usize| tr.frames[k].states[2];
    assert_eq!(got(10), got(5 - 1), "held during the attack");
    assert_ne!(got(10), state(10));
    // The honest broadcast with its noise: close to the state again.
    assert!(
        (got(30) - state(30)).abs() < 0.1,
        "{} vs {}",
        got(30),
        state(30)
    );
    assert_ne!(got(30), got(29));
}
