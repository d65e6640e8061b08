//! Tests of the pipeline: detection, disconnection, hallucination and reconnection on small
//! formations.

use super::*;
use sosh_detect::{FlagRule, LinkStats, Stats, TaylorFit, Thresholds};
use sosh_graph::{Formation, Graph};

/// Thresholds with δ = 0.5 on every link of `g` (mean 0.5, σ 0).
fn flat_thresholds(g: &Graph) -> Arc<Thresholds> {
    let st = Stats {
        count: 1,
        mean: 0.5,
        std: 0.0,
    };
    let mut links = Vec::new();
    for i in 0..g.n_nodes() {
        for &j in g.neighbors(i) {
            links.push(LinkStats {
                agent: i,
                neighbor: j,
                stats: st,
            });
        }
    }
    Arc::new(Thresholds {
        predictor: "nominal".into(),
        warm_up: 1,
        links,
        agents: vec![st; g.n_nodes()],
    })
}

fn setup(g: &Graph, predictor: Predictor, reconnect: Option<usize>) -> Arc<DetectionSetup> {
    Arc::new(DetectionSetup {
        predictor,
        thresholds: Some(flat_thresholds(g)),
        kappa: 3.0,
        floor: 0.0,
        rule: FlagRule::Link,
        warm_up: 1,
        reconnect,
        sequential: None,
    })
}

/// Agent 0 of a 1-D path 0 – 1 with zero displacements: neighbour 1 broadcasts `ys[k]`.
fn drive(method: &SoshPipeline, own: &[f64], ys: &[f64]) -> (Vec<f64>, Vec<bool>) {
    let g = Graph::path(2).unwrap();
    let f = Formation::from_positions(vec![vec![0.0], vec![0.0]]).unwrap();
    let ctx = AgentContext {
        agent: 0,
        graph: &g,
        digraph: None,
        formation: &f,
        dt: 0.1,
    };
    let AgentRule::Local(mut rule) = method.agent_rule(&ctx) else {
        panic!("local expected")
    };
    let mut us = Vec::new();
    let mut flags = Vec::new();
    for (k, (&x, &y)) in own.iter().zip(ys).enumerate() {
        let view = AgentView {
            agent: 0,
            k,
            own: &[x],
            neighbors: &[1],
            received: &[y],
            desired: &[0.0],
            arrivals: &[],
        };
        let mut u = [0.0];
        rule.control(&view, &mut u);
        us.push(u[0]);
        flags.push(!rule.flagged().is_empty());
    }
    (us, flags)
}

#[test]
fn taylor2_hallucination_continues_the_trusted_parabola() {
    let g = Graph::path(2).unwrap();
    let p = SoshPipeline::new(
        setup(&g, Predictor::Taylor(TaylorFit::new(2, 3).unwrap()), None),
        Hallucination::Taylor {
            fit: TaylorFit::new(2, 3).unwrap(),
            horizon: None,
        },
        None,
    )
    .unwrap();
    assert_eq!(p.name(), "sosh_taylor2");
    // j follows t² for k < 5, then jumps by 10 and stays spoofed.
    let ys: Vec<f64> = (0..8)
        .map(|k| {
            let t = k as f64;
            t * t + if k >= 5 { 10.0 } else { 0.0 }
        })
        .collect();
    let own = vec![0.0; 8];
    let (us, flags) = drive(&p, &own, &ys);
    assert_eq!(flags, [false, false, false, false, false, true, true, true]);
    // Before the flag u = 0 − y; after it u = −t² (the parabola continued), not −(t² + 10).
    for k in 0..8 {
        let t = k as f64;
        assert!((us[k] + t * t).abs() < 1e-9, "k = {k}: {}", us[k]);
    }
}

#[test]
fn taylor2_with_horizon_follows_the_parabola_then_holds() {
    let g = Graph::path(2).unwrap();
    let p = SoshPipeline::new(
        setup(&g, Predictor::Taylor(TaylorFit::new(2, 3).unwrap()), None),
        Hallucination::Taylor {
            fit: TaylorFit::new(2, 3).unwrap(),
            horizon: Some(2),
        },
        None,
    )
    .unwrap();
    assert_eq!(p.name(), "sosh_taylor2_h2");
    let ys: Vec<f64> = (0..10)
        .map(|k| {
            let t = k as f64;
            t * t + if k >= 5 { 10.0 } else { 0.0 }
        })
        .collect();
    let (us, _) = drive(&p, &[0.0; 10], &ys);
    // Last trusted value at k = 4; the parabola is followed to k = 6 and then held at 36.
    for k in 0..10 {
        let t = (k.min(6)) as f64;
        assert!((us[k] + t * t).abs() < 1e-9, "k = {k}: {}", us[k]);
    }
}

