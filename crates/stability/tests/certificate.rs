//! Tests of the Lyapunov solver, the coordinate choices and the certificate against closed forms.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sosh_graph::Graph;
use sosh_stability::{
    AttackedSystem, Coordinates, Mat, Network, SearchOptions, SimulationOptions, StabilityError,
    analyse, certify, lyapunov_residual, solve_discrete_lyapunov,
    solve_discrete_lyapunov_kronecker, spectral_radius,
};

fn identity(n: usize, s: f64) -> Mat<f64> {
    Mat::from_fn(n, n, |i, j| if i == j { s } else { 0.0 })
}

fn max_abs_diff(a: &Mat<f64>, b: &Mat<f64>) -> f64 {
    (a - b).norm_max()
}

/// A random matrix rescaled to spectral radius `rho`.
fn random_stable(n: usize, rho: f64, seed: u64) -> Mat<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let a = Mat::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
    let r = spectral_radius(a.as_ref()).unwrap();
    faer::Scale(rho / r) * &a
}

fn graphs() -> Vec<(&'static str, Graph)> {
    vec![
        ("complete5", Graph::complete(5).unwrap()),
        ("cycle6", Graph::cycle(6).unwrap()),
        ("path5", Graph::path(5).unwrap()),
        ("star5", Graph::star(5).unwrap()),
        ("grid2x3", Graph::grid(2, 3).unwrap()),
    ]
}

#[test]
fn lyapunov_residual_small_on_random_stable_matrices() {
    for (seed, n, rho) in [(1, 4, 0.5), (2, 8, 0.9), (3, 12, 0.99), (4, 6, 0.999)] {
        let a = random_stable(n, rho, seed);
        let c = identity(n, 1.0);
        let sol = solve_discrete_lyapunov(a.as_ref(), c.as_ref()).unwrap();
        assert!(
            sol.residual < 1e-10,
            "seed {seed}: residual {}",
            sol.residual
        );
        // Independent check: recompute the residual and compare with the Kronecker solve.
        assert!(lyapunov_residual(a.as_ref(), sol.q.as_ref(), c.as_ref()) < 1e-10);
        let qk = solve_discrete_lyapunov_kronecker(a.as_ref(), c.as_ref()).unwrap();
        let rel = max_abs_diff(&sol.q, &qk) / qk.norm_max();
        assert!(rel < 1e-8, "seed {seed}: doubling vs Kronecker {rel}");
    }
}

#[test]
fn lyapunov_rejects_non_schur_matrices() {
    let a = identity(3, 1.0);
    let err = solve_discrete_lyapunov(a.as_ref(), identity(3, 1.0).as_ref()).unwrap_err();
    assert!(matches!(err, StabilityError::NotSchur { rho } if (rho - 1.0).abs() < 1e-12));
    let rect = Mat::<f64>::zeros(2, 3);
    assert!(matches!(
        solve_discrete_lyapunov(rect.as_ref(), identity(2, 1.0).as_ref()),
        Err(StabilityError::NotSquare { .. })
    ));
}

#[test]
fn scalar_and_scaled_identity_closed_forms() {
    for a in [-0.95, -0.5, 0.0, 0.3, 0.75, 0.999] {
        for alpha in [1e-3, 1.0, 7.0] {
            // Scalar: a² q − q = −α ⇒ q = α/(1 − a²).
            let s = Mat::from_fn(1, 1, |_, _| a);
            let cert = certify(s.as_ref(), alpha).unwrap();
            let q = alpha / (1.0 - a * a);
            assert!((cert.q[(0, 0)] - q).abs() <= 1e-12 * q, "a={a}");
            // Γ_e = aI: Q = α/(1 − a²) I and γ_cert = √(1 − a²).
            let g = identity(4, a);
            let cert = certify(g.as_ref(), alpha).unwrap();
            assert!(max_abs_diff(&cert.q, &identity(4, q)) <= 1e-12 * q);
            assert!((cert.gamma_cert - (1.0 - a * a).sqrt()).abs() < 1e-12);
            assert!((cert.lambda_max_q - q).abs() <= 1e-12 * q);
            assert!(cert.residual < 1e-12);
        }
    }
}

#[test]
fn gamma_cert_does_not_depend_on_alpha() {
    let a = random_stable(6, 0.8, 11);
    let base = certify(a.as_ref(), 1.0).unwrap();
    for alpha in [1e-6, 0.1, 3.0, 1e4] {
        let c = certify(a.as_ref(), alpha).unwrap();
        assert!(
            (c.gamma_cert - base.gamma_cert).abs() < 1e-12,
            "alpha {alpha}"
        );
        assert!((c.gamma_cert_cross_term - base.gamma_cert_cross_term).abs() < 1e-12);
        assert!((c.lambda_max_q / alpha - base.lambda_max_q).abs() < 1e-9 * base.lambda_max_q);
    }
}

