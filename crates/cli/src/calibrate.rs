//! `sosh calibrate <config> --out <file>`: residual thresholds `δ = r̄ + κσ` per link
//! and per agent from attack-free Monte Carlo runs of the config's own scenario (paper,
//! "Threshold Selection"), written as a readable TOML file that a config names with
//! `[detection] thresholds = "<file>"`.

use sosh_sim::{Resources, Validate};
use std::path::PathBuf;

use sosh_report::export::{StagedFile, UsageError};
use sosh_sim::config::MethodSpec;
use sosh_sim::{ConfigError, ExperimentConfig, ThresholdsFile};

/// How every thresholds file sosh writes begins: an existing `--out` is replaced only if it
/// does too (a file of this kind that sosh wrote).
const HEADER: &str = "# Residual thresholds δ = max(mean + κ·std, floor)";

/// Arguments of `sosh calibrate`.
#[derive(Debug, clap::Args)]
pub struct CalibrateArgs {
    /// Config file (needs a `[detection]` section).
    config: PathBuf,
    /// Thresholds file to write.
    #[arg(long)]
    out: PathBuf,
    /// Attack-free trials [default: detection.calibration_trials].
    #[arg(long)]
    trials: Option<usize>,
    /// κ of the `delta` columns and of the reported in-sample rates [default: detection.kappa].
    #[arg(long)]
    kappa: Option<f64>,
}

/// Runs the subcommand.
pub fn run(args: CalibrateArgs) -> anyhow::Result<()> {
    let mut config = ExperimentConfig::load(&args.config)?;
    let spec = config.detection.take().ok_or_else(|| {
        ConfigError::new(
            "detection",
            "calibration needs a [detection] section (see configs/detect.toml)",
        )
    })?;
    let predictor = spec.predictor()?;
    let warm_up = spec.warm_up_for(&predictor);
    let trials = args.trials.unwrap_or(spec.calibration_trials);
    let kappa = args.kappa.unwrap_or(spec.kappa);
    if trials == 0 {
        return Err(UsageError("--trials: must be >= 1".into()).into());
    }
    if !(kappa.is_finite() && kappa >= 0.0) {
        return Err(UsageError("--kappa: must be finite and >= 0".into()).into());
    }
    // The target is checked and locked before anything is simulated.
    let target = StagedFile::create(&args.out, HEADER, &[&args.config])?;
    // The scenario without attack or methods: calibration runs its own monitoring rule.
    config.attack = None;
    config.method = vec![MethodSpec::None];
    // The calibration's size is checked like a run's before anything is simulated.
    let mut probe = config.clone();
    probe.detection = Some(sosh_sim::config::DetectionSpec {
        calibration_trials: trials,
        thresholds: "inline".into(),
        ..spec.clone()
    });
    probe.check_resources(&sosh_sim::config::Limits::current())?;
    let name = config.name.clone();
    let exp = config.validate()?;
    let cal = sosh_sim::calibrate(&exp, &predictor, warm_up, trials);
    let file = ThresholdsFile::new(&name, &cal, trials, kappa, spec.floor);
    target.commit(&file.to_toml())?;
    let r = cal.false_alarm_rates(kappa, spec.floor);
    let (lo, hi) = file.link_delta_range();
    if crate::output::json() {
        let v = serde_json::json!({
            "command": "calibrate",
            "out": args.out.display().to_string(),
            "experiment": name,
            "links": file.link.len(),
            "predictor": predictor.name(),
            "warm_up": warm_up,
            "trials": trials,
            "kappa": kappa,
            "delta_min": lo,
            "delta_max": hi,
            "in_sample": {
                "per_link_step": r.per_link_step,
                "link_steps": r.link_steps,
                "per_agent_step": r.per_agent_step,
                "agent_sum_per_agent_step": r.agent_sum_per_agent_step,
            },
        });
        return crate::output::say_json(&v);
    }
    crate::say!(
        "calibrated {} links of {name} ({} predictor, warm-up {warm_up}, {trials} attack-free trials)",
        file.link.len(),
        predictor.name()
    );
    crate::say!("link thresholds at kappa = {kappa}: delta in [{lo:.6}, {hi:.6}]");
    crate::say!(
        "in-sample false alarms at kappa = {kappa}: {:.6} per link-step ({} link-steps), {:.6} per agent-step (any link), {:.6} per agent-step (r_i > delta_i)",
        r.per_link_step,
        r.link_steps,
        r.per_agent_step,
        r.agent_sum_per_agent_step
    );
    crate::say!("wrote {}", args.out.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A written thresholds file begins with the header that lets the next calibration
    /// replace it.
    #[test]
    fn thresholds_files_begin_with_the_header() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let committed = std::fs::read_to_string(root.join("results/thresholds/detect.toml"))
            .expect("committed thresholds");
        assert!(committed.starts_with(HEADER));
    }
}
