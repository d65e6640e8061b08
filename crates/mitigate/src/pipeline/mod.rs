//! The full SOSH pipeline: detect → disconnect → hallucinate → control (paper, "Response
//! Mechanism"), run by every agent on what it receives.
//!
//! At step `k` agent `i`
//!
//! 1. predicts each neighbour's broadcast `x̂_j[k]` with its [`Predictor`] from the values it
//!    held for `j` (and, for the nominal model, for `j`'s in-neighbours that it hears) at `k − 1`;
//! 2. forms the residuals `r_ij = ‖y_j[k] − x̂_j[k]‖` (eq. residual) and, once warmed up,
//!    tests the trusted links with its [`Detector`](sosh_detect::Detector) (eq. residual_detect);
//! 3. disconnects every flagged `j` and from then on uses a hallucinated value `h_j[k]`,
//!    advanced every step by the [`Hallucination`] model;
//! 4. applies the consensus input `u_i = Σ_j (x_i − b_j − d_ij)` with `b_j = y_j` for trusted
//!    and `b_j = h_j` for disconnected neighbours.
//!
//! Disconnection latches unless a reconnection policy is set: after `m` consecutive steps in
//! which `j`'s broadcasts agree with the prediction again (`r_ij ≤ δ_ij`), `j` is trusted again.
//! While `j` is disconnected its residual is computed from its own received broadcasts (and
//! `i`'s held values of the others), so a false alarm on an honest neighbour heals, while a
//! biased broadcast stays inconsistent with the nominal model (its consensus term carries the
//! bias). A Taylor predictor only sees changes, so with it a constant bias reconnects soon
//! after onset; reconnection is meant for the nominal predictor.
//!
//! Only [`Hallucination::Oracle`] (the paper's `f(x) = γx + Δ(x)`, eq. fsecond, on `j`'s true
//! state) reads the ground truth, and its rules are [`OracleRule`]s.

mod core;
mod hallucination;
#[cfg(test)]
mod tests;

pub use hallucination::Hallucination;

use std::sync::Arc;

use sosh_detect::Predictor;

use self::core::PipelineCore;
use crate::detection::DetectionSetup;
use crate::error::MitigationError;
use crate::kernel::Kernel;
use crate::method::Mitigation;
use crate::rule::{AgentContext, AgentRule, LinkStatus, LocalRule, OracleRule};
use crate::sosh_oracle::SoshOracle;
use crate::view::{AgentView, Truth};

/// The SOSH pipeline as a [`Mitigation`]: one detector + hallucination model per agent.
#[derive(Debug, Clone)]
pub struct SoshPipeline {
    name: String,
    detection: Arc<DetectionSetup>,
    hallucination: Hallucination,
    hallucinate_missing: bool,
}

impl SoshPipeline {
    /// The pipeline named `sosh_<hallucination>` (or `name`).
    pub fn new(
        detection: Arc<DetectionSetup>,
        hallucination: Hallucination,
        name: Option<String>,
    ) -> Result<Self, MitigationError> {
        detection.validate()?;
        if let Hallucination::Oracle { gamma, m } = hallucination {
            SoshOracle::new(gamma, m)?;
        }
        let name = name.unwrap_or_else(|| format!("sosh_{}", hallucination.name()));
        Ok(Self {
            name,
            detection,
            hallucination,
            hallucinate_missing: false,
        })
    }

    /// With `on`, a trusted link on which nothing arrived and whose last value the network
    /// holds ([`Arrival::Held`](crate::Arrival::Held)) is controlled on the hallucination, as
    /// a flagged one is, instead of on the held value. The detector is not involved: the
    /// link is still trusted and is tested again when a message arrives. The stand-in also
    /// becomes the predictor's base for the link, so the first message after a gap is tested
    /// against a prediction of the present, not of the step after the last message that
    /// arrived. A pipeline with it runs through its rules (it has no kernel).
    pub fn hallucinating_missing(mut self, on: bool) -> Self {
        self.hallucinate_missing = on;
        self
    }

    /// Whether held links are hallucinated (see [`SoshPipeline::hallucinating_missing`]).
    pub fn hallucinates_missing(&self) -> bool {
        self.hallucinate_missing
    }

    /// The detection settings.
    pub fn detection(&self) -> &DetectionSetup {
        &self.detection
    }

    /// The hallucination model.
    pub fn hallucination(&self) -> &Hallucination {
        &self.hallucination
    }
}

impl Mitigation for SoshPipeline {
    fn name(&self) -> String {
        self.name.clone()
    }
    fn is_oracle(&self) -> bool {
        matches!(self.hallucination, Hallucination::Oracle { .. })
    }
    fn kernel(&self) -> Option<Kernel> {
        if self.hallucinate_missing {
            return None;
        }
        let oracle = match (&self.detection.predictor, &self.hallucination) {
            (Predictor::Nominal, Hallucination::Nominal) => None,
            (Predictor::Nominal, Hallucination::Oracle { gamma, m }) => Some((*gamma, *m)),
            _ => return None,
        };
        Some(Kernel::Pipeline {
            detection: self.detection.clone(),
            oracle,
        })
    }
    fn agent_rule(&self, ctx: &AgentContext<'_>) -> AgentRule {
        let mut core = PipelineCore::new(ctx, &self.detection, self.hallucination.clone());
        core.hallucinate_missing = self.hallucinate_missing;
        if self.is_oracle() {
            AgentRule::Oracle(Box::new(OraclePipelineRule(core)))
        } else {
            AgentRule::Local(Box::new(PipelineRule(core)))
        }
    }
}

/// The pipeline with a non-oracle hallucination model: uses only the agent's view.
#[derive(Debug, Clone)]
struct PipelineRule(PipelineCore);

impl LocalRule for PipelineRule {
    fn control(&mut self, view: &AgentView<'_>, u: &mut [f64]) {
        self.0.step(view, None, u);
    }
    fn flagged(&self) -> &[usize] {
        &self.0.flagged_list
    }
    fn links(&self) -> &[LinkStatus] {
        &self.0.status
    }
    fn used(&self) -> &[f64] {
        &self.0.held
    }
}

/// The pipeline with the oracle hallucination `f(x_j)` on true states.
#[derive(Debug, Clone)]
struct OraclePipelineRule(PipelineCore);

impl OracleRule for OraclePipelineRule {
    fn control(&mut self, view: &AgentView<'_>, truth: &Truth<'_>, u: &mut [f64]) {
        self.0.step(view, Some(truth), u);
    }
    fn links(&self) -> &[LinkStatus] {
        &self.0.status
    }
    fn used(&self) -> &[f64] {
        &self.0.held
    }
}
