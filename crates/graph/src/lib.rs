//! `sosh-graph`: communication graphs and target formations for the SOSH formation
//! controller.
//!
//! Main types and functions:
//!
//! * [`Graph`] — an undirected simple graph 𝒢 = (𝒱, ℰ) on nodes `0..N`, with constructor
//!   families ([`Graph::complete`], [`Graph::cycle`], [`Graph::path`], [`Graph::star`],
//!   [`Graph::grid`], [`Graph::circulant`], seeded [`Graph::erdos_renyi`] and
//!   [`Graph::random_geometric`]) and CSR neighbour lists.
//! * Dense matrices of a graph: [`Graph::adjacency`] A, [`Graph::degree_matrix`] D,
//!   [`Graph::laplacian`] L = D − A (paper eq. `laplacian`), [`Graph::incidence`] H with
//!   Hᵀ H = L (used to stack link errors in eq. `global_error_stack`; [`edge_incidence`]
//!   for any edge list in its own order), and the Laplacian
//!   spectrum ([`Graph::laplacian_spectrum`], [`Graph::algebraic_connectivity`],
//!   [`Graph::lambda_max`]).
//! * [`kron`] and [`kron_identity`] for G = L ⊗ I_n (paper eq. `Gdef`), and
//!   [`symmetric_eigenvalues`].
//! * [`Digraph`] — a directed simple graph (arc `j → i`: agent `i` receives from `j`) with
//!   in- and out-neighbour CSR lists of `u32` node numbers, constructor families
//!   ([`Digraph::from_arcs`], [`Digraph::from_graph`] with both arcs of every edge,
//!   [`Digraph::complete`], [`Digraph::ring`], [`Digraph::path`], [`Digraph::circulant`],
//!   seeded [`Digraph::erdos_renyi`] and [`Digraph::random_k_in`]), the directed Laplacian
//!   L = D_in − A ([`Digraph::laplacian`]), strong components and spanning-tree roots.
//! * [`Proximity`] and [`ProximityGrid`] — the graph of agents at most a radius apart
//!   (with hysteresis), rebuilt from positions with a cell grid into [`ProximityLinks`];
//!   [`ProximityTracker`] follows it step after step with candidate lists, the same graphs
//!   at less work when agents move little.
//! * [`Formation`] — desired positions p_i and displacements d_ij = p_i − p_j.
//! * [`robustness`]: exact r-robustness of small graphs, the condition of W-MSR; for
//!   digraphs [`digraph_robustness`], (r, s)-robustness ([`digraph_rs_violation`]) and the
//!   (2F+1)-robustness check of W-MSR with its witness and warning ([`wmsr_check`]).
//! * [`GraphError`] and [`FormationError`] for rejected inputs and failed eigensolves.
//!
//! ```
//! use sosh_graph::{kron_identity, Graph};
//!
//! let g = Graph::complete(4).unwrap();
//! let l = g.laplacian();
//!
//! // L · 1 = 0: every row of the Laplacian sums to zero.
//! for i in 0..4 {
//!     let row: f64 = (0..4).map(|j| l[(i, j)]).sum();
//!     assert_eq!(row, 0.0);
//! }
//!
//! // Spectrum of K_4 is {0, 4, 4, 4}.
//! let spec = g.laplacian_spectrum().unwrap();
//! let want = [0.0, 4.0, 4.0, 4.0];
//! assert!(spec.iter().zip(want).all(|(s, w)| (s - w).abs() < 1e-9));
//! assert!(g.algebraic_connectivity().unwrap() > 0.0); // connected
//!
//! // G = L ⊗ I_2 acts on stacked planar states.
//! let big = kron_identity(l.as_ref(), 2);
//! assert_eq!((big.nrows(), big.ncols()), (8, 8));
//! ```
//!
//! Digraphs read in-neighbours; one with both arcs of every edge is the undirected graph:
//!
//! ```
//! use sosh_graph::{Digraph, Graph, digraph_robustness, robustness, wmsr_check};
//!
//! // 0 → 1 → 2 → 3: node 2 receives from node 1 only.
//! let path = Digraph::path(4).unwrap();
//! assert_eq!(path.in_neighbors(2), &[1]);
//! let l = path.laplacian();
//! assert_eq!((l[(2, 2)], l[(2, 1)], l[(1, 2)]), (1.0, -1.0, 0.0));
//!
//! // A directed path is 1-robust (node 0 roots a spanning tree) but not 3-robust, so
//! // W-MSR with F = 1 gets a warning naming two sets that cannot be told apart.
//! assert_eq!(digraph_robustness(&path).unwrap().r, 1);
//! let check = wmsr_check(&path, 1).unwrap();
//! assert!(!check.is_robust());
//! assert!(check.warning().unwrap().contains("not (2F+1) = 3-robust"));
//!
//! // K_5 with both arcs of every edge: the undirected answer, witness included.
//! let k5 = Graph::complete(5).unwrap();
//! let both = Digraph::from_graph(&k5);
//! assert_eq!(both.in_neighbors(0), &[1, 2, 3, 4]);
//! assert_eq!(digraph_robustness(&both).unwrap(), robustness(&k5).unwrap());
//! assert!(wmsr_check(&both, 1).unwrap().is_robust());
//! ```

mod digraph;
mod error;
mod formation;
mod graph;
mod matrices;
mod proximity;
pub mod robust;

pub use digraph::Digraph;
pub use error::{FormationError, GraphError};
pub use faer::{Mat, MatMut, MatRef};
pub use formation::Formation;
pub use graph::Graph;
pub use matrices::{edge_incidence, kron, kron_identity, symmetric_eigenvalues};
pub use proximity::{
    Proximity, ProximityGrid, ProximityLinks, proximity_brute_force, track::ProximityTracker,
};
pub use robust::{
    Robustness, SetPair, WmsrCheck, digraph_robustness, digraph_rs_violation,
    necessary_robustness_violation, robustness, wmsr_check,
};
