//! `sosh stability`: the paper's Lyapunov certificate γ_cert for one experiment config,
//! per error-coordinate choice, beside the boundary γ* of the paper's linearised attack model,
//! and the same questions for the closed loop that the simulator runs (the SOSH oracle in the
//! absolute state) and under the SOSH pipeline with the nominal hallucination once the attacked
//! agent is disconnected, each labelled with the system it is about.

use std::fmt::{self, Write as _};
use std::path::PathBuf;

use anyhow::Result;
use serde_json::{Value, json};
use sosh_report::export::UsageError;
use sosh_sim::config::ExperimentConfig;
use sosh_sim::theory::{
    AtGamma, Case, LoopAtGamma, Theory, full_state_marginal, max_lyapunov_residual,
    pipeline_stable_linear,
};
use sosh_stability::{Analysis, Coordinates, PipelineReport};

/// Arguments of `sosh stability` (`--json` prints the report as one JSON object).
#[derive(Debug, clap::Args)]
pub struct StabilityArgs {
    /// Experiment config (graph, formation, dt, attack.agents; γ and M from the first
    /// `sosh_oracle` method).
    config: PathBuf,
    /// Override γ (default: the first `sosh_oracle` method's gamma, else 0.3).
    #[arg(long)]
    gamma: Option<f64>,
    /// Override M (default: the first `sosh_oracle` method's m, else 0.5).
    #[arg(long)]
    m: Option<f64>,
    /// Override the config's step size Δt.
    #[arg(long)]
    dt: Option<f64>,
    /// Scale α of the Lyapunov right-hand side −αI (γ_cert does not depend on it).
    #[arg(long, default_value_t = 1.0)]
    alpha: f64,
}

/// Runs the subcommand.
pub fn run(args: StabilityArgs) -> Result<()> {
    let report = build_report(&args)?;
    if crate::output::json() {
        crate::output::say_json(&report)?;
    } else {
        crate::say_raw!("{}", render_text(&report));
    }
    Ok(())
}

/// Computes the report for the arguments' config and overrides.
fn build_report(args: &StabilityArgs) -> Result<Value> {
    let flag_error = |m: String| -> anyhow::Error { UsageError(m).into() };
    for (flag, value) in [("--gamma", args.gamma), ("--m", args.m)] {
        if let Some(v) = value
            && !(v.is_finite() && v >= 0.0)
        {
            return Err(flag_error(format!(
                "{flag}: must be finite and >= 0, got {v}"
            )));
        }
    }
    if let Some(dt) = args.dt
        && !(dt.is_finite() && dt > 0.0)
    {
        return Err(flag_error(format!(
            "--dt: must be finite and > 0, got {dt}"
        )));
    }
    if !(args.alpha.is_finite() && args.alpha > 0.0) {
        return Err(flag_error(format!(
            "--alpha: must be finite and > 0, got {}",
            args.alpha
        )));
    }
    let mut cfg = ExperimentConfig::load(&args.config)?;
    if let Some(dt) = args.dt {
        cfg.dt = dt;
    }
    let mut theory = Theory::from_config(&cfg);
    if let Some(g) = args.gamma {
        theory.gamma = g;
    }
    if let Some(m) = args.m {
        theory.m = m;
    }
    theory.alpha = args.alpha;
    theory.validate("theory")?;
    let case = Case::from_config(&cfg, &theory)?;
    let analysis = case.analyse(theory.alpha)?;
    let at = case.at_gamma(&theory)?;
    let lp = case.oracle_loop(&theory)?;
    let mut report = to_json(
        &args.config.display().to_string(),
        &case,
        &theory,
        &analysis,
        &at,
    );
    report["simulated_loop"] = loop_json(&theory, &lp);
    report["pipeline_loop"] = pipeline_json(&case.pipeline_loop(theory.alpha)?);
    Ok(report)
}

