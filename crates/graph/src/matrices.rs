//! Dense graph matrices (adjacency, degree, Laplacian, incidence), Kronecker products and
//! symmetric eigenvalue spectra, all as `faer` matrices.

use faer::{Mat, MatRef, Side};

use crate::GraphError;
use crate::graph::Graph;

impl Graph {
    /// Adjacency matrix A (`n × n`, symmetric, `A_ij = 1` iff `i ~ j`, zero diagonal).
    pub fn adjacency(&self) -> Mat<f64> {
        let n = self.n_nodes();
        let mut a = Mat::zeros(n, n);
        for &(i, j) in self.edges() {
            a[(i, j)] = 1.0;
            a[(j, i)] = 1.0;
        }
        a
    }

    /// Degree matrix D = diag(D_ii), `D_ii = Σ_j A_ij` (paper eq. `laplacian`).
    pub fn degree_matrix(&self) -> Mat<f64> {
        let n = self.n_nodes();
        let mut d = Mat::zeros(n, n);
        for i in 0..n {
            d[(i, i)] = self.degree(i) as f64;
        }
        d
    }

    /// Graph Laplacian L = D − A (paper eq. `laplacian`). Symmetric positive
    /// semidefinite with `L·1 = 0`.
    pub fn laplacian(&self) -> Mat<f64> {
        let n = self.n_nodes();
        let mut l = Mat::zeros(n, n);
        for i in 0..n {
            l[(i, i)] = self.degree(i) as f64;
        }
        for &(i, j) in self.edges() {
            l[(i, j)] = -1.0;
            l[(j, i)] = -1.0;
        }
        l
    }

    /// Oriented incidence matrix H (`m × n`): row `e` for edge `(i, j)` of
    /// [`edges`](Graph::edges) (so `i < j`) has `+1` in column `i` and `−1` in column `j`.
    /// Then `(H x)_e = x_i − x_j`, which is how eq. `global_error_stack` stacks the link
    /// errors via `H ⊗ I_n`, and `Hᵀ H = L`.
    pub fn incidence(&self) -> Mat<f64> {
        edge_incidence(self.n_nodes(), self.edges())
    }

    /// Eigenvalues of L in ascending order (length `n`). The smallest is 0 up to
    /// rounding; the multiplicity of 0 equals [`components`](Graph::components).
    ///
    /// # Errors
    /// [`GraphError::Eigen`] if the dense eigensolver does not converge.
    pub fn laplacian_spectrum(&self) -> Result<Vec<f64>, GraphError> {
        symmetric_eigenvalues(self.laplacian().as_ref(), "the Laplacian")
    }

    /// Algebraic connectivity λ₂(L), the second-smallest Laplacian eigenvalue; positive
    /// iff the graph is connected (compare against a small tolerance, since a
    /// disconnected graph yields λ₂ ≈ ±1e−16). Returns `0.0` when `n == 1`.
    pub fn algebraic_connectivity(&self) -> Result<f64, GraphError> {
        Ok(self.laplacian_spectrum()?.get(1).copied().unwrap_or(0.0))
    }

    /// Largest Laplacian eigenvalue λ_max(L); bounded by `2 · max_degree()`.
    pub fn lambda_max(&self) -> Result<f64, GraphError> {
        Ok(self.laplacian_spectrum()?.last().copied().unwrap_or(0.0))
    }
}

/// Oriented incidence matrix of an arbitrary edge list over `n_nodes` nodes
/// (`edges.len() × n_nodes`): row `e` for edge `(i, j)` has `+1` in column `i` and `−1` in
/// column `j`, so `(H x)_e = x_i − x_j`. Rows follow the order of `edges`, which lets a
/// caller stack the errors of a sub-graph (e.g. a spanning tree in traversal order) without
/// the re-sorting a [`Graph`] would apply; [`Graph::incidence`] is this over the graph's
/// own edges.
///
/// # Panics
/// If an endpoint is `>= n_nodes`.
pub fn edge_incidence(n_nodes: usize, edges: &[(usize, usize)]) -> Mat<f64> {
    let mut h = Mat::zeros(edges.len(), n_nodes);
    for (e, &(i, j)) in edges.iter().enumerate() {
        h[(e, i)] = 1.0;
        h[(e, j)] = -1.0;
    }
    h
}

