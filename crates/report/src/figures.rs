//! Figures of a Monte Carlo run shared by `reproduce`/`run` and the detection outputs: the
//! per-trial AUC violin and the formation error per method, faceted by method family with
//! the interquartile band over trials around each trial-mean curve.

use std::path::Path;

use anyhow::Context;
use sosh_config::spec::{HallucinationSpec, MethodSpec};
use sosh_study::MethodSummary;
use sosh_study::stats::quantile;
use sosh_study::{Experiment, TrialOutcome};

use crate::plot::{self, Bounds, Curve, Marker, Panel, PanelChart, ViolinGroup};

/// Method families: the facets of the error-curve figures and the colours of the violins.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Family {
    /// No mitigation, W-MSR and Huber.
    Baseline,
    /// Methods that read the attacked agent's true state.
    Oracle,
    /// The SOSH pipeline with the nominal or a bounded-horizon Taylor hallucination.
    BoundedPipeline,
    /// The SOSH pipeline with unbounded Taylor extrapolation.
    UnboundedPipeline,
    /// Methods written in Rust through the API.
    Custom,
}

impl Family {
    /// Every family, in facet order.
    pub const ALL: [Family; 5] = [
        Family::Baseline,
        Family::Oracle,
        Family::BoundedPipeline,
        Family::UnboundedPipeline,
        Family::Custom,
    ];

    /// The family of a method.
    pub fn of(spec: &MethodSpec) -> Family {
        match spec {
            MethodSpec::None | MethodSpec::Wmsr { .. } | MethodSpec::Huber { .. } => {
                Family::Baseline
            }
            MethodSpec::SoshOracle { .. } => Family::Oracle,
            MethodSpec::Sosh {
                hallucination,
                horizon,
                ..
            } => match hallucination {
                HallucinationSpec::Oracle => Family::Oracle,
                HallucinationSpec::Nominal => Family::BoundedPipeline,
                _ if horizon.is_some() => Family::BoundedPipeline,
                _ => Family::UnboundedPipeline,
            },
            MethodSpec::Custom { .. } => Family::Custom,
        }
    }

    /// The facet's title in the error-curve figure.
    pub fn title(self) -> &'static str {
        match self {
            Family::Baseline => "no mitigation and robust consensus",
            Family::Oracle => "oracles (read the attacked agent's true state)",
            Family::BoundedPipeline => "SOSH pipeline: nominal and bounded-horizon Taylor",
            Family::UnboundedPipeline => "SOSH pipeline: unbounded Taylor extrapolation",
            Family::Custom => "methods written in Rust through the API",
        }
    }

    /// The short name in the violins' colour key.
    pub fn key(self) -> &'static str {
        match self {
            Family::Baseline => "none, W-MSR, Huber",
            Family::Oracle => "oracles",
            Family::BoundedPipeline => "SOSH, nominal or bounded Taylor",
            Family::UnboundedPipeline => "SOSH, unbounded Taylor",
            Family::Custom => "custom methods",
        }
    }

    /// The palette slot of the family's violins.
    pub fn palette_slot(self) -> usize {
        self as usize
    }
}

/// Per step, the `(q1, q3)` of `V[k]` over the method's trials that did not diverge.
pub fn iqr_band(outcomes: &[TrialOutcome], method: usize) -> Vec<(f64, f64)> {
    let curves: Vec<&[f64]> = outcomes
        .iter()
        .filter(|o| o.method == method && !o.diverged())
        .map(|o| o.curve.as_slice())
        .collect();
    let len = curves.iter().map(|c| c.len()).max().unwrap_or(0);
    let mut column = Vec::with_capacity(curves.len());
    (0..len)
        .map(|k| {
            column.clear();
            column.extend(curves.iter().filter_map(|c| c.get(k)).copied());
            column.sort_by(f64::total_cmp);
            (quantile(&column, 0.25), quantile(&column, 0.75))
        })
        .collect()
}

