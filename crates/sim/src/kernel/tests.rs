//! The kernels against the per-agent rules, bit for bit, in every layout.

//! The lanes and the team's splits against the agent-by-agent loop, bit for bit.

use crate::Validate;
use sosh_mitigate::WmsrVariant;

use super::*;
use crate::ExperimentConfig;
use crate::trial::trial_setup;

/// A kernel with its lanes hidden: the simulator runs it agent by agent.
struct OneByOne<K>(K);

impl<K: LocalKernel> LocalKernel for OneByOne<K> {
    fn reads_positions(&self) -> bool {
        self.0.reads_positions()
    }
    fn control<const D: usize, R: Received<D>>(
        &self,
        z: &[f64; D],
        p: &[f64; D],
        received: &R,
        scratch: &mut KernelScratch,
    ) -> [f64; D] {
        self.0.control(z, p, received, scratch)
    }
}

fn experiment(graph: &str, dim: usize, attack: &str, noise: &str) -> Experiment {
    let text = format!(
        "name = \"lanes\"\nseed = 3\ntrials = 1\nsteps = 12\ndt = 0.05\n\
         [graph]\n{graph}\n[formation]\nkind = \"line\"\nspacing = 0.3\ndim = {dim}\n\
         [initial]\nlow = -0.5\nhigh = 1.5\n[attack]\n{attack}\n\
         [metrics]\nv_at = 3\nsteady_window = [8, 11]\nauc_end = 3\nbootstrap = 10\n\
         {noise}\n[[method]]\nkind = \"none\"\n"
    );
    ExperimentConfig::from_toml_str(&text)
        .unwrap()
        .validate()
        .unwrap()
}

/// The curve of one trial of `kernel` through [`run`], and on a team of 2 with each
/// forced split.
fn curves<const D: usize, K: LocalKernel>(exp: &Experiment, kernel: &K) -> Vec<Curve> {
    let mut setup = trial_setup(exp, 0);
    let serial = run::<D, K>(exp, kernel, None, 0, 0, &mut setup, Parallelism::Serial)
        .expect("a kernel layout");
    let mut out = vec![(serial.curve, serial.diverged_at)];
    let setup = trial_setup(exp, 0);
    let layout = Layout::<D>::new(exp, &setup).expect("a kernel layout");
    if layout.chunks() > 1 {
        for force in [Some(Split::Alone), Some(Split::Team), None] {
            out.push(run_team(exp, kernel, None, &setup, &layout, 2, force));
        }
    }
    out
}

fn same_bits<const D: usize, K: LocalKernel>(exp: &Experiment, kernel: K, what: &str) {
    let lanes = curves::<D, K>(exp, &kernel);
    let one = curves::<D, _>(exp, &OneByOne(kernel));
    let bits = |c: &Curve| (c.0.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), c.1);
    for (a, b) in lanes
        .iter()
        .chain(&one[1..])
        .zip(std::iter::repeat(&one[0]))
    {
        assert_eq!(bits(a), bits(b), "{what}");
    }
    assert!(lanes[0].0.iter().all(|v| v.is_finite()), "{what}");
}

fn all_kernels<const D: usize>(exp: &Experiment, what: &str) {
    same_bits::<D, _>(exp, NoneKernel, &format!("none {what}"));
    for c in [0.05, 1.0] {
        same_bits::<D, _>(exp, HuberKernel { c }, &format!("huber {c} {what}"));
    }
    for variant in [
        WmsrVariant::Standard,
        WmsrVariant::Trimmed,
        WmsrVariant::Distance,
        WmsrVariant::Residual,
    ] {
        for f in [1, 2] {
            let k = WmsrKernel { f, variant };
            same_bits::<D, _>(exp, k, &format!("wmsr {variant:?} F = {f} {what}"));
        }
    }
}

