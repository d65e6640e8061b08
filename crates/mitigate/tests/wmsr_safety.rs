//! W-MSR's published safety property (LeBlanc et al. 2013) on K5 with F = 1: whatever one
//! agent broadcasts, every normal agent's deviation from its formation slot stays, per
//! coordinate, within the range of the normal agents' deviations of the previous step.

use sosh_graph::{Formation, Graph};
use sosh_mitigate::{AgentView, LocalRule, NoMitigation, Wmsr, WmsrVariant};

/// Small deterministic generator so the test needs no RNG crate.
struct SplitMix(u64);
impl SplitMix {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

const MALICIOUS: usize = 2;
const DT: f64 = 0.05;

/// Runs K5 with one agent broadcasting arbitrary values (different to each receiver) and
/// returns the largest violation of the hull property over all steps (0 if it holds).
fn worst_hull_violation(mut make: impl FnMut() -> Box<dyn LocalRule>, seed: u64) -> f64 {
    let g = Graph::complete(5).unwrap();
    let f = Formation::regular_polygon(5, 1.0).unwrap();
    let dim = 2;
    let mut rng = SplitMix(seed);
    let mut x: Vec<f64> = (0..10).map(|_| 4.0 * rng.next_f64() - 2.0).collect();
    let mut rules: Vec<Box<dyn LocalRule>> = (0..5).map(|_| make()).collect();
    let normal: Vec<usize> = (0..5).filter(|&i| i != MALICIOUS).collect();
    let mut worst: f64 = 0.0;
    for k in 0..150 {
        let z = |x: &[f64], i: usize, c: usize| x[i * dim + c] - f.position(i)[c];
        let mut next = x.clone();
        for i in 0..5 {
            let nb = g.neighbors(i);
            let mut received = Vec::new();
            let mut desired = Vec::new();
            for &j in nb {
                for c in 0..dim {
                    let honest = x[j * dim + c];
                    // Arbitrary, receiver-specific, sometimes huge, sometimes plausible.
                    let y = if j == MALICIOUS && i != MALICIOUS {
                        match k % 3 {
                            0 => honest + 50.0 * (rng.next_f64() - 0.5),
                            1 => 1e3 * (rng.next_f64() - 0.5),
                            _ => honest + 0.3 * (rng.next_f64() - 0.5),
                        }
                    } else {
                        honest
                    };
                    received.push(y);
                    desired.push(f.displacement(i, j)[c]);
                }
            }
            let view = AgentView {
                agent: i,
                k,
                own: &x[i * dim..(i + 1) * dim],
                neighbors: nb,
                received: &received,
                desired: &desired,
                arrivals: &[],
            };
            let mut u = [0.0; 2];
            rules[i].control(&view, &mut u);
            for c in 0..dim {
                next[i * dim + c] = x[i * dim + c] - DT * u[c];
            }
        }
        for c in 0..dim {
            let lo = normal
                .iter()
                .map(|&j| z(&x, j, c))
                .fold(f64::INFINITY, f64::min);
            let hi = normal
                .iter()
                .map(|&j| z(&x, j, c))
                .fold(f64::NEG_INFINITY, f64::max);
            for &i in &normal {
                let v = z(&next, i, c);
                worst = worst.max(lo - v).max(v - hi);
            }
        }
        x = next;
    }
    worst
}

#[test]
fn standard_wmsr_keeps_normal_agents_in_the_normal_hull() {
    for seed in 0..20 {
        let w = worst_hull_violation(
            || Box::new(Wmsr::new(1, WmsrVariant::Standard).unwrap()),
            seed,
        );
        assert!(w <= 1e-12, "seed {seed}: violation {w}");
    }
}

#[test]
fn trimmed_wmsr_keeps_normal_agents_in_the_normal_hull() {
    for seed in 0..20 {
        let w = worst_hull_violation(
            || Box::new(Wmsr::new(1, WmsrVariant::Trimmed).unwrap()),
            seed,
        );
        assert!(w <= 1e-12, "seed {seed}: violation {w}");
    }
}

/// The check is not vacuous: without trimming the malicious values drag agents out.
#[test]
fn no_mitigation_leaves_the_hull() {
    let w = worst_hull_violation(|| Box::new(NoMitigation), 1);
    assert!(w > 1.0, "violation {w}");
}
