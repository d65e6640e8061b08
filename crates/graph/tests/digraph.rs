//! Structural invariants of [`Digraph`]: both CSRs consistent with the sorted arc list,
//! the directed Laplacian L = D_in − A with zero row sums, and `from_graph` reproducing an
//! undirected graph's neighbour lists in the same order (what makes a digraph with every
//! edge in both directions run exactly like the undirected graph).

use sosh_graph::{Digraph, Graph};

/// One digraph per directed family and size, labelled for failure messages.
fn directed_families() -> Vec<(String, Digraph)> {
    let mut out = Vec::new();
    for n in [1usize, 2, 3, 5, 8, 13] {
        out.push((format!("complete({n})"), Digraph::complete(n).unwrap()));
        out.push((format!("path({n})"), Digraph::path(n).unwrap()));
        if n >= 2 {
            out.push((format!("ring({n})"), Digraph::ring(n).unwrap()));
        }
        for k in 1..n {
            out.push((
                format!("circulant({n}, {k})"),
                Digraph::circulant(n, k).unwrap(),
            ));
        }
        for (p, seed) in [(0.0, 1), (0.2, 2), (0.5, 3), (1.0, 4)] {
            out.push((
                format!("erdos_renyi({n}, {p}, {seed})"),
                Digraph::erdos_renyi(n, p, seed).unwrap(),
            ));
        }
        for k in [0, 1, n / 2, n - 1].into_iter().filter(|&k| k < n) {
            out.push((
                format!("random_k_in({n}, {k}, 7)"),
                Digraph::random_k_in(n, k, 7).unwrap(),
            ));
        }
    }
    out.push((
        "one-way".into(),
        Digraph::from_arcs(6, &[(0, 1), (1, 2), (2, 0), (3, 4), (5, 4), (4, 0)]).unwrap(),
    ));
    out
}

/// One undirected graph per family and size.
fn undirected_families() -> Vec<(String, Graph)> {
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
        for (p, seed) in [(0.0, 1), (0.3, 2), (0.7, 3)] {
            out.push((
                format!("erdos_renyi({n}, {p}, {seed})"),
                Graph::erdos_renyi(n, p, seed).unwrap(),
            ));
        }
        out.push((
            format!("random_geometric({n}, 0.4, 5)"),
            Graph::random_geometric(n, 0.4, 5).unwrap(),
        ));
    }
    out.push(("grid(3, 4)".into(), Graph::grid(3, 4).unwrap()));
    out.push((
        "disconnected".into(),
        Graph::from_edges(9, &[(0, 1), (1, 2), (3, 4), (6, 8)]).unwrap(),
    ));
    out
}

#[test]
fn structure_is_consistent() {
    for (name, d) in directed_families() {
        let n = d.n_nodes();
        let arcs = d.arcs();
        assert!(
            arcs.iter().all(|&(j, i)| j != i && j < n && i < n),
            "{name}"
        );
        assert!(arcs.windows(2).all(|w| w[0] < w[1]), "{name}: not sorted");
        let (in_off, in_src) = d.in_csr();
        let (out_off, out_tgt) = d.out_csr();
        assert_eq!((in_off.len(), out_off.len()), (n + 1, n + 1), "{name}");
        assert_eq!(
            (in_src.len(), out_tgt.len()),
            (arcs.len(), arcs.len()),
            "{name}"
        );
        let in_sum: usize = (0..n).map(|i| d.in_degree(i)).sum();
        let out_sum: usize = (0..n).map(|i| d.out_degree(i)).sum();
        assert_eq!((in_sum, out_sum), (d.n_arcs(), d.n_arcs()), "{name}");
        for i in 0..n {
            let ins = d.in_neighbors(i);
            assert_eq!(ins, &in_src[in_off[i]..in_off[i + 1]], "{name}");
            assert!(ins.windows(2).all(|w| w[0] < w[1]), "{name}: node {i}");
            for &j in ins {
                let j = j as usize;
                assert!(d.has_arc(j, i), "{name}: {j} -> {i}");
                assert!(d.out_neighbors(j).contains(&(i as u32)), "{name}");
            }
            let outs = d.out_neighbors(i);
            assert_eq!(outs, &out_tgt[out_off[i]..out_off[i + 1]], "{name}");
            assert!(outs.windows(2).all(|w| w[0] < w[1]), "{name}: node {i}");
        }
        // Every arc is listed once as an in-neighbour and once as an out-neighbour.
        for &(j, i) in arcs {
            assert!(d.in_neighbors(i).contains(&(j as u32)), "{name}");
        }
        // The arc list round-trips through the validating constructor, in any order.
        assert_eq!(Digraph::from_arcs(n, arcs).unwrap(), d, "{name}");
        let mut shuffled = arcs.to_vec();
        shuffled.reverse();
        assert_eq!(Digraph::from_arcs(n, &shuffled).unwrap(), d, "{name}");
        assert_eq!(d.reversed().reversed(), d, "{name}");
    }
}

