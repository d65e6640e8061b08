//! `[network]`: what the links deliver — i.i.d. packet loss per link and step — and what a
//! receiver uses when nothing arrives (the missing-message rule, shared with denial-of-service
//! attacks).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::spec::ConfigError;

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

/// The checked network model of an experiment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Network {
    /// Loss probability per directed link and step, in `[0, 1]`.
    pub loss: f64,
    /// One draw per undirected link.
    pub symmetric: bool,
    /// The missing-message rule: hold the last value (`true`) or leave the link out.
    pub hold: bool,
}

impl Network {
    /// The static network of the paper: every message arrives.
    pub const RELIABLE: Network = Network {
        loss: 0.0,
        symmetric: false,
        hold: true,
    };

    /// Checks `network.loss`.
    pub fn from_spec(spec: &NetworkSpec) -> Result<Network, ConfigError> {
        if !(0.0..=1.0).contains(&spec.loss) {
            return Err(ConfigError::new(
                "network.loss",
                format!("must be a probability in [0, 1], got {}", spec.loss),
            ));
        }
        Ok(Network {
            loss: spec.loss,
            symmetric: spec.loss_symmetric,
            hold: spec.missing == MissingSpec::Hold,
        })
    }

    /// Whether messages can be lost.
    pub fn lossy(&self) -> bool {
        self.loss > 0.0
    }
}

/// The stream of a trial's packet losses: its own ChaCha stream of the experiment's seed
/// (`2⁶¹ + trial`), so that a lossless network draws nothing and the other draws of the
/// trial are those of a static run.
pub fn loss_rng(seed: u64, trial: usize) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream((1u64 << 61) + trial as u64);
    rng
}

/// Marks the links lost at one step: `lost[l]` for every CSR link, one uniform draw per
/// directed link in CSR order, or per undirected link `i < j` (in `i`'s CSR order) when
/// symmetric.
pub(crate) fn draw_losses(
    net: &Network,
    offsets: &[usize],
    targets: &[usize],
    rng: &mut ChaCha8Rng,
    lost: &mut [bool],
) {
    let n = offsets.len() - 1;
    if !net.symmetric {
        for v in lost.iter_mut() {
            *v = rng.random::<f64>() < net.loss;
        }
        return;
    }
    for i in 0..n {
        for l in offsets[i]..offsets[i + 1] {
            let j = targets[l];
            if i < j {
                let drop = rng.random::<f64>() < net.loss;
                lost[l] = drop;
                let back = targets[offsets[j]..offsets[j + 1]]
                    .binary_search(&i)
                    .expect("an undirected graph");
                lost[offsets[j] + back] = drop;
            }
        }
    }
}
