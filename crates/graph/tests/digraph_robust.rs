//! Robustness of digraphs against the definitions (LeBlanc et al. 2013) evaluated
//! literally over all `3^N` assignments of nodes to S1, S2 or neither; the undirected check
//! reproduced, witness included, by the digraph with both arcs of every edge; known values
//! (directed path and ring, complete digraphs) and the implications between the
//! conditions.

use sosh_graph::{
    Digraph, Graph, GraphError, digraph_robustness, digraph_rs_violation,
    necessary_robustness_violation, robustness, wmsr_check,
};

/// `|N_i^in \ S|`.
fn outside(d: &Digraph, i: usize, s: &[bool]) -> usize {
    d.in_neighbors(i)
        .iter()
        .filter(|&&j| !s[j as usize])
        .count()
}

/// `|X_S^r|`: nodes of `S` with at least `r` in-neighbours outside `S`.
fn x_count(d: &Digraph, s: &[bool], r: usize) -> usize {
    (0..s.len())
        .filter(|&i| s[i] && outside(d, i, s) >= r)
        .count()
}

/// Every ordered pair of disjoint nonempty sets, as membership vectors.
fn pairs(n: usize) -> impl Iterator<Item = (Vec<bool>, Vec<bool>)> {
    (0..3usize.pow(n as u32)).filter_map(move |mut code| {
        let mut s1 = vec![false; n];
        let mut s2 = vec![false; n];
        for i in 0..n {
            match code % 3 {
                1 => s1[i] = true,
                2 => s2[i] = true,
                _ => {}
            }
            code /= 3;
        }
        (s1.contains(&true) && s2.contains(&true)).then_some((s1, s2))
    })
}

/// The definition, literally: is `d` (r, s)-robust? (r, 1) is r-robust.
fn is_rs_robust(d: &Digraph, r: usize, s: usize) -> bool {
    pairs(d.n_nodes()).all(|(s1, s2)| {
        let (x1, x2) = (x_count(d, &s1, r), x_count(d, &s2, r));
        let size = |v: &[bool]| v.iter().filter(|&&b| b).count();
        x1 == size(&s1) || x2 == size(&s2) || x1 + x2 >= s
    })
}

fn is_r_robust(d: &Digraph, r: usize) -> bool {
    pairs(d.n_nodes()).all(|(s1, s2)| {
        let reachable = |s: &[bool]| (0..s.len()).any(|i| s[i] && outside(d, i, s) >= r);
        reachable(&s1) || reachable(&s2)
    })
}

fn mask(n: usize, set: &[usize]) -> Vec<bool> {
    let mut m = vec![false; n];
    for &i in set {
        m[i] = true;
    }
    m
}

/// Asserts that `(a, b)` are disjoint, nonempty, ascending, and neither is r-reachable.
fn assert_unreachable_pair(d: &Digraph, a: &[usize], b: &[usize], r: usize, what: &str) {
    let n = d.n_nodes();
    assert!(!a.is_empty() && !b.is_empty(), "{what}: empty set");
    assert!(a.iter().all(|i| !b.contains(i)), "{what}: not disjoint");
    assert!(a.windows(2).all(|w| w[0] < w[1]) && b.windows(2).all(|w| w[0] < w[1]));
    for s in [a, b] {
        let m = mask(n, s);
        assert!(
            s.iter().all(|&i| outside(d, i, &m) < r),
            "{what}: {s:?} is {r}-reachable"
        );
    }
}

/// Small digraphs of every kind, labelled.
fn small_digraphs() -> Vec<(String, Digraph)> {
    let mut out = Vec::new();
    for n in 1..=7usize {
        for (p, seed) in [(0.2, 1), (0.4, 2), (0.6, 3), (0.8, 4), (0.9, 5)] {
            out.push((
                format!("erdos_renyi({n}, {p}, {seed})"),
                Digraph::erdos_renyi(n, p, seed).unwrap(),
            ));
        }
        for k in (1..n).step_by(2) {
            out.push((
                format!("random_k_in({n}, {k}, 6)"),
                Digraph::random_k_in(n, k, 6).unwrap(),
            ));
            out.push((
                format!("circulant({n}, {k})"),
                Digraph::circulant(n, k).unwrap(),
            ));
        }
        out.push((format!("path({n})"), Digraph::path(n).unwrap()));
        out.push((format!("complete({n})"), Digraph::complete(n).unwrap()));
    }
    out
}

