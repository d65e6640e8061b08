//! `[attack]`: the attacked agents, the attack's kind and its parameters.

use super::*;

/// `[attack]`: which agents' broadcasts are spoofed, how, and when (their true states
/// evolve nominally). Which other keys `kind` needs: `vector` for `bias`, `ramp` and
/// `two_faced`, `scale` for `noise`, `window` for `replay`, none for `frozen`; a key the
/// kind does not use is an error.
#[derive(Debug, Clone, PartialEq, Default, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(extend("allOf" = [
    {
        "if": { "properties": { "kind": { "enum": ["bias", "ramp", "two_faced"] } } },
        "then": { "required": ["vector"] }
    },
    { "if": { "properties": { "kind": { "const": "noise" } } }, "then": { "required": ["scale"] } },
    { "if": { "properties": { "kind": { "const": "replay" } } }, "then": { "required": ["window"] } },
    { "if": { "properties": { "kind": { "const": "stealthy" } } }, "then": { "required": ["rho", "vector"] } },
    { "if": { "properties": { "kind": { "const": "coordinated" } } }, "then": { "required": ["path"] } },
    { "if": { "properties": { "kind": { "const": "dos" } } }, "then": { "properties": { "start": { "minimum": 1 } } } }
]))]
pub struct AttackSpec {
    /// Attacked (spoofed) agents, 0-based, each below the number of agents and listed once;
    /// required (non-empty) unless `[attack.random]` draws them per trial, and empty then.
    #[serde(default)]
    #[schemars(extend("uniqueItems" = true))]
    pub agents: Vec<usize>,
    /// Attacked set drawn per trial from the trial's stream instead of `agents`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub random: Option<RandomAttackSpec>,
    /// What the attacked agents broadcast.
    pub kind: AttackKindSpec,
    /// The bias `b` added to the broadcast (`bias`; `two_faced`: `+b` to receivers of even
    /// index, `−b` to odd ones) or its increment per step (`ramp`): one entry per coordinate
    /// of the formation's dimension.
    #[serde(default)]
    #[schemars(extend("x-unit" = "state units (ramp: per step)"))]
    pub vector: Option<Vec<f64>>,
    /// Standard deviation per coordinate of the Gaussian noise added to the broadcast
    /// (`noise`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(extend("exclusiveMinimum" = 0, "x-unit" = "state units"))]
    pub scale: Option<f64>,
    /// Steps `[from, to]` of the agent's own honest broadcasts replayed in a loop (`replay`),
    /// with `from <= to < start`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(extend("x-unit" = "steps"))]
    pub window: Option<[usize; 2]>,
    /// Fraction `ρ > 0` of the receiver's threshold the residual is kept at (`stealthy`;
    /// `ρ < 1` is never flagged by the κσ test it was built against).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(extend("exclusiveMinimum" = 0, "x-symbol" = "ρ"))]
    pub rho: Option<f64>,
    /// The κ a `stealthy` attacker who knows only the calibration statistics assumes;
    /// absent, it knows each exact `δ`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(range(min = 0), extend("x-symbol" = "κ̂"))]
    pub assumed_kappa: Option<f64>,
    /// Waypoints `[steps after start, offset...]` of a `coordinated` attack's shared offset,
    /// steps strictly increasing from 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub path: Option<Vec<Vec<f64>>>,
    /// The receivers whose links a `dos` attack silences (absent: all of them).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub receivers: Option<Vec<usize>>,
    /// First attacked step, below `steps` (`frozen` holds the honest broadcast of the step
    /// before).
    #[serde(default)]
    #[schemars(extend("x-unit" = "step"))]
    pub start: usize,
    /// Last attacked step (inclusive, at least `start`); absent means to the end.
    #[serde(default)]
    #[schemars(extend("x-unit" = "step"))]
    pub end: Option<usize>,
}

/// `[attack.random]`: an attacked set drawn per trial, `model = "total"` (`count` agents) or
/// `"local"` (no agent with more than `count` attacked neighbours; in-neighbours on a
/// digraph).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RandomAttackSpec {
    /// How the attackers are drawn.
    pub model: RandomModelSpec,
    /// The attacker bound: attacked agents (`total`) or attacked neighbours per agent
    /// (`local`), below the number of agents.
    #[schemars(range(min = 1), extend("x-symbol" = "F"))]
    pub count: usize,
}

/// `kind` of an `[attack]`.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum AttackKindSpec {
    /// A constant offset: `y_a = x_a + b` (the paper's attack, `b = [3, 3]`).
    #[default]
    Bias,
    /// An offset growing by `b` every step: `y_a[k] = x_a[k] + (k − start + 1)·b`.
    Ramp,
    /// Gaussian noise of standard deviation `scale` per coordinate added to the broadcast.
    Noise,
    /// The agent's own honest broadcasts of steps `window = [from, to]` replayed in a loop.
    Replay,
    /// The last honest broadcast before `start`, held.
    Frozen,
    /// `+b` to receivers of even index, `−b` to odd ones.
    TwoFaced,
    /// Knows each receiver's nominal predictor and threshold: sends `x̂_j + ρδ_ij·u` to
    /// receiver `i` (`u = vector/‖vector‖`), the farthest point along `u` whose residual is
    /// `ρδ_ij`; with `assumed_kappa`, `δ̂ = max(r̄ + κ̂σ, floor)` from the calibration
    /// statistics instead of the exact `δ`. Needs `[detection]`.
    Stealthy,
    /// A consistent lie shared by every attacked agent: the offset `c[k]` interpolated
    /// linearly between the waypoints of `path` (`[step after start, offset...]`, held after
    /// the last) added to each broadcast, so the attackers stay in formation with each other.
    Coordinated,
    /// Denial of service: the attacked agents' messages are dropped (to every receiver, or to
    /// `receivers` only) from `start` to `end`; receivers follow `network.missing`.
    Dos,
}

impl AttackSpec {
    /// A constant offset `vector` added to the broadcasts of `agents` from step 0 on.
    pub fn bias(agents: Vec<usize>, vector: Vec<f64>) -> AttackSpec {
        AttackSpec {
            agents,
            kind: AttackKindSpec::Bias,
            vector: Some(vector),
            ..AttackSpec::default()
        }
    }
}

/// `model` of `[attack.random]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum RandomModelSpec {
    /// F-total: `count` attackers drawn uniformly among all agents.
    Total,
    /// F-local: a maximal random set of attackers in which no agent has more than `count`
    /// attacked neighbours (on a digraph: attacked in-neighbours, the senders it hears).
    Local,
}