/// The report as one JSON object: top-level keys for the default (disagreement) coordinates
/// and a `coordinates` object per choice.
pub fn to_json(config: &str, case: &Case, theory: &Theory, a: &Analysis, at: &AtGamma) -> Value {
    let mut coords = serde_json::Map::new();
    for r in &a.coordinates {
        let entry = match &r.certificate {
            Ok(c) => json!({
                "error_dim": r.error_dim,
                "schur": true,
                "rho_nominal": r.rho_nominal,
                "alpha": c.alpha,
                "lambda_max_q": c.lambda_max_q,
                "lambda_min_q": c.lambda_min_q,
                "gamma_cert": c.gamma_cert,
                "gamma_cert_cross_term": c.gamma_cert_cross_term,
                "lyapunov_residual": c.residual,
            }),
            Err(e) => json!({
                "error_dim": r.error_dim,
                "schur": false,
                "rho_nominal": r.rho_nominal,
                "gamma_cert": Value::Null,
                "reason": e.to_string(),
            }),
        };
        coords.insert(r.coordinates.name().to_string(), entry);
    }
    let default = a.coordinate(Coordinates::Disagreement);
    let cert = default.certificate.as_ref().ok();
    let tree = a
        .coordinate(Coordinates::SpanningTree)
        .certificate
        .as_ref()
        .ok();
    let gamma_cert = cert.map(|c| c.gamma_cert);
    json!({
        "config": config,
        "graph": case.graph,
        "n_agents": case.network.n_agents(),
        "dim": case.network.dim(),
        "dt": case.dt,
        "attacked": a.attacked,
        "lambda_max_l": a.lambda_max_l,
        "step_size_limit": a.step_size_limit,
        "rho_full_state": a.rho_full_state,
        "alpha": theory.alpha,
        "rho_nominal": default.rho_nominal,
        "lambda_max_q": cert.map(|c| c.lambda_max_q),
        "gamma_cert": gamma_cert,
        "gamma_cert_tree": tree.map(|c| c.gamma_cert),
        "gamma_cert_cross_term": cert.map(|c| c.gamma_cert_cross_term),
        "lyapunov_residual": max_lyapunov_residual(a),
        "gamma_star": a.gamma_star,
        "gamma_star_error_model": a.gamma_star_error_model,
        "coordinates": Value::Object(coords),
        "gamma": theory.gamma,
        "m": theory.m,
        "rho_linear": at.rho_linear,
        "decay_rate_sim": at.decay_rate_sim,
        "stable_linear": at.stable_linear(),
        "stable_sim": at.stable_sim,
        "certified": theory.certified_by(gamma_cert),
    })
}

/// The simulated loop's report as JSON (the `simulated_loop` object).
pub fn loop_json(theory: &Theory, lp: &LoopAtGamma) -> Value {
    let r = &lp.report;
    json!({
        "rho": r.rho,
        "gamma_star": r.gamma_star,
        "lyapunov_lambda_max_q": r.lyapunov.as_ref().map(|c| c.lambda_max_q),
        "lyapunov_residual": r.lyapunov.as_ref().map(|c| c.residual),
        "rho_disconnected": r.rho_disconnected,
        "injection_norm": r.injection_norm,
        "gamma_cert_paper_form": r.gamma_cert_paper_form,
        "gamma_cert_cross_term": r.gamma_cert_cross_term,
        "decay_rate_sim": lp.point.decay_rate_sim,
        "diverged_sim": lp.point.diverged_sim,
        "stable_sim": lp.point.stable_sim,
        "stable_linear": lp.stable_linear(),
        "certified_paper_form": theory.certified_by(r.gamma_cert_paper_form),
        "certified_cross_term": theory.certified_by(r.gamma_cert_cross_term),
    })
}

/// The pipeline loop's report as JSON (the `pipeline_loop` object): no γ, the hallucination's
/// gain on the belief errors is 1.
pub fn pipeline_json(r: &PipelineReport) -> Value {
    json!({
        "rho": r.rho,
        "rho_full": r.rho_full,
        "marginal_modes": r.marginal_modes,
        "rho_nominal": r.rho_nominal,
        "rho_beliefs": r.rho_beliefs,
        "lyapunov_lambda_max_q": r.lyapunov.as_ref().map(|c| c.lambda_max_q),
        "lyapunov_residual": r.lyapunov.as_ref().map(|c| c.residual),
        "injection_norm": r.injection_norm,
        "gain_cert_paper_form": r.gain_cert_paper_form,
        "gain_cert_cross_term": r.gain_cert_cross_term,
        "stable_linear": pipeline_stable_linear(r),
        "certified_paper_form": r.certified_paper_form(),
        "certified_cross_term": r.certified_cross_term(),
    })
}

