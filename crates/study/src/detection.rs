//! The detection study of an experiment with `[detection]`: its extra attack scenarios, the
//! κ sweep (ROC) with its own calibration, and per scenario and method the detection delays,
//! false alarms and the paper's metrics.
//!
//! [`DetectionStudy::run`] computes everything `sosh-report` writes for such a run; the
//! derived experiments are validated before any of them is run.

use crate::{MethodSummary, summarize};
use sosh_sim::Validate;
use sosh_sim::config::{AttackSpec, ConfigError, MethodSpec};
use sosh_sim::{Experiment, ExperimentConfig, TrialOutcome, run_all};

/// One evaluated scenario.
pub struct Scenario {
    /// Label (`<kind>_k<start>` for the main attack, `attack_free`, or the config's).
    pub label: String,
    /// Attack kind (`none` when attack-free).
    pub kind: String,
    /// Method names, in table order.
    pub names: Vec<String>,
    /// Whether each method is an oracle.
    pub oracle: Vec<bool>,
    /// Every (method, trial) outcome.
    pub outcomes: Vec<TrialOutcome>,
    /// Per-method summaries of `outcomes`.
    pub summaries: Vec<MethodSummary>,
}

/// Detection metrics of one method in one scenario.
pub struct Row {
    /// Scenario label.
    pub scenario: String,
    /// Attack kind.
    pub kind: String,
    /// Method name.
    pub method: String,
    /// Whether the method raised any alarm (it detects at all).
    pub detecting: bool,
    /// Whether the method is an oracle.
    pub oracle: bool,
    /// (trial, attacked agent, normal neighbour) pairs.
    pub pairs: usize,
    /// Pairs detected at or after the onset.
    pub detected: usize,
    /// Pairs detected within one step of the onset.
    pub within_one: usize,
    /// Mean detection delay in steps (NaN when none detected).
    pub delay_mean: f64,
    /// Median detection delay.
    pub delay_median: f64,
    /// Largest detection delay.
    pub delay_max: f64,
    /// False alarms per normal link-step.
    pub fa_link: f64,
    /// False alarms per normal agent-step (any link).
    pub fa_agent: f64,
    /// False alarms per agent-step before the onset.
    pub fa_pre_onset: f64,
    /// Trial-mean `V_100` (NaN without survivors).
    pub v100: f64,
    /// Trial-mean `V_∞`.
    pub vinf: f64,
    /// Trial-mean `AUC_0–100`.
    pub auc: f64,
    /// Diverged trials.
    pub diverged: usize,
}

/// The label of the scenario without an attack (where false alarms are counted).
pub const ATTACK_FREE: &str = "attack_free";

/// The label of a scenario with this attack.
pub fn label_of(attack: Option<&AttackSpec>) -> String {
    match attack {
        None => ATTACK_FREE.into(),
        Some(a) => format!("{}_k{}", a.kind, a.start),
    }
}

/// Summarizes one scenario's outcomes.
pub fn scenario(label: &str, exp: &Experiment, outcomes: Vec<TrialOutcome>) -> Scenario {
    let summaries = summarize(exp, &outcomes);
    Scenario {
        label: label.to_string(),
        kind: exp.attack.kind().map_or("none", |k| k.as_str()).to_string(),
        names: exp.methods.iter().map(|m| m.name()).collect(),
        oracle: exp.methods.iter().map(|m| m.is_oracle()).collect(),
        outcomes,
        summaries,
    }
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    crate::stats::quantile(v, 0.5)
}

/// Detection metrics per method of one scenario.
pub fn rows_of(s: &Scenario) -> Vec<Row> {
    s.names
        .iter()
        .enumerate()
        .map(|(m, name)| {
            let mine: Vec<&TrialOutcome> = s.outcomes.iter().filter(|o| o.method == m).collect();
            let mut counts = sosh_sim::AlarmCounts::default();
            mine.iter().for_each(|o| counts.add(&o.alarms));
            let dets: Vec<_> = mine.iter().flat_map(|o| o.detections.iter()).collect();
            let mut delays: Vec<f64> = dets
                .iter()
                .filter_map(|d| d.delay())
                .map(|d| d as f64)
                .collect();
            let sm = &s.summaries[m];
            let metric =
                |f: fn(&sosh_sim::CurveMetrics) -> f64| sm.on_mean.as_ref().map_or(f64::NAN, f);
            Row {
                scenario: s.label.clone(),
                kind: s.kind.clone(),
                method: name.clone(),
                detecting: counts.agent_steps > 0,
                oracle: s.oracle[m],
                pairs: dets.len(),
                detected: delays.len(),
                within_one: delays.iter().filter(|&&d| d <= 1.0).count(),
                delay_mean: if delays.is_empty() {
                    f64::NAN
                } else {
                    delays.iter().sum::<f64>() / delays.len() as f64
                },
                delay_max: delays.iter().copied().fold(f64::NAN, f64::max),
                delay_median: median(&mut delays),
                fa_link: counts.per_link_step(),
                fa_agent: counts.per_agent_step(),
                fa_pre_onset: counts.pre_onset_per_agent_step(),
                v100: metric(|c| c.v_at),
                vinf: metric(|c| c.v_inf),
                auc: metric(|c| c.auc),
                diverged: sm.diverged,
            }
        })
        .collect()
}

/// Attack-free false alarms or detection delays of one κ-sweep run.
pub struct AlarmsOrDelays {
    /// False alarms per normal link-step.
    pub fa_link: f64,
    /// False alarms per normal agent-step.
    pub fa_agent: f64,
    /// Attacked pairs.
    pub pairs: usize,
    /// Pairs detected.
    pub detected: usize,
    /// Mean detection delay in steps.
    pub delay_mean: f64,
    /// Largest detection delay.
    pub delay_max: f64,
}

