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
//! The grid's cells have side at least about `r(1 + h)/2`, so every pair within that
//! distance lies at most two cells apart along each axis, and there are at most about `4N`
//! of them, which keeps the memory at O(N) however far apart the agents are. A position that
//! is not finite (a diverged agent) has no neighbours.

use crate::GraphError;

mod grid;
mod rank;
// Uses this module's types; re-exported from the crate root, so no import leads back.
pub(crate) mod track;

use grid::Grid;
use rank::{extend_sorted, put_ranked};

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
/// The rebuild makes four passes, each over arrays read in order but for one or two random
/// accesses an agent:
///
/// 1. the agents are sorted by cell (a counting sort over a row-major grid of at most about
///    `4N` cells), their positions copied into cell order;
/// 2. the cells are taken in that order, and each agent tests only the candidates after it
///    in cell order: per row of cells (fixed coordinates on every axis but the first) from
///    its cell's on, the cells along the first axis that can hold an agent within `r(1 + h)`
///    of one of the cell's, one contiguous run of entries (on its own row from the next
///    entry on). So every pair is tested once, and the links found are kept per agent with
///    the number of earlier agents linked with each, which places every agent's row, in cell
///    order, as soon as its own turn comes;
/// 3. every link is written into both agents' rows, all of them near the agent's own;
/// 4. the rows are taken in agent order (loaded a batch at a time, so the random loads
///    overlap), the ring's candidates checked against the previous graph's row, and each
///    row put in ascending order by ranks counted branch-free.
///
/// When the agents are spread so thinly that the cells would outnumber `4N` the grid covers
/// the central 99% of the agents along each axis with larger cells and clamps the others
/// into its border cells (clamping never separates two agents within `r(1 + h)` by more
/// cells than the runs reach: it keeps the order of cells, and does not widen gaps).
#[derive(Debug, Clone, Default)]
pub struct ProximityGrid {
    /// Per agent: its cell, `u32::MAX` when its position is not finite.
    cell: Vec<u32>,
    /// Per cell: where its agents start in the sorted order (one more entry than cells).
    start: Vec<u32>,
    next: Vec<u32>,
    /// Per agent in cell order: its `dim` coordinates, and its id.
    coords: Vec<f64>,
    ids: Vec<u32>,
    /// Scratch for the quantiles of one axis.
    axis: Vec<f64>,
    /// Per agent in cell order, the later agents it is linked with (their places in cell
    /// order): those within `r`, then those of the ring between `r` and `r(1 + h)`, which
    /// are linked if they were before; with room to spare at the end.
    later: Vec<u32>,
    later_ring: Vec<u32>,
    /// Per agent in cell order: how many of each of those two kinds it has.
    n_later: Vec<[u32; 2]>,
    /// Per agent in cell order: first the number of earlier agents linked with it of each
    /// kind, then where the next link of each kind goes in `rows`.
    cursor: Vec<[usize; 2]>,
    /// The agents' rows in cell order: per agent its links within `r`, then the ring's
    /// candidates, both in no order; with room to spare at the end.
    rows: Vec<u32>,
    /// Per agent in cell order (and one more, empty, for agents whose position is not
    /// finite): where its row is in `rows`.
    span: Vec<Span>,
    /// Per agent: its place in cell order (`span`'s last for a position not finite).
    pos: Vec<u32>,
    /// The length of the rows of the last scan.
    placed: usize,
}

/// Cells of the grid per agent, at most.
const CELLS_PER_AGENT: f64 = 4.0;

/// Cells per outer radius along each axis, at most: just under a whole number, so that the
/// reach of a cell's agents ends just inside a cell rather than just past a border. Cells of
/// half the radius test fewer candidates than cells of the radius; narrower ones (3 or 4 a
/// radius, along the first axis or all) cost more per cell than they save (see
/// docs/performance.md).
const CELLS_PER_RADIUS: f64 = 1.99;

