//! `ProximityTracker`: the proximity graph followed step after step with a candidate list
//! (neighbour list with a skin, as in molecular dynamics), the same graphs as rebuilding
//! every step, with a fallback to plain rebuilds for swarms that move too fast for lists.
//!
//! The candidate list holds every pair within `R = (r(1 + h) + s)(1 + 10⁻⁹)` at reference
//! positions `q` (skin `s`). While every agent is at most `s/2` from its reference position
//! no pair outside the list can come within `r(1 + h)`, so filtering the list with the
//! linking rule gives the whole graph; the list is rebuilt only when an agent has moved
//! farther.

use super::{Proximity, ProximityGrid, ProximityLinks, as_points, extend_sorted};
use crate::GraphError;

/// The default skin, as a fraction of the outer radius `r(1 + h)` (see docs/performance.md:
/// 0.2, 0.25 and 0.3 measured on the benchmark's swarm; lists last about `(s/0.2)²` times as
/// long as at 0.2 for about `((1.1 + s)/1.3)²` times the candidates at h = 0.1).
const DEFAULT_SKIN: f64 = 0.25;

/// The longest run of plain rebuilds after lists that kept expiring too soon.
const MAX_BACKOFF: usize = 64;

/// Steps a list must serve to pay for itself: building one costs about 2.7 rebuilds and
/// filtering it about a quarter of one a step (docs/performance.md), so lists that serve
/// fewer than about 4 steps are slower than rebuilding every step; 5 leaves a margin.
const SHORTEST_LIST: usize = 5;

/// Relative widening of the candidates' radius, which covers rounding. Every computed
/// squared distance, `Σ (p_a − q_a)²` of terms `≥ 0`, is the true one within a factor
/// `1 ± 4ε` (ε = 2⁻⁵³: the difference, square and sum each round by a relative ε, as long as
/// nothing underflows or overflows, which the radius checks rule out), and so are `r²`,
/// `(s/2)²` and `R²`. A pair linked at `x` is then truly at most `r(1 + h)(1 + 4ε)` apart,
/// each of its agents at most `(s/2)(1 + 4ε)` from its reference position, so the pair was
/// at most `(r(1 + h) + s)(1 + 4ε)` apart at `q`, which computes to below `R²` by a factor
/// of about `1 − 2·10⁻⁹`: it is in the list.
const WIDENING: f64 = 1e-9;

/// Outer radii whose squares lie below this are followed by plain rebuilds: the distances'
/// terms could underflow, and the argument for lists speaks of relative errors only.
const SMALLEST_SQUARE: f64 = 1e-280;

/// Values a row is copied by at once, past its end into room that is written again or cut
/// (longer rows are copied by length).
const LANES: usize = 16;

/// Where the graph of the previous step is kept.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Previous {
    /// There is none: the first step, after `reset`, or the number of agents changed.
    None,
    /// The graph of the last filter: the candidates flagged in `linked`, staged in `staged`.
    Flags,
    /// `last` (and, right after a list is built, the candidates flagged in `linked`).
    Graph,
}

