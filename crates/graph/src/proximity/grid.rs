//! The cell grid of `ProximityGrid`: cells of agents' coordinates, and bounds on how many
//! cells away an agent's candidates can lie.

/// A row-major grid of cells of side `side` from `lo` (unused axes have one cell); the cells
/// on each axis's border also hold every agent beyond it.
#[derive(Debug, Clone, Copy)]
pub(super) struct Grid {
    pub(super) cells: [usize; 3],
    pub(super) lo: [f64; 3],
    pub(super) side: f64,
    /// `1 / side`.
    pub(super) per_side: f64,
}

impl Grid {
    /// The cell of coordinates `c` in row-major order, axis 0 fastest.
    pub(super) fn linear(&self, c: [usize; 3]) -> usize {
        c[0] + self.cells[0] * (c[1] + self.cells[1] * c[2])
    }

    /// How many cells on each side along axis 0 can hold an agent within `reach2.sqrt()` of
    /// an agent of a cell, in the row of cells `d1`, `d2` cells from that cell's on axes 1
    /// and 2; `None` when none can.
    pub(super) fn cells_within(&self, d1: usize, d2: usize, reach2: f64) -> Option<usize> {
        let g1 = self.gap(1, d1);
        let g2 = self.gap(2, d2);
        let rest = reach2 - (g1 * g1 + g2 * g2);
        // NaN only from an infinite reach: every cell of the row.
        (rest >= 0.0 || rest.is_nan()).then(|| self.cells_away(0, rest.sqrt()))
    }

    /// How many cells on each side along axis `a` can hold an agent at most `reach` away
    /// along that axis from an agent of a cell: one for the agent's place in its cell, and
    /// the whole cells that `reach` spans, widened for the rounding of the agents' cell
    /// coordinates (all of them when that cannot be told).
    pub(super) fn cells_away(&self, a: usize, reach: f64) -> usize {
        let cells = reach * self.per_side + 1e-3 + 1e-12 * self.cells[a] as f64;
        if cells < self.cells[a] as f64 {
            cells as usize + 1
        } else {
            self.cells[a]
        }
    }

    /// A lower bound on the distance along axis `a` between any agent of a cell and any agent
    /// of a cell `d` cells from it on that axis (the cells between, less rounding: border
    /// cells reach to infinity, but only outwards).
    fn gap(&self, a: usize, d: usize) -> f64 {
        // The rounding of the agents' cell coordinates, in cells.
        let slack = 1e-3 + 1e-12 * self.cells[a] as f64;
        let cells = (d as f64 - 1.0 - slack).max(0.0);
        if cells > 0.0 { cells * self.side } else { 0.0 }
    }

    /// The cell on axis `a` of coordinate `v`, clamped into the grid; monotone in `v` (every
    /// step rounds monotonically), so bounds on coordinates give bounds on cells.
    pub(super) fn cell_of(&self, a: usize, v: f64) -> usize {
        // The floor of a value `>= 0` is its truncation; `as` saturates (and takes NaN to
        // 0); clamping keeps outliers in the border cells.
        (((v - self.lo[a]) * self.per_side).max(0.0) as usize).min(self.cells[a] - 1)
    }
}
