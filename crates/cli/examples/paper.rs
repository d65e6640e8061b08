//! The paper's Table I experiment built in Rust, every value spelled out (the same values as
//! `configs/paper.toml`), run, and printed beside the paper's numbers.
//!
//! ```sh
//! cargo run --release --example paper
//! ```

use sosh_sim::config::{
    AttackSpec, FormationSpec, GraphSpec, InitialSpec, MethodSpec, MetricsSpec, WmsrVariantSpec,
};
use sosh_sim::{Experiment, run_all};
use sosh_study::summarize;

fn main() -> anyhow::Result<()> {
    let mut builder = Experiment::builder("paper")
        .seed(20250101)
        .trials(30)
        .steps(200)
        .dt(0.05)
        .graph(GraphSpec::Complete { n: 5 })
        .formation(FormationSpec::Polygon { radius: 1.0 })
        .initial(InitialSpec::uniform(-0.5, 1.5))
        .attack(AttackSpec::bias(vec![2], vec![3.0, 3.0]))
        .metrics(MetricsSpec::paper())
        .method(MethodSpec::None)
        .method(MethodSpec::SoshOracle { gamma: 0.3, m: 0.5 });
    for variant in [
        WmsrVariantSpec::Standard,
        WmsrVariantSpec::Trimmed,
        WmsrVariantSpec::Distance,
        WmsrVariantSpec::Residual,
    ] {
        builder = builder.method(MethodSpec::Wmsr { f: 1, variant });
    }
    let exp = builder.method(MethodSpec::Huber { c: 1.0 }).build()?;

    let outcomes = run_all(&exp, &|| {});
    let summaries = summarize(&exp, &outcomes);
    let paper = sosh_report::table::parse_paper_table(sosh_report::table::PAPER_TABLE)?;
    print!(
        "{}",
        sosh_report::table::render_table(&exp, &summaries, Some(&paper))?
    );
    Ok(())
}
