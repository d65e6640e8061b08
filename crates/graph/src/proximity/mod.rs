//! Proximity graphs: agents linked when their positions are at most a radius `r` apart,
//! rebuilt step after step from a cell grid (no O(N²) scan), with optional hysteresis.
//!
//! With hysteresis `h ≥ 0` a link forms when two agents come within `r` and breaks only
//! when they move more than `r(1 + h)` apart, so agents near the boundary do not flicker
//! in and out of each other's neighbourhoods:
//!
//! ```text
//! (i, j) ∈ 𝒢[k]  ⇔  ‖p_i − p_j‖ ≤ r   or   (‖p_i − p_j‖ ≤ r(1 + h) and (i, j) ∈ 𝒢[k−1])
//! ```
//!
//! The grid's cells have side at least `r(1 + h)`, so every pair within that distance lies
//! in the same or an adjacent cell, and there are at most about `4N` of them, which keeps
//! the memory at O(N) however far apart the agents are. A position that is not finite (a
//! diverged agent) has no neighbours.

use crate::GraphError;

/// The linking rule of a proximity graph: radius and hysteresis, checked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Proximity {
    radius: f64,
    hysteresis: f64,
}

impl Proximity {
    /// Links within `radius` (finite, `> 0`) that break beyond `radius·(1 + hysteresis)`
    /// (`hysteresis` finite, `≥ 0`; `0` is the plain disk graph).
    pub fn new(radius: f64, hysteresis: f64) -> Result<Self, GraphError> {
        if !(radius.is_finite() && radius > 0.0) {
            return Err(GraphError::InvalidParameter {
                name: "radius",
                reason: format!("must be finite and > 0, got {radius}"),
            });
        }
        if !(hysteresis.is_finite() && hysteresis >= 0.0) {
            return Err(GraphError::InvalidParameter {
                name: "hysteresis",
                reason: format!("must be finite and >= 0, got {hysteresis}"),
            });
        }
        Ok(Self { radius, hysteresis })
    }

    /// The radius within which a link forms.
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// The distance beyond which a link breaks, `r(1 + h)`.
    pub fn outer_radius(&self) -> f64 {
        self.radius * (1.0 + self.hysteresis)
    }

    /// Whether a pair at squared distance `d2` is linked, given whether it was before.
    fn links(&self, d2: f64, before: bool) -> bool {
        let (r, out) = (self.radius, self.outer_radius());
        d2 <= r * r || (before && d2 <= out * out)
    }
}

/// Neighbour lists of a proximity graph in CSR form: `targets[offsets[i]..offsets[i + 1]]`
/// are agent `i`'s neighbours, ascending. Symmetric by construction.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ProximityLinks {
    offsets: Vec<usize>,
    targets: Vec<u32>,
}