/// Relative widening of the outer radius when choosing runs, far above the rounding of the
/// squared-distance test, so that no pair the test would link is left out of the runs.
const RUN_SLACK: f64 = 1e-9;

/// Agents whose rows are loaded together before they are put in order.
const BATCH: usize = 16;

/// Values of a row loaded with the batch; longer rows are read again.
const LANES: usize = 16;

/// A row of cells relative to a cell's: `d1`, `d2` rows away on axes 1 and 2 (`step` cells
/// in row-major order), and the cells on each side along axis 0 that can hold candidates.
#[derive(Debug, Clone, Copy, Default)]
struct RowOffset {
    d1: isize,
    d2: usize,
    within: usize,
    step: isize,
}

/// Rows of cells an agent's candidates can lie in, at most (25, see `ProximityGrid::scan`).
const MAX_ROWS: usize = 32;

/// Where an agent's row lies in the scan's rows.
#[derive(Debug, Clone, Copy, Default)]
struct Span {
    at: usize,
    /// Its links within `r`, then its candidates of the ring.
    links: u32,
    ring: u32,
}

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
        self.cell_rows(rule, positions, dim, previous.is_some());
        self.in_agent_order(previous, out);
        Ok(())
    }

    /// Passes 1 to 3 (`dim` in `1..=3`, checked by the caller): the agents in cell order
    /// (`ids`, `coords`, `pos`) and each one's row of links in `rows` at `span`, as agent ids
    /// in no order; with `ring`, followed by the candidates of the ring.
    fn cell_rows(&mut self, rule: &Proximity, positions: &[f64], dim: usize, ring: bool) {
        let outer = rule.outer_radius();
        let grid = match dim {
            1 => self.sort_into_cells::<1>(outer, positions),
            2 => self.sort_into_cells::<2>(outer, positions),
            _ => self.sort_into_cells::<3>(outer, positions),
        };
        match dim {
            1 => self.scan::<1>(rule, &grid, ring),
            2 => self.scan::<2>(rule, &grid, ring),
            _ => self.scan::<3>(rule, &grid, ring),
        }
        self.scatter();
    }

    /// The links within `rule`'s radius of the agent at place `k` of the last
    /// [`Self::cell_rows`] without a ring, as agent ids in no order (none for the place
    /// past the last, that of every agent whose position is not finite).
    fn links_at(&self, k: usize) -> &[u32] {
        let s = self.span[k];
        &self.rows[s.at..s.at + s.links as usize]
    }

    /// Pass 2: every agent's links with the agents after it in cell order (their places in
    /// cell order) into `later` and `later_ring`, their numbers into `n_later`; counts the
    /// earlier links of each agent in `cursor`, and turns them into where its row goes once
    /// they are all counted (when the agent's own turn comes). `ring`: whether candidates
    /// of the ring are wanted.
    // Each pass is kept out of line: compiled apart, each loop keeps its own registers (the
    // benchmark runs fewer instructions so).
    #[inline(never)]
    fn scan<const D: usize>(&mut self, rule: &Proximity, grid: &Grid, ring: bool) {
        // The same products as `Proximity::links`, so the test is the definition's.
        let r2 = rule.radius * rule.radius;
        let outer = rule.outer_radius();
        // Without a ring the second bound is the first, and the ring always empty.
        let out2 = if ring { outer * outer } else { r2 };
        let reach = outer * (1.0 + RUN_SLACK);
        let reach2 = reach * reach;
        // The rows of cells from a cell's own on that can hold an agent within reach of one
        // of the cell's: their offsets on axes 1 and 2, and how many cells on each side along
        // axis 0. `cells_away` is at most 3 for cells at least half the reach wide (2, but for
        // the slack for rounding on grids of billions of cells), so there are at most 4 rows
        // on the cell's own layer and 7 on each of 3 later layers.
        let [nx, ny, nz] = grid.cells;
        let rows_within = [1, 2].map(|a| grid.cells_away(a, reach).min(grid.cells[a] - 1) as isize);
        let mut offsets = [RowOffset::default(); MAX_ROWS];
        let mut n_offsets = 0;
        for d2 in 0..=rows_within[1] {
            let first = if d2 == 0 { 0 } else { -rows_within[0] };
            for d1 in first..=rows_within[0] {
                if let Some(within) = grid.cells_within(d1.unsigned_abs(), d2 as usize, reach2) {
                    offsets[n_offsets] = RowOffset {
                        d1,
                        d2: d2 as usize,
                        within,
                        step: d1 * nx as isize + d2 * (nx * ny) as isize,
                    };
                    n_offsets += 1;
                }
            }
        }
        let offsets = &offsets[..n_offsets];
        let mut runs = [[0usize; 2]; MAX_ROWS];
        let coords: &[[f64; D]] = as_points(&self.coords);
        let count = self.ids.len();
        let start = &self.start[..];
        let (later, later_ring) = (&mut self.later, &mut self.later_ring);
        let (n_later, cursor) = (&mut self.n_later, &mut self.cursor);
        n_later.clear();
        n_later.resize(count, [0; 2]);
        cursor.clear();
        cursor.resize(count, [0; 2]);
        let (mut used, mut used_ring, mut placed) = (0usize, 0usize, 0usize);
        let mut c = 0;
        for z in 0..nz {
            for y in 0..ny {
                for x in 0..nx {
                    let (from, to) = (start[c] as usize, start[c + 1] as usize);
                    c += 1;
                    if from == to {
                        continue;
                    }
                    // The runs of the cell's agents; the first is the cell's own row, which
                    // each agent reads from the next entry on.
                    let mut n_runs = 0;
                    for o in offsets {
                        let (v, w) = (y as isize + o.d1, z + o.d2);
                        if v < 0 || v >= ny as isize || w >= nz {
                            continue;
                        }
                        let first = x.saturating_sub(o.within);
                        let last = x.saturating_add(o.within).min(nx - 1);
                        let row = (c as isize - 1 + o.step) as usize - x;
                        runs[n_runs] =
                            [start[row + first] as usize, start[row + last + 1] as usize];
                        n_runs += 1;
                    }
                    let runs = &mut runs[..n_runs];
                    let total: usize = runs.iter().map(|&[f, l]| l - f).sum();
                    for k in from..to {
                        let p = coords[k];
                        runs[0][0] = k + 1;
                        if later.len() < used + total {
                            later.resize((used + total).max(2 * later.len()), 0);
                        }
                        if later_ring.len() < used_ring + total {
                            later_ring.resize((used_ring + total).max(2 * later_ring.len()), 0);
                        }
                        let row = &mut later[used..used + total];
                        let ring = &mut later_ring[used_ring..used_ring + total];
                        let (mut len, mut n_ring) = (0usize, 0usize);
                        for &[first, last] in runs.iter() {
                            // Branch-free: every candidate is written to both lists, and each
                            // length advances over the ones that belong there.
                            for (m, e) in (first as u32..).zip(&coords[first..last]) {
                                let mut d2 = 0.0;
                                for a in 0..D {
                                    d2 += (p[a] - e[a]) * (p[a] - e[a]);
                                }
                                let (near, within) = (d2 <= r2, d2 <= out2);
                                row[len] = m;
                                len += usize::from(near);
                                ring[n_ring] = m;
                                n_ring += usize::from(within) - usize::from(near);
                            }
                        }
                        for &m in &later[used..used + len] {
                            cursor[m as usize][0] += 1;
                        }
                        for &m in &later_ring[used_ring..used_ring + n_ring] {
                            cursor[m as usize][1] += 1;
                        }
                        used += len;
                        used_ring += n_ring;
                        n_later[k] = [len as u32, n_ring as u32];
                        // Every earlier link is counted: the agent's row goes next.
                        let [back, back_ring] = cursor[k];
                        let links = placed + back + len;
                        cursor[k] = [placed, links];
                        placed = links + back_ring + n_ring;
                    }
                }
            }
        }
        // Room for the rows, each of which can be read a whole batch lane long.
        if self.rows.len() < placed + LANES {
            self.rows.resize(placed + LANES, 0);
        }
        self.placed = placed;
    }

    /// Pass 3: writes every link the scan found into both agents' rows, and notes in cell
    /// order where each row is (in order: noted by agent, these were random stores).
    #[inline(never)]
    fn scatter(&mut self) {
        let ids = &self.ids[..];
        let (later, later_ring) = (&self.later[..], &self.later_ring[..]);
        let (n_later, cursor) = (&self.n_later[..], &mut self.cursor[..]);
        let (rows, span) = (&mut self.rows[..], &mut self.span[..]);
        let id = |k: usize| ids[k];
        let (mut used, mut used_ring, mut at) = (0usize, 0usize, 0usize);
        for (k, &[len, n_ring]) in n_later.iter().enumerate() {
            let (len, n_ring) = (len as usize, n_ring as usize);
            let me = id(k);
            let [mut mine, mut mine_ring] = cursor[k];
            for &m in &later[used..used + len] {
                let m = m as usize;
                rows[cursor[m][0]] = me;
                cursor[m][0] += 1;
                rows[mine] = id(m);
                mine += 1;
            }
            for &m in &later_ring[used_ring..used_ring + n_ring] {
                let m = m as usize;
                rows[cursor[m][1]] = me;
                cursor[m][1] += 1;
                rows[mine_ring] = id(m);
                mine_ring += 1;
            }
            used += len;
            used_ring += n_ring;
            span[k] = Span {
                at,
                links: (mine - at) as u32,
                ring: (mine_ring - mine) as u32,
            };
            at = mine_ring;
        }
        // The place of every agent whose position is not finite: an empty row.
        span[n_later.len()] = Span::default();
    }

    /// Pass 4: `out` from the rows, agent after agent: the ring's candidates that were linked
    /// in `previous` join the links, and each row is put in ascending order. The rows and
    /// their places lie at random places, so those of a batch of agents are loaded first,
    /// independent loads that the processor overlaps.
    #[inline(never)]
    fn in_agent_order(&mut self, previous: Option<&ProximityLinks>, out: &mut ProximityLinks) {
        let n = self.cell.len();
        let (rows, span, pos) = (&self.rows[..], &self.span[..], &self.pos[..n]);
        // Both written in place, then cut to length: only what the last graph did not reach
        // is zero-filled.
        let (offsets, targets) = (&mut out.offsets, &mut out.targets);
        offsets.truncate(n + 1);
        offsets.resize(n + 1, 0);
        // Room for the lanes of the last row, which are all written.
        if targets.len() < self.placed + 2 * LANES {
            targets.resize(self.placed + 2 * LANES, 0);
        }
        // Ids below `i32::MAX` are ranked by differences (see `put_ranked`).
        let small_ids = n <= i32::MAX as usize;
        let mut at = 0;
        let mut batch = [[0u32; LANES]; BATCH];
        let mut spans = [Span::default(); BATCH];
        for (c, places) in pos.chunks(BATCH).enumerate() {
            // Two rounds of independent loads: the rows' places, then the rows.
            let spans = &mut spans[..places.len()];
            for (s, &k) in spans.iter_mut().zip(places) {
                *s = span[k as usize];
            }
            for (lanes, s) in batch.iter_mut().zip(spans.iter()) {
                lanes.copy_from_slice(&rows[s.at..s.at + LANES]);
            }
            for (b, (s, lanes)) in spans.iter().zip(&batch).enumerate() {
                let i = c * BATCH + b;
                let (links, ring) = (s.links as usize, s.ring as usize);
                let mut len = links;
                if links + ring <= LANES && small_ids {
                    // Every lane past the row is dropped, and so is every candidate of the ring
                    // that was not linked before.
                    let mut dropped = !0u32 << (links + ring);
                    if ring > 0
                        && let Some(before) = previous
                    {
                        let before = before.neighbors(i);
                        for (l, &j) in (links..).zip(&lanes[links..links + ring]) {
                            let kept = before.binary_search(&j).is_ok();
                            len += usize::from(kept);
                            dropped |= u32::from(!kept) << l;
                        }
                    } else {
                        dropped |= !0u32 << links;
                    }
                    let out: &mut [u32; 2 * LANES] =
                        (&mut targets[at..at + 2 * LANES]).try_into().unwrap();
                    put_ranked(lanes, u64::from(dropped), out);
                } else {
                    let row = &rows[s.at..s.at + links + ring];
                    targets[at..at + links].copy_from_slice(&row[..links]);
                    if let Some(before) = previous {
                        let before = before.neighbors(i);
                        for &j in &row[links..] {
                            targets[at + len] = j;
                            len += usize::from(before.binary_search(&j).is_ok());
                        }
                    }
                    targets[at..at + len].sort_unstable();
                }
                at += len;
                offsets[i + 1] = at;
            }
        }
        targets.truncate(at);
    }

    /// Pass 1: lays the grid over the agents (`D` coordinates each), sorts them by cell
    /// (`coords`, `ids`, `start`) and notes each agent's place in cell order (`pos`).
    #[inline(never)]
    fn sort_into_cells<const D: usize>(&mut self, outer: f64, positions: &[f64]) -> Grid {
        let dim = D;
        let points: &[[f64; D]] = as_points(positions);
        let finite = |p: &[f64]| p.iter().all(|v| v.is_finite());
        let mut lo = [0.0f64; 3];
        let mut extent = [0.0f64; 3];
        // One pass for the count of finite positions and their bounds.
        let (mut mn, mut mx) = ([f64::INFINITY; D], [f64::NEG_INFINITY; D]);
        let mut count = 0usize;
        for p in points {
            if finite(p) {
                count += 1;
                for a in 0..D {
                    mn[a] = mn[a].min(p[a]);
                    mx[a] = mx[a].max(p[a]);
                }
            }
        }
        for a in 0..D {
            lo[a] = if mn[a].is_finite() { mn[a] } else { 0.0 };
            // Finite even for agents at ±f64::MAX, so the cells can always be counted.
            extent[a] = (mx[a] - mn[a]).clamp(0.0, f64::MAX);
        }
        let budget = (CELLS_PER_AGENT * count.max(1) as f64).max(1.0);
        let min_side = outer / CELLS_PER_RADIUS;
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
        let (cell, start) = (&mut self.cell, &mut self.start);
        start.clear();
        start.resize(total + 1, 0);
        cell.clear();
        cell.extend(points.iter().map(|p| {
            if !finite(p) {
                return u32::MAX;
            }
            let mut c = [0usize; 3];
            for a in 0..D {
                c[a] = grid.cell_of(a, p[a]);
            }
            let c = grid.linear(c);
            start[c + 1] += 1;
            c as u32
        }));
        for c in 0..total {
            start[c + 1] += start[c];
        }
        self.next.clear();
        self.next.extend_from_slice(&start[..total]);
        self.coords.clear();
        self.coords.resize(count * D, 0.0);
        self.ids.clear();
        self.ids.resize(count, 0);
        if self.span.len() < count + 1 {
            self.span.resize(count + 1, Span::default());
        }
        self.pos.clear();
        self.pos.resize(points.len(), count as u32);
        let coords = self.coords.as_chunks_mut::<D>().0;
        for (i, (&c, p)) in cell.iter().zip(points).enumerate() {
            if c != u32::MAX {
                let at = self.next[c as usize] as usize;
                self.next[c as usize] += 1;
                coords[at] = *p;
                self.ids[at] = i as u32;
                self.pos[i] = at as u32;
            }
        }
        grid
    }
}

/// Coordinates as points of `D` values (`values.len()` a multiple of `D`).
fn as_points<const D: usize>(values: &[f64]) -> &[[f64; D]] {
    let (points, rest) = values.as_chunks::<D>();
    debug_assert!(rest.is_empty());
    points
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
