//! Violin plots: one kernel density estimate per group, with median, IQR and whiskers, on
//! a y scale set by the typical groups ([`scale`]) and drawn by [`draw`].

mod draw;
pub(crate) mod scale;

use std::path::Path;

use anyhow::{Context, Result};
use sosh_study::density::{gaussian_kde_grid, silverman_bandwidth};
use sosh_study::stats::quantile;

use super::ViolinGroup;
use super::render::render;
use draw::ViolinFigure;
use scale::Scale;

/// Largest half-width of a violin, in category units (1.0 = distance between violins).
pub(crate) const VIOLIN_HALF_WIDTH: f64 = 0.4;
/// Number of density evaluations along each violin.
pub(crate) const KDE_STEPS: usize = 200;

/// Violin plot: one violin per group (kernel density estimate, Gaussian kernel, Silverman
/// bandwidth, mirrored), with the median marked by a white dot and the IQR by a thick central
/// bar, like the classic seaborn/matplotlib violin. Writes `{stem}.svg` and `{stem}.png`.
///
/// Non-finite values are ignored. The y axis is set by the typical groups (`scale.rs`):
/// a group far from the others, or a few extreme trials, are cut at the axis edge and
/// counted there instead of stretching it for everyone. When the typical values span more
/// than two decades the axis is logarithmic and the density is estimated on log10 of the
/// values. Each violin
/// spans its group's observed range and is scaled to the same maximum width; thin whiskers
/// reach the last values within 1.5 IQR. A group without values keeps its slot (marked "all
/// diverged" or "no data"); a group whose values are all equal is drawn as a flat line.
pub fn violin(
    stem: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    groups: &[ViolinGroup],
) -> Result<()> {
    let scale = Scale::robust(groups);
    let shapes: Vec<ViolinShape> = groups
        .iter()
        .map(|g| ViolinShape::new(g, scale.log))
        .collect();
    let mut key: Vec<(usize, &str)> = Vec::new();
    for g in groups.iter().filter(|g| !g.color_label.is_empty()) {
        if !key.iter().any(|k| k.0 == g.color) {
            key.push((g.color, &g.color_label));
        }
    }
    let figure = ViolinFigure {
        title,
        x_label,
        y_label,
        shapes: &shapes,
        scale,
        key,
    };
    render(stem, &figure).with_context(|| format!("violin plot {title:?}"))
}

/// Everything needed to draw one violin, computed once for both backends. On a log axis
/// every value here is log10 of the data.
#[derive(Debug, Clone)]
pub(crate) struct ViolinShape {
    pub(crate) label: String,
    pub(crate) diverged: usize,
    pub(crate) color: usize,
    pub(crate) stats: Option<Summary>,
    /// `(y, half_width)` along the violin, already scaled to category units; empty when the
    /// bandwidth is zero (draw a flat line instead).
    pub(crate) outline: Vec<(f64, f64)>,
    /// The values in chart space, ascending (to count those beyond the axis).
    pub(crate) sorted: Vec<f64>,
}

/// Five-number summary plus the Tukey whisker ends (1.5 IQR, clamped to the data).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Summary {
    pub(crate) min: f64,
    pub(crate) q1: f64,
    pub(crate) median: f64,
    pub(crate) q3: f64,
    pub(crate) max: f64,
    pub(crate) whisker_lo: f64,
    pub(crate) whisker_hi: f64,
}

impl ViolinShape {
    pub(crate) fn new(group: &ViolinGroup, log: bool) -> Self {
        let values: Vec<f64> = if log {
            group
                .values
                .iter()
                .filter(|&&v| v > 0.0)
                .map(|v| v.log10())
                .collect()
        } else {
            group.values.clone()
        };
        let sorted = finite_sorted(&values);
        let mut shape = Self {
            label: group.name.clone(),
            diverged: group.diverged,
            color: group.color,
            stats: None,
            outline: Vec::new(),
            sorted: Vec::new(),
        };
        let Some(stats) = summary(&sorted) else {
            return shape;
        };
        let h = silverman_bandwidth(&sorted);
        // Density is evaluated only over the observed range (matplotlib's choice): a bounded
        // metric such as an error norm never appears to extend below zero.
        let mut outline = if h > 0.0 && stats.max > stats.min {
            gaussian_kde_grid(&sorted, h, stats.min, stats.max, KDE_STEPS)
        } else {
            Vec::new()
        };
        let peak = outline.iter().map(|&(_, d)| d).fold(0.0, f64::max);
        if peak > 0.0 && peak.is_finite() {
            for p in &mut outline {
                p.1 = p.1 / peak * VIOLIN_HALF_WIDTH;
            }
        } else {
            outline.clear();
        }
        shape.stats = Some(stats);
        shape.outline = outline;
        shape.sorted = sorted;
        shape
    }
}

/// Finite values of `values`, sorted ascending.
pub(crate) fn finite_sorted(values: &[f64]) -> Vec<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    v
}

/// Summary of ascending `sorted`, or `None` if it is empty.
pub(crate) fn summary(sorted: &[f64]) -> Option<Summary> {
    let (&min, &max) = (sorted.first()?, sorted.last()?);
    let q1 = quantile(sorted, 0.25);
    let q3 = quantile(sorted, 0.75);
    let reach = 1.5 * (q3 - q1);
    // Whiskers end at the most extreme observations within 1.5 IQR of the box (Tukey).
    let whisker_lo = sorted
        .iter()
        .copied()
        .find(|&v| v >= q1 - reach)
        .unwrap_or(min);
    let whisker_hi = sorted
        .iter()
        .rev()
        .copied()
        .find(|&v| v <= q3 + reach)
        .unwrap_or(max);
    Some(Summary {
        min,
        q1,
        median: quantile(sorted, 0.5),
        q3,
        max,
        whisker_lo,
        whisker_hi,
    })
}