/// Proximity graphs of a moving swarm, one a step, each exactly what
/// [`ProximityGrid::rebuild`] gives with the previous step's graph (hysteresis), at about
/// half its work when the agents move little between steps (a hundredth of the radius a
/// step: docs/performance.md), and about its work when they move too fast for lists.
///
/// ```
/// use sosh_graph::{Proximity, ProximityGrid, ProximityLinks, ProximityTracker};
///
/// let rule = Proximity::new(1.0, 0.2).unwrap();
/// let mut tracker = ProximityTracker::new(rule, 2).unwrap();
/// let mut x = vec![0.0, 0.0, 0.9, 0.0, 5.0, 5.0];
/// let (mut out, mut prev) = (ProximityLinks::default(), None::<ProximityLinks>);
/// for _ in 0..10 {
///     tracker.step(&x, &mut out).unwrap();
///     // The same graph as a rebuild from the previous one.
///     let mut want = ProximityLinks::default();
///     ProximityGrid::new().rebuild(&rule, &x, 2, prev.as_ref(), &mut want).unwrap();
///     assert_eq!(out, want);
///     prev = Some(want);
///     x[2] += 0.012; // agent 1 drifts off to 1.008: still linked (hysteresis)
/// }
/// assert!(out.has_link(0, 1));
/// assert_eq!(tracker.rebuilds(), 1); // one candidate list served all ten steps
/// ```
#[derive(Debug, Clone)]
pub struct ProximityTracker {
    rule: Proximity,
    dim: usize,
    /// The skin, absolute, and `(skin/2)²`, the squared displacement a list tolerates.
    skin: f64,
    tolerance: f64,
    /// The rule that finds the candidates: radius `R`, no hysteresis. `None` when lists
    /// cannot be trusted at this radius (see `SMALLEST_SQUARE`): every step is a rebuild.
    wide: Option<Proximity>,
    grid: ProximityGrid,
    /// The agents in the cell order of the list's grid (finite at the reference positions
    /// only), and per agent its place in that order (`order.len()` when not finite).
    order: Vec<u32>,
    place: Vec<u32>,
    /// The reference positions the list was built at, in agent order, and this step's in
    /// cell order (finite agents only): the filter reads the positions of an agent's
    /// candidates near its own.
    reference: Vec<f64>,
    now: Vec<f64>,
    /// The candidates per agent in cell order (`rows[k]..rows[k + 1]` for place `k`): within
    /// `R` at `reference`, ascending by agent; as agents and as places; and whether each
    /// was linked at the previous step (when `previous` is `Flags`).
    rows: Vec<usize>,
    ids: Vec<u32>,
    places: Vec<u32>,
    linked: Vec<bool>,
    /// The graph of the last filter in cell order: per place its linked candidates
    /// (`staged[starts[k]..starts[k + 1]]`, and one empty row past the last place), with
    /// `LANES` values of room at the end.
    staged: Vec<u32>,
    starts: Vec<usize>,
    /// Whether the list is that of `reference` and the current number of agents.
    listed: bool,
    /// Steps the current list has served.
    age: usize,
    previous: Previous,
    /// The previous step's graph (when `previous` is `Graph`), and room for the next.
    last: ProximityLinks,
    spare: ProximityLinks,
    n_agents: usize,
    /// The fallback: plain rebuilds still to come, and the length of the last such run.
    plain_left: usize,
    backoff: usize,
    rebuilds: usize,
    plain_steps: usize,
}

impl ProximityTracker {
    /// A tracker of graphs under `rule` of agents with `dim` coordinates (`1..=3`), with
    /// the default skin (a quarter of `r(1 + h)`) and no previous graph.
    ///
    /// # Errors
    /// `dim` outside `1..=3`.
    pub fn new(rule: Proximity, dim: usize) -> Result<Self, GraphError> {
        if !(1..=3).contains(&dim) {
            return Err(GraphError::InvalidParameter {
                name: "dim",
                reason: format!("must be 1, 2 or 3, got {dim}"),
            });
        }
        let mut tracker = Self {
            rule,
            dim,
            skin: 0.0,
            tolerance: 0.0,
            wide: None,
            grid: ProximityGrid::new(),
            order: Vec::new(),
            place: Vec::new(),
            reference: Vec::new(),
            now: Vec::new(),
            rows: Vec::new(),
            ids: Vec::new(),
            places: Vec::new(),
            linked: Vec::new(),
            staged: Vec::new(),
            starts: Vec::new(),
            listed: false,
            age: 0,
            previous: Previous::None,
            last: ProximityLinks::default(),
            spare: ProximityLinks::default(),
            n_agents: 0,
            plain_left: 0,
            backoff: 0,
            rebuilds: 0,
            plain_steps: 0,
        };
        tracker.set_skin(DEFAULT_SKIN);
        Ok(tracker)
    }

    /// The same tracker with a skin of `fraction` (finite, `≥ 0`) of the outer radius
    /// `r(1 + h)`: wider skins keep lists longer, at more candidates to filter every step.
    ///
    /// # Errors
    /// `fraction` negative or not finite.
    pub fn with_skin(mut self, fraction: f64) -> Result<Self, GraphError> {
        if !(fraction.is_finite() && fraction >= 0.0) {
            return Err(GraphError::InvalidParameter {
                name: "skin",
                reason: format!("must be finite and >= 0, got {fraction}"),
            });
        }
        self.set_skin(fraction);
        self.listed = false;
        Ok(self)
    }

    fn set_skin(&mut self, fraction: f64) {
        let outer = self.rule.outer_radius();
        self.skin = fraction * outer;
        self.tolerance = (0.5 * self.skin) * (0.5 * self.skin);
        let radius = (outer + self.skin) * (1.0 + WIDENING);
        // Squares far from both ends of the range, so that the errors stay relative.
        let fits = outer * outer >= SMALLEST_SQUARE && radius * radius <= 0.25 * f64::MAX;
        self.wide = Proximity::new(radius, 0.0).ok().filter(|_| fits);
    }

    /// The linking rule.
    pub fn rule(&self) -> &Proximity {
        &self.rule
    }

    /// The skin, absolute: lists are kept while no agent has moved more than half of it.
    pub fn skin(&self) -> f64 {
        self.skin
    }

    /// How many candidate lists were built since the tracker was made.
    pub fn rebuilds(&self) -> usize {
        self.rebuilds
    }

