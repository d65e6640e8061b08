//! `[formation]` and `[initial]`: the desired positions and the initial states.

use super::*;

/// `[formation]`: the desired formation, positions `p_i` (one per agent of the graph) whose
/// differences are the desired displacements `d_ij = p_i − p_j`; `kind` selects the shape.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum FormationSpec {
    /// Regular polygon in the plane (state dimension 2), `p_i = radius · (cos 2πi/N,
    /// sin 2πi/N)`: agent 0 at angle 0, the centroid at the origin (the paper's pentagon).
    Polygon {
        /// Circumradius.
        #[serde(default = "one")]
        #[schemars(extend("x-unit" = "state units"))]
        radius: f64,
    },
    /// Agents evenly spaced on the first axis, `p_i = (i·spacing, 0, …, 0)`.
    Line {
        /// Distance between neighbouring positions.
        #[serde(default = "one")]
        #[schemars(extend("x-unit" = "state units"))]
        spacing: f64,
        /// State dimension.
        #[serde(default = "two")]
        #[schemars(range(min = 1), extend("x-symbol" = "n"))]
        dim: usize,
    },
    /// Rectangular lattice in the plane (state dimension 2): agent `r·cols + c` at
    /// `(c·spacing, r·spacing)`, matching the numbering of `kind = "grid"` graphs;
    /// `rows · cols` must equal the number of agents.
    Grid {
        /// Rows.
        #[schemars(range(min = 1))]
        rows: usize,
        /// Columns.
        #[schemars(range(min = 1))]
        cols: usize,
        /// Distance between neighbouring positions.
        #[serde(default = "one")]
        #[schemars(extend("x-unit" = "state units"))]
        spacing: f64,
    },
    /// Explicit positions, one row per agent; the state dimension is the length of the rows
    /// (at least 1, the same for every row).
    Positions {
        /// Positions `p_i`, one row per agent of the graph.
        #[schemars(
            length(min = 1),
            inner(length(min = 1)),
            extend("x-symbol" = "p_i", "x-unit" = "state units")
        )]
        positions: Vec<Vec<f64>>,
    },
}

pub(super) fn one() -> f64 {
    1.0
}
pub(super) fn two() -> usize {
    2
}

impl FormationSpec {
    /// Builds the formation for `n_agents` agents.
    pub fn build(&self, n_agents: usize) -> Result<Formation, ConfigError> {
        let f = match self {
            FormationSpec::Polygon { radius } => Formation::regular_polygon(n_agents, *radius),
            FormationSpec::Line { spacing, dim } => Formation::line(n_agents, *spacing, *dim),
            FormationSpec::Grid {
                rows,
                cols,
                spacing,
            } => Formation::grid(*rows, *cols, *spacing),
            FormationSpec::Positions { positions } => Formation::from_positions(positions.clone()),
        }
        .map_err(|e| ConfigError::with_kind("formation", ConfigErrorKind::Formation(e)))?;
        if f.n_agents() != n_agents {
            return Err(ConfigError::new(
                "formation",
                format!(
                    "has {} agents but the graph has {n_agents} nodes",
                    f.n_agents()
                ),
            ));
        }
        Ok(f)
    }
}

/// `[initial]`: initial states, either `x_i[0] ~ U([low, high]^n)` drawn per trial or given
/// explicitly (`states`, one row per agent, the same in every trial): `low` and `high`
/// together, or `states` alone.
#[derive(Debug, Clone, PartialEq, Default, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(extend("oneOf" = [{ "required": ["low", "high"] }, { "required": ["states"] }]))]
pub struct InitialSpec {
    /// Lower corner of the box, the same for every coordinate (at most `high`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(extend("x-unit" = "state units"))]
    pub low: Option<f64>,
    /// Upper corner of the box, the same for every coordinate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(extend("x-unit" = "state units"))]
    pub high: Option<f64>,
    /// Explicit initial states `x_i[0]`, one row per agent, each with as many coordinates
    /// as the formation's dimension.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(extend("x-symbol" = "x_i[0]", "x-unit" = "state units"))]
    pub states: Option<Vec<Vec<f64>>>,
}

impl InitialSpec {
    /// States drawn uniformly from the box `[low, high]^n` in every trial.
    pub fn uniform(low: f64, high: f64) -> InitialSpec {
        InitialSpec {
            low: Some(low),
            high: Some(high),
            states: None,
        }
    }

    /// The same explicit states `x_i[0]` (one row per agent) in every trial.
    pub fn states(states: Vec<Vec<f64>>) -> InitialSpec {
        InitialSpec {
            low: None,
            high: None,
            states: Some(states),
        }
    }

    /// Checks the spec against the formation's shape and builds it.
    pub fn build(&self, n_agents: usize, dim: usize) -> Result<InitialStates, ConfigError> {
        match (self.low, self.high, &self.states) {
            (Some(low), Some(high), None) => {
                if !(low.is_finite() && high.is_finite() && low <= high) {
                    return Err(ConfigError::new(
                        "initial",
                        format!(
                            "needs finite low <= high, got low = {}, high = {}",
                            shown_number(low),
                            shown_number(high)
                        ),
                    ));
                }
                Ok(InitialStates::Uniform { low, high })
            }
            (None, None, Some(rows)) => {
                if rows.len() != n_agents {
                    return Err(ConfigError::new(
                        "initial.states",
                        format!("needs one row per agent ({n_agents}), got {}", rows.len()),
                    ));
                }
                let mut flat = Vec::with_capacity(n_agents * dim);
                for (i, row) in rows.iter().enumerate() {
                    if row.len() != dim {
                        return Err(ConfigError::new(
                            format!("initial.states[{i}]"),
                            format!(
                                "needs {dim} coordinates (the formation's dimension), got {}",
                                row.len()
                            ),
                        ));
                    }
                    if let Some(v) = row.iter().find(|v| !v.is_finite()) {
                        return Err(ConfigError::new(
                            format!("initial.states[{i}]"),
                            format!("must be finite, got {}", shown_number(*v)),
                        ));
                    }
                    flat.extend_from_slice(row);
                }
                Ok(InitialStates::Explicit(flat))
            }
            _ => Err(ConfigError::new(
                "initial",
                "needs either low and high (uniform per trial) or states (explicit), not both",
            )),
        }
    }
}

/// Validated initial states of an experiment (sosh-sim's `Experiment`).
#[derive(Debug, Clone, PartialEq)]
pub enum InitialStates {
    /// `x_i[0] ~ U([low, high]^n)`, drawn from each trial's stream.
    Uniform {
        /// Lower corner.
        low: f64,
        /// Upper corner.
        high: f64,
    },
    /// The same states in every trial, agent-major (`x_i[c]` at `i·dim + c`).
    Explicit(Vec<f64>),
}