#[test]
fn taylor1_hallucination_is_a_line_and_latches() {
    let g = Graph::path(2).unwrap();
    let p = SoshPipeline::new(
        setup(&g, Predictor::Taylor(TaylorFit::new(1, 2).unwrap()), None),
        Hallucination::Taylor {
            fit: TaylorFit::new(1, 2).unwrap(),
            horizon: None,
        },
        None,
    )
    .unwrap();
    // Linear 2k, spoofed by +5 only at k = 4..5, honest again afterwards.
    let ys: Vec<f64> = (0..9)
        .map(|k| 2.0 * k as f64 + if (4..=5).contains(&k) { 5.0 } else { 0.0 })
        .collect();
    let (us, flags) = drive(&p, &[0.0; 9], &ys);
    assert!(flags[4] && flags[8], "latched");
    for k in 0..9 {
        assert!((us[k] + 2.0 * k as f64).abs() < 1e-9, "k = {k}");
    }
}

#[test]
fn reconnects_after_m_agreeing_steps() {
    let g = Graph::path(2).unwrap();
    let p = SoshPipeline::new(
        setup(
            &g,
            Predictor::Taylor(TaylorFit::new(1, 2).unwrap()),
            Some(2),
        ),
        Hallucination::Taylor {
            fit: TaylorFit::new(1, 2).unwrap(),
            horizon: None,
        },
        None,
    )
    .unwrap();
    let ys: Vec<f64> = (0..9)
        .map(|k| 2.0 * k as f64 + if k == 4 { 5.0 } else { 0.0 })
        .collect();
    let (_, flags) = drive(&p, &[0.0; 9], &ys);
    // Flagged at 4. Residuals come from the received broadcasts: the spike spoils the
    // first-order predictions of 5 and 6, those of 7 and 8 agree → trusted again at 8.
    assert_eq!(
        flags,
        [false, false, false, false, true, true, true, true, false]
    );
    // Nominal predictor, formed pair, one spoofed broadcast at k = 3: the prediction of 4
    // starts from the spike and disagrees, 5 and 6 agree → trusted again at 6.
    let p = SoshPipeline::new(
        setup(&g, Predictor::Nominal, Some(2)),
        Hallucination::Nominal,
        None,
    )
    .unwrap();
    let (_, flags) = drive(&p, &[1.0; 8], &[1.0, 1.0, 1.0, 4.0, 1.0, 1.0, 1.0, 1.0]);
    assert_eq!(flags, [false, false, false, true, true, true, false, false]);
    // A persisting bias b never agrees with the nominal model again, whose consensus term
    // carries Δt·b = 1 > δ: latched in effect.
    let (_, flags) = drive(
        &p,
        &[1.0; 8],
        &[1.0, 1.0, 1.0, 11.0, 11.0, 11.0, 11.0, 11.0],
    );
    assert_eq!(flags, [false, false, false, true, true, true, true, true]);
}

#[test]
fn nominal_predictor_flags_a_bias_at_once_on_a_formed_pair() {
    let g = Graph::path(2).unwrap();
    let p = SoshPipeline::new(
        setup(&g, Predictor::Nominal, None),
        Hallucination::Nominal,
        None,
    )
    .unwrap();
    // Both at rest at 1.0 (formed); j's broadcast jumps by 3 at k = 3.
    let ys = [1.0, 1.0, 1.0, 4.0, 4.0, 4.0];
    let (us, flags) = drive(&p, &[1.0; 6], &ys);
    assert_eq!(flags, [false, false, false, true, true, true]);
    // The nominal rollout holds j at rest: u = 0 throughout.
    assert!(us.iter().all(|u| u.abs() < 1e-12), "{us:?}");
}

#[test]
fn oracle_hallucination_is_an_oracle_rule() {
    let g = Graph::path(2).unwrap();
    let f = Formation::from_positions(vec![vec![0.0], vec![0.0]]).unwrap();
    let p = SoshPipeline::new(
        setup(&g, Predictor::Nominal, None),
        Hallucination::Oracle { gamma: 0.3, m: 0.5 },
        None,
    )
    .unwrap();
    assert!(p.is_oracle());
    let ctx = AgentContext {
        agent: 0,
        graph: &g,
        digraph: None,
        formation: &f,
        dt: 0.1,
    };
    assert!(p.agent_rule(&ctx).is_oracle());
    assert!(
        SoshPipeline::new(
            setup(&g, Predictor::Nominal, None),
            Hallucination::Oracle {
                gamma: -1.0,
                m: 0.5
            },
            None
        )
        .is_err()
    );
}

#[test]
fn monitor_never_flags() {
    let p = SoshPipeline::new(
        Arc::new(DetectionSetup::monitor(Predictor::Nominal, 1)),
        Hallucination::Nominal,
        Some("monitor".into()),
    )
    .unwrap();
    let (_, flags) = drive(&p, &[0.0; 4], &[0.0, 100.0, -100.0, 5.0]);
    assert!(flags.iter().all(|f| !f));
}