/// Kronecker product A ⊗ B: the `(ra·rb) × (ca·cb)` block matrix whose block `(i, j)` is
/// `A_ij · B`, i.e. entry `(i·rb + k, j·cb + l)` is `A_ij · B_kl`.
pub fn kron(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
    let (rb, cb) = (b.nrows(), b.ncols());
    Mat::from_fn(a.nrows() * rb, a.ncols() * cb, |r, c| {
        a[(r / rb, c / cb)] * b[(r % rb, c % cb)]
    })
}

/// A ⊗ I_n (paper eq. `Gdef`: G = L ⊗ I_n). Block `(i, j)` is `A_ij · I_n`, which acts
/// on the agent-major stacked state X = [x_1ᵀ … x_Nᵀ]ᵀ of eq. `stacked_state`.
/// Cheaper than [`kron`] with an explicit identity: only the `n` diagonal entries of each
/// block with `A_ij ≠ 0` are written.
pub fn kron_identity(a: MatRef<'_, f64>, n: usize) -> Mat<f64> {
    let mut g = Mat::zeros(a.nrows() * n, a.ncols() * n);
    for i in 0..a.nrows() {
        for j in 0..a.ncols() {
            let v = a[(i, j)];
            if v != 0.0 {
                for k in 0..n {
                    g[(i * n + k, j * n + k)] = v;
                }
            }
        }
    }
    g
}

