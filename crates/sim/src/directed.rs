//! Directed graphs in the simulator: [`Directed`], a digraph with the static mask of its
//! underlying undirected graph's neighbour slots whose arc is missing (those slots are
//! always [`Arrival::Absent`]), and the arrivals the views get on it.
//!
//! The experiment's `graph` of a directed kind is the digraph's underlying undirected graph:
//! agent `i` has a slot for `j` wherever `j → i` or `i → j` is an arc, so every rule and
//! kernel keeps the one CSR layout. A slot whose arc `j → i` is missing never carries a
//! message: it is out of control and detection at every step, which makes every built-in
//! method run on in-neighbours.

use sosh_graph::{Digraph, Graph};
use sosh_mitigate::Arrival;

/// A directed network: its digraph and, per CSR link of the underlying graph, whether the
/// link's arc exists.
#[derive(Debug, Clone)]
pub struct Directed {
    digraph: Digraph,
    /// Per CSR link `l` of agent `i` for neighbour `j`: `Fresh` when `j → i` is an arc,
    /// `Absent` otherwise; empty when every link has its arc (a symmetric digraph).
    mask: Vec<Arrival>,
}

impl Directed {
    /// The mask of `digraph` over the slots of `universe`, its underlying undirected graph.
    ///
    /// # Panics
    /// If `universe` has another node count or lacks an edge of an arc.
    pub fn new(digraph: Digraph, universe: &Graph) -> Directed {
        assert_eq!(digraph.n_nodes(), universe.n_nodes(), "node counts differ");
        let (offsets, targets) = universe.csr();
        let mut mask = Vec::new();
        if !digraph.is_symmetric() {
            mask = vec![Arrival::Absent; targets.len()];
            for i in 0..universe.n_nodes() {
                let slots = &targets[offsets[i]..offsets[i + 1]];
                for &j in digraph.in_neighbors(i) {
                    let s = slots
                        .binary_search(&(j as usize))
                        .expect("the universe has an edge for every arc");
                    mask[offsets[i] + s] = Arrival::Fresh;
                }
            }
        }
        Directed { digraph, mask }
    }

    /// The digraph.
    pub fn digraph(&self) -> &Digraph {
        &self.digraph
    }

    /// Whether every link of the underlying graph has its arc both ways (nothing is masked,
    /// and the run is that of the undirected graph).
    pub fn is_symmetric(&self) -> bool {
        self.mask.is_empty()
    }

    /// Per CSR link of the underlying graph, `Fresh` where the arc exists and `Absent`
    /// where it does not; empty for a symmetric digraph.
    pub fn mask(&self) -> &[Arrival] {
        &self.mask
    }

    /// Whether CSR link `l` of the underlying graph has its arc.
    pub fn present(&self, l: usize) -> bool {
        self.mask.get(l).is_none_or(|&a| a == Arrival::Fresh)
    }
}

/// What the views get at a step: `delivered` (per link, empty when every message arrived)
/// with every link of a missing arc `Absent`. Borrows the mask itself when nothing else is
/// missing, else writes into `buf`.
pub(crate) fn arrivals<'a>(
    directed: Option<&'a Directed>,
    delivered: &'a [Arrival],
    buf: &'a mut Vec<Arrival>,
) -> &'a [Arrival] {
    let Some(mask) = directed.map(Directed::mask).filter(|m| !m.is_empty()) else {
        return delivered;
    };
    if delivered.is_empty() {
        return mask;
    }
    buf.clear();
    buf.extend(delivered.iter().zip(mask).map(|(&a, &m)| {
        if m == Arrival::Absent {
            Arrival::Absent
        } else {
            a
        }
    }));
    buf
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The path 0 → 1 → 2 over the undirected path: agent 1 hears 0, not 2; agent 2 hears 1;
    /// agent 0 hears nobody.
    #[test]
    fn masks_the_slots_of_missing_arcs() {
        let d = Digraph::path(3).unwrap();
        let g = crate::spec::underlying_graph(&d).unwrap();
        let dir = Directed::new(d, &g);
        // CSR: 0:[1], 1:[0, 2], 2:[1].
        use Arrival::{Absent, Fresh};
        assert_eq!(dir.mask(), &[Absent, Fresh, Absent, Fresh]);
        assert!(!dir.is_symmetric());
        // A lost message stays lost, a missing arc is absent whatever arrived.
        let mut buf = Vec::new();
        let delivered = [Fresh, Arrival::Held, Fresh, Arrival::Held];
        assert_eq!(
            arrivals(Some(&dir), &delivered, &mut buf),
            &[Absent, Arrival::Held, Absent, Arrival::Held]
        );
        assert_eq!(arrivals(Some(&dir), &[], &mut buf), dir.mask());
        // Both arcs of every edge: nothing masked.
        let both = Directed::new(Digraph::from_graph(&g), &g);
        assert!(both.is_symmetric() && both.present(0));
        assert!(arrivals(Some(&both), &[], &mut buf).is_empty());
    }
}
