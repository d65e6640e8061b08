//! `[network]` as written in TOML: packet loss, delays, the missing-message rule, and the
//! switching and proximity tables.

use serde::{Deserialize, Serialize};
use sosh_graph::{GraphError, Proximity};

use super::{ConfigError, GraphSpec};

/// `[network]` as written in TOML.
#[derive(Debug, Clone, PartialEq, Default, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct NetworkSpec {
    /// What a receiver uses for a link on which nothing arrived at a step: the last value
    /// received on it (`hold`), or nothing (`absent`: the link is left out of that step's
    /// control). Detectors skip the step either way.
    #[serde(default)]
    pub missing: MissingSpec,
    /// Probability that a message is lost, per directed link and step (from step 1 on; every
    /// link delivers the broadcasts of step 0).
    #[serde(default)]
    #[schemars(range(min = 0, max = 1), extend("x-symbol" = "p"))]
    pub loss: f64,
    /// Lose both directions of a link together (one draw per undirected link and step).
    #[serde(default)]
    pub loss_symmetric: bool,
    /// Steps every message takes to arrive (0: at once). Receivers know their neighbours'
    /// broadcasts of step 0 from the start.
    #[serde(default)]
    #[schemars(range(max = 1000), extend("x-symbol" = "τ", "x-unit" = "steps"))]
    pub delay: usize,
    /// With it, each message's delay is drawn uniformly from `delay..=delay_max` (its own
    /// stream); a receiver uses the newest message that has arrived.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(range(max = 1000), extend("x-unit" = "steps"))]
    pub delay_max: Option<usize>,
    /// A network that switches among listed graphs (absent: the top-level `[graph]` at every
    /// step).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub switching: Option<SwitchingSpec>,
    /// A proximity network: a link of `[graph]` exists at a step only while its two agents'
    /// true positions are within `radius` (absent: every link of the graph exists).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub proximity: Option<ProximitySpec>,
}

impl NetworkSpec {
    /// Whether every message arrives (the section can be left out).
    pub fn is_reliable(&self) -> bool {
        *self == NetworkSpec::default()
    }
}

/// `network.missing`.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum MissingSpec {
    /// Use the last value received on the link.
    #[default]
    Hold,
    /// Leave the link out of the step.
    Absent,
}

/// `[network.proximity]` as written in TOML.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ProximitySpec {
    /// Two agents are linked at a step when their true positions are at most this far
    /// apart (and the pair is an edge of `[graph]`, the pairs that may ever be linked).
    #[schemars(extend("exclusiveMinimum" = 0, "x-symbol" = "r", "x-unit" = "state units"))]
    pub radius: f64,
    /// A link, once formed, breaks only beyond `radius·(1 + hysteresis)`.
    #[serde(default)]
    #[schemars(range(min = 0), extend("x-symbol" = "h"))]
    pub hysteresis: f64,
}

impl ProximitySpec {
    /// Checks the radius and hysteresis, and that the formation has 1 to 3 coordinates.
    pub fn check(&self, dim: usize) -> Result<Proximity, ConfigError> {
        let rule = Proximity::new(self.radius, self.hysteresis).map_err(|e| match e {
            GraphError::InvalidParameter { name, reason } => {
                ConfigError::new(format!("network.proximity.{name}"), reason)
            }
            other => ConfigError::new("network.proximity", other.to_string()),
        })?;
        if !(1..=3).contains(&dim) {
            return Err(ConfigError::new(
                "network.proximity",
                format!("needs positions of 1 to 3 coordinates, the formation has {dim}"),
            ));
        }
        Ok(rule)
    }
}

/// `[network.switching]` as written in TOML: the graphs and exactly one of `period`, `at`
/// or `markov`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SwitchingSpec {
    /// The graphs the network switches among (`{ kind = ..., ... }` as `[graph]`), all on the
    /// same agents. The top-level `[graph]` must be their union: it fixes the links every
    /// method and detector keeps a slot for, and the formation error `V[k]` is taken over its
    /// edges at every step (so that it is comparable across switches). A link not in the
    /// current graph is out of that step's control and detection, whatever `network.missing`
    /// says (that rule is about lost messages on present links).
    #[schemars(length(min = 1, max = 1000))]
    pub graphs: Vec<GraphSpec>,
    /// Graph `(k / period) mod len` at step `k`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(range(min = 1), extend("x-unit" = "steps"))]
    pub period: Option<usize>,
    /// Switch steps, strictly ascending and `>= 1`: graph 0 before the first, then the next
    /// listed graph at each (cycling through the list).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub at: Option<Vec<usize>>,
    /// Row-stochastic `len × len` transition matrix: at every step `k >= 1` the graph moves
    /// from `i` to `j` with probability `markov[i][j]`, one uniform draw per step from the
    /// trial's own ChaCha stream (`2⁶² + trial` of the experiment's seed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub markov: Option<Vec<Vec<f64>>>,
    /// The Markov chain's graph at step 0 (default 0; only with `markov`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial: Option<usize>,
}
