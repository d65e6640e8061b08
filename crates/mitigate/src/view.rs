//! What an agent receives ([`AgentView`]) and what only an oracle may read ([`Truth`]).

/// Everything agent `i` has at step `k`: its own state and its neighbours' broadcasts.
///
/// Slices are agent-major with `dim = own.len()` entries per agent; neighbour slot `s`
/// (the `s`-th entry of `neighbors`) occupies `received[s*dim..(s+1)*dim]` and
/// `desired[s*dim..(s+1)*dim]`.
#[derive(Debug, Clone, Copy)]
pub struct AgentView<'a> {
    /// Index of the agent.
    pub agent: usize,
    /// Time step.
    pub k: usize,
    /// The agent's own state `x_i[k]`.
    pub own: &'a [f64],
    /// Neighbour indices `N_i`, ascending.
    pub neighbors: &'a [usize],
    /// Broadcasts `y_j[k]` as received by `i`, one block per neighbour slot.
    pub received: &'a [f64],
    /// Desired displacements `d_ij = p_i − p_j`, one block per neighbour slot.
    pub desired: &'a [f64],
    /// Per neighbour slot, what arrived from it at this step (empty: every message arrived).
    /// Where nothing arrived, `received` holds the last value that did.
    pub arrivals: &'a [Arrival],
}

/// What a link delivered at one step, as its receiver knows it.
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Arrival {
    /// The message arrived.
    #[default]
    Fresh,
    /// Nothing arrived and the network's missing-message rule holds the last value received
    /// (`network.missing = "hold"`): it takes part in control, not in detection.
    Held,
    /// The link is out of this step: nothing arrived under `network.missing = "absent"`, or
    /// the link is not in this step's topology. It takes part in neither control nor detection.
    Absent,
}

impl<'a> AgentView<'a> {
    /// State dimension `n`.
    pub fn dim(&self) -> usize {
        self.own.len()
    }

    /// Number of neighbours.
    pub fn degree(&self) -> usize {
        self.neighbors.len()
    }

    /// What arrived on slot `s` at this step.
    pub fn arrival(&self, s: usize) -> Arrival {
        self.arrivals.get(s).copied().unwrap_or_default()
    }

    /// Whether slot `s`'s message arrived at this step.
    pub fn arrived(&self, s: usize) -> bool {
        self.arrival(s) == Arrival::Fresh
    }

    /// Whether slot `s` takes part in this step's control: its message arrived, or the
    /// network holds the last value of a missing one.
    pub fn in_use(&self, s: usize) -> bool {
        self.arrival(s) != Arrival::Absent
    }

    /// Broadcast of neighbour slot `s`.
    ///
    /// # Panics
    /// If `s >= self.degree()`.
    pub fn received_from(&self, s: usize) -> &'a [f64] {
        let n = self.dim();
        &self.received[s * n..(s + 1) * n]
    }

    /// Desired displacement `d_ij` for neighbour slot `s`.
    ///
    /// # Panics
    /// If `s >= self.degree()`.
    pub fn desired_to(&self, s: usize) -> &'a [f64] {
        let n = self.dim();
        &self.desired[s * n..(s + 1) * n]
    }

    /// Link error `e_ij = x_i − y_j − d_ij` (paper eq. formationerror_individual, with the
    /// received broadcast in place of `x_j`) written into `out`.
    pub fn link_error_into(&self, s: usize, out: &mut [f64]) {
        self.link_error_with(s, self.received_from(s), out);
    }

    /// Link error against a substitute value `y` for neighbour slot `s` (e.g. a
    /// hallucinated state).
    pub fn link_error_with(&self, s: usize, y: &[f64], out: &mut [f64]) {
        let d = self.desired_to(s);
        for (c, o) in out.iter_mut().enumerate() {
            *o = self.own[c] - y[c] - d[c];
        }
    }
}

/// Ground truth of the simulation, visible only to rules that are oracles.
#[derive(Debug, Clone, Copy)]
pub struct Truth<'a> {
    /// True states of all agents, agent-major.
    pub states: &'a [f64],
    /// `attacked[j]` is true when agent `j`'s broadcast is currently spoofed.
    pub attacked: &'a [bool],
}

impl<'a> Truth<'a> {
    /// True state of agent `j`.
    ///
    /// # Panics
    /// If `j` is out of range.
    pub fn state(&self, j: usize, dim: usize) -> &'a [f64] {
        &self.states[j * dim..(j + 1) * dim]
    }
}