    /// How many steps were plain rebuilds (the fallback) since the tracker was made.
    pub fn plain_steps(&self) -> usize {
        self.plain_steps
    }

    /// Forgets the previous graph (the next step has none, as for a new trial), the
    /// candidate list and the fallback's state; keeps the memory and the counts.
    pub fn reset(&mut self) {
        self.previous = Previous::None;
        self.listed = false;
        self.age = 0;
        self.plain_left = 0;
        self.backoff = 0;
    }

    /// The graph of `positions` (`n·dim` values, agent-major) into `out`: exactly what
    /// `ProximityGrid::rebuild(rule, positions, dim, previous, out)` gives, `previous` the
    /// graph of the previous call, or `None` on the first call, after [`Self::reset`] and
    /// when the number of agents differs from the previous call's. `out`'s contents are not
    /// read.
    ///
    /// # Errors
    /// `positions` not a multiple of `dim`, or more than `u32::MAX - 1` agents.
    pub fn step(&mut self, positions: &[f64], out: &mut ProximityLinks) -> Result<(), GraphError> {
        let dim = self.dim;
        if !positions.len().is_multiple_of(dim) {
            return Err(GraphError::InvalidParameter {
                name: "dim",
                reason: format!("must divide the {} coordinates, got {dim}", positions.len()),
            });
        }
        let n = positions.len() / dim;
        if n >= u32::MAX as usize {
            return Err(GraphError::InvalidParameter {
                name: "positions",
                reason: format!("fewer than {} agents, got {n}", u32::MAX),
            });
        }
        if n != self.n_agents {
            self.previous = Previous::None;
            self.listed = false;
            self.n_agents = n;
        }
        let Some(wide) = self.wide.filter(|_| self.plain_left == 0) else {
            self.plain_left = self.plain_left.saturating_sub(1);
            return self.plain(positions, out);
        };
        if self.listed && self.within_skin(positions) {
            self.filter(out);
            return Ok(());
        }
        if self.listed && self.age < SHORTEST_LIST {
            // The list did not pay for itself: rebuild plainly for a while, longer each time
            // this happens in a row.
            self.backoff = (2 * self.backoff).clamp(1, MAX_BACKOFF);
            self.plain_left = self.backoff - 1;
            return self.plain(positions, out);
        }
        self.list(&wide, positions);
        self.filter(out);
        Ok(())
    }

    /// Whether every agent is within half the skin of its reference position (not when a
    /// position is not finite: NaN compares false, and an agent not finite at the reference
    /// is not in the list); the positions into `now`, in cell order, on the way.
    fn within_skin(&mut self, positions: &[f64]) -> bool {
        match self.dim {
            1 => self.gather_within::<1>(positions),
            2 => self.gather_within::<2>(positions),
            _ => self.gather_within::<3>(positions),
        }
    }

    fn gather_within<const D: usize>(&mut self, positions: &[f64]) -> bool {
        // Every agent was finite at the reference, so each has a place in `now`.
        if self.now.len() != positions.len() || self.reference.len() != positions.len() {
            return false;
        }
        let lim = self.tolerance;
        let x = as_points::<D>(positions);
        let q = as_points::<D>(&self.reference);
        let now = self.now.as_chunks_mut::<D>().0;
        let mut ok = true;
        // In agent order: the reads stream, and the positions are scattered to their places
        // (stores that do not wait, where gathering them waited on a load each).
        for ((p, e), &k) in x.iter().zip(q).zip(&self.place) {
            let mut disp2 = 0.0;
            for a in 0..D {
                disp2 += (p[a] - e[a]) * (p[a] - e[a]);
            }
            ok &= disp2 <= lim;
            now[k as usize] = *p;
        }
        ok
    }

    /// The previous step's graph into `last`, if it is kept as the last filter's.
    fn keep_previous(&mut self) {
        if self.previous == Previous::Flags {
            let mut last = std::mem::take(&mut self.last);
            self.write_staged(&mut last);
            self.last = last;
            self.previous = Previous::Graph;
        }
    }

    /// A step by `ProximityGrid::rebuild` from the previous graph.
    fn plain(&mut self, positions: &[f64], out: &mut ProximityLinks) -> Result<(), GraphError> {
        self.keep_previous();
        let previous = (self.previous == Previous::Graph).then_some(&self.last);
        self.grid
            .rebuild(&self.rule, positions, self.dim, previous, &mut self.spare)?;
        std::mem::swap(&mut self.last, &mut self.spare);
        out.clone_from(&self.last);
        self.previous = Previous::Graph;
        self.listed = false;
        self.plain_steps += 1;
        Ok(())
    }

