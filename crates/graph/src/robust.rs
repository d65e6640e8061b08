//! r-robustness (LeBlanc et al., "Resilient asymptotic consensus in robust networks"): the
//! graph condition under which W-MSR with `F` trimmed values per side is resilient to `F`
//! adversaries in total, namely `(2F + 1)`-robustness.
//!
//! A set `S` is *r-reachable* if some node of `S` has at least `r` neighbours outside `S`;
//! the graph is *r-robust* if of every two disjoint nonempty node sets at least one is
//! r-reachable. The check is exact and enumerates all `3^N` ordered pairs of disjoint sets,
//! so it is done only up to [`MAX_EXACT_NODES`] nodes.
//!
//! # Digraphs
//!
//! The definitions are stated for digraphs, on in-neighbours (the nodes a node receives
//! from); an undirected graph is the digraph with both arcs of every edge:
//!
//! ```text
//! S is r-reachable      ⇔  ∃ i ∈ S : |N_i^in \ S| ≥ r
//! X_S^r                 =  { i ∈ S : |N_i^in \ S| ≥ r }
//! D is r-robust         ⇔  ∀ nonempty disjoint S1, S2 : S1 or S2 is r-reachable
//! D is (r, s)-robust    ⇔  ∀ nonempty disjoint S1, S2 :
//!                            |X_S1^r| = |S1|  or  |X_S2^r| = |S2|  or  |X_S1^r| + |X_S2^r| ≥ s
//! ```
//!
//! r-robust is (r, 1)-robust. In LeBlanc et al.'s analysis, W-MSR with parameter `F`
//! reaches resilient consensus against `F` malicious agents in total (each sending the same
//! value to all its receivers) exactly when the digraph is (F + 1, F + 1)-robust, and
//! (2F + 1)-robustness implies it (and also covers `F` malicious agents per
//! neighbourhood). A digraph is 1-robust exactly when it has a rooted spanning tree
//! ([`Digraph::has_spanning_tree`]), and for `r ≥ 2` an r-robust digraph has every
//! in-degree at least `r`.
//!
//! [`digraph_robustness`], [`digraph_rs_violation`] and [`wmsr_check`] are exact for up to
//! [`MAX_EXACT_DIGRAPH_NODES`] nodes and return [`GraphError::TooLargeForExactCheck`]
//! beyond. They do not enumerate the `3^N` pairs: with a table over the `2^N` sets and its
//! minimum over subsets (`O(N 2^N)` time, `2^N` bytes per table),
//!
//! ```text
//! reach(S) = max_{i ∈ S} |N_i^in \ S|          (S is r-reachable ⇔ reach(S) ≥ r)
//! low(M)   = min_{∅ ≠ T ⊆ M} reach(T)
//! r_max    = min_{∅ ≠ S1 ⊊ V} max(reach(S1), low(V \ S1))
//! ```
//!
//! and likewise for (r, s) with `|X_S^r|` in place of `reach`.
//! [`necessary_robustness_violation`] is a cheap test of the necessary conditions above for
//! digraphs of any size.

use crate::{Digraph, Graph, GraphError};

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

/// Two disjoint nonempty node sets, each ascending: a witness that a robustness condition
/// fails.
pub type SetPair = (Vec<usize>, Vec<usize>);

/// Largest digraph accepted by the exact digraph checks ([`digraph_robustness`],
/// [`digraph_rs_violation`], [`wmsr_check`]): their tables take `2^20` bytes each and
/// `O(20 · 2^20)` steps.
pub const MAX_EXACT_DIGRAPH_NODES: usize = 20;

/// `TooLargeForExactCheck` above [`MAX_EXACT_DIGRAPH_NODES`], else the in-neighbour bit
/// mask of every node.
fn in_masks(d: &Digraph, what: &'static str) -> Result<Vec<u32>, GraphError> {
    let n = d.n_nodes();
    if n > MAX_EXACT_DIGRAPH_NODES {
        return Err(GraphError::TooLargeForExactCheck {
            what,
            n,
            max: MAX_EXACT_DIGRAPH_NODES,
        });
    }
    Ok((0..n)
        .map(|i| d.in_neighbors(i).iter().fold(0u32, |m, &j| m | (1 << j)))
        .collect())
}

/// For every set `S` (a bit mask over `masks.len()` nodes), `value(S, |N_i^in \ S|)`
/// folded over `i ∈ S` by `fold`, starting from `init`.
fn set_table(masks: &[u32], init: u8, fold: impl Fn(u8, u32) -> u8) -> Vec<u8> {
    let full: u32 = (1u32 << masks.len()) - 1;
    (0..=full)
        .map(|s| {
            let mut acc = init;
            let mut bits = s;
            while bits != 0 {
                let i = bits.trailing_zeros() as usize;
                acc = fold(acc, (masks[i] & !s).count_ones());
                bits &= bits - 1;
            }
            acc
        })
        .collect()
}

