//! Unit tests of `runner`.

use super::*;
use crate::Validate;
use crate::{ExperimentBuilder, ExperimentConfig};
use sosh_mitigate::{LocalRule, LocalStepRule, OracleStepRule, StepRule, StepView};

/// Any method's per-agent rules driven as one step rule: for each agent, its own rule on
/// its own rows of the step view.
struct AsStep(Box<dyn Mitigation>);

struct Agents(Vec<AgentRule>);

impl Agents {
    fn control(&mut self, view: &StepView<'_>, truth: Option<&Truth<'_>>, u: &mut [f64]) {
        let d = view.dim;
        for (i, rule) in self.0.iter_mut().enumerate() {
            let (a, ui) = (view.agent(i), &mut u[i * d..(i + 1) * d]);
            match (rule, truth) {
                (AgentRule::Local(r), _) => r.control(&a, ui),
                (AgentRule::Oracle(r), Some(t)) => r.control(&a, t, ui),
                (AgentRule::Oracle(_), None) => panic!("an oracle rule in a local step rule"),
            }
        }
    }
}

impl LocalStepRule for Agents {
    fn control(&mut self, view: &StepView<'_>, u: &mut [f64]) {
        Agents::control(self, view, None, u);
    }
}

impl OracleStepRule for Agents {
    fn control(&mut self, view: &StepView<'_>, truth: &Truth<'_>, u: &mut [f64]) {
        Agents::control(self, view, Some(truth), u);
    }
}

impl Mitigation for AsStep {
    fn name(&self) -> String {
        format!("{}_step", self.0.name())
    }
    fn is_oracle(&self) -> bool {
        self.0.is_oracle()
    }
    fn agent_rule(&self, ctx: &AgentContext<'_>) -> AgentRule {
        self.0.agent_rule(ctx)
    }
    fn step_rule(&self, ctx: &StepContext<'_>) -> Option<StepRule> {
        let rules: Vec<AgentRule> = (0..ctx.graph.n_nodes())
            .map(|agent| {
                self.0.agent_rule(&AgentContext {
                    agent,
                    graph: ctx.graph,
                    digraph: None,
                    formation: ctx.formation,
                    dt: ctx.dt,
                })
            })
            .collect();
        Some(if rules.iter().any(AgentRule::is_oracle) {
            StepRule::Oracle(Box::new(Agents(rules)))
        } else {
            StepRule::Local(Box::new(Agents(rules)))
        })
    }
}

/// The median filter of `crates/cli/examples/custom_method.rs`, per agent.
struct Median;

impl LocalRule for Median {
    fn control(&mut self, view: &AgentView<'_>, u: &mut [f64]) {
        let (d, deg) = (view.dim(), view.degree());
        let mut errors = Vec::with_capacity(deg);
        for c in 0..d {
            errors.clear();
            errors.extend(
                (0..deg).map(|s| view.own[c] - view.received[s * d + c] - view.desired[s * d + c]),
            );
            errors.sort_by(f64::total_cmp);
            let median = if deg % 2 == 1 {
                errors[deg / 2]
            } else {
                0.5 * (errors[deg / 2 - 1] + errors[deg / 2])
            };
            u[c] += deg as f64 * median;
        }
    }
}

impl Mitigation for Median {
    fn name(&self) -> String {
        "median".into()
    }
    fn is_oracle(&self) -> bool {
        false
    }
    fn agent_rule(&self, _: &AgentContext<'_>) -> AgentRule {
        AgentRule::Local(Box::new(Median))
    }
}

/// The paper's setup with a few trials, its methods, and the median filter.
fn paper(trials: usize) -> ExperimentConfig {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/paper.toml");
    let mut config = ExperimentConfig::load(path.as_ref()).unwrap();
    config.trials = trials;
    config.trajectories = None;
    config
}

/// Every per-agent rule of the paper's methods (the oracle among them) and the median
/// filter give the same bits when the same rules are driven as one step rule.
#[test]
fn step_rules_give_the_bits_of_the_per_agent_rules() {
    let base = paper(3).validate().unwrap();
    let mut builder = ExperimentBuilder::from_config(paper(3)).custom_method(Median);
    for m in paper(3).method {
        let built = m.build_with("method", None).unwrap();
        builder = builder.custom_method(AsStep(built));
    }
    let exp = builder
        .custom_method(AsStep(Box::new(Median)))
        .build()
        .unwrap();
    let per_agent = base.methods.len() + 1;
    assert_eq!(exp.methods.len(), 2 * per_agent);
    for m in 0..per_agent {
        let step = per_agent + m;
        assert_eq!(
            exp.methods[step].name(),
            format!("{}_step", exp.methods[m].name())
        );
        for t in 0..3 {
            let rules = run_trial_rules(&exp, m, t);
            let stepped = run_trial(&exp, step, t);
            let bits = |o: &TrialOutcome| o.curve.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(
                bits(&rules),
                bits(&stepped),
                "{} trial {t}",
                exp.methods[m].name()
            );
            assert_eq!(rules.diverged_at, stepped.diverged_at);
        }
    }
    // The oracle stays an oracle as a step rule.
    let oracle = exp
        .methods
        .iter()
        .position(|m| m.name() == "sosh_oracle_step")
        .unwrap();
    assert!(exp.methods[oracle].is_oracle());
}

/// A run that is not stopped gives `run_all`'s outcomes; a stopped one gives nothing.
#[test]
fn run_all_until_stops_and_otherwise_matches_run_all() {
    let exp = ExperimentBuilder::from_config(paper(4))
        .custom_method(AsStep(Box::new(Median)))
        .build()
        .unwrap();
    let go = AtomicBool::new(false);
    let all = run_all(&exp, &|| {});
    let until = run_all_until(&exp, &|| {}, &go).unwrap();
    assert_eq!(all.len(), until.len());
    for (a, b) in all.iter().zip(&until) {
        assert_eq!((a.method, a.trial), (b.method, b.trial));
        assert_eq!(a.curve, b.curve);
    }
    let stop = AtomicBool::new(true);
    assert!(run_all_until(&exp, &|| {}, &stop).is_none());
    // Set while running (by the progress callback after the first trial).
    let stop = AtomicBool::new(false);
    let stopped = run_all_until(&exp, &|| stop.store(true, Ordering::Relaxed), &stop);
    assert!(stopped.is_none());
}
