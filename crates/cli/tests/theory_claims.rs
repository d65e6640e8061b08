//! The sentences of docs/theory.md that are not generated, checked against the committed γ
//! sweep (`results/gamma/sweep.parquet`), and its generated block against `boundaries.md`.

use std::path::{Path, PathBuf};

use sosh_report::export::read_parquet;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// One row of the sweep: the columns the claims need (NaN for null).
struct Row {
    case: String,
    dt_fraction: f64,
    m: f64,
    gamma: f64,
    cert: f64,
    cert_tree: f64,
    cert_full_edge: f64,
    cert_cross: f64,
    gamma_star: f64,
    gamma_star_error_model: f64,
    stable_linear: bool,
    stable_sim: bool,
    loop_gamma_star: f64,
    loop_paper: f64,
    loop_proven: f64,
    loop_stable_sim: Option<bool>,
}

fn rows() -> Vec<Row> {
    let df = read_parquet(&root().join("results/gamma/sweep.parquet")).unwrap();
    let f = |name: &str| -> Vec<f64> {
        df.column(name)
            .unwrap()
            .f64()
            .unwrap()
            .iter()
            .map(|v| v.unwrap_or(f64::NAN))
            .collect()
    };
    let b = |name: &str| -> Vec<Option<bool>> {
        df.column(name).unwrap().bool().unwrap().iter().collect()
    };
    let case: Vec<String> = df
        .column("case")
        .unwrap()
        .str()
        .unwrap()
        .iter()
        .map(|s| s.unwrap().to_string())
        .collect();
    let (dtf, m, g) = (f("dt_fraction"), f("m"), f("gamma"));
    let (cert, tree, full, cross) = (
        f("gamma_cert_disagreement"),
        f("gamma_cert_tree"),
        f("gamma_cert_full_edge"),
        f("gamma_cert_cross_term_disagreement"),
    );
    let (star, star_em) = (f("gamma_star"), f("gamma_star_error_model"));
    let (sl, ss) = (b("stable_linear"), b("stable_sim"));
    let (lstar, lpaper, lproven) = (
        f("loop_gamma_star"),
        f("loop_gamma_cert_paper_form"),
        f("loop_gamma_cert_cross_term"),
    );
    let lss = b("loop_stable_sim");
    (0..df.height())
        .map(|i| Row {
            case: case[i].clone(),
            dt_fraction: dtf[i],
            m: m[i],
            gamma: g[i],
            cert: cert[i],
            cert_tree: tree[i],
            cert_full_edge: full[i],
            cert_cross: cross[i],
            gamma_star: star[i],
            gamma_star_error_model: star_em[i],
            stable_linear: sl[i].unwrap(),
            stable_sim: ss[i].unwrap(),
            loop_gamma_star: lstar[i],
            loop_paper: lpaper[i],
            loop_proven: lproven[i],
            loop_stable_sim: lss[i],
        })
        .collect()
}

#[test]
fn gamma_sweep_claims_hold() {
    let rows = rows();
    assert!(rows.len() > 1000);
    let with_cycles = ["complete", "cycle", "rgg"];
    for r in &rows {
        let at = format!(
            "{} at {} (γ = {}, M = {})",
            r.case, r.dt_fraction, r.gamma, r.m
        );
        // "Tree coordinates give a smaller γ_cert than the disagreement basis on graphs with
        // cycles (cycle, random geometric graph) and the same value on trees and on the
        // complete graph."
        if r.case == "cycle" || r.case == "rgg" {
            assert!(r.cert_tree < r.cert - 1e-9, "{at}");
        } else {
            assert!((r.cert_tree - r.cert).abs() < 1e-9, "{at}");
        }
        // "full-edge coordinates give no certificate on any graph with a cycle"
        if with_cycles.contains(&r.case.as_str()) {
            assert!(r.cert_full_edge.is_nan(), "{at}");
        }
        // "the cross-term bound is below γ* in every row"
        assert!(r.cert_cross < r.gamma_star, "{at}");
        // "γ* of the paper's error model ... is above the model's γ* in every row"
        assert!(r.gamma_star_error_model > r.gamma_star, "{at}");
        // "in every such grid point the model's simulation diverges"
        if r.gamma > 0.0 && r.gamma < r.cert && !r.stable_linear {
            assert!(!r.stable_sim, "{at}");
        }
        // "Simulated loop: the boundary is γ = 1 in every case"
        assert!((r.loop_gamma_star - 1.0).abs() < 1e-6, "{at}");
        // "keeping the cross term gives a bound below the boundary in every case"
        assert!(r.loop_proven < r.loop_gamma_star, "{at}");
        // "the bound with the cross term dropped exceeds γ = 1 far from the step-size limit"
        if r.dt_fraction < 0.2 {
            assert!(r.loop_paper > 1.0, "{at}");
        }
    }
    // "the loop's own simulation stops decaying there (at M = 20 up to one grid step
    // earlier)": per case, the first grid γ > 0 that does not decay.
    let mut cases: Vec<(String, u64, u64)> = rows
        .iter()
        .map(|r| (r.case.clone(), r.dt_fraction.to_bits(), r.m.to_bits()))
        .collect();
    cases.sort();
    cases.dedup();
    for (case, dtf, m) in cases {
        let first = rows
            .iter()
            .filter(|r| r.case == case && r.dt_fraction.to_bits() == dtf && r.m.to_bits() == m)
            .filter(|r| r.gamma > 0.0 && r.loop_stable_sim == Some(false))
            .map(|r| r.gamma)
            .fold(f64::INFINITY, f64::min);
        let m = f64::from_bits(m);
        let allowed = if m > 1.0 { 0.98 } else { 1.0 };
        assert!(
            (allowed - 1e-9..=1.0 + 1e-9).contains(&first),
            "{case} M = {m}: first non-decaying γ {first}"
        );
    }
}

#[test]
fn theory_doc_block_is_the_committed_boundaries_table() {
    let doc = std::fs::read_to_string(root().join("docs/theory.md")).unwrap();
    let table = std::fs::read_to_string(root().join("results/gamma/boundaries.md")).unwrap();
    let begin = "<!-- begin generated: gamma-boundaries -->\n";
    let end = "<!-- end generated: gamma-boundaries -->";
    let b = doc.find(begin).expect("begin marker") + begin.len();
    let e = doc.find(end).expect("end marker");
    assert_eq!(
        &doc[b..e],
        format!("{}\n", table.trim_end()),
        "docs/theory.md is stale: run `cargo xtask sweep configs/gamma_sweep.toml --force`"
    );
}
