//! Unit tests of `attack`.

use super::*;
use rand::SeedableRng;

fn spec(kind: &str) -> AttackSpec {
    AttackSpec {
        agents: vec![1],
        kind: *AttackKindSpec::ALL
            .iter()
            .find(|k| k.as_str() == kind)
            .unwrap(),
        vector: Some(vec![3.0, -1.0]),
        start: 2,
        end: Some(4),
        ..AttackSpec::default()
    }
}

/// Honest broadcasts of 3 agents in 2-D: agent a at step k sends (10k + a, −k).
fn log_for(steps: usize) -> Vec<f64> {
    (0..steps)
        .flat_map(|k| (0..3).flat_map(move |a| [10.0 * k as f64 + a as f64, -(k as f64)]))
        .collect()
}

fn get(a: &Attack, receiver: usize, k: usize, log: &[f64], injected: &[f64]) -> [f64; 2] {
    let honest = [10.0 * k as f64 + 1.0, -(k as f64)];
    let mut memory = AttackMemory::new(a, 2);
    for step in 0..=k {
        memory.record(step, |j| &log[(step * 3 + j) * 2..(step * 3 + j + 1) * 2]);
    }
    let mut out = [0.0; 2];
    a.received_in(1, receiver, k, &honest, &memory, injected, &mut out);
    out
}

#[test]
fn bias_is_added_inside_the_window_only() {
    let a = Attack::from_spec(&spec("bias"), 3, 2).unwrap();
    let mut out = [0.0; 2];
    a.received(1, 0, 1, &[1.0, 1.0], &mut out);
    assert_eq!(out, [1.0, 1.0]);
    a.received(1, 0, 2, &[1.0, 1.0], &mut out);
    assert_eq!(out, [4.0, 0.0]);
    a.received(1, 0, 5, &[1.0, 1.0], &mut out);
    assert_eq!(out, [1.0, 1.0]);
    a.received(0, 1, 3, &[1.0, 1.0], &mut out);
    assert_eq!(out, [1.0, 1.0]);
}

#[test]
fn ramp_grows_by_the_vector_each_step() {
    let a = Attack::from_spec(&spec("ramp"), 3, 2).unwrap();
    let log = log_for(6);
    assert_eq!(get(&a, 0, 1, &log, &[]), [11.0, -1.0]);
    assert_eq!(get(&a, 0, 2, &log, &[]), [21.0 + 3.0, -2.0 - 1.0]);
    assert_eq!(get(&a, 0, 4, &log, &[]), [41.0 + 9.0, -4.0 - 3.0]);
    assert_eq!(get(&a, 0, 5, &log, &[]), [51.0, -5.0]);
}

#[test]
fn two_faced_tells_even_and_odd_receivers_opposite_stories() {
    let a = Attack::from_spec(&spec("two_faced"), 3, 2).unwrap();
    let log = log_for(4);
    assert_eq!(get(&a, 0, 3, &log, &[]), [34.0, -4.0]);
    assert_eq!(get(&a, 2, 3, &log, &[]), [34.0, -4.0]);
    let mut s = spec("two_faced");
    s.agents = vec![0];
    let a = Attack::from_spec(&s, 3, 2).unwrap();
    let mut out = [0.0; 2];
    a.received(0, 1, 3, &[0.0, 0.0], &mut out);
    assert_eq!(out, [-3.0, 1.0]);
    a.received(0, 2, 3, &[0.0, 0.0], &mut out);
    assert_eq!(out, [3.0, -1.0]);
}

#[test]
fn noise_adds_the_injected_draw() {
    let mut s = spec("noise");
    s.vector = None;
    s.scale = Some(0.5);
    let a = Attack::from_spec(&s, 3, 2).unwrap();
    let log = log_for(4);
    assert_eq!(get(&a, 0, 3, &log, &[0.25, -0.5]), [31.25, -3.5]);
    assert_eq!(get(&a, 0, 1, &log, &[0.25, -0.5]), [11.0, -1.0]);
}