#[test]
fn exact_robustness_matches_the_definition() {
    for (name, d) in small_digraphs() {
        let rob = digraph_robustness(&d).unwrap();
        if d.n_nodes() < 2 {
            assert_eq!((rob.r, rob.witness), (0, None), "{name}");
            continue;
        }
        assert!(is_r_robust(&d, rob.r), "{name}: claimed {}-robust", rob.r);
        assert!(!is_r_robust(&d, rob.r + 1), "{name}: {}-robust", rob.r + 1);
        let (a, b) = rob.witness.unwrap();
        assert_unreachable_pair(&d, &a, &b, rob.r + 1, &name);
    }
}

#[test]
fn rs_violation_matches_the_definition() {
    for (name, d) in small_digraphs()
        .into_iter()
        .filter(|(_, d)| d.n_nodes() <= 6)
    {
        let n = d.n_nodes();
        for r in 0..=4 {
            for s in 0..=n + 1 {
                let got = digraph_rs_violation(&d, r, s).unwrap();
                let want = n < 2 || is_rs_robust(&d, r, s);
                assert_eq!(got.is_none(), want, "{name}: ({r}, {s})");
                if let Some((a, b)) = got {
                    let (m1, m2) = (mask(n, &a), mask(n, &b));
                    assert!(a.iter().all(|i| !b.contains(i)), "{name}");
                    let (x1, x2) = (x_count(&d, &m1, r), x_count(&d, &m2, r));
                    assert!(x1 < a.len() && x2 < b.len() && x1 + x2 < s, "{name}");
                }
            }
            // (r, 1)-robust is r-robust.
            assert_eq!(
                digraph_rs_violation(&d, r, 1).unwrap().is_none(),
                n < 2 || is_r_robust(&d, r),
                "{name}: r = {r}"
            );
        }
    }
}

#[test]
fn both_directions_of_every_edge_give_the_undirected_robustness_and_witness() {
    let mut graphs = Vec::new();
    for n in 1..=10usize {
        for seed in 0..6 {
            for p in [0.3, 0.5, 0.7, 0.9] {
                graphs.push(Graph::erdos_renyi(n, p, seed * 31 + n as u64).unwrap());
            }
        }
        graphs.push(Graph::complete(n).unwrap());
        graphs.push(Graph::path(n).unwrap());
        if n >= 3 {
            graphs.push(Graph::cycle(n).unwrap());
        }
        for k in 1..n.div_ceil(2) {
            graphs.push(Graph::circulant(n, k).unwrap());
        }
    }
    graphs.push(Graph::grid(3, 4).unwrap());
    graphs.push(Graph::random_geometric(14, 0.5, 3).unwrap());
    graphs.push(Graph::from_edges(6, &[(0, 1), (1, 2), (3, 4)]).unwrap());
    for g in graphs {
        let d = Digraph::from_graph(&g);
        let want = robustness(&g).unwrap();
        assert_eq!(digraph_robustness(&d).unwrap(), want, "{:?}", g.edges());
        for f in 0..3 {
            let check = wmsr_check(&d, f).unwrap();
            assert_eq!(check.robustness, want);
            assert_eq!(
                check.is_robust(),
                g.n_nodes() < 2 || want.r > 2 * f,
                "{:?}",
                g.edges()
            );
        }
    }
}

