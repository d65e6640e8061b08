//! One experiment's run as typed results: every method's trials, their summaries, the
//! detection study and the recorded trajectories, which is everything `sosh run` writes,
//! computed before any file is written.

use crate::{MethodSummary, summarize};
use sosh_sim::{ConfigError, Experiment, Trajectory, TrialOutcome, record_trajectory, run_all};

use crate::detection::DetectionStudy;

/// What a run of an experiment computes; sosh-report writes it.
pub struct RunResults {
    /// Every (method, trial), in [`run_all`] order.
    pub outcomes: Vec<TrialOutcome>,
    /// Per method, the paper's metrics and their intervals ([`summarize`]).
    pub summaries: Vec<MethodSummary>,
    /// The detection study, when the experiment has `[detection]`.
    pub detection: Option<DetectionStudy>,
    /// The `[trajectories]` recorded (trial-major, every method per trial); empty when the
    /// experiment records none or they were not asked for.
    pub trajectories: Vec<Trajectory>,
}

impl RunResults {
    /// The results of `exp` whose trials have run (`outcomes`, in [`run_all`] order): the
    /// summaries, the detection study (its scenarios and κ sweep run here) and, when
    /// `trajectories`, the experiment's `[trajectories]` recorded.
    ///
    /// # Errors
    /// A derived detection experiment that does not validate, or a recorded trial that is not
    /// run; the error names the key.
    pub fn of(
        exp: &Experiment,
        outcomes: Vec<TrialOutcome>,
        trajectories: bool,
    ) -> Result<RunResults, ConfigError> {
        let summaries = summarize(exp, &outcomes);
        let detection = DetectionStudy::run(exp, &outcomes, &|_| {})?;
        let trajectories = if trajectories {
            record(exp)?
        } else {
            Vec::new()
        };
        Ok(RunResults {
            outcomes,
            summaries,
            detection,
            trajectories,
        })
    }

    /// Runs every method of `exp` on every trial (`progress` called per trial, on the rayon
    /// pool) and computes the rest as [`RunResults::of`].
    ///
    /// # Errors
    /// As [`RunResults::of`].
    pub fn run(
        exp: &Experiment,
        trajectories: bool,
        progress: &(dyn Fn() + Sync),
    ) -> Result<RunResults, ConfigError> {
        RunResults::of(exp, run_all(exp, progress), trajectories)
    }
}

/// The experiment's `[trajectories]`: per recorded trial, every method in order.
fn record(exp: &Experiment) -> Result<Vec<Trajectory>, ConfigError> {
    let Some(rec) = exp.trajectories.as_ref() else {
        return Ok(Vec::new());
    };
    if rec.stride == 0 {
        return Err(ConfigError::new(
            "trajectories.stride",
            "must be at least 1",
        ));
    }
    if let Some(&t) = rec.trials.iter().find(|&&t| t >= exp.config.trials) {
        return Err(ConfigError::new(
            "trajectories.trials",
            format!(
                "trial {t} is not run (the experiment has {} trials)",
                exp.config.trials
            ),
        ));
    }
    let mut out = Vec::new();
    for &trial in &rec.trials {
        for method in 0..exp.methods.len() {
            out.push(record_trajectory(exp, method, trial, rec.stride));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use sosh_sim::ExperimentConfig;
    use sosh_sim::Validate;
    use sosh_sim::config::TrajectoriesSpec;

    /// The paper's setup with three trials, recording `trials` every 20 steps.
    fn paper(trials: Vec<usize>) -> Experiment {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let mut config = ExperimentConfig::load(&root.join("configs/paper.toml")).unwrap();
        config.trials = 3;
        config.trajectories = Some(TrajectoriesSpec { stride: 20, trials });
        config.validate().unwrap()
    }

    /// The results hold the run's outcomes and summaries, and the recorded trajectories are
    /// the recorder's for every (trial, method), trial-major; a recorded trial that is not
    /// run is refused with its key.
    #[test]
    fn results_record_the_asked_trajectories_in_order() {
        let exp = paper(vec![2, 0]);
        let results = RunResults::run(&exp, true, &|| {}).unwrap();
        let m = exp.methods.len();
        assert_eq!(results.outcomes.len(), 3 * m);
        assert_eq!(results.summaries.len(), m);
        assert!(results.detection.is_none());
        let order: Vec<(usize, usize)> = results
            .trajectories
            .iter()
            .map(|t| (t.trial, t.method))
            .collect();
        let expected: Vec<(usize, usize)> = [2, 0]
            .into_iter()
            .flat_map(|t| (0..m).map(move |k| (t, k)))
            .collect();
        assert_eq!(order, expected);
        let again = record_trajectory(&exp, 1, 2, 20);
        assert_eq!(results.trajectories[1], again);
        assert!(
            RunResults::run(&exp, false, &|| {})
                .unwrap()
                .trajectories
                .is_empty()
        );

        let mut bad = exp;
        bad.trajectories.as_mut().unwrap().trials = vec![3];
        let e = RunResults::of(&bad, Vec::new(), true).err().unwrap();
        assert_eq!(e.key, "trajectories.trials");
    }
}