impl ProximityLinks {
    /// Number of agents.
    pub fn n_nodes(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// Number of directed links (twice the number of edges).
    pub fn n_links(&self) -> usize {
        self.targets.len()
    }

    /// Agent `i`'s neighbours, ascending.
    ///
    /// # Panics
    /// If `i >= self.n_nodes()`.
    pub fn neighbors(&self, i: usize) -> &[u32] {
        &self.targets[self.offsets[i]..self.offsets[i + 1]]
    }

    /// Whether `i` and `j` are linked.
    pub fn has_link(&self, i: usize, j: usize) -> bool {
        u32::try_from(j).is_ok_and(|j| self.neighbors(i).binary_search(&j).is_ok())
    }

    /// The undirected edges `(i, j)`, `i < j`, in CSR order.
    pub fn edges(&self) -> Vec<(usize, usize)> {
        (0..self.n_nodes())
            .flat_map(|i| {
                self.neighbors(i)
                    .iter()
                    .map(|&j| j as usize)
                    .filter(move |&j| i < j)
                    .map(move |j| (i, j))
            })
            .collect()
    }
}

/// A reusable cell grid that rebuilds proximity graphs from positions (agent-major,
/// `dim` coordinates per agent) without allocating once it has seen the largest graph.
///
/// Agents are sorted by cell (a counting sort over a row-major grid of at most about `4N`
/// cells of side at least `r(1 + h)`), each with its position and id copied into one
/// contiguous entry, so the candidates of an agent are a few contiguous runs of the sorted
/// entries: per row of cells (fixed coordinates on every axis but the first) that can hold
/// a point within `r(1 + h)`, the cells along the first axis that the chord of the ball
/// through that row meets. When the agents are spread so thinly that such cells would
/// outnumber `4N` the grid covers the central 99% of the agents along each axis with larger
/// cells and clamps the others into its border cells (clamping never separates two agents
/// within `r(1 + h)`: the runs are bounds on cell coordinates, and clamping keeps their order).
#[derive(Debug, Clone, Default)]
pub struct ProximityGrid {
    /// Per agent: its cell, `u32::MAX` when its position is not finite.
    cell: Vec<u32>,
    /// Per cell: where its agents start in the sorted order (one more entry than cells).
    start: Vec<u32>,
    next: Vec<u32>,
    /// Per agent in cell order: its `dim` coordinates, then its id (as the bits of an
    /// `f64`), `dim + 1` values an entry.
    sorted: Vec<f64>,
    /// Scratch for the quantiles of one axis.
    axis: Vec<f64>,
    /// Scratch of one agent: its links within `r`, and its candidates in the ring between
    /// `r` and `r(1 + h)` (linked if they were before).
    row: Vec<u32>,
    ring: Vec<u32>,
    /// The candidate runs of a batch of agents: first and last cells, then the ranges of
    /// sorted entries they hold.
    runs: Vec<[u32; 2]>,
}

/// Cells of the grid per agent, at most.
const CELLS_PER_AGENT: f64 = 4.0;

/// Cells per outer radius along each axis, at most. Finer cells fit the runs closer to the
/// ball but give more runs per agent, each a load from a random place: at 2 the benchmark
/// (docs/performance.md) was slower.
const CELLS_PER_RADIUS: f64 = 1.0;

/// Relative widening of the outer radius when choosing runs, far above the rounding of the
/// squared-distance test, so that no pair the test would link is left out of the runs.
const RUN_SLACK: f64 = 1e-9;

/// Agents whose runs are found together before their candidates are tested.
const BATCH: usize = 16;

/// How many agents ahead of the one being tested the first entries of the runs are loaded.
const AHEAD: usize = 2;

impl ProximityGrid {
    /// An empty grid.
    pub fn new() -> Self {
        Self::default()
    }

    /// The proximity graph of `positions` (`n·dim` values, `dim` in `1..=3`) under `rule`,
    /// given the graph of the previous step for hysteresis (`None`: no link existed). Writes
    /// it into `out`.
    ///
    /// # Errors
    /// `dim` outside `1..=3`, `positions` not a multiple of `dim`, more than `u32::MAX - 1`
    /// agents, or a `previous` graph with another number of agents.
    pub fn rebuild(
        &mut self,
        rule: &Proximity,
        positions: &[f64],
        dim: usize,
        previous: Option<&ProximityLinks>,
        out: &mut ProximityLinks,
    ) -> Result<(), GraphError> {
        if !(1..=3).contains(&dim) || !positions.len().is_multiple_of(dim) {
            return Err(GraphError::InvalidParameter {
                name: "dim",
                reason: format!(
                    "must be 1, 2 or 3 and divide the {} coordinates, got {dim}",
                    positions.len()
                ),
            });
        }
        let n = positions.len() / dim;
        if n >= u32::MAX as usize {
            return Err(GraphError::InvalidParameter {
                name: "positions",
                reason: format!("fewer than {} agents, got {n}", u32::MAX),
            });
        }
        if let Some(p) = previous.filter(|p| p.n_nodes() != n) {
            return Err(GraphError::InvalidParameter {
                name: "previous",
                reason: format!("has {} agents, the positions {n}", p.n_nodes()),
            });
        }
        let grid = self.sort_into_cells(rule.outer_radius(), positions, dim);
        out.offsets.clear();
        out.targets.clear();
        out.offsets.reserve(n + 1);
        out.offsets.push(0);
        match dim {
            1 => self.scan::<1, 2>(rule, &grid, positions, previous, out),
            2 => self.scan::<2, 3>(rule, &grid, positions, previous, out),
            _ => self.scan::<3, 4>(rule, &grid, positions, previous, out),
        }
        Ok(())
    }