#[test]
fn directed_path_is_one_robust_and_not_two_robust() {
    // S is not 1-reachable iff every i in S has i − 1 in S (or is 0): S is a prefix
    // {0, …, k}. Two prefixes always meet, so the path is 1-robust (node 0 roots it); with
    // every in-degree at most 1 no set is 2-reachable, so not 2-robust.
    for n in 2..=12 {
        let d = Digraph::path(n).unwrap();
        let rob = digraph_robustness(&d).unwrap();
        assert_eq!(rob.r, 1, "path({n})");
        let (a, b) = rob.witness.clone().unwrap();
        assert_unreachable_pair(&d, &a, &b, 2, "path");
        // The W-MSR condition: F = 0 holds, F = 1 fails with a warning naming the sets.
        assert!(wmsr_check(&d, 0).unwrap().is_robust());
        let check = wmsr_check(&d, 1).unwrap();
        assert!(!check.is_robust());
        assert_eq!(check.witness(), Some((&a[..], &b[..])));
        let msg = check.warning().unwrap();
        assert!(
            msg.starts_with("the digraph is 1-robust, not (2F+1) = 3-robust"),
            "{msg}"
        );
        assert!(msg.contains(&format!("{a:?}")) && msg.contains(&format!("{b:?}")));
        assert!(msg.contains("the largest F it supports is 0"), "{msg}");
        assert!(!msg.contains('\n'));
        // Not (2, 2)-robust either: no node has 2 in-neighbours, so every X^2 is empty.
        assert!(!check.is_f_total_robust(), "path({n})");
        assert!(!msg.contains("(F+1, F+1)"), "{msg}");
    }
    assert_eq!(
        digraph_robustness(&Digraph::path(5).unwrap())
            .unwrap()
            .witness,
        Some((vec![0], vec![1, 2, 3, 4]))
    );
}

#[test]
fn direction_matters() {
    // Hub 0 sending to every leaf: 0 roots a spanning tree, 1-robust.
    let out_star = Digraph::from_arcs(5, &[(0, 1), (0, 2), (0, 3), (0, 4)]).unwrap();
    assert_eq!(digraph_robustness(&out_star).unwrap().r, 1);
    // Every leaf sending to the hub: the leaves hear nobody, 0-robust.
    let in_star = out_star.reversed();
    let rob = digraph_robustness(&in_star).unwrap();
    assert_eq!(rob.r, 0);
    let (a, b) = rob.witness.unwrap();
    assert_unreachable_pair(&in_star, &a, &b, 1, "in-star");
    // A directed ring is 1-robust (only V itself is closed under predecessors).
    for n in 2..=9 {
        assert_eq!(digraph_robustness(&Digraph::ring(n).unwrap()).unwrap().r, 1);
    }
}

#[test]
fn complete_digraphs_are_half_n_robust_and_no_more() {
    for n in 2..=14 {
        let d = Digraph::complete(n).unwrap();
        let rob = digraph_robustness(&d).unwrap();
        assert_eq!(rob.r, n.div_ceil(2), "K_{n}");
        let (a, b) = rob.witness.unwrap();
        assert_unreachable_pair(&d, &a, &b, rob.r + 1, "complete");
        if n <= 7 {
            assert!(is_r_robust(&d, rob.r) && !is_r_robust(&d, rob.r + 1));
        }
    }
    // K_5 supports W-MSR with F = 1 and no more, as in the undirected check.
    let k5 = Digraph::complete(5).unwrap();
    assert!(wmsr_check(&k5, 1).unwrap().is_robust());
    assert_eq!(wmsr_check(&k5, 1).unwrap().warning(), None);
    // K_4 is 2-robust, not 3-robust, yet (2, 2)-robust: the warning says
    // that F = 1 attackers in total who broadcast one value are still tolerated.
    let k4 = wmsr_check(&Digraph::complete(4).unwrap(), 1).unwrap();
    assert!(!k4.is_robust() && k4.is_f_total_robust());
    let msg = k4.warning().unwrap();
    assert!(
        msg.starts_with("the digraph is 2-robust, not (2F+1) = 3-robust"),
        "{msg}"
    );
    assert!(msg.ends_with("; it is (F+1, F+1) = (2, 2)-robust, which suffices for F = 1 attackers in total that send all their receivers the same value"), "{msg}");
    // K_n is (F+1, F+1)-robust exactly when n >= 2F + 1: X^(F+1) of a set is the whole
    // set up to n − F − 1 nodes and empty beyond, and two disjoint sets of n − F nodes
    // each fit only when n <= 2F.
    for n in 2..=9 {
        for f in 1..=3 {
            let check = wmsr_check(&Digraph::complete(n).unwrap(), f).unwrap();
            assert_eq!(check.is_f_total_robust(), n > 2 * f, "K_{n}, F = {f}");
        }
    }
    let f2 = wmsr_check(&k5, 2).unwrap();
    assert!(!f2.is_robust());
    assert!(
        f2.warning()
            .unwrap()
            .contains("not (2F+1) = 5-robust, so W-MSR is not guaranteed to tolerate F = 2")
    );
}