#[test]
fn error_coordinates_intertwine_with_gamma() {
    for (name, g) in graphs() {
        let net = Network::from_graph(&g, 2).unwrap();
        let gamma = net.nominal_closed_loop(0.1);
        for c in Coordinates::ALL {
            let ed = net.error_dynamics(0.1, c).unwrap();
            // T Γ = Γ_e T: the error coordinates evolve autonomously.
            let lhs = &ed.map * &gamma;
            let rhs = &ed.gamma_e * &ed.map;
            assert!(max_abs_diff(&lhs, &rhs) < 1e-12, "{name} {c:?}");
            // The consensus direction is invisible in every error coordinate.
            let one = Mat::from_fn(
                net.state_dim(),
                1,
                |r, _| if r % 2 == 0 { 1.0 } else { 0.0 },
            );
            assert!((&ed.map * &one).norm_max() < 1e-12, "{name} {c:?}");
        }
    }
}

#[test]
fn disagreement_basis_is_orthonormal_complement_of_consensus() {
    let net = Network::from_graph(&Graph::path(6).unwrap(), 3).unwrap();
    let u = net.disagreement_basis();
    assert_eq!((u.nrows(), u.ncols()), (18, 15));
    assert!(max_abs_diff(&(u.transpose() * &u), &identity(15, 1.0)) < 1e-12);
    for c in 0..3 {
        let one = Mat::from_fn(18, 1, |r, _| if r % 3 == c { 1.0 } else { 0.0 });
        assert!((u.transpose() * &one).norm_max() < 1e-12);
    }
}

#[test]
fn full_edge_coordinates_fail_on_cycles() {
    for (name, g) in [
        ("cycle5", Graph::cycle(5).unwrap()),
        ("complete5", Graph::complete(5).unwrap()),
    ] {
        let net = Network::from_graph(&g, 2).unwrap();
        let ed = net.error_dynamics(0.05, Coordinates::FullEdge).unwrap();
        let rho = spectral_radius(ed.gamma_e.as_ref()).unwrap();
        assert!((rho - 1.0).abs() < 1e-12, "{name}: rho {rho}");
        assert!(matches!(
            certify(ed.gamma_e.as_ref(), 1.0),
            Err(StabilityError::NotSchur { .. })
        ));
        // The reduced coordinates are Schur on the same graph and step.
        for c in [Coordinates::Disagreement, Coordinates::SpanningTree] {
            let ed = net.error_dynamics(0.05, c).unwrap();
            assert!(
                spectral_radius(ed.gamma_e.as_ref()).unwrap() < 1.0,
                "{name} {c:?}"
            );
        }
    }
    // On a tree the full edge set is the spanning tree, so it is Schur.
    let net = Network::from_graph(&Graph::path(5).unwrap(), 2).unwrap();
    let ed = net.error_dynamics(0.05, Coordinates::FullEdge).unwrap();
    assert!(spectral_radius(ed.gamma_e.as_ref()).unwrap() < 1.0);
}

#[test]
fn reduced_coordinates_are_schur_iff_step_below_two_over_lambda_max() {
    let mut all = graphs();
    all.push(("rgg8", Graph::random_geometric(8, 0.7, 3).unwrap()));
    for (name, g) in all {
        if !g.is_connected() {
            continue;
        }
        let net = Network::from_graph(&g, 2).unwrap();
        let limit = net.step_size_limit().unwrap();
        assert!((limit - 2.0 / g.lambda_max().unwrap()).abs() < 1e-12);
        for c in [Coordinates::Disagreement, Coordinates::SpanningTree] {
            for (dt, schur) in [
                (0.5 * limit, true),
                (0.99 * limit, true),
                (1.01 * limit, false),
                (1.5 * limit, false),
            ] {
                let ed = net.error_dynamics(dt, c).unwrap();
                let rho = spectral_radius(ed.gamma_e.as_ref()).unwrap();
                assert_eq!(rho < 1.0, schur, "{name} {c:?} dt={dt} rho={rho}");
                assert_eq!(certify(ed.gamma_e.as_ref(), 1.0).is_ok(), schur);
            }
        }
    }
}

