//! Unit tests of `digraph`.

use super::*;

#[test]
fn from_arcs_sorts_and_builds_both_csrs() {
    let d = Digraph::from_arcs(4, &[(3, 1), (0, 2), (1, 0), (0, 1)]).unwrap();
    assert_eq!(d.arcs(), &[(0, 1), (0, 2), (1, 0), (3, 1)]);
    assert_eq!(d.in_neighbors(1), &[0, 3]);
    assert_eq!(d.in_neighbors(3), &[] as &[u32]);
    assert_eq!(d.out_neighbors(0), &[1, 2]);
    assert_eq!(d.out_neighbors(3), &[1]);
    let (off, src) = d.in_csr();
    assert_eq!(off, &[0, 1, 3, 4, 4]);
    assert_eq!(src, &[1, 0, 3, 0]);
    let (off, tgt) = d.out_csr();
    assert_eq!(off, &[0, 2, 3, 3, 4]);
    assert_eq!(tgt, &[1, 2, 0, 1]);
    assert!(d.has_arc(3, 1) && !d.has_arc(1, 3));
    assert!(d.has_arc(0, 1) && d.has_arc(1, 0));
    assert!(!d.has_arc(0, 9) && !d.has_arc(9, 0) && !d.has_arc(2, 2));
    assert_eq!((d.in_degree(1), d.out_degree(1)), (2, 1));
    assert_eq!((d.max_in_degree(), d.min_in_degree()), (2, 0));
    assert!(!d.is_symmetric());
    assert_eq!(d.to_graph(), None);
}

#[test]
fn rejects_invalid_arcs_with_typed_errors() {
    assert_eq!(
        Digraph::from_arcs(5, &[(0, 1), (3, 3)]),
        Err(GraphError::SelfLoop { node: 3 })
    );
    let dup = Digraph::from_arcs(3, &[(1, 2), (2, 1), (1, 2)]).unwrap_err();
    assert_eq!(dup, GraphError::DuplicateArc { from: 1, to: 2 });
    assert_eq!(dup.to_string(), "duplicate directed edge 1 -> 2");
    assert_eq!(
        Digraph::from_arcs(5, &[(7, 0)]),
        Err(GraphError::OutOfRange { node: 7, n: 5 })
    );
    // Range is checked before the loop test, as for undirected graphs.
    assert_eq!(
        Digraph::from_arcs(5, &[(5, 5)]),
        Err(GraphError::OutOfRange { node: 5, n: 5 })
    );
    assert!(matches!(
        Digraph::from_arcs(0, &[]),
        Err(GraphError::InvalidParameter { name: "n", .. })
    ));
}

#[test]
fn rejects_bad_parameters() {
    assert!(Digraph::complete(0).is_err());
    assert!(Digraph::ring(1).is_err());
    assert!(Digraph::path(0).is_err());
    assert!(Digraph::circulant(5, 0).is_err());
    assert!(Digraph::circulant(5, 5).is_err());
    assert_eq!(
        Digraph::circulant(5, 4).unwrap(),
        Digraph::complete(5).unwrap()
    );
    assert!(Digraph::random_k_in(5, 5, 0).is_err());
    assert!(Digraph::random_k_in(1, 0, 0).is_ok());
    for p in [-0.1, 1.5, f64::NAN] {
        assert!(Digraph::erdos_renyi(5, p, 0).is_err(), "p = {p}");
    }
    assert_eq!(
        Digraph::erdos_renyi(5, 1.5, 0).unwrap_err().to_string(),
        "invalid parameter p: must be in [0, 1], got 1.5"
    );
    if usize::BITS > 32 {
        let err = Digraph::path(u32::MAX as usize + 1).unwrap_err();
        assert!(matches!(
            err,
            GraphError::InvalidParameter { name: "n", .. }
        ));
    }
}