/// The paper's Figure 2: per-trial AUC per method, coloured by family, with diverged trials
/// counted under their method rather than plotted.
pub fn auc_violin(
    stem: &Path,
    exp: &Experiment,
    summaries: &[MethodSummary],
) -> anyhow::Result<()> {
    let auc = format!("₀₋{}", subscript(exp.metrics.auc_end));
    let groups: Vec<ViolinGroup> = summaries
        .iter()
        .zip(&exp.config.method)
        .map(|(s, spec)| ViolinGroup {
            name: s.name.clone(),
            values: s.per_trial.iter().map(|(_, m)| m.auc).collect(),
            diverged: s.diverged,
            color: Family::of(spec).palette_slot(),
            color_label: Family::of(spec).key().to_owned(),
        })
        .collect();
    plot::violin(
        stem,
        &format!(
            "AUC{auc} of V[k] per trial ({}, {} trials)",
            exp.config.name, exp.config.trials
        ),
        "method",
        &format!("AUC{auc} = Σₖ V[k] Δt"),
        &groups,
    )
    .context("drawing the AUC violin plot")
}

/// How far outside its IQR band a trial mean must be to be marked atypical: one decade on
/// the figure's log axis.
pub const ATYPICAL_FACTOR: f64 = 10.0;

/// Per step, whether the trial mean `mean` lies more than [`ATYPICAL_FACTOR`] outside the
/// interquartile band `band` (a few trials far from the rest set it).
pub fn atypical_means(mean: &[f64], band: &[(f64, f64)]) -> Vec<bool> {
    mean.iter()
        .zip(band)
        .map(|(&m, &(q1, q3))| m > ATYPICAL_FACTOR * q3 || m * ATYPICAL_FACTOR < q1)
        .collect()
}

/// Formation error per method, one panel per method family on common log axes: the
/// trial-mean `V̄[k]` with the IQR over trials as a band, "none" repeated as a dashed
/// reference, the attack onset marked when it is after k = 0. A method keeps its palette
/// colour (its position in the config) in every figure of a run; where its mean leaves its
/// band by more than a decade the curve is dotted and its legend says so.
pub fn error_curves(
    stem: &Path,
    title: &str,
    exp: &Experiment,
    outcomes: &[TrialOutcome],
    summaries: &[MethodSummary],
) -> anyhow::Result<()> {
    let curve_of = |m: usize| -> Curve {
        let s = &summaries[m];
        let band = iqr_band(outcomes, m);
        let atypical = atypical_means(&s.mean_curve, &band);
        let mut label = s.name.clone();
        if s.diverged > 0 {
            label.push_str(&format!(" ({} diverged)", s.diverged));
        }
        if atypical.iter().any(|&a| a) {
            label.push_str(" · mean ≫ IQR");
        }
        Curve {
            band: band
                .into_iter()
                .enumerate()
                .map(|(k, (lo, hi))| (k as f64, lo, hi))
                .collect(),
            color: Some(m),
            atypical,
            ..Curve::new(label, indexed(&s.mean_curve))
        }
    };
    let none = exp
        .config
        .method
        .iter()
        .position(|m| matches!(m, MethodSpec::None));
    let mut panels: Vec<Panel> = Vec::new();
    for family in Family::ALL {
        let members: Vec<usize> = (0..summaries.len())
            .filter(|&m| Family::of(&exp.config.method[m]) == family)
            .collect();
        if members.is_empty() {
            continue;
        }
        let mut curves = Vec::new();
        if let Some(n) = none.filter(|n| !members.contains(n)) {
            curves.push(Curve {
                reference: true,
                ..Curve::new(
                    format!("{} (reference)", summaries[n].name),
                    indexed(&summaries[n].mean_curve),
                )
            });
        }
        curves.extend(members.into_iter().map(curve_of));
        panels.push(Panel {
            title: family.title().to_owned(),
            curves,
            note: "no trial survived".into(),
        });
    }
    let markers: Vec<Marker> = exp
        .attack
        .kind()
        .map(|_| exp.attack.start())
        .filter(|&k| k > 0)
        .map(|k| Marker {
            x: k as f64,
            label: format!("attack onset k = {k}"),
        })
        .into_iter()
        .collect();
    let marked = panels
        .iter()
        .flat_map(|p| &p.curves)
        .any(|c| c.atypical.iter().any(|&a| a));
    let mut subtitle =
        "lines: trial mean V̄[k] · bands: interquartile range over trials · log scale".to_owned();
    if marked {
        subtitle.push_str(" · dotted: mean > 10× outside the IQR (a few trials dominate)");
    }
    plot::panel_chart(
        stem,
        &PanelChart {
            title,
            subtitle: &subtitle,
            x_label: &format!("step k (Δt = {})", exp.config.dt),
            y_label: "V[k]",
            log_y: true,
            columns: 1,
            shared_y: true,
            markers: &markers,
            panels: &panels,
            y_bounds: Bounds::NON_NEGATIVE,
            ..PanelChart::default()
        },
    )
    .context("drawing the error curves")
}