#[test]
fn replay_loops_an_earlier_window_and_frozen_holds_the_pre_onset_value() {
    let mut s = spec("replay");
    s.vector = None;
    s.window = Some([0, 1]);
    s.end = None;
    let a = Attack::from_spec(&s, 3, 2).unwrap();
    let log = log_for(7);
    // k = 2, 3, 4, 5 replay steps 0, 1, 0, 1 of agent 1.
    assert_eq!(get(&a, 0, 2, &log, &[]), [1.0, 0.0]);
    assert_eq!(get(&a, 0, 3, &log, &[]), [11.0, -1.0]);
    assert_eq!(get(&a, 0, 4, &log, &[]), [1.0, 0.0]);
    assert_eq!(get(&a, 0, 5, &log, &[]), [11.0, -1.0]);
    let mut s = spec("frozen");
    s.vector = None;
    let a = Attack::from_spec(&s, 3, 2).unwrap();
    assert_eq!(get(&a, 0, 3, &log, &[]), [11.0, -1.0]);
    assert_eq!(get(&a, 0, 4, &log, &[]), [11.0, -1.0]);
}

#[test]
fn each_kind_requires_its_fields() {
    let mut s = spec("noise");
    s.vector = None;
    assert_eq!(Attack::from_spec(&s, 3, 2).unwrap_err().key, "attack.scale");
    let mut s = spec("replay");
    s.vector = None;
    assert_eq!(
        Attack::from_spec(&s, 3, 2).unwrap_err().key,
        "attack.window"
    );
    s.window = Some([1, 2]);
    assert_eq!(
        Attack::from_spec(&s, 3, 2).unwrap_err().key,
        "attack.window"
    );
    let mut s = spec("frozen");
    s.vector = Some(vec![1.0, 1.0]);
    assert_eq!(
        Attack::from_spec(&s, 3, 2).unwrap_err().key,
        "attack.vector"
    );
}

/// On a digraph an F-local set bounds in-neighbours only: on a directed ring (agent `a`
/// sends to `a + 1` only) with F = 1 every agent can be attacked, and the set is never
/// smaller than on the undirected ring, where no two neighbours of an agent may be.
#[test]
fn random_local_sets_on_a_digraph_count_in_neighbours() {
    let d = sosh_graph::Digraph::ring(8).unwrap();
    let g = Graph::cycle(8).unwrap();
    let mut s = spec("bias");
    s.agents = vec![];
    s.random = Some(crate::spec::RandomAttackSpec {
        model: RandomModelSpec::Local,
        count: 1,
    });
    let a = Attack::from_spec(&s, 8, 2).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for _ in 0..20 {
        let directed = a.for_trial(&g, Some(&d), &mut rng);
        assert_eq!(
            directed.agents().len(),
            8,
            "each agent has one in-neighbour"
        );
        let undirected = a.for_trial(&g, None, &mut rng);
        assert!(undirected.agents().len() <= 4);
    }
}

#[test]
fn random_sets_are_f_total_or_f_local() {
    let g = Graph::cycle(8).unwrap();
    let mut s = spec("bias");
    s.agents = vec![];
    s.random = Some(crate::spec::RandomAttackSpec {
        model: RandomModelSpec::Total,
        count: 3,
    });
    let a = Attack::from_spec(&s, 8, 2).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let t = a.for_trial(&g, None, &mut rng);
    assert_eq!(t.agents().len(), 3);
    s.random = Some(crate::spec::RandomAttackSpec {
        model: RandomModelSpec::Local,
        count: 1,
    });
    let a = Attack::from_spec(&s, 8, 2).unwrap();
    for _ in 0..20 {
        let t = a.for_trial(&g, None, &mut rng);
        assert!(!t.agents().is_empty());
        for v in 0..8 {
            let hit = g
                .neighbors(v)
                .iter()
                .filter(|&&u| t.is_active(u, 2))
                .count();
            assert!(hit <= 1);
        }
    }
}
