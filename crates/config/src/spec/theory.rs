//! `[theory]` of a stability sweep as written in TOML: the parameters of the attacked theory
//! dynamics that are not part of the experiment schema.

use serde::Deserialize;

use super::{ConfigError, ExperimentConfig, MethodSpec};

/// Parameters of the attacked theory dynamics that are not part of the experiment schema:
/// the `[theory]` table of a stability sweep, where `gamma` and `m` default to those of the
/// base config's first `sosh_oracle` method (0.3 and 0.5 without one).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(transform = gamma_and_m_from_the_base)]
pub struct Theory {
    /// Linear gain γ of the hallucination f(x) = γx + Δ(x).
    #[schemars(
        range(min = 0),
        extend("x-symbol" = "γ", "x-default" = "the base's first sosh_oracle γ, else 0.3")
    )]
    pub gamma: f64,
    /// Curvature bound M of Δ, ‖Δ(x)‖ ≤ (M/2)‖x‖².
    #[schemars(
        range(min = 0),
        extend("x-symbol" = "M", "x-default" = "the base's first sosh_oracle M, else 0.5")
    )]
    pub m: f64,
    /// Lyapunov scale α of the certificate `γ² < α/λ_max(Q_e)`.
    #[serde(default = "default_alpha")]
    #[schemars(extend("exclusiveMinimum" = 0, "x-symbol" = "α"))]
    pub alpha: f64,
    /// If set, Δt = dt_fraction · 2/λ_max(L) replaces the config's dt.
    #[serde(default)]
    #[schemars(extend("exclusiveMinimum" = 0, "x-default" = "the config's dt", "x-unit" = "fraction of 2/λ_max(L)"))]
    pub dt_fraction: Option<f64>,
    /// `‖z[0]‖` of the simulated decay (z = X − p, the deviation from the formation).
    #[serde(default = "default_initial_norm")]
    #[schemars(extend("exclusiveMinimum" = 0, "x-unit" = "state units"))]
    pub initial_norm: f64,
    /// Steps of the simulated decay (its rate is fitted on the second half).
    #[serde(default = "default_steps")]
    #[schemars(range(min = 2, max = 10_000_000), extend("x-unit" = "steps"))]
    pub steps: usize,
    /// Seed of the initial direction.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// ‖z‖ above this counts as diverged (keep it O(1): beyond it Δ dominates and the fitted
    /// rate no longer measures the local dynamics).
    #[serde(default = "default_divergence_norm")]
    #[schemars(extend("exclusiveMinimum" = 0, "x-unit" = "state units"))]
    pub divergence_norm: f64,
}

fn default_alpha() -> f64 {
    1.0
}

fn default_initial_norm() -> f64 {
    1e-3
}

fn default_divergence_norm() -> f64 {
    1.0
}

fn default_steps() -> usize {
    2000
}

fn default_seed() -> u64 {
    1
}

impl Theory {
    /// γ and M from the first `sosh_oracle` method of `cfg` (0.3 and 0.5 if there is none).
    pub fn from_config(cfg: &ExperimentConfig) -> Theory {
        let (gamma, m) = cfg
            .method
            .iter()
            .find_map(|m| match m {
                MethodSpec::SoshOracle { gamma, m } => Some((*gamma, *m)),
                _ => None,
            })
            .unwrap_or((0.3, 0.5));
        Theory {
            gamma,
            m,
            alpha: default_alpha(),
            dt_fraction: None,
            initial_norm: default_initial_norm(),
            steps: default_steps(),
            seed: default_seed(),
            divergence_norm: default_divergence_norm(),
        }
    }

    /// Whether this γ lies strictly below `bound` (a certificate γ_cert or a loop's bound):
    /// the verdict "certified" (`None` where there is no bound).
    pub fn certified_by(&self, bound: Option<f64>) -> Option<bool> {
        bound.map(|g| self.gamma < g)
    }

    /// Checks the domains, naming the offending key under `prefix`.
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        let bad = |name: &str, what: &str, v: String| {
            Err(ConfigError::new(
                format!("{prefix}.{name}"),
                format!("{what}, got {v}"),
            ))
        };
        for (name, v) in [("gamma", self.gamma), ("m", self.m)] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(name, "must be finite and >= 0", v.to_string());
            }
        }
        if !(self.alpha.is_finite() && self.alpha > 0.0) {
            return bad("alpha", "must be finite and > 0", self.alpha.to_string());
        }
        if !(self.initial_norm.is_finite() && self.initial_norm > 0.0) {
            return bad(
                "initial_norm",
                "must be finite and > 0",
                self.initial_norm.to_string(),
            );
        }
        if !(self.divergence_norm.is_finite() && self.divergence_norm > 0.0) {
            return bad(
                "divergence_norm",
                "must be finite and > 0",
                self.divergence_norm.to_string(),
            );
        }
        if self.steps < 2 {
            return bad("steps", "must be >= 2", self.steps.to_string());
        }
        // The simulated decay costs one dense step per step; a typo must not hang.
        if self.steps > MAX_THEORY_STEPS {
            return bad(
                "steps",
                &format!("must be <= {MAX_THEORY_STEPS}"),
                self.steps.to_string(),
            );
        }
        if let Some(f) = self.dt_fraction
            && !(f.is_finite() && f > 0.0)
        {
            return bad("dt_fraction", "must be finite and > 0", f.to_string());
        }
        Ok(())
    }
}

/// `[theory]` of a stability sweep: `gamma` and `m` default to the base config's (the
/// sweep fills them in before [`Theory`] is read), so they are not required.
pub fn gamma_and_m_from_the_base(schema: &mut schemars::Schema) {
    if let Some(serde_json::Value::Array(required)) = schema.get_mut("required") {
        required.retain(|k| k != "gamma" && k != "m");
        if required.is_empty() {
            schema.remove("required");
        }
    }
}

/// Largest `theory.steps` of the simulated decay.
const MAX_THEORY_STEPS: usize = 10_000_000;
