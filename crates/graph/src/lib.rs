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
//! * [`Formation`] — desired positions p_i and displacements d_ij = p_i − p_j.
//! * [`robustness`]: exact r-robustness of small graphs, the condition of W-MSR.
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

mod error;
mod formation;
mod graph;
mod matrices;
pub mod robust;

pub use error::{FormationError, GraphError};
pub use faer::{Mat, MatMut, MatRef};
pub use formation::Formation;
pub use graph::Graph;
pub use matrices::{edge_incidence, kron, kron_identity, symmetric_eigenvalues};
pub use robust::{Robustness, robustness};