fn num(v: &Value) -> String {
    match v.as_f64() {
        Some(x) if x != 0.0 && (x.abs() < 1e-4 || x.abs() >= 1e6) => format!("{x:.3e}"),
        Some(x) => format!("{x:.6}"),
        None if v.is_null() => "none".into(),
        None => v.to_string(),
    }
}

/// The human-readable report.
fn render_text(r: &Value) -> String {
    let mut s = String::new();
    // Writing into a `String` cannot fail.
    render_system(&mut s, r).unwrap();
    render_coordinates(&mut s, r).unwrap();
    render_theory_model(&mut s, r).unwrap();
    render_simulated_loop(&mut s, r).unwrap();
    render_pipeline_loop(&mut s, r).unwrap();
    s
}

/// The config, graph, step-size limit and α lines, then a blank line.
fn render_system(s: &mut String, r: &Value) -> fmt::Result {
    writeln!(
        s,
        "config                  {}",
        r["config"].as_str().unwrap_or("")
    )?;
    writeln!(
        s,
        "graph                   {} (N = {}, n = {}), dt = {}, attacked {}",
        r["graph"].as_str().unwrap_or(""),
        r["n_agents"],
        r["dim"],
        num(&r["dt"]),
        r["attacked"]
    )?;
    writeln!(
        s,
        "lambda_max(L)           {}   step-size limit 2/lambda_max(L) = {}",
        num(&r["lambda_max_l"]),
        num(&r["step_size_limit"])
    )?;
    let rho_full = r["rho_full_state"].as_f64().unwrap_or(f64::NAN);
    let why = if full_state_marginal(rho_full) {
        "(consensus mode, marginal)"
    } else {
        "(beyond the step-size limit: unstable)"
    };
    writeln!(
        s,
        "rho(Gamma) full state   {}   {why}",
        num(&r["rho_full_state"])
    )?;
    writeln!(s, "alpha                   {}", num(&r["alpha"]))?;
    writeln!(s)?;
    Ok(())
}

/// The certificate table, one row per error-coordinate choice, then a blank line.
fn render_coordinates(s: &mut String, r: &Value) -> fmt::Result {
    writeln!(
        s,
        "{:<14}{:>5}{:>14}{:>14}{:>14}{:>14}{:>16}{:>12}",
        "coordinates",
        "dim",
        "rho_nominal",
        "lambda_max_q",
        "lambda_min_q",
        "gamma_cert",
        "cert_cross_term",
        "residual"
    )?;
    for c in Coordinates::ALL {
        let e = &r["coordinates"][c.name()];
        if e["schur"].as_bool() == Some(true) {
            writeln!(
                s,
                "{:<14}{:>5}{:>14}{:>14}{:>14}{:>14}{:>16}{:>12}",
                c.name(),
                e["error_dim"].to_string(),
                num(&e["rho_nominal"]),
                num(&e["lambda_max_q"]),
                num(&e["lambda_min_q"]),
                num(&e["gamma_cert"]),
                num(&e["gamma_cert_cross_term"]),
                format!(
                    "{:.1e}",
                    e["lyapunov_residual"].as_f64().unwrap_or(f64::NAN)
                ),
            )?;
        } else {
            writeln!(
                s,
                "{:<14}{:>5}{:>14}   not Schur: {}",
                c.name(),
                e["error_dim"].to_string(),
                num(&e["rho_nominal"]),
                e["reason"].as_str().unwrap_or("")
            )?;
        }
    }
    writeln!(s)?;
    Ok(())
}

/// The paper's linearised attack model at the config's γ and M.
fn render_theory_model(s: &mut String, r: &Value) -> fmt::Result {
    writeln!(
        s,
        "theory model: the paper's z+ = Gamma z - P f(z) in deviation coordinates (not the loop sosh simulates)"
    )?;
    writeln!(
        s,
        "gamma_star              {}   (rho(Gamma - gamma P) reaches 1)",
        num(&r["gamma_star"])
    )?;
    writeln!(
        s,
        "gamma_star_error_model  {}   (rho(Gamma_e - gamma U^T P U) reaches 1)",
        num(&r["gamma_star_error_model"])
    )?;
    writeln!(
        s,
        "at gamma = {}, M = {}: rho_linear = {}, decay_rate_sim = {}, stable_sim = {}, certified = {}",
        num(&r["gamma"]),
        num(&r["m"]),
        num(&r["rho_linear"]),
        num(&r["decay_rate_sim"]),
        r["stable_sim"],
        r["certified"]
    )?;
    Ok(())
}