#[test]
fn implications_between_the_conditions() {
    for (name, d) in small_digraphs() {
        let n = d.n_nodes();
        if n < 2 {
            continue;
        }
        let r = digraph_robustness(&d).unwrap().r;
        // 1-robust exactly when some node roots a spanning tree.
        assert_eq!(r >= 1, d.has_spanning_tree(), "{name}");
        // For r >= 2, r-robust forces every in-degree to be at least r.
        if r >= 2 {
            assert!(d.min_in_degree() >= r, "{name}");
        }
        for f in 0..=3 {
            let check = wmsr_check(&d, f).unwrap();
            assert_eq!(check.is_robust(), r > 2 * f, "{name}");
            // (2F+1)-robust implies (F+1, F+1)-robust.
            if check.is_robust() {
                assert!(check.is_f_total_robust(), "{name}: F = {f}");
                assert_eq!(check.warning(), None);
            } else {
                assert!(check.warning().is_some());
            }
        }
        // (r, s) is monotone in both arguments.
        for rr in 1..=3 {
            for s in 1..=n {
                if digraph_rs_violation(&d, rr, s).unwrap().is_none() {
                    assert!(digraph_rs_violation(&d, rr - 1, s).unwrap().is_none());
                    assert!(digraph_rs_violation(&d, rr, s - 1).unwrap().is_none());
                }
            }
        }
    }
}

#[test]
fn necessary_conditions_are_sound() {
    let mut found = 0;
    for (name, d) in small_digraphs() {
        let exact = digraph_robustness(&d).unwrap().r;
        for r in 0..=5 {
            if let Some((a, b)) = necessary_robustness_violation(&d, r) {
                found += 1;
                assert!(exact < r, "{name}: {exact}-robust yet refuted at {r}");
                assert_unreachable_pair(&d, &a, &b, r, &name);
            }
        }
        // Below 2, the spanning-tree test is exact.
        if d.n_nodes() >= 2 {
            assert_eq!(
                necessary_robustness_violation(&d, 1).is_some(),
                exact == 0,
                "{name}"
            );
        }
    }
    assert!(found > 50, "only {found} refutations");
    // Works beyond the exact checks' limit: a 1000-node directed ring is not 2-robust.
    let ring = Digraph::ring(1000).unwrap();
    let (a, b) = necessary_robustness_violation(&ring, 2).unwrap();
    assert_eq!((a.len(), b.len()), (1, 999));
    assert_eq!(necessary_robustness_violation(&ring, 1), None);
    let two_roots = Digraph::from_arcs(30, &[(0, 2), (1, 2)]).unwrap();
    let (a, b) = necessary_robustness_violation(&two_roots, 1).unwrap();
    assert_unreachable_pair(&two_roots, &a, &b, 1, "two roots");
}

#[test]
fn exact_checks_are_limited_in_size() {
    let max = sosh_graph::robust::MAX_EXACT_DIGRAPH_NODES;
    let big = Digraph::complete(max + 1).unwrap();
    let err = digraph_robustness(&big).unwrap_err();
    assert_eq!(
        err,
        GraphError::TooLargeForExactCheck {
            what: "r-robustness",
            n: max + 1,
            max
        }
    );
    assert_eq!(
        err.to_string(),
        format!(
            "exact r-robustness check is limited to {max} nodes, got {}",
            max + 1
        )
    );
    assert!(matches!(
        digraph_rs_violation(&big, 1, 1),
        Err(GraphError::TooLargeForExactCheck { .. })
    ));
    assert!(matches!(
        wmsr_check(&big, 1),
        Err(GraphError::TooLargeForExactCheck { .. })
    ));
    // At the limit the check runs: a directed circulant receiving from 6 predecessors.
    let at = Digraph::circulant(max, 6).unwrap();
    let rob = digraph_robustness(&at).unwrap();
    assert!((1..=6).contains(&rob.r), "r = {}", rob.r);
    let (a, b) = rob.witness.unwrap();
    assert_unreachable_pair(&at, &a, &b, rob.r + 1, "circulant at the limit");
}