#[test]
fn families_have_their_degrees() {
    let k = Digraph::complete(6).unwrap();
    assert_eq!(k.n_arcs(), 30);
    assert!((0..6).all(|i| k.in_degree(i) == 5 && k.out_degree(i) == 5));
    assert!(k.is_symmetric());
    assert_eq!(k.to_graph(), Some(Graph::complete(6).unwrap()));

    let r = Digraph::ring(5).unwrap();
    assert_eq!(r.n_arcs(), 5);
    assert_eq!(r.in_neighbors(0), &[4]);
    assert_eq!(r.in_neighbors(3), &[2]);
    assert!(r.is_strongly_connected());
    let two = Digraph::ring(2).unwrap();
    assert_eq!(two.arcs(), &[(0, 1), (1, 0)]);

    let p = Digraph::path(4).unwrap();
    assert_eq!(p.arcs(), &[(0, 1), (1, 2), (2, 3)]);
    assert_eq!(p.in_degree(0), 0);
    assert!(!p.is_strongly_connected());
    assert_eq!(p.spanning_tree_roots(), vec![0]);

    for (n, k) in [(5, 1), (7, 3), (9, 8)] {
        let c = Digraph::circulant(n, k).unwrap();
        assert!((0..n).all(|i| c.in_degree(i) == k && c.out_degree(i) == k));
        assert!(c.has_arc(n - k, 0), "n = {n}, k = {k}");
        assert_eq!(c.has_arc(1, 0), k == n - 1, "n = {n}, k = {k}");
    }
    assert_eq!(Digraph::circulant(6, 1).unwrap(), Digraph::ring(6).unwrap());
}

#[test]
fn erdos_renyi_is_seeded_and_exact_at_the_extremes() {
    assert_eq!(Digraph::erdos_renyi(7, 0.0, 1).unwrap().n_arcs(), 0);
    assert_eq!(
        Digraph::erdos_renyi(7, 1.0, 1).unwrap(),
        Digraph::complete(7).unwrap()
    );
    let a = Digraph::erdos_renyi(30, 0.2, 9).unwrap();
    assert_eq!(a, Digraph::erdos_renyi(30, 0.2, 9).unwrap());
    assert_ne!(a, Digraph::erdos_renyi(30, 0.2, 10).unwrap());
    // The two directions are independent: at p = 0.5 some links are one-way.
    assert!(!Digraph::erdos_renyi(20, 0.5, 3).unwrap().is_symmetric());
}

#[test]
fn random_k_in_has_in_degree_k_without_loops() {
    for (n, k, seed) in [(10, 3, 1), (50, 1, 2), (6, 5, 3), (1000, 4, 4)] {
        let d = Digraph::random_k_in(n, k, seed).unwrap();
        assert!((0..n).all(|i| d.in_degree(i) == k), "n = {n}, k = {k}");
        assert_eq!(d, Digraph::random_k_in(n, k, seed).unwrap());
    }
    assert_eq!(
        Digraph::random_k_in(6, 5, 3).unwrap(),
        Digraph::complete(6).unwrap()
    );
    // Every sender is equally likely: over many nodes each of the n − 1 others is
    // picked about k/(n − 1) of the time.
    let d = Digraph::random_k_in(4001, 2, 5).unwrap();
    let mut gap_counts = [0usize; 4];
    for (from, to) in d.arcs() {
        // Distance behind the receiver, 1..=4000; bucket into quarters.
        let gap = (to + 4001 - from) % 4001;
        gap_counts[(gap - 1) / 1000] += 1;
    }
    for c in gap_counts {
        assert!((1800..2200).contains(&c), "{gap_counts:?}");
    }
}

#[test]
fn components_and_roots() {
    // 0 → 1 → 2 → 0 is a cycle feeding 3 → 4 ⇄ 5.
    let d =
        Digraph::from_arcs(6, &[(0, 1), (1, 2), (2, 0), (2, 3), (3, 4), (4, 5), (5, 4)]).unwrap();
    let (count, comp) = d.strong_components();
    assert_eq!(count, 3);
    assert_eq!(comp, vec![0, 0, 0, 1, 2, 2]);
    assert_eq!(d.spanning_tree_roots(), vec![0, 1, 2]);
    assert!(d.has_spanning_tree());
    // Two sources: nobody reaches both 0 and 2.
    let v = Digraph::from_arcs(3, &[(0, 1), (2, 1)]).unwrap();
    assert!(v.spanning_tree_roots().is_empty());
    assert_eq!(v.reversed().spanning_tree_roots(), vec![1]);
    assert_eq!(Digraph::path(1).unwrap().spanning_tree_roots(), vec![0]);
    assert!(Digraph::path(1).unwrap().is_strongly_connected());
    assert_eq!(Digraph::from_arcs(3, &[]).unwrap().strong_components().0, 3);
}

#[test]
fn reversed_swaps_in_and_out() {
    let d = Digraph::erdos_renyi(12, 0.3, 4).unwrap();
    let r = d.reversed();
    assert_eq!(r.reversed(), d);
    for i in 0..12 {
        assert_eq!(r.in_neighbors(i), d.out_neighbors(i));
        assert_eq!(r.out_neighbors(i), d.in_neighbors(i));
    }
}
