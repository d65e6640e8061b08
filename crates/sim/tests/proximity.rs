//! Proximity networks (`[network.proximity]`): a radius beyond every distance is the static
//! run, a link is in use exactly while its agents' true positions are within the radius
//! (with hysteresis, until they leave the outer radius), and the warnings and key checks.

use sosh_sim::Validate;
use std::sync::{Arc, Mutex};

use sosh_mitigate::{AgentContext, AgentRule, AgentView, Mitigation, OracleRule, Truth};
use sosh_sim::{
    Experiment, ExperimentBuilder, ExperimentConfig, TrialOutcome, run_all, run_trial,
    run_trial_rules,
};

fn paper(trials: usize) -> ExperimentConfig {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/paper.toml");
    let mut c = ExperimentConfig::load(path.as_ref()).unwrap();
    c.trials = trials;
    c.trajectories = None;
    c
}

fn with_network(network: &str) -> ExperimentConfig {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/paper.toml");
    let text = std::fs::read_to_string(path).unwrap();
    let text = text.replace("[trajectories]\nstride = 1\ntrials = [0]\n", "");
    let mut c = ExperimentConfig::from_toml_str(&format!("{text}\n{network}")).unwrap();
    c.trials = 3;
    c.steps = 80;
    c.metrics.steady_window = Some([60, 79]);
    c.metrics.v_at = Some(50);
    c.metrics.auc_end = Some(50);
    c.metrics.bootstrap = 10;
    c
}

/// Every method and trial through the per-agent rules (a proximity trial takes no kernel).
fn static_rules(exp: &Experiment) -> Vec<TrialOutcome> {
    (0..exp.methods.len())
        .flat_map(|m| (0..exp.config.trials).map(move |t| (m, t)))
        .map(|(m, t)| run_trial_rules(exp, m, t))
        .collect()
}

#[test]
fn a_radius_beyond_every_distance_gives_the_static_bits_for_every_paper_method() {
    let base = paper(4).validate().unwrap();
    let expected = static_rules(&base);
    let mut c = paper(4);
    c.network.proximity = Some(sosh_sim::config::ProximitySpec {
        radius: 1e9,
        hysteresis: 0.5,
    });
    let exp = c.validate().unwrap();
    assert_eq!(exp.warnings, base.warnings);
    assert_eq!(run_all(&exp, &|| {}), expected);
}

/// Per step and agent: for every neighbour slot, the true distance and whether the link
/// was in use.
type Seen = Vec<(usize, usize, usize, f64, bool)>;

/// Plain consensus on the links in use, recording distances from the ground truth (an
/// oracle only to read true positions; it moves like no mitigation).
#[derive(Clone, Default)]
struct Recorder(Arc<Mutex<Seen>>);

impl OracleRule for Recorder {
    fn control(&mut self, view: &AgentView<'_>, truth: &Truth<'_>, u: &mut [f64]) {
        let d = view.dim();
        let mut log = self.0.lock().unwrap();
        for s in 0..view.degree() {
            let j = view.neighbors[s];
            let dist = view
                .own
                .iter()
                .zip(truth.state(j, d))
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
                .sqrt();
            log.push((view.k, view.agent, j, dist, view.in_use(s)));
            if view.in_use(s) {
                for c in 0..d {
                    u[c] += view.own[c] - view.received[s * d + c] - view.desired[s * d + c];
                }
            }
        }
    }
}

impl Mitigation for Recorder {
    fn name(&self) -> String {
        "recorder".into()
    }
    fn is_oracle(&self) -> bool {
        true
    }
    fn agent_rule(&self, _: &AgentContext<'_>) -> AgentRule {
        AgentRule::Oracle(Box::new(self.clone()))
    }
}

fn seen(radius: f64, hysteresis: f64) -> Seen {
    let rec = Recorder::default();
    let c = with_network(&format!(
        "[network.proximity]\nradius = {radius}\nhysteresis = {hysteresis}"
    ));
    let exp = ExperimentBuilder::from_config(c)
        .custom_method(rec.clone())
        .build()
        .unwrap();
    let recorder = exp.methods.len() - 1;
    run_trial(&exp, recorder, 1);
    let log = rec.0.lock().unwrap().clone();
    assert_eq!(log.len(), 80 * 5 * 4);
    log
}

#[test]
fn a_link_is_in_use_exactly_while_its_agents_are_within_the_radius() {
    let log = seen(1.3, 0.0);
    for &(k, i, j, dist, used) in &log {
        assert_eq!(used, dist <= 1.3, "k = {k}, {i} <- {j} at {dist}");
    }
    // The run moves through both cases: the random start spreads agents up to 2√2 apart.
    assert!(log.iter().any(|s| s.4) && log.iter().any(|s| !s.4));
}

#[test]
fn with_hysteresis_a_link_breaks_only_beyond_the_outer_radius() {
    let (r, h) = (1.2, 0.25);
    let log = seen(r, h);
    let mut before = std::collections::HashMap::new();
    let mut kept = 0;
    for &(k, i, j, dist, used) in &log {
        let was = before
            .get(&(i.min(j), i.max(j), k))
            .copied()
            .unwrap_or(false);
        let want = dist <= r || (dist <= r * (1.0 + h) && was);
        assert_eq!(used, want, "k = {k}, {i} <- {j} at {dist}");
        kept += usize::from(used && dist > r);
        before.insert((i.min(j), i.max(j), k + 1), used);
    }
    assert!(kept > 0, "no link was held by the hysteresis");
}

#[test]
fn a_formation_wider_than_the_radius_warns_and_keys_are_checked() {
    // The unit pentagon's side is 2 sin 36° ≈ 1.176.
    let far = with_network("[network.proximity]\nradius = 1.0")
        .validate()
        .unwrap();
    assert!(
        far.warnings.iter().any(|w| w.starts_with(
            "network.proximity.radius: at r = 1 the desired formation is not connected"
        )),
        "{:?}",
        far.warnings
    );
    let near = with_network("[network.proximity]\nradius = 1.2")
        .validate()
        .unwrap();
    assert!(
        !near
            .warnings
            .iter()
            .any(|w| w.starts_with("network.proximity"))
    );
    for (net, want) in [
        (
            "[network.proximity]\nradius = 0.0",
            "network.proximity.radius: must be finite and > 0, got 0",
        ),
        (
            "[network.proximity]\nradius = 1.0\nhysteresis = -1.0",
            "network.proximity.hysteresis: must be finite and >= 0, got -1",
        ),
    ] {
        let e = with_network(net).validate().unwrap_err().to_string();
        assert_eq!(e, want);
    }
    let e = ExperimentConfig::from_toml_str(
        &std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../configs/paper.toml"
        ))
        .unwrap()
        .replace(
            "[graph]",
            "[network.proximity]\nradius = 1.0\nrange = 2.0\n[graph]",
        ),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("range"), "{e}");
}