    /// The neighbours of every agent, in agent order, into `out` (`S = D + 1` values per
    /// sorted entry). An agent's runs lie at random places of the sorted entries, so agents
    /// go in batches: the runs of a whole batch are found first (the cells' starts are
    /// independent loads, which the processor overlaps), and the first entry of each run is
    /// loaded `AHEAD` agents before its candidates are tested, so that it arrives meanwhile.
    fn scan<const D: usize, const S: usize>(
        &mut self,
        rule: &Proximity,
        grid: &Grid,
        positions: &[f64],
        previous: Option<&ProximityLinks>,
        out: &mut ProximityLinks,
    ) {
        debug_assert_eq!(S, D + 1);
        // The same products as `Proximity::links`, so the test is the definition's.
        let r2 = rule.radius * rule.radius;
        let outer = rule.outer_radius();
        let out2 = outer * outer;
        let reach = outer * (1.0 + RUN_SLACK);
        let reach2 = reach * reach;
        let ring_wanted = previous.is_some() && out2 > r2;
        let sorted: &[[f64; S]] = as_points(&self.sorted);
        let points: &[[f64; D]] = as_points(positions);
        let (row, ring, runs) = (&mut self.row, &mut self.ring, &mut self.runs);
        // The early loads, folded into a value that is kept so they are not optimised away.
        let mut touched = 0u64;
        for (batch, chunk) in points.chunks(BATCH).enumerate() {
            let base = batch * BATCH;
            // Each agent's runs: per row of cells within reach, the cells its chord meets
            // (first and last cell), then where those cells start in the sorted entries.
            runs.clear();
            let mut ends = [0usize; BATCH];
            for (b, pi) in chunk.iter().enumerate() {
                if self.cell[base + b] != u32::MAX {
                    grid.runs(pi, reach, reach2, runs);
                }
                ends[b] = runs.len();
            }
            for run in runs.iter_mut() {
                *run = [self.start[run[0] as usize], self.start[run[1] as usize + 1]];
            }
            for &[from, _] in &runs[..ends[AHEAD.min(chunk.len()) - 1]] {
                touched ^= self
                    .sorted
                    .get(from as usize * S)
                    .map_or(0, |v| v.to_bits());
            }
            let mut first = 0;
            for (b, pi) in chunk.iter().enumerate() {
                let i = base + b;
                let me = i as u32;
                // The first entries of the runs of the agent `AHEAD` places on.
                if b + AHEAD < chunk.len() {
                    for &[from, _] in &runs[ends[b + AHEAD - 1]..ends[b + AHEAD]] {
                        touched ^= self
                            .sorted
                            .get(from as usize * S)
                            .map_or(0, |v| v.to_bits());
                    }
                }
                let mine = &runs[first..ends[b]];
                let total: usize = mine.iter().map(|&[f, t]| (t - f) as usize).sum();
                if total > row.len() {
                    row.resize(total, 0);
                    ring.resize(total, 0);
                }
                let (row, ring) = (&mut row[..], &mut ring[..]);
                let (mut len, mut rings) = (0usize, 0usize);
                for &[from, to] in mine {
                    // Branch-free: every candidate is written to both lists, and each length
                    // advances over the ones that belong there.
                    for e in &sorted[from as usize..to as usize] {
                        let j = e[D].to_bits() as u32;
                        let mut d2 = 0.0;
                        for a in 0..D {
                            d2 += (pi[a] - e[a]) * (pi[a] - e[a]);
                        }
                        row[len] = j;
                        len += usize::from((d2 <= r2) & (j != me));
                        ring[rings] = j;
                        rings += usize::from(ring_wanted & (d2 > r2) & (d2 <= out2));
                    }
                }
                first = ends[b];
                if rings > 0
                    && let Some(before) = previous
                {
                    let before = before.neighbors(i);
                    for &j in &ring[..rings] {
                        row[len] = j;
                        len += usize::from(before.binary_search(&j).is_ok());
                    }
                }
                push_sorted(&row[..len], &mut out.targets);
                out.offsets.push(out.targets.len());
            }
        }
        std::hint::black_box(touched);
    }