/// Trial 0 of `mitigation` through its kernel (called directly, so not the rules) and
/// through its rules: the same curve to rounding (the kernels work in deviation
/// coordinates) and the same divergence. Returns the kernel's curve.
fn kernel_follows_rules(
    exp: &Experiment,
    mitigation: &dyn sosh_mitigate::Mitigation,
    what: &str,
) -> Vec<f64> {
    let kernel = mitigation.kernel().expect("a built-in kernel");
    let mut setup = trial_setup(exp, 0);
    let fast =
        simulate(exp, kernel, 0, 0, &mut setup, Parallelism::Serial).expect("a kernel layout");
    let slow = crate::runner::simulate_with(
        exp,
        mitigation,
        0,
        0,
        trial_setup(exp, 0),
        &mut |_, _, _| {},
    );
    assert_eq!(fast.diverged_at, slow.diverged_at, "{what}");
    assert_eq!(fast.curve.len(), slow.curve.len(), "{what}");
    for (a, b) in fast.curve.iter().zip(&slow.curve) {
        assert!(
            (a - b).abs() <= 1e-9 * a.abs().max(b.abs()) + 1e-13,
            "{what}: {a} vs {b}"
        );
    }
    fast.curve
}

/// Links that can be silent or late and double integrators through the kernels
/// themselves (called here directly, so not the rules), against the rules of the same
/// methods: the same curves to rounding (the kernels work in deviation coordinates).
#[test]
fn kernels_run_lossy_links_and_double_integrators_as_the_rules_do() {
    use sosh_mitigate::{Huber, Mitigation, NoMitigation, SoshOracle, Wmsr};
    let methods: Vec<Box<dyn Mitigation>> = vec![
        Box::new(NoMitigation),
        Box::new(Huber::new(0.5).unwrap()),
        Box::new(Wmsr::new(1, WmsrVariant::Standard).unwrap()),
        Box::new(Wmsr::new(2, WmsrVariant::Trimmed).unwrap()),
        Box::new(Wmsr::new(1, WmsrVariant::Distance).unwrap()),
        Box::new(Wmsr::new(1, WmsrVariant::Residual).unwrap()),
        Box::new(SoshOracle::new(0.3, 0.5).unwrap()),
    ];
    // Degrees of about 20, and about 100 (beyond the stack buffer of links in use).
    let graphs = [
        "kind = \"random_geometric\"\nn = 60\nradius = 0.35\nseed = 4",
        "kind = \"random_geometric\"\nn = 150\nradius = 0.6\nseed = 4",
    ];
    let bias = "agents = [2, 9]\nkind = \"bias\"\nvector = [2.0, 2.0]\nend = 7";
    let dos = "agents = [5]\nkind = \"dos\"\nstart = 2\nend = 9";
    let two_faced = "agents = [2]\nkind = \"two_faced\"\nvector = [1.0, -1.0]\nend = 9";
    for (attack, extra) in [
        (bias, "[network]\nloss = 0.3\nmissing = \"absent\""),
        (bias, "[network]\nloss = 0.3"),
        (two_faced, "[network]\nloss = 0.4\nloss_symmetric = true"),
        (two_faced, "[network]\nloss = 1.0"),
        (bias, "[network]\nloss = 0.2\ndelay = 1\ndelay_max = 3"),
        (bias, "[dynamics]\nkind = \"double\"\nk_v = 2.0"),
        (
            dos,
            "[network]\nmissing = \"absent\"\n[dynamics]\nkind = \"double\"\nk_v = 2.0",
        ),
    ] {
        for graph in graphs {
            let exp = experiment(graph, 2, attack, extra);
            for mitigation in &methods {
                let what = format!("{} / {attack} / {extra}", mitigation.name());
                kernel_follows_rules(&exp, mitigation.as_ref(), &what);
            }
        }
    }
}

