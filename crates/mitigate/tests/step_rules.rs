//! Step rules against per-agent rules: the agent views are the step view's rows, and one
//! rule's arithmetic gives the same bits per agent, for the whole step and wrapped back.

use sosh_mitigate::{AgentRule, Huber, LocalRule, LocalStepRule, StepRule, StepView, Truth};

/// Huber's per-agent rule, driven for every agent of a step through the step view.
struct HuberStep(Huber);

impl LocalStepRule for HuberStep {
    fn control(&mut self, view: &StepView<'_>, u: &mut [f64]) {
        let d = view.dim;
        for i in 0..view.n() {
            LocalRule::control(&mut self.0, &view.agent(i), &mut u[i * d..(i + 1) * d]);
        }
    }
}

/// A triangle in the plane with one spoofed broadcast.
fn triangle<'a>(received: &'a [f64], desired: &'a [f64]) -> StepView<'a> {
    StepView {
        k: 3,
        dim: 2,
        offsets: &[0, 2, 4, 6],
        neighbors: &[1, 2, 0, 2, 0, 1],
        own: &[0.0, 0.0, 1.0, 0.0, 0.0, 1.0],
        received,
        desired,
        arrivals: &[],
    }
}

#[test]
fn agent_views_are_the_rows_of_the_step_view() {
    let received = [1.0, 0.0, 4.0, 4.0, 0.0, 0.0, 4.0, 4.0, 0.0, 0.0, 1.0, 0.0];
    let desired = [
        -1.0, 0.0, 0.0, -1.0, 1.0, 0.0, 1.0, -1.0, 0.0, 1.0, -1.0, 1.0,
    ];
    let view = triangle(&received, &desired);
    assert_eq!((view.n(), view.links()), (3, 6));
    let a = view.agent(1);
    assert_eq!((a.agent, a.k, a.own), (1, 3, &[1.0, 0.0][..]));
    assert_eq!(a.neighbors, [0, 2]);
    assert_eq!(a.received, [0.0, 0.0, 4.0, 4.0]);
    assert_eq!(a.desired, [1.0, 0.0, 1.0, -1.0]);
}

/// The same per-agent arithmetic gives the same bits whether it is called per agent, for
/// the whole step, or as a step rule wrapped back into per-agent rules.
#[test]
fn step_rule_per_agent_gives_the_per_agent_bits() {
    let received = [1.0, 0.0, 4.0, 4.0, 0.0, 0.0, 4.0, 4.0, 0.0, 0.0, 1.0, 0.0];
    let desired = [
        -1.0, 0.0, 0.0, -1.0, 1.0, 0.0, 1.0, -1.0, 0.0, 1.0, -1.0, 1.0,
    ];
    let view = triangle(&received, &desired);
    let huber = || Huber::new(0.7).unwrap();
    let mut per_agent = [0.0; 6];
    for i in 0..3 {
        huber().control(&view.agent(i), &mut per_agent[2 * i..2 * i + 2]);
    }
    let mut whole = [0.0; 6];
    StepRule::Local(Box::new(HuberStep(huber()))).control(
        &view,
        &Truth {
            states: view.own,
            attacked: &[false, false, true],
        },
        &mut whole,
    );
    assert_eq!(whole.map(f64::to_bits), per_agent.map(f64::to_bits));
    let AgentRule::Local(mut wrapped) = StepRule::Local(Box::new(HuberStep(huber()))).per_agent()
    else {
        panic!("a local step rule wraps into a local agent rule");
    };
    let mut again = [0.0; 6];
    for i in 0..3 {
        wrapped.control(&view.agent(i), &mut again[2 * i..2 * i + 2]);
    }
    assert_eq!(again.map(f64::to_bits), per_agent.map(f64::to_bits));
    assert!(per_agent.iter().any(|&v| v != 0.0));
}