    /// Lays the grid over the agents and sorts them by cell (`sorted`, `start`).
    fn sort_into_cells(&mut self, outer: f64, positions: &[f64], dim: usize) -> Grid {
        let n = positions.len() / dim;
        let min_side = outer / CELLS_PER_RADIUS;
        let finite = |p: &[f64]| p.iter().all(|v| v.is_finite());
        let mut lo = [0.0f64; 3];
        let mut extent = [0.0f64; 3];
        let count = positions.chunks_exact(dim).filter(|p| finite(p)).count();
        for a in 0..dim {
            let vals = positions
                .chunks_exact(dim)
                .filter(|p| finite(p))
                .map(|p| p[a]);
            let (mn, mx) = vals.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
                (l.min(v), h.max(v))
            });
            lo[a] = if mn.is_finite() { mn } else { 0.0 };
            // Finite even for agents at ±f64::MAX, so the cells can always be counted.
            extent[a] = (mx - mn).clamp(0.0, f64::MAX);
        }
        let budget = (CELLS_PER_AGENT * count.max(1) as f64).max(1.0);
        let cells_at = |side: f64, extent: &[f64; 3]| -> f64 {
            (0..dim).map(|a| (extent[a] / side).floor() + 1.0).product()
        };
        let mut side = min_side;
        if cells_at(side, &extent) > budget {
            // Too thin for cells of the minimum side: the central 99% per axis, larger cells.
            for a in 0..dim {
                self.axis.clear();
                self.axis.extend(
                    positions
                        .chunks_exact(dim)
                        .filter(|p| finite(p))
                        .map(|p| p[a]),
                );
                let m = self.axis.len();
                let (k0, k1) = (m / 200, m - 1 - m / 200);
                let q0 = *self.axis.select_nth_unstable_by(k0, f64::total_cmp).1;
                let q1 = *self.axis.select_nth_unstable_by(k1, f64::total_cmp).1;
                lo[a] = q0;
                extent[a] = (q1 - q0).clamp(0.0, f64::MAX);
            }
            let volume: f64 = (0..dim).map(|a| extent[a].max(min_side)).product();
            side = side.max((volume / budget).powf(1.0 / dim as f64));
            while cells_at(side, &extent) > budget {
                side *= 1.25;
            }
        }
        let mut cells = [1usize; 3];
        for a in 0..dim {
            cells[a] = (extent[a] / side).floor() as usize + 1;
        }
        let grid = Grid {
            cells,
            lo,
            side,
            per_side: 1.0 / side,
        };
        let total = cells[0] * cells[1] * cells[2];
        self.cell.clear();
        self.cell.extend(positions.chunks_exact(dim).map(|p| {
            if !finite(p) {
                return u32::MAX;
            }
            let mut c = [0usize; 3];
            for a in 0..dim {
                c[a] = grid.cell_of(a, p[a]);
            }
            grid.linear(c) as u32
        }));
        self.start.clear();
        self.start.resize(total + 1, 0);
        for &c in &self.cell {
            if c != u32::MAX {
                self.start[c as usize + 1] += 1;
            }
        }
        for c in 0..total {
            self.start[c + 1] += self.start[c];
        }
        self.next.clear();
        self.next.extend_from_slice(&self.start[..total]);
        let stride = dim + 1;
        self.sorted.clear();
        self.sorted.resize(count * stride, 0.0);
        for (i, &c) in self.cell.iter().enumerate() {
            if c != u32::MAX {
                let p = self.next[c as usize] as usize;
                self.next[c as usize] += 1;
                let entry = &mut self.sorted[p * stride..(p + 1) * stride];
                entry[..dim].copy_from_slice(&positions[i * dim..(i + 1) * dim]);
                entry[dim] = f64::from_bits(i as u64);
            }
        }
        debug_assert_eq!(n, self.cell.len());
        grid
    }
}

/// Appends `row` (distinct values) to `out` in ascending order: small rows by rank (each
/// value's count of smaller ones, compared branch-free), longer ones by a sort.
#[inline]
fn push_sorted(row: &[u32], out: &mut Vec<u32>) {
    if row.len() <= 16 {
        push_ranked::<16>(row, out);
    } else if row.len() <= 32 {
        push_ranked::<32>(row, out);
    } else {
        let at = out.len();
        out.extend_from_slice(row);
        out[at..].sort_unstable();
    }
}

/// [`push_sorted`] for `row.len() <= W`, `W` a power of two.
#[inline]
fn push_ranked<const W: usize>(row: &[u32], out: &mut Vec<u32>) {
    let mut keys = [u32::MAX; W];
    keys[..row.len()].copy_from_slice(row);
    let mut rank = [0u32; W];
    for &v in row {
        for (r, &k) in rank.iter_mut().zip(&keys) {
            *r += u32::from(k > v);
        }
    }
    let mut ranked = [0u32; W];
    for (&r, &k) in rank.iter().zip(&keys).take(row.len()) {
        ranked[r as usize & (W - 1)] = k;
    }
    out.extend_from_slice(&ranked[..row.len()]);
}

/// Coordinates as points of `D` values (`values.len()` a multiple of `D`).
fn as_points<const D: usize>(values: &[f64]) -> &[[f64; D]] {
    let (points, rest) = values.as_chunks::<D>();
    debug_assert!(rest.is_empty());
    points
}

/// A row-major grid of cells of side `side` from `lo` (unused axes have one cell); the
/// cells on each axis's border also hold every agent beyond it.
#[derive(Debug, Clone, Copy)]
struct Grid {
    cells: [usize; 3],
    lo: [f64; 3],
    side: f64,
    /// `1 / side`.
    per_side: f64,
}

impl Grid {
    fn linear(&self, c: [usize; 3]) -> usize {
        c[0] + self.cells[0] * (c[1] + self.cells[1] * c[2])
    }