/// `low[M] = min over nonempty T ⊆ M of table[T]`, and `u8::MAX` for the empty set.
fn subset_min(table: &[u8]) -> Vec<u8> {
    let mut low = table.to_vec();
    low[0] = u8::MAX;
    let mut bit = 1usize;
    while bit < low.len() {
        for m in 0..low.len() {
            if m & bit != 0 {
                low[m] = low[m].min(low[m ^ bit]);
            }
        }
        bit <<= 1;
    }
    low
}

/// The nodes of bit set `s`, ascending.
fn members(n: usize, s: u32) -> Vec<usize> {
    (0..n).filter(|&i| s & (1 << i) != 0).collect()
}

/// Exact robustness of a digraph: the largest `r` for which `d` is r-robust, on
/// in-neighbours, with a pair of disjoint nonempty sets neither of which is
/// `(r + 1)`-reachable.
///
/// Conventions as [`robustness`]: `r = 0` and no witness below two nodes; `r = 0` also
/// when `d` has no rooted spanning tree. For [`Digraph::from_graph`] the result, witness
/// included, equals [`robustness`] of the graph: the witness is the first limiting pair
/// in the order that [`robustness`] enumerates (`S1` by increasing bit mask, `S2` over the
/// subsets of the rest by decreasing bit mask).
///
/// # Errors
/// [`GraphError::TooLargeForExactCheck`] above [`MAX_EXACT_DIGRAPH_NODES`] nodes.
pub fn digraph_robustness(d: &Digraph) -> Result<Robustness, GraphError> {
    let masks = in_masks(d, "r-robustness")?;
    let n = masks.len();
    if n < 2 {
        return Ok(Robustness {
            r: 0,
            witness: None,
        });
    }
    // In-degrees are below n <= 20, so every count fits a byte.
    let reach = set_table(&masks, 0, |acc, outside| acc.max(outside as u8));
    let low = subset_min(&reach);
    let full: u32 = (1u32 << n) - 1;
    let (mut best, mut s1) = (u8::MAX, 0u32);
    for s in 1..full {
        let v = reach[s as usize].max(low[(full & !s) as usize]);
        if v < best {
            (best, s1) = (v, s);
            if best == 0 {
                break;
            }
        }
    }
    // The first subset of the rest, by decreasing mask, that is not (best + 1)-reachable;
    // one exists because low(rest) <= best.
    let rest = full & !s1;
    let mut s2 = rest;
    while reach[s2 as usize] > best {
        s2 = (s2 - 1) & rest;
    }
    Ok(Robustness {
        r: best as usize,
        witness: Some((members(n, s1), members(n, s2))),
    })
}

/// Exact (r, s)-robustness of a digraph: `None` if `d` is (r, s)-robust, otherwise a pair
/// `(S1, S2)` of disjoint nonempty sets (ascending node numbers) with
///
/// ```text
/// |X_S1^r| < |S1|,   |X_S2^r| < |S2|,   |X_S1^r| + |X_S2^r| < s
/// ```
///
/// where `X_S^r` is the set of nodes of `S` with at least `r` in-neighbours outside `S`.
/// `(r, 1)` is r-robustness; every digraph is (0, s)- and (r, 0)-robust, and so is any
/// digraph with fewer than two nodes. The witness is the first violating pair with `S1` by
/// increasing and `S2` by decreasing bit mask.
///
/// # Errors
/// [`GraphError::TooLargeForExactCheck`] above [`MAX_EXACT_DIGRAPH_NODES`] nodes.
pub fn digraph_rs_violation(
    d: &Digraph,
    r: usize,
    s: usize,
) -> Result<Option<SetPair>, GraphError> {
    let masks = in_masks(d, "(r, s)-robustness")?;
    let n = masks.len();
    if n < 2 || r == 0 || s == 0 {
        return Ok(None);
    }
    // count[S] = |X_S^r| when some node of S is not r-reachable from outside, and
    // u8::MAX (the condition |X_S^r| = |S| holds) otherwise.
    let mut count = set_table(&masks, 0, |acc, outside| {
        acc + u8::from(outside as usize >= r)
    });
    for (set, c) in count.iter_mut().enumerate() {
        if *c as u32 == set.count_ones() {
            *c = u8::MAX;
        }
    }
    let low = subset_min(&count);
    let violates = |a: u8, b: u8| a != u8::MAX && b != u8::MAX && (a as usize) + (b as usize) < s;
    let full: u32 = (1u32 << n) - 1;
    for s1 in 1..full {
        let rest = full & !s1;
        if violates(count[s1 as usize], low[rest as usize]) {
            let mut s2 = rest;
            while !violates(count[s1 as usize], count[s2 as usize]) {
                s2 = (s2 - 1) & rest;
            }
            return Ok(Some((members(n, s1), members(n, s2))));
        }
    }
    Ok(None)
}