#[test]
fn directed_laplacian_is_in_degree_minus_adjacency_with_zero_row_sums() {
    for (name, d) in directed_families() {
        let n = d.n_nodes();
        let l = d.laplacian();
        let a = d.adjacency();
        let deg = d.in_degree_matrix();
        for i in 0..n {
            let row: f64 = (0..n).map(|j| l[(i, j)]).sum();
            assert_eq!(row, 0.0, "{name}: row {i}");
            for j in 0..n {
                assert_eq!(l[(i, j)], deg[(i, j)] - a[(i, j)], "{name}: ({i}, {j})");
                let want = if i == j {
                    d.in_degree(i) as f64
                } else if d.has_arc(j, i) {
                    -1.0
                } else {
                    0.0
                };
                assert_eq!(l[(i, j)], want, "{name}: ({i}, {j})");
            }
        }
        // Column j of L sums to in_degree(j) − out_degree(j): zero only when balanced.
        for j in 0..n {
            let col: f64 = (0..n).map(|i| l[(i, j)]).sum();
            assert_eq!(
                col,
                d.in_degree(j) as f64 - d.out_degree(j) as f64,
                "{name}: column {j}"
            );
        }
        // (L x)_i = Σ_{j → i} (x_i − x_j), the update read off the in-neighbour lists.
        let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.7).sin()).collect();
        for i in 0..n {
            let lx: f64 = (0..n).map(|j| l[(i, j)] * x[j]).sum();
            let direct: f64 = d
                .in_neighbors(i)
                .iter()
                .map(|&j| x[i] - x[j as usize])
                .sum();
            assert!((lx - direct).abs() < 1e-12, "{name}: node {i}");
        }
    }
}

#[test]
fn from_graph_has_the_graphs_neighbour_lists_in_the_same_order() {
    for (name, g) in undirected_families() {
        let d = Digraph::from_graph(&g);
        let n = g.n_nodes();
        assert_eq!(d.n_nodes(), n, "{name}");
        assert_eq!(d.n_arcs(), 2 * g.n_edges(), "{name}");
        let (g_off, g_tgt) = g.csr();
        for (off, idx) in [d.in_csr(), d.out_csr()] {
            assert_eq!(off, g_off, "{name}");
            let idx: Vec<usize> = idx.iter().map(|&v| v as usize).collect();
            assert_eq!(idx, g_tgt, "{name}");
        }
        for i in 0..n {
            let ins: Vec<usize> = d.in_neighbors(i).iter().map(|&v| v as usize).collect();
            assert_eq!(ins, g.neighbors(i), "{name}: node {i}");
            assert_eq!(d.in_degree(i), g.degree(i), "{name}");
        }
        assert_eq!(d.max_in_degree(), g.max_degree(), "{name}");
        assert!(d.is_symmetric(), "{name}");
        assert_eq!(d.to_graph().as_ref(), Some(&g), "{name}");
        assert_eq!(d.reversed(), d, "{name}");
        assert_eq!(d.laplacian(), g.laplacian(), "{name}");
        assert_eq!(d.adjacency(), g.adjacency(), "{name}");
        // Connectivity notions agree: strongly connected iff connected.
        assert_eq!(d.is_strongly_connected(), g.is_connected(), "{name}");
        assert_eq!(d.strong_components().0, g.components(), "{name}");
    }
    // The digraph of both arcs of every edge given as arcs is the same value.
    let g = Graph::erdos_renyi(9, 0.5, 21).unwrap();
    let arcs: Vec<(usize, usize)> = g
        .edges()
        .iter()
        .flat_map(|&(i, j)| [(j, i), (i, j)])
        .collect();
    assert_eq!(
        Digraph::from_arcs(9, &arcs).unwrap(),
        Digraph::from_graph(&g)
    );
}

#[test]
fn spanning_tree_roots_reach_every_node() {
    for (name, d) in directed_families() {
        let n = d.n_nodes();
        let reach_all = |root: usize| {
            let mut seen = vec![false; n];
            let mut stack = vec![root];
            seen[root] = true;
            while let Some(v) = stack.pop() {
                for &w in d.out_neighbors(v) {
                    if !seen[w as usize] {
                        seen[w as usize] = true;
                        stack.push(w as usize);
                    }
                }
            }
            seen.iter().all(|&s| s)
        };
        let want: Vec<usize> = (0..n).filter(|&v| reach_all(v)).collect();
        assert_eq!(d.spanning_tree_roots(), want, "{name}");
        assert_eq!(d.is_strongly_connected(), want.len() == n, "{name}");
        // Components are numbered topologically: arcs never go to a lower number.
        let (_, comp) = d.strong_components();
        assert!(
            d.arcs().iter().all(|&(j, i)| comp[j] <= comp[i]),
            "{name}: {comp:?}"
        );
    }
}
