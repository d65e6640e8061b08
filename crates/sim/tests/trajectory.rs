//! Recorded trajectories: frame count, the spoofed broadcast, the oracle's substitute, and
//! agreement with the trial's curve.

use sosh_sim::Validate;
use sosh_sim::{ExperimentConfig, record_trajectory, run_trial};

#[test]
fn trajectory_records_states_spoofed_broadcasts_and_substitutes() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/paper.toml"
    ))
    .unwrap();
    let exp = ExperimentConfig::from_toml_str(&text)
        .unwrap()
        .validate()
        .unwrap();
    let oracle = (0..exp.methods.len())
        .find(|&m| exp.methods[m].name() == "sosh_oracle")
        .unwrap();
    let tr = record_trajectory(&exp, oracle, 3, 7);
    let steps = exp.config.steps;
    assert_eq!(tr.frames.len(), steps.div_ceil(7));
    assert_eq!(tr.final_step, steps);
    assert_eq!(tr.attackers, vec![2]);
    let curve = run_trial(&exp, oracle, 3).curve;
    let (n, dim) = (tr.n, tr.dim);
    for f in &tr.frames {
        assert_eq!(f.k % 7, 0);
        assert!((f.v - curve[f.k]).abs() <= 1e-9 * curve[f.k].abs() + 1e-13);
        assert_eq!(f.states.len(), n * dim);
        for i in 0..n {
            for l in tr.offsets[i]..tr.offsets[i + 1] {
                let j = tr.targets[l];
                let x = &f.states[j * dim..(j + 1) * dim];
                let r = &f.received[l * dim..(l + 1) * dim];
                let u = &f.used[l * dim..(l + 1) * dim];
                if j == 2 {
                    // Spoofed: x_j + [3, 3]; used: f(x_j) = (γ + (M/2)‖x_j‖) x_j.
                    assert_eq!(r, &[x[0] + 3.0, x[1] + 3.0][..]);
                    let s = 0.3 + 0.25 * (x[0] * x[0] + x[1] * x[1]).sqrt();
                    assert!((u[0] - s * x[0]).abs() < 1e-12 && (u[1] - s * x[1]).abs() < 1e-12);
                } else {
                    assert_eq!(r, x);
                    assert_eq!(u, x);
                }
            }
        }
    }
}
