//! The benchmarks' workload configs validate into experiments for any horizon.

use sosh_config::{ExperimentConfig, workload_toml};
use sosh_sim::Validate;

#[test]
fn workloads_are_valid_configs_for_any_horizon() {
    for steps in [1, 2, 20, 200] {
        let text = workload_toml(
            "kind = \"circulant\"\nn = 12\nk = 2",
            steps,
            3,
            "[[method]]\nkind = \"none\"\n",
        );
        let exp = ExperimentConfig::from_toml_str(&text)
            .and_then(ExperimentConfig::validate)
            .unwrap_or_else(|e| panic!("steps = {steps}: {e}"));
        assert_eq!((exp.config.steps, exp.config.trials), (steps, 3));
    }
}