    /// Appends to `runs` the first and last cells of runs of cells that hold every agent
    /// within `reach` of `p`: per row of cells (coordinates on axes 1..) within reach,
    /// the cells along axis 0 that the chord of the ball (`reach2 = reach²`) through the row
    /// meets.
    fn runs<const D: usize>(
        &self,
        p: &[f64; D],
        reach: f64,
        reach2: f64,
        runs: &mut Vec<[u32; 2]>,
    ) {
        let mut lo = [0usize; 3];
        let mut hi = [0usize; 3];
        let mut u = [0.0; 3];
        for a in 1..D {
            lo[a] = self.cell_of(a, p[a] - reach);
            hi[a] = self.cell_of(a, p[a] + reach);
            u[a] = self.unit(a, p[a]);
        }
        let mut w = lo;
        loop {
            let mut gap2 = 0.0;
            for a in 1..D {
                let g = self.gap(a, u[a], w[a]);
                gap2 += g * g;
            }
            let rest = reach2 - gap2;
            if rest >= 0.0 || rest.is_nan() {
                // NaN only from an infinite reach: every cell of the row.
                let half = if rest >= 0.0 {
                    rest.sqrt()
                } else {
                    f64::INFINITY
                };
                w[0] = self.cell_of(0, p[0] - half);
                let first = self.linear(w);
                w[0] = self.cell_of(0, p[0] + half);
                let last = self.linear(w);
                runs.push([first as u32, last as u32]);
            }
            // The next row, axis 1 fastest.
            let mut a = 1;
            while a < D && w[a] == hi[a] {
                w[a] = lo[a];
                a += 1;
            }
            if a >= D {
                return;
            }
            w[a] += 1;
        }
    }

    /// The coordinate on axis `a` in cells from `lo`, unclamped.
    fn unit(&self, a: usize, v: f64) -> f64 {
        (v - self.lo[a]) * self.per_side
    }

    /// The cell on axis `a` of coordinate `v`, clamped into the grid; monotone in `v` (every
    /// step rounds monotonically), so bounds on coordinates give bounds on cells.
    fn cell_of(&self, a: usize, v: f64) -> usize {
        // The floor of a value `>= 0` is its truncation; `as` saturates (and takes NaN to
        // 0); clamping keeps outliers in the border cells.
        (self.unit(a, v).max(0.0) as usize).min(self.cells[a] - 1)
    }

    /// A lower bound on the distance along axis `a` from the point at `u` (its [`Self::unit`])
    /// to any agent in cell `w` of that
    /// axis (border cells reach to infinity), widened for rounding: never more than the
    /// distance, and `0` when that cannot be told.
    fn gap(&self, a: usize, u: f64, w: usize) -> f64 {
        let last = self.cells[a] - 1;
        let below = if w == 0 { f64::NEG_INFINITY } else { w as f64 };
        let above = if w == last {
            f64::INFINITY
        } else {
            (w + 1) as f64
        };
        // The rounding of `u` and of the agents' own cell coordinates, in cells.
        let slack = 1e-3 + 1e-12 * (u.abs() + last as f64);
        // `f64::max` ignores a NaN operand; an infinite `u` leaves a NaN that ends as `0`.
        let cells = ((below - u).max(u - above) - slack).max(0.0);
        if cells > 0.0 { cells * self.side } else { 0.0 }
    }
}

/// The proximity graph by the definition, comparing every pair: O(N²), for tests and
/// small graphs.
///
/// # Panics
/// If `positions.len()` is not a multiple of `dim`, or `previous` has another size.
pub fn proximity_brute_force(
    rule: &Proximity,
    positions: &[f64],
    dim: usize,
    previous: Option<&ProximityLinks>,
) -> ProximityLinks {
    assert!(dim > 0 && positions.len().is_multiple_of(dim));
    let n = positions.len() / dim;
    let mut out = ProximityLinks {
        offsets: vec![0],
        targets: Vec::new(),
    };
    let p = |i: usize| &positions[i * dim..(i + 1) * dim];
    for i in 0..n {
        for j in (0..n).filter(|&j| j != i) {
            let finite = p(i).iter().chain(p(j)).all(|v| v.is_finite());
            let d2: f64 = p(i).iter().zip(p(j)).map(|(a, b)| (a - b) * (a - b)).sum();
            let was = previous.is_some_and(|g| g.has_link(i, j));
            if finite && rule.links(d2, was) {
                out.targets.push(j as u32);
            }
        }
        out.offsets.push(out.targets.len());
    }
    out
}

#[cfg(test)]
mod tests;