/// A switching network through the kernels (each step on the current graph's own
/// lists) against the rules, which leave the links outside it out: the same curves to
/// rounding, with spoofed links in and out of the current graph.
#[test]
fn kernels_run_switching_networks_as_the_rules_do() {
    use sosh_mitigate::{Huber, Mitigation, NoMitigation, Wmsr};
    let methods: Vec<Box<dyn Mitigation>> = vec![
        Box::new(NoMitigation),
        Box::new(Huber::new(0.5).unwrap()),
        Box::new(Wmsr::new(1, WmsrVariant::Standard).unwrap()),
        Box::new(Wmsr::new(1, WmsrVariant::Distance).unwrap()),
        Box::new(Wmsr::new(2, WmsrVariant::Residual).unwrap()),
    ];
    let graph = "kind = \"circulant\"\nn = 40\nk = 3";
    let graphs = "graphs = [{ kind = \"circulant\", n = 40, k = 3 }, \
                  { kind = \"cycle\", n = 40 }, \
                  { kind = \"edges\", n = 40, edges = [[0, 2], [2, 4], [1, 3]] }]";
    let bias = "agents = [2, 9]\nkind = \"bias\"\nvector = [2.0, 2.0]\nend = 9";
    let two_faced = "agents = [3]\nkind = \"two_faced\"\nvector = [1.0, -1.0]\nstart = 2";
    for (attack, schedule) in [
        (bias, "period = 2"),
        (two_faced, "at = [1, 4, 5, 9]"),
        (
            two_faced,
            "markov = [[0.5, 0.5, 0.0], [0.2, 0.5, 0.3], [0.6, 0.0, 0.4]]",
        ),
    ] {
        let extra = format!("[network.switching]\n{graphs}\n{schedule}");
        let exp = experiment(graph, 2, attack, &extra);
        let fixed = experiment(graph, 2, attack, "");
        for mitigation in &methods {
            let kernel = mitigation.kernel().expect("a built-in kernel");
            let mut setup = trial_setup(&fixed, 0);
            let still = simulate(&fixed, kernel, 0, 0, &mut setup, Parallelism::Serial)
                .expect("a kernel layout");
            let what = format!("{} / {attack} / {schedule}", mitigation.name());
            let curve = kernel_follows_rules(&exp, mitigation.as_ref(), &what);
            assert_ne!(curve, still.curve, "{what}: the switching changes the run");
        }
    }
}

/// A digraph with one-way arcs through the kernels (the static update on its arcs'
/// own lists) against the rules, which leave the missing arcs out: the same curves to
/// rounding, with spoofed links on one-way arcs.
#[test]
fn kernels_run_one_way_digraphs_as_the_rules_do() {
    use sosh_mitigate::{Huber, Mitigation, NoMitigation, Wmsr};
    let methods: Vec<Box<dyn Mitigation>> = vec![
        Box::new(NoMitigation),
        Box::new(Huber::new(0.5).unwrap()),
        Box::new(Wmsr::new(1, WmsrVariant::Standard).unwrap()),
        Box::new(Wmsr::new(1, WmsrVariant::Distance).unwrap()),
        Box::new(Wmsr::new(1, WmsrVariant::Residual).unwrap()),
    ];
    let bias = "agents = [2, 9]\nkind = \"bias\"\nvector = [2.0, 2.0]\nend = 9";
    let two_faced = "agents = [3]\nkind = \"two_faced\"\nvector = [1.0, -1.0]\nstart = 2";
    for graph in [
        "kind = \"directed_circulant\"\nn = 30\nk = 4",
        "kind = \"directed_ring\"\nn = 30",
    ] {
        for attack in [bias, two_faced] {
            let exp = experiment(graph, 2, attack, "");
            assert!(exp.directed.as_ref().is_some_and(|d| !d.is_symmetric()));
            for mitigation in &methods {
                let what = format!("{} / {graph} / {attack}", mitigation.name());
                kernel_follows_rules(&exp, mitigation.as_ref(), &what);
            }
        }
    }
}

