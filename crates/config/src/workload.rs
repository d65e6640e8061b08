//! The synthetic workload the benchmarks time: the polygon formation on a given graph, a
//! constant bias on agent 2, no noise, as TOML text to which method tables are appended.

/// The workload's config text: `graph` is the body of the `[graph]` table (e.g.
/// `kind = "circulant"\nn = 10000\nk = 5`), `methods` the `[[method]]` tables (and a
/// `[detection]` table if a method needs one). Metrics are placed inside the horizon; the
/// divergence bound is wide, so long runs of undamped methods are timed, not cut short.
///
/// # Panics
/// If `steps == 0`.
pub fn workload_toml(graph: &str, steps: usize, trials: usize, methods: &str) -> String {
    assert!(steps > 0, "a workload needs at least one step");
    let half = (steps / 2).max(1);
    let lo = steps.saturating_sub(10).max(half).min(steps - 1);
    format!(
        r#"name = "bench"
seed = 1
trials = {trials}
steps = {steps}
dt = 0.05
divergence_bound = 1e12
[graph]
{graph}
[formation]
kind = "polygon"
[initial]
low = -0.5
high = 1.5
[attack]
agents = [2]
kind = "bias"
vector = [3.0, 3.0]
[metrics]
v_at = {half}
steady_window = [{lo}, {hi}]
auc_end = {half}
bootstrap = 10
{methods}"#,
        hi = steps - 1,
    )
}
