//! Cross-family invariants of `sosh-graph`: structural consistency (sorted edges, CSR),
//! Laplacian identities (L·1 = 0, symmetry, Hᵀ H = L, PSD, trace = 2m), and the spectral
//! link between zero eigenvalues and connectivity, for every constructor at a few sizes.

use sosh_graph::{Formation, Graph, kron_identity};

const TOL: f64 = 1e-9;

/// One graph per constructor family and size, labelled for failure messages.
fn all_families() -> Vec<(String, Graph)> {
    let mut out = Vec::new();
    for n in [1usize, 2, 3, 5, 8, 13] {
        out.push((format!("complete({n})"), Graph::complete(n).unwrap()));
        out.push((format!("path({n})"), Graph::path(n).unwrap()));
        if n >= 2 {
            out.push((format!("star({n})"), Graph::star(n).unwrap()));
        }
        if n >= 3 {
            out.push((format!("cycle({n})"), Graph::cycle(n).unwrap()));
        }
        for k in 1..n.div_ceil(2) {
            out.push((
                format!("circulant({n}, {k})"),
                Graph::circulant(n, k).unwrap(),
            ));
        }
        for (p, seed) in [(0.0, 1), (0.2, 2), (0.5, 3), (1.0, 4)] {
            out.push((
                format!("erdos_renyi({n}, {p}, {seed})"),
                Graph::erdos_renyi(n, p, seed).unwrap(),
            ));
        }
        for (r, seed) in [(0.0, 5), (0.3, 6), (0.7, 7)] {
            out.push((
                format!("random_geometric({n}, {r}, {seed})"),
                Graph::random_geometric(n, r, seed).unwrap(),
            ));
        }
    }
    for (r, c) in [(1, 1), (1, 4), (2, 2), (3, 4)] {
        out.push((format!("grid({r}, {c})"), Graph::grid(r, c).unwrap()));
    }
    out.push((
        "disconnected".into(),
        Graph::from_edges(9, &[(0, 1), (1, 2), (3, 4), (6, 8)]).unwrap(),
    ));
    out
}

#[test]
fn structure_is_consistent() {
    for (name, g) in all_families() {
        let n = g.n_nodes();
        let edges = g.edges();
        assert!(edges.iter().all(|&(i, j)| i < j && j < n), "{name}");
        assert!(edges.windows(2).all(|w| w[0] < w[1]), "{name}: not sorted");
        let (offsets, targets) = g.csr();
        assert_eq!(offsets.len(), n + 1, "{name}");
        assert_eq!(targets.len(), 2 * g.n_edges(), "{name}");
        let degree_sum: usize = (0..n).map(|i| g.degree(i)).sum();
        assert_eq!(degree_sum, 2 * g.n_edges(), "{name}");
        for i in 0..n {
            let nb = g.neighbors(i);
            assert_eq!(nb, &targets[offsets[i]..offsets[i + 1]], "{name}");
            assert!(nb.windows(2).all(|w| w[0] < w[1]), "{name}: node {i}");
            assert!(nb.iter().all(|&j| j != i && g.has_edge(j, i)), "{name}");
        }
        // The edge list round-trips through the validating constructor.
        assert_eq!(Graph::from_edges(n, edges).unwrap(), g, "{name}");
    }
}

#[test]
fn laplacian_identities() {
    for (name, g) in all_families() {
        let n = g.n_nodes();
        let l = g.laplacian();
        let (d, a) = (g.degree_matrix(), g.adjacency());
        let mut trace = 0.0;
        for i in 0..n {
            let row: f64 = (0..n).map(|j| l[(i, j)]).sum();
            assert_eq!(row, 0.0, "{name}: L·1 row {i}");
            trace += l[(i, i)];
            for j in 0..n {
                assert_eq!(l[(i, j)], l[(j, i)], "{name}: symmetry");
                assert_eq!(l[(i, j)], d[(i, j)] - a[(i, j)], "{name}: L = D - A");
            }
        }
        assert_eq!(trace, 2.0 * g.n_edges() as f64, "{name}: trace");

        let h = g.incidence();
        assert_eq!((h.nrows(), h.ncols()), (g.n_edges(), n), "{name}");
        let hth = h.transpose() * &h;
        for i in 0..n {
            for j in 0..n {
                assert!((hth[(i, j)] - l[(i, j)]).abs() < TOL, "{name}: HᵀH = L");
            }
        }

        let gk = kron_identity(l.as_ref(), 3);
        assert_eq!((gk.nrows(), gk.ncols()), (3 * n, 3 * n), "{name}");
        for r in 0..3 * n {
            let row: f64 = (0..3 * n).map(|c| gk[(r, c)]).sum();
            assert_eq!(row, 0.0, "{name}: (L ⊗ I)·1");
        }
    }
}

#[test]
fn spectrum_matches_connectivity() {
    for (name, g) in all_families() {
        let spec = g.laplacian_spectrum().unwrap();
        assert_eq!(spec.len(), g.n_nodes(), "{name}");
        assert!(spec.windows(2).all(|w| w[0] <= w[1]), "{name}: ascending");
        assert!(spec.iter().all(|&x| x >= -1e-12), "{name}: PSD {spec:?}");
        assert!(spec[0].abs() < TOL, "{name}: λ₁ = 0");
        let zeros = spec.iter().filter(|x| x.abs() < 1e-8).count();
        assert_eq!(zeros, g.components(), "{name}: zero multiplicity");
        assert_eq!(
            g.algebraic_connectivity().unwrap() > 1e-8,
            g.is_connected() && g.n_nodes() > 1,
            "{name}: λ₂"
        );
        let sum: f64 = spec.iter().sum();
        assert!((sum - 2.0 * g.n_edges() as f64).abs() < 1e-8, "{name}: Σλ");
        assert!(
            g.lambda_max().unwrap() <= 2.0 * g.max_degree() as f64 + TOL,
            "{name}: λ_max ≤ 2Δ"
        );
    }
}

#[test]
fn formation_edge_displacements_vanish_error_at_target() {
    // With X = stacked target positions, (H ⊗ I_n) X − d = 0 (eq. global_error_stack).
    for (g, f) in [
        (
            Graph::cycle(6).unwrap(),
            Formation::regular_polygon(6, 2.0).unwrap(),
        ),
        (
            Graph::grid(2, 3).unwrap(),
            Formation::grid(2, 3, 1.5).unwrap(),
        ),
        (Graph::path(4).unwrap(), Formation::line(4, 1.0, 3).unwrap()),
    ] {
        let dim = f.dim();
        let hk = sosh_graph::kron_identity(g.incidence().as_ref(), dim);
        let x = f.translated(&vec![0.7; dim]);
        let d = f.edge_displacements(&g);
        for (r, &dr) in d.iter().enumerate() {
            let e: f64 = (0..hk.ncols()).map(|c| hk[(r, c)] * x.positions()[c]).sum();
            assert!((e - dr).abs() < 1e-12);
        }
    }
}