/// Alarms and delays of one κ-sweep run.
pub fn roc_point(o: &[TrialOutcome]) -> AlarmsOrDelays {
    let mut counts = sosh_sim::AlarmCounts::default();
    o.iter().for_each(|t| counts.add(&t.alarms));
    let delays: Vec<f64> = o
        .iter()
        .flat_map(|t| t.detections.iter())
        .filter_map(|d| d.delay())
        .map(|d| d as f64)
        .collect();
    AlarmsOrDelays {
        fa_link: counts.per_link_step(),
        fa_agent: counts.per_agent_step(),
        pairs: o.iter().map(|t| t.detections.len()).sum(),
        detected: delays.len(),
        delay_mean: if delays.is_empty() {
            f64::NAN
        } else {
            delays.iter().sum::<f64>() / delays.len() as f64
        },
        delay_max: delays.iter().copied().fold(f64::NAN, f64::max),
    }
}

/// Everything the detection outputs are made of.
pub struct DetectionStudy {
    /// The main scenario (the experiment's own attack) first, then `detection.scenario`.
    pub scenarios: Vec<Scenario>,
    /// The experiment of each scenario after the first, in order.
    pub scenario_experiments: Vec<Experiment>,
    /// Detection metrics per scenario and method.
    pub rows: Vec<Row>,
    /// The κ sweep: (κ, scenario label, alarms or delays) per run.
    pub roc: Vec<(f64, String, AlarmsOrDelays)>,
    /// The method the κ sweep runs (the first detecting, non-oracle method).
    pub roc_method: Option<usize>,
    /// The attack-free calibration of the κ sweep's in-sample rates.
    pub calibration: Option<sosh_detect::Calibration>,
}

impl DetectionStudy {
    /// Runs the study of `exp`, whose main scenario's outcomes are `outcomes`; `None` when
    /// the experiment has no detection. `progress` is called with each scenario's label.
    ///
    /// # Errors
    /// A derived scenario or κ-sweep experiment that does not validate, with its key.
    pub fn run(
        exp: &Experiment,
        outcomes: &[TrialOutcome],
        progress: &dyn Fn(&str),
    ) -> Result<Option<DetectionStudy>, ConfigError> {
        let (Some(info), Some(spec)) = (&exp.detection, &exp.config.detection) else {
            return Ok(None);
        };
        let thresholds = info
            .setup
            .thresholds
            .as_deref()
            .ok_or_else(|| ConfigError::new("detection.thresholds", "not calibrated"))?
            .clone();
        // Build (validate) every derived experiment before running or writing anything.
        let derive = |attack: Option<AttackSpec>, kappa: f64, methods: Option<Vec<MethodSpec>>| {
            let mut cfg: ExperimentConfig = exp.config.clone();
            cfg.attack = attack;
            let d = cfg.detection.as_mut().expect("has detection");
            d.kappa = kappa;
            d.scenario.clear();
            d.kappa_sweep.clear();
            if let Some(m) = methods {
                cfg.method = m;
            }
            cfg.validate_with_thresholds(Some(thresholds.clone()))
        };
        let mut extra = Vec::new();
        for (q, sc) in spec.scenario.iter().enumerate() {
            let e = derive(sc.attack.clone(), spec.kappa, None)
                .map_err(|e| e.within(&format!("detection.scenario[{q}]")))?;
            extra.push((sc.label.clone(), sc.attack.clone(), e));
        }
        let roc_method = outcomes
            .iter()
            .find(|o| o.alarms.agent_steps > 0 && !exp.methods[o.method].is_oracle())
            .map(|o| o.method);
        let mut roc_exps = Vec::new();
        if let Some(m) = roc_method {
            let method = vec![exp.config.method[m].clone()];
            let mut attacks: Vec<(String, Option<AttackSpec>)> = vec![(
                label_of(exp.config.attack.as_ref()),
                exp.config.attack.clone(),
            )];
            attacks.extend(
                spec.scenario
                    .iter()
                    .map(|s| (s.label.clone(), s.attack.clone())),
            );
            if !attacks.iter().any(|(_, a)| a.is_none()) {
                attacks.push((ATTACK_FREE.into(), None));
            }
            for &kappa in &spec.kappa_sweep {
                for (label, attack) in &attacks {
                    let e = derive(attack.clone(), kappa, Some(method.clone())).map_err(|e| {
                        ConfigError::with_kind(
                            format!("detection.kappa_sweep ({kappa}): {}", e.key),
                            e.kind,
                        )
                    })?;
                    roc_exps.push((kappa, label.clone(), e));
                }
            }
        }

        let main_label = label_of(exp.config.attack.as_ref());
        let mut scenarios = vec![scenario(&main_label, exp, outcomes.to_vec())];
        for (label, _, e) in &extra {
            progress(label);
            let o = run_all(e, &|| {});
            scenarios.push(scenario(label, e, o));
        }
        let rows: Vec<Row> = scenarios.iter().flat_map(rows_of).collect();

        // κ sweep.
        let mut roc: Vec<(f64, String, AlarmsOrDelays)> = Vec::new();
        for (kappa, label, e) in &roc_exps {
            let o = run_all(e, &|| {});
            roc.push((*kappa, label.clone(), roc_point(&o)));
        }
        let predictor = spec.predictor()?;
        let cal = (!spec.kappa_sweep.is_empty()).then(|| {
            sosh_sim::calibrate(
                exp,
                &predictor,
                spec.warm_up_for(&predictor),
                spec.calibration_trials,
            )
        });

        Ok(Some(DetectionStudy {
            scenarios,
            scenario_experiments: extra.into_iter().map(|(_, _, e)| e).collect(),
            rows,
            roc,
            roc_method,
            calibration: cal,
        }))
    }
}