/// The simulated loop's section, when the report has one.
fn render_simulated_loop(s: &mut String, r: &Value) -> fmt::Result {
    let l = &r["simulated_loop"];
    if l.is_object() {
        writeln!(s)?;
        writeln!(
            s,
            "simulated loop: the SOSH oracle as sosh runs it, X+ = X - dt[(D x I)X - (A x I)Y(X) - (L x I)p]"
        )?;
        writeln!(
            s,
            "loop gamma_star         {}   (rho(J(gamma)) reaches 1, J = Gamma + (gamma - 1)B)",
            num(&l["gamma_star"])
        )?;
        writeln!(
            s,
            "loop rho_disconnected   {}   (rho(J0), J0 = Gamma - B: neighbours ignore the attacked agent)   |B| = {}",
            num(&l["rho_disconnected"]),
            num(&l["injection_norm"])
        )?;
        writeln!(
            s,
            "loop paper-form bound   {}   (sqrt(alpha/lambda_max(Q0))/|B|, cross term dropped: not a proof)",
            num(&l["gamma_cert_paper_form"])
        )?;
        writeln!(
            s,
            "loop proven bound       {}   (cross term kept)",
            num(&l["gamma_cert_cross_term"])
        )?;
        writeln!(
            s,
            "at gamma = {}, M = {}: loop rho = {}, decay_rate_sim = {}, diverged_sim = {}, lyapunov lambda_max(Q) = {}",
            num(&r["gamma"]),
            num(&r["m"]),
            num(&l["rho"]),
            num(&l["decay_rate_sim"]),
            l["diverged_sim"],
            num(&l["lyapunov_lambda_max_q"])
        )?;
    }
    Ok(())
}

/// The pipeline loop's section, when the report has one.
fn render_pipeline_loop(s: &mut String, r: &Value) -> fmt::Result {
    let p = &r["pipeline_loop"];
    if p.is_object() {
        writeln!(s)?;
        writeln!(
            s,
            "simulated loop, pipeline with nominal hallucination: every neighbour has flagged the attacked agent and holds a belief h following its nominal update (no gamma)"
        )?;
        writeln!(
            s,
            "pipeline rho            {}   (rho(R): formation error per step once flagged; rho(Gamma_e) = {}, beliefs rho(E) = {})",
            num(&p["rho"]),
            num(&p["rho_nominal"]),
            num(&p["rho_beliefs"])
        )?;
        writeln!(
            s,
            "pipeline marginal modes {}   (eigenvalues 1 of R, (c - 1)n when removing the attacked agents leaves c pieces)",
            p["marginal_modes"]
        )?;
        writeln!(
            s,
            "pipeline paper-form     {}   (bound on the belief errors' gain, sqrt(alpha/lambda_max(Q0))/|G|, cross term dropped: not a proof; the pipeline runs gain 1)   |G| = {}",
            num(&p["gain_cert_paper_form"]),
            num(&p["injection_norm"])
        )?;
        writeln!(
            s,
            "pipeline proven bound   {}   (cross term kept)",
            num(&p["gain_cert_cross_term"])
        )?;
        writeln!(
            s,
            "pipeline lyapunov lambda_max(Q) = {}   (R^T Q R - Q = -alpha I; none unless R is Schur)",
            num(&p["lyapunov_lambda_max_q"])
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod doc_tests {
    use super::*;

    /// docs/theory.md quotes the command's output for the paper's setup and the Δt = 0.38
    /// counterexample; this fails when the numbers change and the page was not updated.
    #[test]
    fn theory_doc_quotes_the_current_output() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let doc = std::fs::read_to_string(root.join("docs/theory.md")).unwrap();
        for (dt, gamma) in [(None, None), (Some(0.38), Some(0.3))] {
            let args = StabilityArgs {
                config: "configs/paper.toml".into(),
                gamma,
                m: None,
                dt,
                alpha: 1.0,
            };
            let args_abs = StabilityArgs {
                config: root.join("configs/paper.toml"),
                ..args
            };
            let mut report = build_report(&args_abs).unwrap();
            // The page shows the path as typed from the repository root.
            report["config"] = Value::from("configs/paper.toml");
            for line in render_text(&report).lines().filter(|l| !l.is_empty()) {
                assert!(doc.contains(line), "docs/theory.md is missing: {line}");
            }
        }
    }
}