/// Eigenvalues of a symmetric matrix, ascending. Only the lower triangle is read, so the
/// caller is responsible for symmetry. A `0 × 0` input gives an empty vector. `what` names
/// the matrix in the error.
///
/// # Errors
/// [`GraphError::Eigen`] if an entry is not finite or the eigensolver does not converge.
///
/// # Panics
/// If `a` is not square.
pub fn symmetric_eigenvalues(
    a: MatRef<'_, f64>,
    what: &'static str,
) -> Result<Vec<f64>, GraphError> {
    assert_eq!(
        a.nrows(),
        a.ncols(),
        "symmetric_eigenvalues needs a square matrix, got {}x{}",
        a.nrows(),
        a.ncols()
    );
    if a.nrows() == 0 {
        return Ok(Vec::new());
    }
    // faer's QR iteration on NaN or ±inf gives no convergence or NaN eigenvalues.
    for j in 0..a.ncols() {
        for i in j..a.nrows() {
            let v = a[(i, j)];
            if !v.is_finite() {
                return Err(GraphError::Eigen {
                    what,
                    reason: format!("entry ({i}, {j}) is {v}"),
                });
            }
        }
    }
    let mut eig = a
        .self_adjoint_eigenvalues(Side::Lower)
        .map_err(|e| GraphError::Eigen {
            what,
            reason: format!("the eigensolver failed ({e:?})"),
        })?;
    // faer documents nondecreasing order; sorting guards the contract cheaply.
    eig.sort_by(f64::total_cmp);
    Ok(eig)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    const TOL: f64 = 1e-9;

    fn assert_spectrum(got: &[f64], mut want: Vec<f64>) {
        want.sort_by(f64::total_cmp);
        assert_eq!(got.len(), want.len());
        for (k, (g, w)) in got.iter().zip(&want).enumerate() {
            assert!((g - w).abs() < TOL, "eigenvalue {k}: got {g}, want {w}");
        }
    }

    fn sample_graphs() -> Vec<Graph> {
        vec![
            Graph::complete(5).unwrap(),
            Graph::cycle(6).unwrap(),
            Graph::path(4).unwrap(),
            Graph::star(5).unwrap(),
            Graph::grid(2, 3).unwrap(),
            Graph::from_edges(6, &[(0, 1), (2, 3), (3, 4)]).unwrap(),
        ]
    }

    #[test]
    fn laplacian_kills_ones_and_is_symmetric() {
        for g in sample_graphs() {
            let l = g.laplacian();
            let n = g.n_nodes();
            for i in 0..n {
                let row: f64 = (0..n).map(|j| l[(i, j)]).sum();
                assert_eq!(row, 0.0);
                for j in 0..n {
                    assert_eq!(l[(i, j)], l[(j, i)]);
                }
            }
        }
    }

    #[test]
    fn laplacian_is_degree_minus_adjacency() {
        let g = Graph::from_edges(4, &[(0, 1), (1, 2), (1, 3)]).unwrap();
        let (l, d, a) = (g.laplacian(), g.degree_matrix(), g.adjacency());
        assert_eq!(d[(1, 1)], 3.0);
        assert_eq!(a[(3, 1)], 1.0);
        assert_eq!(a[(0, 2)], 0.0);
        for i in 0..4 {
            for j in 0..4 {
                assert_eq!(l[(i, j)], d[(i, j)] - a[(i, j)]);
            }
        }
    }

    #[test]
    fn incidence_gram_is_laplacian() {
        for g in sample_graphs() {
            let h = g.incidence();
            assert_eq!((h.nrows(), h.ncols()), (g.n_edges(), g.n_nodes()));
            let hth = h.transpose() * &h;
            let l = g.laplacian();
            for i in 0..g.n_nodes() {
                for j in 0..g.n_nodes() {
                    assert!((hth[(i, j)] - l[(i, j)]).abs() < TOL);
                }
            }
        }
        // Orientation: +1 at the smaller endpoint.
        let h = Graph::path(3).unwrap().incidence();
        assert_eq!((h[(1, 1)], h[(1, 2)], h[(1, 0)]), (1.0, -1.0, 0.0));
    }

    #[test]
    fn edge_incidence_keeps_the_given_row_order() {
        // Unsorted, either orientation: rows follow the list, +1 at the first endpoint.
        let h = edge_incidence(4, &[(2, 3), (1, 0), (0, 2)]);
        assert_eq!((h.nrows(), h.ncols()), (3, 4));
        let want = [
            [0.0, 0.0, 1.0, -1.0],
            [-1.0, 1.0, 0.0, 0.0],
            [1.0, 0.0, -1.0, 0.0],
        ];
        for (e, row) in want.iter().enumerate() {
            for (v, &w) in row.iter().enumerate() {
                assert_eq!(h[(e, v)], w, "entry ({e}, {v})");
            }
        }
        let g = Graph::cycle(5).unwrap();
        assert_eq!(edge_incidence(5, g.edges()), g.incidence());
    }

    #[test]
    fn laplacian_is_psd() {
        for g in sample_graphs() {
            let spec = g.laplacian_spectrum().unwrap();
            assert!(spec.iter().all(|&x| x >= -1e-12), "{spec:?}");
            assert!(spec.windows(2).all(|w| w[0] <= w[1]));
        }
    }

    #[test]
    fn complete_spectrum() {
        for n in [2, 3, 6] {
            let mut want = vec![n as f64; n - 1];
            want.push(0.0);
            assert_spectrum(
                &Graph::complete(n).unwrap().laplacian_spectrum().unwrap(),
                want,
            );
        }
    }

    #[test]
    fn cycle_spectrum() {
        for n in [3, 5, 8] {
            let want = (0..n)
                .map(|k| 2.0 - 2.0 * (2.0 * PI * k as f64 / n as f64).cos())
                .collect();
            assert_spectrum(
                &Graph::cycle(n).unwrap().laplacian_spectrum().unwrap(),
                want,
            );
        }
    }

    #[test]
    fn path_spectrum() {
        for n in [1, 2, 4, 7] {
            let want = (0..n)
                .map(|k| 2.0 - 2.0 * (PI * k as f64 / n as f64).cos())
                .collect();
            assert_spectrum(&Graph::path(n).unwrap().laplacian_spectrum().unwrap(), want);
        }
    }

    #[test]
    fn star_spectrum() {
        for n in [2, 3, 6] {
            let mut want = vec![1.0; n - 2];
            want.push(0.0);
            want.push(n as f64);
            assert_spectrum(&Graph::star(n).unwrap().laplacian_spectrum().unwrap(), want);
        }
    }

    #[test]
    fn lambda2_positive_iff_connected() {
        for g in sample_graphs() {
            assert_eq!(g.algebraic_connectivity().unwrap() > TOL, g.is_connected());
        }
        let split = Graph::from_edges(4, &[(0, 1), (2, 3)]).unwrap();
        assert!(split.algebraic_connectivity().unwrap().abs() < TOL);
        assert_eq!(
            Graph::path(1).unwrap().algebraic_connectivity().unwrap(),
            0.0
        );
        assert!((Graph::complete(4).unwrap().lambda_max().unwrap() - 4.0).abs() < TOL);
    }

    #[test]
    fn kron_matches_hand_computation() {
        let a = Mat::from_fn(2, 2, |i, j| [[1.0, 2.0], [3.0, 4.0]][i][j]);
        let b = Mat::from_fn(2, 2, |i, j| [[0.0, 5.0], [6.0, 7.0]][i][j]);
        let want = [
            [0.0, 5.0, 0.0, 10.0],
            [6.0, 7.0, 12.0, 14.0],
            [0.0, 15.0, 0.0, 20.0],
            [18.0, 21.0, 24.0, 28.0],
        ];
        let k = kron(a.as_ref(), b.as_ref());
        assert_eq!((k.nrows(), k.ncols()), (4, 4));
        for (i, row) in want.iter().enumerate() {
            for (j, &w) in row.iter().enumerate() {
                assert_eq!(k[(i, j)], w, "entry ({i}, {j})");
            }
        }
    }

    #[test]
    fn kron_rectangular_shape() {
        let a = Mat::from_fn(2, 3, |i, j| (i * 3 + j) as f64);
        let b = Mat::from_fn(1, 2, |_, j| (j + 1) as f64);
        let k = kron(a.as_ref(), b.as_ref());
        assert_eq!((k.nrows(), k.ncols()), (2, 6));
        assert_eq!(k[(1, 5)], 5.0 * 2.0);
    }

    #[test]
    fn kron_identity_matches_kron_and_rows_sum_to_zero() {
        let l = Graph::path(3).unwrap().laplacian();
        let g = kron_identity(l.as_ref(), 2);
        assert_eq!((g.nrows(), g.ncols()), (6, 6));
        for i in 0..6 {
            let row: f64 = (0..6).map(|j| g[(i, j)]).sum();
            assert_eq!(row, 0.0);
        }
        let eye = Mat::<f64>::identity(2, 2);
        let k = kron(l.as_ref(), eye.as_ref());
        assert_eq!(g, k);
        // Block structure: G[(0, 2)] = L_01 * I_2[(0, 0)] = -1, G[(0, 3)] = 0.
        assert_eq!((g[(0, 2)], g[(0, 3)]), (-1.0, 0.0));
    }

    #[test]
    #[should_panic(expected = "square")]
    fn symmetric_eigenvalues_rejects_non_square() {
        let m = Mat::<f64>::zeros(2, 3);
        let _ = symmetric_eigenvalues(m.as_ref(), "m");
    }

    #[test]
    fn symmetric_eigenvalues_of_non_finite_input_is_an_error_naming_the_matrix() {
        let mut m = Mat::<f64>::identity(3, 3);
        m[(2, 1)] = f64::NAN;
        let e = symmetric_eigenvalues(m.as_ref(), "the test matrix").unwrap_err();
        assert_eq!(
            e.to_string(),
            "eigenvalues of the test matrix: entry (2, 1) is NaN"
        );
        // Only the lower triangle is read.
        m[(2, 1)] = 0.0;
        m[(0, 2)] = f64::INFINITY;
        assert_eq!(symmetric_eigenvalues(m.as_ref(), "m").unwrap(), [1.0; 3]);
    }
}
