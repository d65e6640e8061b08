//! `[dynamics]` as written in TOML: single or double integrators.

use serde::{Deserialize, Serialize};

/// `[dynamics]` as written in TOML.
#[derive(Debug, Clone, PartialEq, Default, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DynamicsSpec {
    /// The agents' model.
    #[serde(default)]
    pub kind: DynamicsKindSpec,
    /// Velocity damping gain of double integrators.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(extend("exclusiveMinimum" = 0, "x-symbol" = "k_v"))]
    pub k_v: Option<f64>,
}

/// `dynamics.kind`.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum DynamicsKindSpec {
    /// `x[k+1] = x[k] − Δt u[k]` (the paper's).
    #[default]
    Single,
    /// Position and velocity; `u` is an acceleration, damped by `k_v`.
    Double,
}

impl DynamicsSpec {
    /// Whether this is the paper's single integrator (the section can be left out).
    pub fn is_single(&self) -> bool {
        *self == DynamicsSpec::default()
    }
}