#[test]
fn complete_graph_closed_form() {
    for (n, dt) in [(5usize, 0.05), (5, 0.3), (7, 0.1)] {
        let net = Network::from_graph(&Graph::complete(n).unwrap(), 2).unwrap();
        let ed = net.error_dynamics(dt, Coordinates::Disagreement).unwrap();
        // L = N I − 11ᵀ, so Γ on 1^⊥ is (1 − NΔt) I.
        let a = 1.0 - n as f64 * dt;
        let dim = 2 * (n - 1);
        assert!(max_abs_diff(&ed.gamma_e, &identity(dim, a)) < 1e-12);
        for alpha in [1.0, 0.25] {
            let cert = certify(ed.gamma_e.as_ref(), alpha).unwrap();
            assert!(max_abs_diff(&cert.q, &identity(dim, alpha / (1.0 - a * a))) < 1e-10);
            assert!((cert.gamma_cert - (1.0 - a * a).sqrt()).abs() < 1e-12);
        }
    }
}

#[test]
fn consensus_mode_is_marginal_without_attack_gain() {
    let net = Network::from_graph(&Graph::cycle(5).unwrap(), 2).unwrap();
    let sys = AttackedSystem::new(&net, 0.1, &[1]).unwrap();
    assert!((sys.rho_linear(0.0).unwrap() - 1.0).abs() < 1e-12);
    // Any γ > 0 pulls the translation mode in: first-order eigenvalue 1 − γ |attacked| / N.
    let r = sys.rho_linear(1e-3).unwrap();
    assert!(r < 1.0 && (r - (1.0 - 1e-3 / 5.0)).abs() < 1e-6, "rho {r}");
    // Without attacked agents nothing anchors translation: no γ* exists.
    let none = AttackedSystem::new(&net, 0.1, &[]).unwrap();
    assert_eq!(none.gamma_star(SearchOptions::default()).unwrap(), None);
}

#[test]
fn gamma_star_is_a_stability_boundary() {
    let net = Network::from_graph(&Graph::star(5).unwrap(), 2).unwrap();
    for attacked in [[0usize], [1]] {
        let sys = AttackedSystem::new(&net, 0.1, &attacked).unwrap();
        let gs = sys.gamma_star(SearchOptions::default()).unwrap().unwrap();
        assert!(sys.rho_linear(gs - 1e-6).unwrap() < 1.0);
        assert!(sys.rho_linear(gs + 1e-6).unwrap() > 1.0);
    }
}

#[test]
fn simulated_decay_matches_linearisation_for_small_deviations() {
    let net = Network::from_graph(&Graph::cycle(5).unwrap(), 2).unwrap();
    let sys = AttackedSystem::new(&net, 0.1, &[0]).unwrap();
    let opts = SimulationOptions {
        initial_norm: 1e-4,
        ..SimulationOptions::default()
    };
    for gamma in [0.2, 0.8] {
        let sim = sys.simulate(gamma, 0.5, opts);
        let rho = sys.rho_linear(gamma).unwrap();
        assert!(!sim.diverged);
        assert!(
            (sim.decay_rate - rho).abs() < 1e-3,
            "gamma {gamma}: {} vs {rho}",
            sim.decay_rate
        );
    }
    let gs = sys.gamma_star(SearchOptions::default()).unwrap().unwrap();
    let sim = sys.simulate(gs + 0.05, 0.5, opts);
    assert!(sim.diverged || sim.decay_rate > 1.0);
}

#[test]
fn certificate_fails_near_the_step_size_limit() {
    // Complete graph N = 5 with Δt = 0.39 < 2/λ_max = 0.4: γ_cert ≈ 0.31, but the most negative
    // disagreement eigenvalue 1 − NΔt = −0.95 is pushed below −1 by any γ > ~0.06 on agent 0.
    let net = Network::from_graph(&Graph::complete(5).unwrap(), 2).unwrap();
    let a = analyse(&net, 0.39, &[0], 1.0, SearchOptions::default()).unwrap();
    let cert = a
        .coordinate(Coordinates::Disagreement)
        .certificate
        .as_ref()
        .unwrap();
    let gs = a.gamma_star.unwrap();
    assert!(
        gs < cert.gamma_cert,
        "gamma* {gs} vs gamma_cert {}",
        cert.gamma_cert
    );
    // Also in the paper's own error model (the mean of z dropped).
    assert!(a.gamma_star_error_model.unwrap() < cert.gamma_cert);
    // The corrected bound that keeps the cross term is below γ* (it is sufficient).
    assert!(cert.gamma_cert_cross_term < gs);
    let sys = AttackedSystem::new(&net, 0.39, &[0]).unwrap();
    let g = 0.5 * (gs + cert.gamma_cert);
    let sim = sys.simulate(g, 0.5, SimulationOptions::default());
    assert!(
        sim.diverged || sim.decay_rate > 1.0,
        "gamma {g}: rate {}",
        sim.decay_rate
    );
}