/// Whether a digraph meets the condition of W-MSR with `F` trimmed values per side,
/// (2F + 1)-robustness, from [`wmsr_check`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WmsrCheck {
    /// The `F` checked.
    pub f: usize,
    /// Number of nodes of the digraph.
    pub n: usize,
    /// The exact robustness of the digraph, with its limiting pair of sets.
    pub robustness: Robustness,
    /// `None` if the digraph is (F + 1, F + 1)-robust, else a violating pair of sets (see
    /// [`digraph_rs_violation`]).
    pub f_total_violation: Option<SetPair>,
}

impl WmsrCheck {
    /// 2F + 1, the robustness W-MSR needs (saturating for a huge `F`).
    pub fn need(&self) -> usize {
        self.f.saturating_mul(2).saturating_add(1)
    }

    /// Whether the digraph is (2F + 1)-robust. A single node is (it has no two disjoint
    /// nonempty sets), though its [`Robustness::r`] is 0 by convention.
    pub fn is_robust(&self) -> bool {
        self.n < 2 || self.robustness.r >= self.need()
    }

    /// Two disjoint nonempty sets neither of which is (2F + 1)-reachable, when the digraph
    /// is not (2F + 1)-robust.
    pub fn witness(&self) -> Option<(&[usize], &[usize])> {
        if self.is_robust() {
            return None;
        }
        self.robustness
            .witness
            .as_ref()
            .map(|(a, b)| (a.as_slice(), b.as_slice()))
    }

    /// Whether the digraph is (F + 1, F + 1)-robust, the exact condition for `F`
    /// malicious agents in total.
    pub fn is_f_total_robust(&self) -> bool {
        self.f_total_violation.is_none()
    }

    /// One line for a warning when the digraph is not (2F + 1)-robust, naming the
    /// robustness it has, the witness sets, the largest `F` it supports and whether the
    /// weaker (F + 1, F + 1) condition still holds; `None` when it is (2F + 1)-robust.
    pub fn warning(&self) -> Option<String> {
        let (a, b) = self.witness()?;
        let (f, need) = (self.f, self.need());
        let mut msg = format!(
            "the digraph is {}-robust, not (2F+1) = {need}-robust, so W-MSR is not guaranteed to tolerate F = {f} attackers (no node of {a:?} nor of {b:?} has {need} in-neighbours outside its set); the largest F it supports is {}",
            self.robustness.r,
            self.robustness.max_wmsr_f()
        );
        if self.is_f_total_robust() {
            msg.push_str(&format!(
                "; it is (F+1, F+1) = ({0}, {0})-robust, which suffices for F = {f} attackers in total that send all their receivers the same value",
                f + 1
            ));
        }
        Some(msg)
    }
}

/// Exact check of the condition of W-MSR with `F` trimmed values per side on a digraph:
/// its robustness, whether it is (2F + 1)-robust (with a witness pair of sets if not, for
/// a warning) and whether it is (F + 1, F + 1)-robust.
///
/// # Errors
/// [`GraphError::TooLargeForExactCheck`] above [`MAX_EXACT_DIGRAPH_NODES`] nodes; then
/// [`necessary_robustness_violation`] still finds the common failures.
pub fn wmsr_check(d: &Digraph, f: usize) -> Result<WmsrCheck, GraphError> {
    let robustness = digraph_robustness(d)?;
    let f1 = f.saturating_add(1);
    Ok(WmsrCheck {
        f,
        n: d.n_nodes(),
        robustness,
        f_total_violation: digraph_rs_violation(d, f1, f1)?,
    })
}

/// A cheap proof, for a digraph of any size, that it is not r-robust: a pair of disjoint
/// nonempty sets neither of which is r-reachable, found from the necessary conditions
///
/// * `r >= 1`: a rooted spanning tree. Without one there are two strongly connected
///   components that receive from no other component; they are the pair.
/// * `r >= 2`: every in-degree at least `r`. A node `i` with fewer in-neighbours gives
///   the pair `({i}, V \ {i})`, as no node of `V \ {i}` receives from more than one node
///   outside it.
///
/// `None` means only that these conditions hold, not that `d` is r-robust (use
/// [`digraph_robustness`] for that on small digraphs). Always `None` below two nodes.
/// `O(n + arcs)`.
pub fn necessary_robustness_violation(d: &Digraph, r: usize) -> Option<SetPair> {
    let n = d.n_nodes();
    if n < 2 || r == 0 {
        return None;
    }
    if r >= 2
        && let Some(i) = (0..n).find(|&i| d.in_degree(i) < r)
    {
        return Some((vec![i], (0..n).filter(|&j| j != i).collect()));
    }
    let (count, comp) = d.strong_components();
    let mut has_input = vec![false; count];
    for &(from, to) in d.arcs() {
        if comp[from] != comp[to] {
            has_input[comp[to]] = true;
        }
    }
    let mut sources = (0..count).filter(|&c| !has_input[c]);
    let (c1, c2) = (sources.next()?, sources.next()?);
    let of = |c: usize| (0..n).filter(|&v| comp[v] == c).collect::<Vec<_>>();
    Some((of(c1), of(c2)))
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
