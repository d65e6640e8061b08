//! The y scale of a violin plot, chosen by its typical groups so that one outlying method (or
//! a few extreme trials) does not set the axis, linear or logarithmic, for all the others.

use sosh_study::stats::quantile;

use super::finite_sorted;
use crate::plot::ViolinGroup;

/// The axis goes logarithmic when the typical values span more than this ratio.
pub(crate) const LOG_SPAN: f64 = 100.0;
/// A group is atypical when its median lies more than this many decades from the median of
/// the groups' medians (or 3 median absolute deviations, if that is more).
const OUTLYING_DECADES: f64 = 1.0;
/// Values further than this many IQRs beyond a group's quartiles do not widen the axis.
const FAR_IQR: f64 = 3.0;

/// The y scale: logarithmic or not, and the data extent the axis must show (data units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Scale {
    pub(crate) log: bool,
    pub(crate) extent: Option<(f64, f64)>,
    /// Whether some values lie outside `extent` (and are counted at the axis edge).
    pub(crate) clipped: bool,
}

impl Scale {
    /// The scale of `groups`, set by the typical groups: those whose median is within a
    /// decade of the others' (all groups when there are fewer than three or a median is not
    /// positive). Each typical group contributes its values up to 3 IQR beyond its quartiles
    /// (Tukey's far fences, in log space when every value is positive); the rest is cut at
    /// the axis and counted.
    pub(crate) fn robust(groups: &[ViolinGroup]) -> Scale {
        let sorted: Vec<Vec<f64>> = groups.iter().map(|g| finite_sorted(&g.values)).collect();
        let typical = typical(&sorted);
        let kept: Vec<&Vec<f64>> = sorted
            .iter()
            .zip(&typical)
            .filter(|(v, t)| **t && !v.is_empty())
            .map(|(v, _)| v)
            .collect();
        let positive = kept.iter().all(|v| v[0] > 0.0);
        let log_extent = positive.then(|| fenced_extent(&kept, true)).flatten();
        let log = log_extent.is_some_and(|(lo, hi)| hi / lo > LOG_SPAN);
        let extent = if log {
            log_extent
        } else {
            fenced_extent(&kept, false)
        };
        let clipped = extent.is_some_and(|(lo, hi)| {
            sorted
                .iter()
                .flatten()
                .any(|&v| v < lo || v > hi || (log && v <= 0.0))
        });
        Scale {
            log,
            extent,
            clipped,
        }
    }
}

/// Per group: whether it is typical (empty groups count as typical; they draw nothing).
fn typical(sorted: &[Vec<f64>]) -> Vec<bool> {
    let medians: Vec<Option<f64>> = sorted
        .iter()
        .map(|v| (!v.is_empty()).then(|| quantile(v, 0.5)))
        .collect();
    let known: Vec<f64> = medians.iter().flatten().copied().collect();
    if known.len() < 3 || known.iter().any(|&m| m <= 0.0) {
        return vec![true; sorted.len()];
    }
    let logs = finite_sorted(&known.iter().map(|m| m.log10()).collect::<Vec<f64>>());
    let centre = quantile(&logs, 0.5);
    let deviations = finite_sorted(&logs.iter().map(|l| (l - centre).abs()).collect::<Vec<_>>());
    let reach = OUTLYING_DECADES.max(3.0 * quantile(&deviations, 0.5));
    medians
        .iter()
        .map(|m| m.is_none_or(|m| (m.log10() - centre).abs() <= reach))
        .collect()
}

/// The extent of the groups' values within their far fences (in log10 space when `log`),
/// back in data units.
fn fenced_extent(groups: &[&Vec<f64>], log: bool) -> Option<(f64, f64)> {
    let to = |v: f64| if log { v.log10() } else { v };
    let from = |e: f64| if log { 10f64.powf(e) } else { e };
    let mut ext: Option<(f64, f64)> = None;
    for v in groups {
        let t: Vec<f64> = v.iter().map(|&x| to(x)).collect();
        let (q1, q3) = (quantile(&t, 0.25), quantile(&t, 0.75));
        let reach = FAR_IQR * (q3 - q1);
        let lo = t[0].max(q1 - reach);
        let hi = t[t.len() - 1].min(q3 + reach);
        ext = Some(match ext {
            None => (lo, hi),
            Some((a, b)) => (a.min(lo), b.max(hi)),
        });
    }
    ext.map(|(lo, hi)| (from(lo), from(hi)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn group(values: Vec<f64>) -> ViolinGroup {
        ViolinGroup {
            name: "g".into(),
            values,
            diverged: 0,
            color: 0,
            color_label: String::new(),
        }
    }

    fn spread(centre: f64) -> Vec<f64> {
        (0..50)
            .map(|k| centre * (1.0 + 0.01 * f64::from(k)))
            .collect()
    }

    #[test]
    fn one_outlying_group_does_not_set_the_scale() {
        // Eleven methods around 1 to 8 and one at 10³ with a tail to 3×10⁷: the typical
        // eleven read on a linear axis; the outlier is cut and counted.
        let mut groups: Vec<ViolinGroup> = (1..=11)
            .map(|k| group(spread(f64::from(k) * 0.7)))
            .collect();
        let mut wild = spread(600.0);
        wild.push(3e7);
        groups.push(group(wild));
        let s = Scale::robust(&groups);
        assert!(!s.log, "{s:?}");
        let (_, hi) = s.extent.unwrap();
        assert!(hi < 20.0, "{s:?}");
        assert!(s.clipped);
        // Without the outlier nothing is cut and the scale is the same.
        let s2 = Scale::robust(&groups[..11]);
        assert!(!s2.clipped && !s2.log);
    }

    #[test]
    fn spread_typical_groups_still_go_logarithmic() {
        let groups = vec![group(spread(1.0)), group(spread(1e2)), group(spread(1e4))];
        // Medians a decade or more apart each, but the spread of the medians is itself wide:
        // every group is typical and the axis spans the four decades on a log scale.
        let s = Scale::robust(&groups);
        assert!(s.log && !s.clipped, "{s:?}");
    }

    #[test]
    fn a_few_extreme_trials_are_cut_not_followed() {
        let mut v = spread(2.0);
        v.push(1e6);
        let s = Scale::robust(&[group(spread(1.0)), group(v), group(spread(3.0))]);
        assert!(!s.log && s.clipped, "{s:?}");
        assert!(s.extent.unwrap().1 < 10.0);
    }
}
