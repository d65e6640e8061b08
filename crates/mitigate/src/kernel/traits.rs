//! The kernel traits: the received values of one agent or of lanes of agents, the kernel
//! itself and its scratch.

/// The received values `ζ_s = y_s − p_s` of one agent's neighbour slots, with the
/// neighbours' desired positions `p_s` (public, part of the formation).
pub trait Received<const D: usize> {
    /// Number of neighbour slots.
    fn degree(&self) -> usize;
    /// `ζ_s` of slot `s`.
    fn get(&self, s: usize) -> [f64; D];
    /// Desired position `p_s` of slot `s`'s neighbour.
    fn position(&self, s: usize) -> [f64; D];
}

/// The received values of `L` agents side by side, lane `l` being one agent: what each would
/// see through [`Received`], slot by slot. A kernel's [`LocalKernel::control_lanes`] does in
/// each lane the operations of its `control` in the same order, so the same bits.
pub trait ReceivedLanes<const D: usize, const L: usize> {
    /// Whether the lanes' degrees may differ: slots past a lane's degree are then padding,
    /// which a kernel must leave out (`false`: every lane has [`Self::slots`] slots).
    const PADDED: bool;
    /// Slots to visit: the largest degree of the lanes.
    fn slots(&self) -> usize;
    /// Each lane's degree.
    fn degrees(&self) -> [usize; L];
    /// `ζ_s` of slot `s` in every lane (any value in a lane's padding).
    fn get(&self, s: usize) -> [[f64; D]; L];
    /// Desired positions `p_s` of slot `s`'s neighbours in every lane.
    fn position(&self, s: usize) -> [[f64; D]; L];
}

/// Scratch reused across agents and steps so that no kernel allocates in the loop.
#[derive(Debug, Clone, Default)]
pub struct KernelScratch {
    pub(super) low: Vec<i128>,
    pub(super) high: Vec<i128>,
    pub(super) dropped: Vec<bool>,
    pub(super) keys: Vec<f64>,
}

/// A local rule in deviation coordinates: `u_i` from `z_i`, `p_i` and the received values.
pub trait LocalKernel: Sync {
    /// The consensus input `u_i` (the simulator applies `z_i ← z_i − Δt u_i`).
    fn control<const D: usize, R: Received<D>>(
        &self,
        z: &[f64; D],
        p: &[f64; D],
        received: &R,
        scratch: &mut KernelScratch,
    ) -> [f64; D];

    /// Whether [`Self::control_lanes`] is implemented for this kernel's parameters (else
    /// the simulator calls [`Self::control`] agent by agent).
    fn has_lanes(&self) -> bool {
        false
    }

    /// Whether the kernel's loops run faster compiled for the machine's widest vector
    /// instructions, which a simulator may choose at run time (the same IEEE operations, so
    /// the same bits). W-MSR's selection vectorises; plain sums over gathered neighbours ran
    /// slower so (see docs/performance.md).
    fn vectorizes(&self) -> bool {
        false
    }

    /// Whether the kernel reads its neighbours' desired positions
    /// ([`Received::position`]); a simulator may then leave them out of its layout.
    fn reads_positions(&self) -> bool {
        true
    }

    /// [`Self::control`] of `L` agents at once, each lane with the operations of `control`
    /// in the same order. Called only when [`Self::has_lanes`].
    fn control_lanes<const D: usize, const L: usize, R: ReceivedLanes<D, L>>(
        &self,
        z: &[[f64; D]; L],
        p: &[[f64; D]; L],
        received: &R,
    ) -> [[f64; D]; L] {
        let _ = (z, p, received);
        unreachable!("control_lanes without has_lanes")
    }
}
