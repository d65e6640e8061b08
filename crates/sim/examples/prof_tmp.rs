//! temporary
use sosh_sim::{ExperimentConfig, Parallelism, run_trial_with};
fn main() {
    let m = std::env::args().nth(1).unwrap();
    let method = match m.as_str() {
        "none" => "[[method]]\nkind = \"none\"",
        "huber" => "[[method]]\nkind = \"huber\"\nc = 1.0",
        "wmsr" => "[[method]]\nkind = \"wmsr\"\nf = 1",
        _ => {
            "[detection]\npredictor = \"nominal\"\nthresholds = \"inline\"\ncalibration_trials = 1\nwarm_up = 1\n[[method]]\nkind = \"sosh\"\nhallucination = \"nominal\""
        }
    };
    let text = format!(
        "name = \"b\"\nseed = 1\ntrials = 1\nsteps = 20\ndt = 0.05\ndivergence_bound = 1e12\n[graph]\nkind = \"circulant\"\nn = 10000\nk = 5\n[formation]\nkind = \"polygon\"\n[initial]\nlow = -0.5\nhigh = 1.5\n[attack]\nagents = [2]\nkind = \"bias\"\nvector = [3.0, 3.0]\n[metrics]\nv_at = 10\nsteady_window = [10, 19]\nauc_end = 10\nbootstrap = 10\n{method}\n"
    );
    let exp = ExperimentConfig::from_toml_str(&text)
        .unwrap()
        .validate()
        .unwrap();
    let mut s = 0.0;
    for _ in 0..5 {
        s += run_trial_with(&exp, 0, 0, Parallelism::Serial).curve[10];
    }
    println!("{s}");
}
