//! [`WmsrVariant`]: which values W-MSR trims, shared by its rule and its kernel.

/// Which values W-MSR removes before summing the remaining link errors.
///
/// The value neighbour `j` proposes for agent `i` is `v_j = y_j + d_ij` (where `j` says `i`
/// should be); `u_i = Σ_{kept j} (x_i − v_j)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WmsrVariant {
    /// LeBlanc et al. (2013): per coordinate, among the values strictly above the agent's own
    /// value drop the `F` largest (all of them if fewer than `F`), likewise below; values equal
    /// to the own value are kept.
    Standard,
    /// The paper's wording ("trim the single highest and lowest neighbor reading"): per
    /// coordinate drop the `F` largest and `F` smallest values whatever the own value.
    Trimmed,
    /// Per neighbour: rank by the distance `‖x_i − y_j‖` between the agent and the received
    /// position and drop the `F` nearest and `F` farthest.
    Distance,
    /// Per neighbour: rank by link-error length `‖x_i − y_j − d_ij‖` (the distance corrected
    /// by the desired displacement) and drop the `F` smallest and `F` largest.
    Residual,
}

impl WmsrVariant {
    /// Name as used in configs and tables.
    pub fn as_str(self) -> &'static str {
        match self {
            WmsrVariant::Standard => "standard",
            WmsrVariant::Trimmed => "trimmed",
            WmsrVariant::Distance => "distance",
            WmsrVariant::Residual => "residual",
        }
    }
}