/// `n` in Unicode subscript digits.
fn subscript(n: usize) -> String {
    n.to_string()
        .chars()
        .map(|c| char::from_u32(0x2080 + c.to_digit(10).unwrap_or(0)).unwrap_or(c))
        .collect()
}

fn indexed(curve: &[f64]) -> Vec<(f64, f64)> {
    curve
        .iter()
        .enumerate()
        .map(|(k, v)| (k as f64, *v))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn outcome(method: usize, curve: Vec<f64>, diverged: bool) -> TrialOutcome {
        TrialOutcome {
            method,
            trial: 0,
            curve,
            diverged_at: diverged.then_some(1),
            attackers: vec![],
            flags: vec![],
            detections: vec![],
            alarms: Default::default(),
        }
    }

    #[test]
    fn band_is_the_iqr_of_surviving_trials() {
        let outcomes = vec![
            outcome(0, vec![1.0, 10.0], false),
            outcome(0, vec![2.0, 20.0], false),
            outcome(0, vec![3.0, 30.0], false),
            outcome(0, vec![4.0, 40.0], false),
            outcome(0, vec![5.0, 50.0], false),
            // Another method and a diverged trial stay out of the band.
            outcome(1, vec![100.0, 100.0], false),
            outcome(0, vec![1e9], true),
        ];
        let band = iqr_band(&outcomes, 0);
        assert_eq!(band, vec![(2.0, 4.0), (20.0, 40.0)]);
        assert!(iqr_band(&outcomes, 2).is_empty());
    }

    #[test]
    fn families_split_baselines_oracles_and_pipelines() {
        let sosh = |h: HallucinationSpec, horizon: Option<usize>| MethodSpec::Sosh {
            hallucination: h,
            window: None,
            horizon,
            gamma: None,
            m: None,
            detector: None,
            hallucinate_missing: false,
            name: None,
        };
        assert_eq!(Family::of(&MethodSpec::None), Family::Baseline);
        assert_eq!(Family::of(&MethodSpec::Huber { c: 1.0 }), Family::Baseline);
        assert_eq!(
            Family::of(&MethodSpec::SoshOracle { gamma: 0.3, m: 0.5 }),
            Family::Oracle
        );
        assert_eq!(
            Family::of(&sosh(HallucinationSpec::Oracle, None)),
            Family::Oracle
        );
        assert_eq!(
            Family::of(&sosh(HallucinationSpec::Nominal, None)),
            Family::BoundedPipeline
        );
        assert_eq!(
            Family::of(&sosh(HallucinationSpec::Taylor2, Some(10))),
            Family::BoundedPipeline
        );
        assert_eq!(
            Family::of(&sosh(HallucinationSpec::Taylor2, None)),
            Family::UnboundedPipeline
        );
        assert_eq!(
            Family::of(&MethodSpec::Custom {
                name: "median".into()
            }),
            Family::Custom
        );
    }
}
