//! A small sweep from code: the SOSH oracle's gain γ on the paper's setup, one experiment per
//! value, with the trial-mean steady-state error `V_∞` and `AUC` of each.
//!
//! ```sh
//! cargo run --release --example sweep
//! ```

use sosh_sim::config::MethodSpec;
use sosh_sim::{ExperimentBuilder, ExperimentConfig, run_all};
use sosh_study::summarize;

fn main() -> anyhow::Result<()> {
    let mut paper = ExperimentConfig::from_toml_str(sosh_cli::PAPER_CONFIG)?;
    paper.method.clear();
    paper.trajectories = None;
    println!("| γ | V∞ | AUC | diverged |");
    println!("|---|---|---|---|");
    for gamma in [0.05, 0.1, 0.3, 1.0, 3.0] {
        let exp = ExperimentBuilder::from_config(paper.clone())
            .method(MethodSpec::SoshOracle { gamma, m: 0.5 })
            .build()?;
        let summary = &summarize(&exp, &run_all(&exp, &|| {}))[0];
        match summary.on_mean {
            Some(m) => println!(
                "| {gamma} | {:.3e} | {:.4} | {}/{} |",
                m.v_inf, m.auc, summary.diverged, summary.trials
            ),
            None => println!(
                "| {gamma} | – | – | {}/{} |",
                summary.diverged, summary.trials
            ),
        }
    }
    Ok(())
}
