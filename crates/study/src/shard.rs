//! The deterministic split of a sweep's (point × trial) work into shards, and what a point
//! costs: its work, edge-updates and peak memory.

use sosh_sim::Resources;
use std::ops::Range;
use std::str::FromStr;

use sosh_config::SweepError;
use sosh_sim::Experiment;

/// Estimated work of one trial of every method of `exp`: agent updates plus link updates
/// (each undirected edge is read from both ends) over all steps.
pub fn trial_work(exp: &Experiment) -> u64 {
    let n = exp.graph.n_nodes() as u64;
    let links = 2 * exp.graph.n_edges() as u64;
    (exp.config.steps as u64)
        .saturating_mul(n + links)
        .saturating_mul(exp.methods.len() as u64)
}

/// Link updates of one trial of every method (the dry run's "edge-updates").
pub fn edge_updates(exp: &Experiment) -> u64 {
    (exp.config.steps as u64)
        .saturating_mul(2 * exp.graph.n_edges() as u64)
        .saturating_mul(exp.methods.len() as u64)
}

/// Estimated peak memory of running one point with at most `threads` trials at once: the
/// sum of [`Resources::memory_with`], the terms config validation checks (with
/// [`sosh_sim::config::ESTIMATE_THREADS`] trials at once) and a sweep's held experiments
/// ([`Resources::resident_bytes`]) add up.
pub fn peak_memory_bytes(exp: &Experiment, threads: usize) -> u64 {
    // Saturating: an estimate beyond u64 reads as u64::MAX.
    exp.config.memory_with(threads).total() as u64
}

/// A slice `I/N` of a sweep's work (`0 <= I < N`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This shard, from 0.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl Shard {
    /// The whole sweep.
    pub const ALL: Shard = Shard { index: 0, count: 1 };
}

impl FromStr for Shard {
    type Err = SweepError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || {
            SweepError::new(
                "--shard",
                format!("expected I/N with integers 0 <= I < N, got {s:?}"),
            )
        };
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// The (point, trials) slices of `shard`, in point order.
///
/// The units (point, trial) are listed point-major; unit `u` of weight `w_p` (the point's
/// [`trial_work`]) goes to shard `⌊N (W_<u + w_p/2) / W⌋`, `W` the total weight and `W_<u`
/// the weight before it. Shards are thus contiguous, balanced by work, disjoint and together
/// cover every unit; with more shards than units some are empty. Integer arithmetic keeps
/// the split identical on every machine.
pub fn split_work(work: &[u64], trials: &[usize], shard: Shard) -> Vec<(usize, Range<usize>)> {
    assert_eq!(work.len(), trials.len(), "one work estimate per point");
    let n = shard.count as u128;
    let w: Vec<u128> = work.iter().map(|&c| u128::from(c.max(1))).collect();
    let total: u128 = w.iter().zip(trials).map(|(c, &t)| c * t as u128).sum();
    let owner = |before: u128, c: u128| ((2 * before + c) * n / (2 * total.max(1))).min(n - 1);
    let mut out = Vec::new();
    let mut acc = 0u128;
    for (p, (&c, &t)) in w.iter().zip(trials).enumerate() {
        // Owners increase with the trial, so this shard's trials form one range; find its
        // ends by bisection.
        let first_at_least = |s: u128| {
            let (mut lo, mut hi) = (0usize, t);
            while lo < hi {
                let mid = (lo + hi) / 2;
                if owner(acc + mid as u128 * c, c) >= s {
                    hi = mid;
                } else {
                    lo = mid + 1;
                }
            }
            lo
        };
        let s = shard.index as u128;
        let (a, b) = (first_at_least(s), first_at_least(s + 1));
        if a < b {
            out.push((p, a..b));
        }
        acc += c * t as u128;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shard_parsing_checks_bounds() {
        assert_eq!(
            "2/5".parse::<Shard>().unwrap(),
            Shard { index: 2, count: 5 }
        );
        for bad in ["5/5", "1/0", "x/3", "3", "-1/2"] {
            let e = bad.parse::<Shard>().unwrap_err();
            assert_eq!(e.key, "--shard", "{bad}");
        }
    }

    /// Every unit goes to exactly one shard, shards are contiguous and balanced by work.
    fn check_split(work: &[u64], trials: &[usize], n: usize) -> Vec<Vec<(usize, Range<usize>)>> {
        let shards: Vec<_> = (0..n)
            .map(|i| split_work(work, trials, Shard { index: i, count: n }))
            .collect();
        let mut seen: Vec<Vec<u32>> = trials.iter().map(|&t| vec![0; t]).collect();
        let mut last = (0usize, 0usize);
        for s in &shards {
            for (p, r) in s {
                assert!((*p, r.start) >= last, "shards are contiguous in unit order");
                last = (*p, r.end);
                for t in r.clone() {
                    seen[*p][t] += 1;
                }
            }
        }
        assert!(seen.iter().flatten().all(|&c| c == 1), "{seen:?}");
        shards
    }

    #[test]
    fn split_is_a_balanced_partition() {
        // Uneven: 7 points × 3 trials in 4 shards.
        let shards = check_split(&[1; 7], &[3; 7], 4);
        let sizes: Vec<usize> = shards
            .iter()
            .map(|s| s.iter().map(|(_, r)| r.len()).sum())
            .collect();
        assert_eq!(sizes.iter().sum::<usize>(), 21);
        assert!(sizes.iter().all(|&s| s == 5 || s == 6), "{sizes:?}");
        // More shards than points and than units: some shards are empty, none overlap.
        let shards = check_split(&[10, 10], &[2, 2], 9);
        assert!(shards.iter().any(|s| s.is_empty()));
        check_split(&[3, 1, 100, 7], &[5, 1, 2, 4], 5);
        check_split(&[0, 0], &[3, 3], 2);
        // Work-weighted: a heavy point's trials are spread over several shards.
        let shards = check_split(&[1, 1, 1, 1000], &[4, 4, 4, 4], 4);
        assert_eq!(shards[0], vec![(0, 0..4), (1, 0..4), (2, 0..4), (3, 0..1)]);
        assert_eq!(shards[3], vec![(3, 3..4)]);
        // One shard is everything.
        assert_eq!(
            split_work(&[5, 5], &[2, 3], Shard::ALL),
            vec![(0, 0..2), (1, 0..3)]
        );
    }
}