    /// A new candidate list at `positions`, each candidate flagged as linked when it is in
    /// the previous graph.
    fn list(&mut self, wide: &Proximity, positions: &[f64]) {
        self.keep_previous();
        // `step` checked the dimension and the number of agents, as `rebuild` would.
        self.grid.cell_rows(wide, positions, self.dim, false);
        // The grid's cell order and its positions in that order, and the list in it, read
        // from the grid's rows in the same order.
        let grid = &self.grid;
        self.order.clone_from(&grid.ids);
        self.place.clone_from(&grid.pos);
        self.reference.clear();
        self.reference.extend_from_slice(positions);
        self.now.clone_from(&grid.coords);
        let had_previous = self.previous == Previous::Graph;
        let (rows, ids, places) = (&mut self.rows, &mut self.ids, &mut self.places);
        let (linked, place, last) = (&mut self.linked, &self.place, &self.last);
        rows.clear();
        rows.push(0);
        ids.clear();
        places.clear();
        linked.clear();
        let small_ids = positions.len() / self.dim <= i32::MAX as usize;
        for (k, &i) in self.order.iter().enumerate() {
            let at = ids.len();
            extend_sorted(ids, grid.links_at(k), small_ids);
            let row = &ids[at..];
            places.extend(row.iter().map(|&j| place[j as usize]));
            if had_previous {
                // Both rows ascending: one merge.
                let before = last.neighbors(i as usize);
                let mut b = 0;
                linked.extend(row.iter().map(|&j| {
                    while b < before.len() && before[b] < j {
                        b += 1;
                    }
                    b < before.len() && before[b] == j
                }));
            } else {
                linked.resize(ids.len(), false);
            }
            rows.push(ids.len());
        }
        self.listed = true;
        self.age = 0;
        self.rebuilds += 1;
    }

    /// The graph at the positions in `now` from the candidate list, the flags updated to it.
    fn filter(&mut self, out: &mut ProximityLinks) {
        match self.dim {
            1 => self.filter_in::<1>(out),
            2 => self.filter_in::<2>(out),
            _ => self.filter_in::<3>(out),
        }
        self.previous = Previous::Flags;
        self.age += 1;
        if self.age >= SHORTEST_LIST {
            self.backoff = 0;
        }
    }

    fn filter_in<const D: usize>(&mut self, out: &mut ProximityLinks) {
        let points = as_points::<D>(&self.now);
        // The flags hold the previous graph: the last filter's, or `last`'s from the list.
        let had_previous = self.previous != Previous::None;
        // `Proximity::links`'s bounds, the same products.
        let r2 = self.rule.radius * self.rule.radius;
        let outer = self.rule.outer_radius();
        let out2 = outer * outer;
        // In cell order: every read of a position is near the last ones. The linked
        // candidates are staged in the same order, and copied into agent order after.
        self.staged.resize(self.ids.len() + LANES, 0);
        // Slices, not the vectors: the stores of the loop cannot then move their headers.
        let (staged, starts) = (&mut self.staged[..], &mut self.starts);
        let (rows, places, ids) = (&self.rows[..], &self.places[..], &self.ids[..]);
        let linked = &mut self.linked[..];
        starts.clear();
        starts.push(0);
        let mut len = 0;
        for (k, p) in points.iter().enumerate() {
            let (from, to) = (rows[k], rows[k + 1]);
            let row = places[from..to].iter().zip(&ids[from..to]);
            for ((&m, &j), was) in row.zip(&mut linked[from..to]) {
                let e = points[m as usize];
                let mut d2 = 0.0;
                for a in 0..D {
                    d2 += (p[a] - e[a]) * (p[a] - e[a]);
                }
                // `d2 <= r2 || (before && d2 <= out2)`, without branches.
                let kept = (d2 <= r2) | (had_previous & *was & (d2 <= out2));
                *was = kept;
                staged[len] = j;
                len += usize::from(kept);
            }
            starts.push(len);
        }
        starts.push(len);
        self.write_staged(out);
    }

    /// The staged rows into `out` in agent order. Each row is read at its place, a copy of
    /// `LANES` values whatever its length, so that no branch waits on a row's length.
    fn write_staged(&self, out: &mut ProximityLinks) {
        let (staged, starts) = (&self.staged, &self.starts);
        let total = starts[starts.len() - 1];
        out.offsets.clear();
        out.offsets.push(0);
        if out.targets.len() < total + LANES {
            out.targets.resize(total + LANES, 0);
        }
        let mut len = 0;
        for &k in &self.place {
            let (from, to) = (starts[k as usize], starts[k as usize + 1]);
            let n = to - from;
            if n <= LANES {
                out.targets[len..len + LANES].copy_from_slice(&staged[from..from + LANES]);
            } else {
                out.targets[len..len + n].copy_from_slice(&staged[from..to]);
            }
            len += n;
            out.offsets.push(len);
        }
        out.targets.truncate(len);
    }
}

#[cfg(test)]
mod tests;
