//! r-robustness (LeBlanc et al., "Resilient asymptotic consensus in robust networks"): the
//! graph condition under which W-MSR with `F` trimmed values per side is resilient to `F`
//! adversaries in total, namely `(2F + 1)`-robustness.
//!
//! A set `S` is *r-reachable* if some node of `S` has at least `r` neighbours outside `S`;
//! the graph is *r-robust* if of every two disjoint nonempty node sets at least one is
//! r-reachable. The check is exact and enumerates all `3^N` ordered pairs of disjoint sets,
//! so it is done only up to [`MAX_EXACT_NODES`] nodes.

use crate::Graph;

/// Largest graph whose robustness [`robustness`] computes (3^14 ≈ 4.8 million set pairs).
pub const MAX_EXACT_NODES: usize = 14;

/// The robustness of a graph and a pair of sets that limits it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Robustness {
    /// The largest `r` for which the graph is r-robust (0 for a disconnected graph or one
    /// with fewer than two nodes).
    pub r: usize,
    /// Two disjoint nonempty sets neither of which is `(r + 1)`-reachable (ascending node
    /// numbers); `None` for fewer than two nodes.
    pub witness: Option<(Vec<usize>, Vec<usize>)>,
}

impl Robustness {
    /// The largest `F` for which W-MSR is resilient to `F` adversaries in total, i.e. with
    /// `2F + 1 <= r` (0 when not even `F = 1` is supported).
    pub fn max_wmsr_f(&self) -> usize {
        self.r.saturating_sub(1) / 2
    }
}

/// Exact robustness of `g`, or `None` when `g` has more than [`MAX_EXACT_NODES`] nodes.
pub fn robustness(g: &Graph) -> Option<Robustness> {
    let n = g.n_nodes();
    if n > MAX_EXACT_NODES {
        return None;
    }
    if n < 2 {
        return Some(Robustness {
            r: 0,
            witness: None,
        });
    }
    let nbr: Vec<u32> = (0..n)
        .map(|i| g.neighbors(i).iter().fold(0u32, |m, &j| m | (1 << j)))
        .collect();
    let full: u32 = (1u32 << n) - 1;
    // reach[S] = max over i in S of |N_i \ S|: S is r-reachable iff reach[S] >= r.
    let reach: Vec<u32> = (0..=full)
        .map(|s| {
            (0..n)
                .filter(|&i| s & (1 << i) != 0)
                .map(|i| (nbr[i] & !s).count_ones())
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut best = u32::MAX;
    let mut witness = (0u32, 0u32);
    for s1 in 1..=full {
        // No pair with this S1 can lower the minimum.
        if reach[s1 as usize] >= best {
            continue;
        }
        let rest = full & !s1;
        // Every nonempty submask of the complement.
        let mut s2 = rest;
        while s2 != 0 {
            let v = reach[s1 as usize].max(reach[s2 as usize]);
            if v < best {
                best = v;
                witness = (s1, s2);
                if best == 0 {
                    break;
                }
            }
            s2 = (s2 - 1) & rest;
        }
        if best == 0 {
            break;
        }
    }
    let members = |s: u32| (0..n).filter(|&i| s & (1 << i) != 0).collect::<Vec<_>>();
    Some(Robustness {
        r: best as usize,
        witness: Some((members(witness.0), members(witness.1))),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The definition, literally: is `g` r-robust?
    fn is_r_robust(g: &Graph, r: usize) -> bool {
        let n = g.n_nodes();
        let reachable = |s: &[bool]| {
            (0..n).any(|i| s[i] && g.neighbors(i).iter().filter(|&&j| !s[j]).count() >= r)
        };
        // Assign each node to S1 (1), S2 (2) or neither (0).
        let total = 3usize.pow(n as u32);
        (0..total).all(|mut code| {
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
            !s1.contains(&true) || !s2.contains(&true) || reachable(&s1) || reachable(&s2)
        })
    }

    fn check_against_definition(g: &Graph) {
        let rob = robustness(g).unwrap();
        assert!(is_r_robust(g, rob.r), "claimed {}-robust", rob.r);
        assert!(!is_r_robust(g, rob.r + 1), "is {}-robust too", rob.r + 1);
        let (a, b) = rob.witness.unwrap();
        assert!(!a.is_empty() && !b.is_empty() && a.iter().all(|i| !b.contains(i)));
        for s in [&a, &b] {
            let out = |i: usize| g.neighbors(i).iter().filter(|j| !s.contains(j)).count();
            assert!(
                s.iter().all(|&i| out(i) <= rob.r),
                "witness is {}-reachable",
                rob.r + 1
            );
        }
    }

    #[test]
    fn complete_graphs_are_half_n_robust() {
        for n in 2..=9 {
            let rob = robustness(&Graph::complete(n).unwrap()).unwrap();
            assert_eq!(rob.r, n.div_ceil(2), "K_{n}");
        }
        // The paper's K_5 supports W-MSR with F = 1 and no more.
        assert_eq!(
            robustness(&Graph::complete(5).unwrap())
                .unwrap()
                .max_wmsr_f(),
            1
        );
    }

    #[test]
    fn sparse_families_are_one_robust_and_disconnected_zero() {
        for g in [Graph::cycle(6), Graph::path(5), Graph::star(6)] {
            assert_eq!(robustness(&g.unwrap()).unwrap().r, 1);
        }
        let two_parts = Graph::from_edges(4, &[(0, 1), (2, 3)]).unwrap();
        let rob = robustness(&two_parts).unwrap();
        assert_eq!(rob.r, 0);
        assert_eq!(rob.max_wmsr_f(), 0);
        assert!(robustness(&Graph::cycle(MAX_EXACT_NODES + 1).unwrap()).is_none());
    }

    #[test]
    fn matches_the_definition_on_assorted_graphs() {
        for g in [
            Graph::circulant(8, 2),
            Graph::circulant(7, 3),
            Graph::grid(2, 3),
            Graph::erdos_renyi(7, 0.6, 3),
            Graph::erdos_renyi(8, 0.8, 11),
            Graph::complete(6),
        ] {
            check_against_definition(&g.unwrap());
        }
    }
}