/// Lossy links holding their last value through [`HeldLinks`] against the general
/// [`Delivered`] path, bit for bit: the same values in the same order reach every
/// kernel. Two chunks, so the spoofed links are patched rather than written in place.
#[test]
fn held_links_give_the_bits_of_every_delivered_link() {
    let bias = "agents = [2, 4100]\nkind = \"bias\"\nvector = [2.0, 2.0]\nend = 7";
    let two_faced = "agents = [3]\nkind = \"two_faced\"\nvector = [1.0, -1.0]\nstart = 2";
    let noisy = "[noise.broadcast]\nkind = \"gaussian\"\nscale = 0.02";
    for (graph, attack, extra) in [
        (
            "kind = \"circulant\"\nn = 4200\nk = 2",
            bias,
            "[network]\nloss = 0.3",
        ),
        (
            "kind = \"circulant\"\nn = 4200\nk = 2",
            two_faced,
            "[network]\nloss = 0.5",
        ),
        (
            "kind = \"random_geometric\"\nn = 300\nradius = 0.2\nseed = 4",
            two_faced,
            &format!("[network]\nloss = 0.2\nloss_symmetric = true\n{noisy}"),
        ),
        (
            "kind = \"random_geometric\"\nn = 300\nradius = 0.2\nseed = 4",
            "agents = [2, 250]\nkind = \"bias\"\nvector = [2.0, 2.0]\nend = 7",
            "[network]\nloss = 0.9\n[dynamics]\nkind = \"double\"\nk_v = 2.0",
        ),
    ] {
        let exp = experiment(graph, 2, attack, extra);
        let bits = |c: &Curve| (c.0.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), c.1);
        let run = |kernel: &dyn Fn(bool) -> Curve| (kernel(true), kernel(false));
        let check = |name: &str, (held, general): (Curve, Curve)| {
            assert_eq!(bits(&held), bits(&general), "{name} / {attack} / {extra}");
            assert!(held.0.iter().all(|v| v.is_finite()), "{name}");
        };
        fn serial<const D: usize, K: LocalKernel>(exp: &Experiment, k: &K, held: bool) -> Curve {
            let setup = trial_setup(exp, 0);
            let layout = Layout::<D>::new(exp, &setup).expect("a kernel layout");
            run_serial(exp, k, None, 0, &setup, layout, held)
        }
        check("none", run(&|h| serial::<2, _>(&exp, &NoneKernel, h)));
        check(
            "huber",
            run(&|h| serial::<2, _>(&exp, &HuberKernel { c: 0.5 }, h)),
        );
        for variant in [
            WmsrVariant::Standard,
            WmsrVariant::Distance,
            WmsrVariant::Residual,
        ] {
            let k = WmsrKernel { f: 1, variant };
            check(
                &format!("{variant:?}"),
                run(&|h| serial::<2, _>(&exp, &k, h)),
            );
        }
    }
}

#[test]
fn lanes_and_splits_give_the_bits_of_one_agent_at_a_time() {
    let graphs = [
        // Every degree equal; two chunks, so the team runs.
        "kind = \"circulant\"\nn = 4200\nk = 2",
        // Degrees from 0 to over 20 in one graph: groups of one degree side by side
        // beside groups of differing degrees and isolated agents, one by one.
        "kind = \"random_geometric\"\nn = 700\nradius = 0.08\nseed = 4",
    ];
    let noisy = "[noise.process]\nkind = \"gaussian\"\nscale = 0.01\n\
                 [noise.broadcast]\nkind = \"gaussian\"\nscale = 0.02";
    for g in graphs {
        for dim in 1..=3 {
            let v = vec!["2.0"; dim].join(", ");
            let attacks = [
                format!("agents = [2, 9, 690]\nkind = \"bias\"\nvector = [{v}]"),
                format!("agents = [3]\nkind = \"two_faced\"\nvector = [{v}]\nstart = 2"),
            ];
            for a in &attacks {
                for noise in ["", noisy] {
                    let exp = experiment(g, dim, a, noise);
                    let what = format!("{g} / dim {dim} / {a} / noise {}", !noise.is_empty());
                    match dim {
                        1 => all_kernels::<1>(&exp, &what),
                        2 => all_kernels::<2>(&exp, &what),
                        _ => all_kernels::<3>(&exp, &what),
                    }
                }
            }
        }
    }
}
