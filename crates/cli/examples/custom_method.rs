//! A method of your own: a median filter written against `sosh-mitigate`'s local-rule trait,
//! run on the paper's setup beside no mitigation and W-MSR, and written to parquet, a
//! Markdown table and figures exactly like a built-in method.
//!
//! ```sh
//! cargo run --release --example custom_method -- [OUT_DIR]   # default target/examples/custom_method
//! ```

use std::path::PathBuf;

use sosh_mitigate::{AgentContext, AgentRule, AgentView, LocalRule, Mitigation};
use sosh_sim::config::{MethodSpec, WmsrVariantSpec};
use sosh_sim::{ExperimentBuilder, ExperimentConfig};

/// Per coordinate, the agent moves against the median of its link errors
/// `e_ij = x_i − y_j − d_ij`, scaled by its degree: `u_i = deg_i · median_j e_ij`. One spoofed
/// neighbour among four moves the median by at most one order statistic.
#[derive(Debug, Clone, Copy)]
struct MedianFilter;

impl LocalRule for MedianFilter {
    fn control(&mut self, view: &AgentView<'_>, u: &mut [f64]) {
        let (d, deg) = (view.dim(), view.degree());
        let mut errors = Vec::with_capacity(deg);
        for c in 0..d {
            errors.clear();
            errors.extend(
                (0..deg).map(|s| view.own[c] - view.received[s * d + c] - view.desired[s * d + c]),
            );
            errors.sort_by(f64::total_cmp);
            let median = if deg % 2 == 1 {
                errors[deg / 2]
            } else {
                0.5 * (errors[deg / 2 - 1] + errors[deg / 2])
            };
            u[c] += deg as f64 * median;
        }
    }
}

impl Mitigation for MedianFilter {
    fn name(&self) -> String {
        "median".into()
    }
    fn is_oracle(&self) -> bool {
        false
    }
    fn agent_rule(&self, _ctx: &AgentContext<'_>) -> AgentRule {
        AgentRule::Local(Box::new(MedianFilter))
    }
}

fn main() -> anyhow::Result<()> {
    let out = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("target/examples/custom_method"));
    // The paper's setup (graph, formation, initial states, attack, metrics), our methods.
    let mut paper = ExperimentConfig::from_toml_str(sosh_cli::PAPER_CONFIG)?;
    paper.name = "custom_method".into();
    paper.method.clear();
    paper.trajectories = None;
    let exp = ExperimentBuilder::from_config(paper)
        .method(MethodSpec::None)
        .method(MethodSpec::Wmsr {
            f: 1,
            variant: WmsrVariantSpec::Standard,
        })
        .custom_method(MedianFilter)
        .build()?;

    let results = sosh_study::RunResults::run(&exp, true, &|| {})?;
    let staging = sosh_report::export::Staging::create(&out, true)?;
    let report = sosh_report::run::write_run(staging.dir(), &exp, &results, Default::default())?;
    staging.commit()?;
    print!("{}", report.table);
    println!("wrote {}", out.display());
    Ok(())
}
