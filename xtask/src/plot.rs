//! Report figures (violin plots and line charts), each written as SVG and PNG with an embedded font.
//!
//! The PNG backend rasterises text itself, so the DejaVu Sans file is compiled into the
//! binary: figures then render identically on machines without any system fonts.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::{Context, Result, anyhow};
use plotters::coord::Shift;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::register_font;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// The committed font file; `include_bytes!` gives it the `'static` lifetime plotters needs.
const FONT_BYTES: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Family name used for every piece of text. It is also written verbatim as the SVG
/// `font-family`, so it doubles as a CSS fallback list for viewers without DejaVu Sans.
const FONT: &str = "DejaVu Sans, sans-serif";

/// Figure size in pixels (SVG user units and PNG pixels alike).
const SIZE: (u32, u32) = (900, 600);

const TITLE_PX: u32 = 24;
const LABEL_PX: u32 = 15;
const AXIS_DESC_PX: u32 = 17;

/// Matplotlib's "tab10": ten colours that stay distinguishable for most colour-blind readers.
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Colour of the IQR bar and whiskers inside violins.
const INNER: RGBColor = RGBColor(51, 51, 51);
/// Colour of vertical markers and their labels.
const MARKER: RGBColor = RGBColor(60, 60, 60);

/// Largest half-width of a violin, in category units (1.0 = distance between violins).
const VIOLIN_HALF_WIDTH: f64 = 0.4;
/// Number of density evaluations along each violin.
const KDE_STEPS: usize = 200;

/// One named curve.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// `(x, y)` points, drawn in the given order.
    pub points: Vec<(f64, f64)>,
}

/// A vertical marker line (e.g. attack onset, γ_cert, γ*), drawn dashed with its label.
#[derive(Debug, Clone, PartialEq)]
pub struct Marker {
    /// Position on the x axis.
    pub x: f64,
    /// Text written next to the top of the line.
    pub label: String,
}

/// Violin plot: one violin per group (kernel density estimate, Gaussian kernel, Silverman
/// bandwidth, mirrored), with the median marked by a white dot and the IQR by a thick central
/// bar, like the classic seaborn/matplotlib violin. Writes `{stem}.svg` and `{stem}.png`.
///
/// Non-finite values are ignored. A group without values keeps its slot on the axis (labelled
/// "no data"); a group whose values are all equal is drawn as a flat line.
pub fn violin(
    stem: &Path,
    title: &str,
    y_label: &str,
    groups: &[(String, Vec<f64>)],
) -> Result<()> {
    let shapes: Vec<ViolinShape> = groups
        .iter()
        .map(|(name, values)| ViolinShape::new(name, values))
        .collect();
    let figure = ViolinFigure {
        title,
        y_label,
        shapes: &shapes,
    };
    render(stem, &figure).with_context(|| format!("violin plot {title:?}"))
}

/// Line chart of several series (distinct colours + legend), optional log-scale y
/// (non-positive or non-finite points are skipped on log scale, and NaN/inf always), optional
/// vertical markers. Writes `{stem}.svg` and `{stem}.png`.
///
/// Series are drawn in the given point order; short series (at most 40 points) also get a dot
/// per point so that sweeps with few values stay readable.
pub fn line_chart(
    stem: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    log_y: bool,
    markers: &[Marker],
) -> Result<()> {
    let figure = LineFigure::new(title, x_label, y_label, series, log_y, markers);
    render(stem, &figure).with_context(|| format!("line chart {title:?}"))
}

// ---------------------------------------------------------------------------------------------
// Rendering to both backends

/// A figure's drawing routine, generic over the backend. Closures cannot be generic, so each
/// figure is a small struct; `render` then draws it once per backend.
trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static;
}

/// Registers the embedded font under [`FONT`] (and `sans-serif`, so text whose family we
/// forgot to set still renders instead of failing) exactly once per process.
fn ensure_font() -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        [FONT, "sans-serif"]
            .iter()
            .all(|name| register_font(name, FontStyle::Normal, FONT_BYTES).is_ok())
    });
    if ok {
        Ok(())
    } else {
        Err(anyhow!(
            "embedded font assets/DejaVuSans.ttf is not a valid font"
        ))
    }
}

/// `stem` with `.ext` appended (not replaced: stems like `gamma_0.5` contain dots).
fn with_suffix(stem: &Path, ext: &str) -> PathBuf {
    let mut s = OsString::from(stem.as_os_str());
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

/// Renders `figure` to `{stem}.svg` and `{stem}.png`, creating the parent directory.
fn render(stem: &Path, figure: &impl Figure) -> Result<()> {
    ensure_font()?;
    if let Some(dir) = stem.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("creating directory {}", dir.display()))?;
    }

    let svg = with_suffix(stem, "svg");
    {
        let root = SVGBackend::new(&svg, SIZE).into_drawing_area();
        figure
            .draw(&root)
            .and_then(|()| Ok(root.present()?))
            .with_context(|| format!("writing {}", svg.display()))?;
    }

    let png = with_suffix(stem, "png");
    {
        let root = BitMapBackend::new(&png, SIZE).into_drawing_area();
        figure
            .draw(&root)
            .and_then(|()| Ok(root.present()?))
            .with_context(|| format!("writing {}", png.display()))?;
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Violin plot

/// Everything needed to draw one violin, computed once for both backends.
#[derive(Debug, Clone)]
struct ViolinShape {
    label: String,
    stats: Option<Summary>,
    /// `(y, half_width)` along the violin, already scaled to category units; empty when the
    /// bandwidth is zero (draw a flat line instead).
    outline: Vec<(f64, f64)>,
}

/// Five-number summary plus the Tukey whisker ends (1.5 IQR, clamped to the data).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Summary {
    min: f64,
    q1: f64,
    median: f64,
    q3: f64,
    max: f64,
    whisker_lo: f64,
    whisker_hi: f64,
}

impl ViolinShape {
    fn new(name: &str, values: &[f64]) -> Self {
        let sorted = finite_sorted(values);
        let Some(stats) = summary(&sorted) else {
            return Self {
                label: format!("{name} (no data)"),
                stats: None,
                outline: Vec::new(),
            };
        };
        let h = silverman_bandwidth(&sorted);
        // Density is evaluated only over the observed range (matplotlib's choice): a bounded
        // metric such as an error norm never appears to extend below zero.
        let mut outline = if h > 0.0 && stats.max > stats.min {
            kde_profile(&sorted, h, stats.min, stats.max, KDE_STEPS)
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
        Self {
            label: name.to_owned(),
            stats: Some(stats),
            outline,
        }
    }
}

struct ViolinFigure<'a> {
    title: &'a str,
    y_label: &'a str,
    shapes: &'a [ViolinShape],
}

impl Figure for ViolinFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE)?;
        let n = self.shapes.len();
        let extent = extent(
            self.shapes
                .iter()
                .filter_map(|s| s.stats)
                .flat_map(|s| [s.min, s.max]),
        );
        let (y_lo, y_hi) = padded(extent.unwrap_or((0.0, 1.0)), 0.05);
        let y_ticks = nice_ticks(y_lo, y_hi, 8);
        let y_step = tick_step(&y_ticks);
        let x_keys: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let x_hi = n.max(1) as f64 - 0.5;

        let mut chart = ChartBuilder::on(root)
            .caption(self.title, (FONT, TITLE_PX))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(85)
            .build_cartesian_2d(
                TickedAxis::new(-0.5, x_hi, x_keys, Vec::new()),
                TickedAxis::new(y_lo, y_hi, y_ticks, Vec::new()),
            )?;

        let x_fmt = |x: &f64| {
            let i = x.round();
            if i >= 0.0 {
                self.shapes
                    .get(i as usize)
                    .map(|s| s.label.clone())
                    .unwrap_or_default()
            } else {
                String::new()
            }
        };
        let y_fmt = |y: &f64| format_linear(*y, y_step);
        chart
            .configure_mesh()
            .disable_x_mesh()
            .bold_line_style(BLACK.mix(0.12))
            .y_desc(self.y_label)
            .x_label_formatter(&x_fmt)
            .y_label_formatter(&y_fmt)
            .label_style((FONT, LABEL_PX))
            .axis_desc_style((FONT, AXIS_DESC_PX))
            .draw()?;

        for (i, shape) in self.shapes.iter().enumerate() {
            let Some(s) = shape.stats else { continue };
            let c = i as f64;
            let color = PALETTE[i % PALETTE.len()];
            if shape.outline.is_empty() {
                // Zero bandwidth (one value, or all equal): the density is a spike; show it as
                // a flat line at full violin width.
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![
                        (c - VIOLIN_HALF_WIDTH, s.median),
                        (c + VIOLIN_HALF_WIDTH, s.median),
                    ],
                    color.stroke_width(3),
                )))?;
            } else {
                let mut body: Vec<(f64, f64)> =
                    shape.outline.iter().map(|&(y, w)| (c - w, y)).collect();
                body.extend(shape.outline.iter().rev().map(|&(y, w)| (c + w, y)));
                chart.draw_series(std::iter::once(Polygon::new(
                    body.clone(),
                    color.mix(0.6).filled(),
                )))?;
                body.push(body[0]);
                chart.draw_series(std::iter::once(PathElement::new(
                    body,
                    color.stroke_width(2),
                )))?;
            }
            // Zero-length thick segments are skipped: their normal is undefined and they would
            // render as nothing (or garbage) anyway.
            if s.whisker_hi > s.whisker_lo {
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![(c, s.whisker_lo), (c, s.whisker_hi)],
                    INNER.stroke_width(2),
                )))?;
            }
            if s.q3 > s.q1 {
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![(c, s.q1), (c, s.q3)],
                    INNER.stroke_width(9),
                )))?;
            }
            chart.draw_series(std::iter::once(Circle::new(
                (c, s.median),
                4,
                WHITE.filled(),
            )))?;
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// Line chart

/// Minimum number of points above which per-point dots are no longer drawn.
const DOT_LIMIT: usize = 40;

struct LineFigure<'a> {
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
    /// Finite points only; on a log axis `y` is already `log10(y)` because the chart is drawn
    /// on a linear axis in exponent space (one coordinate type for both modes).
    series: Vec<(&'a str, Vec<(f64, f64)>)>,
    markers: Vec<&'a Marker>,
    log_y: bool,
    x_range: (f64, f64),
    y_range: (f64, f64),
    x_ticks: Vec<f64>,
    y_ticks: Vec<f64>,
    y_minor: Vec<f64>,
    legend: Corner,
}

impl<'a> LineFigure<'a> {
    fn new(
        title: &'a str,
        x_label: &'a str,
        y_label: &'a str,
        series: &'a [Series],
        log_y: bool,
        markers: &'a [Marker],
    ) -> Self {
        let series: Vec<(&str, Vec<(f64, f64)>)> = series
            .iter()
            .map(|s| {
                let pts = s
                    .points
                    .iter()
                    .copied()
                    .filter(|&(x, y)| x.is_finite() && y.is_finite() && (!log_y || y > 0.0))
                    .map(|(x, y)| (x, if log_y { y.log10() } else { y }))
                    .collect();
                (s.label.as_str(), pts)
            })
            .collect();
        let markers: Vec<&Marker> = markers.iter().filter(|m| m.x.is_finite()).collect();

        let all = || series.iter().flat_map(|(_, p)| p.iter().copied());
        // Markers widen the x range so that e.g. γ* outside a sweep is still visible.
        let x_ext = extent(all().map(|p| p.0).chain(markers.iter().map(|m| m.x)));
        let x_range = padded(x_ext.unwrap_or((0.0, 1.0)), 0.02);
        let x_ticks = nice_ticks(x_range.0, x_range.1, 9);

        let (y_range, y_ticks, y_minor) = if log_y {
            let (lo, hi) = log_decades(all().map(|p| p.1)).unwrap_or((0, 1));
            let (major, minor) = log_ticks(lo, hi);
            ((f64::from(lo), f64::from(hi)), major, minor)
        } else {
            let r = padded(extent(all().map(|p| p.1)).unwrap_or((0.0, 1.0)), 0.05);
            (r, nice_ticks(r.0, r.1, 8), Vec::new())
        };

        let legend = {
            let labelled: Vec<&str> = series
                .iter()
                .map(|(l, _)| *l)
                .filter(|l| !l.is_empty())
                .collect();
            // Rough legend box in pixels (swatch + text + padding) over the plotting area
            // (figure minus margins, caption and label areas).
            let chars = labelled
                .iter()
                .map(|l| l.chars().count())
                .max()
                .unwrap_or(0);
            let box_w = (45.0 + 8.5 * chars as f64) / 785.0;
            let box_h = (14.0 + 20.0 * labelled.len() as f64) / 480.0;
            let norm = |(x, y): (f64, f64)| {
                (
                    (x - x_range.0) / (x_range.1 - x_range.0),
                    (y - y_range.0) / (y_range.1 - y_range.0),
                )
            };
            let mut occupied: Vec<(f64, f64)> = Vec::new();
            for (_, pts) in &series {
                occupied.extend(densify(pts).into_iter().map(norm));
            }
            // Marker labels sit at the top edge, right of their line.
            for (i, m) in markers.iter().enumerate() {
                let x = norm((m.x, y_range.1)).0;
                let y = 1.0 - (8.0 + 18.0 * i as f64) / 480.0;
                let w = (8.0 * m.label.chars().count() as f64) / 785.0;
                occupied.extend((0..=10).map(|k| (x + w * f64::from(k) / 10.0, y)));
            }
            legend_corner(&occupied, box_w, box_h)
        };

        Self {
            title,
            x_label,
            y_label,
            series,
            markers,
            log_y,
            x_range,
            y_range,
            x_ticks,
            y_ticks,
            y_minor,
            legend,
        }
    }
}

impl Figure for LineFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE)?;
        let (x_lo, x_hi) = self.x_range;
        let (y_lo, y_hi) = self.y_range;
        let mut chart = ChartBuilder::on(root)
            .caption(self.title, (FONT, TITLE_PX))
            .margin(15)
            .x_label_area_size(55)
            .y_label_area_size(85)
            .build_cartesian_2d(
                TickedAxis::new(x_lo, x_hi, self.x_ticks.clone(), Vec::new()),
                TickedAxis::new(y_lo, y_hi, self.y_ticks.clone(), self.y_minor.clone()),
            )?;

        let x_step = tick_step(&self.x_ticks);
        let y_step = tick_step(&self.y_ticks);
        let x_fmt = |x: &f64| format_linear(*x, x_step);
        let y_fmt = |y: &f64| {
            if self.log_y {
                format_log(*y)
            } else {
                format_linear(*y, y_step)
            }
        };
        chart
            .configure_mesh()
            .bold_line_style(BLACK.mix(0.15))
            .light_line_style(BLACK.mix(0.05))
            .x_desc(self.x_label)
            .y_desc(self.y_label)
            .x_label_formatter(&x_fmt)
            .y_label_formatter(&y_fmt)
            .label_style((FONT, LABEL_PX))
            .axis_desc_style((FONT, AXIS_DESC_PX))
            .draw()?;

        for (i, m) in self.markers.iter().enumerate() {
            chart.draw_series(DashedLineSeries::new(
                vec![(m.x, y_lo), (m.x, y_hi)],
                8,
                5,
                MARKER.stroke_width(2),
            ))?;
            // Labels near the right edge go left of their line so they are not clipped;
            // successive labels step down so close markers do not overprint each other.
            let right_side = (m.x - x_lo) / (x_hi - x_lo) < 0.8;
            let (dx, h) = if right_side {
                (5, HPos::Left)
            } else {
                (-5, HPos::Right)
            };
            let style = TextStyle::from((FONT, LABEL_PX).into_font())
                .color(&MARKER)
                .pos(Pos::new(h, VPos::Top));
            let dy = 4 + 18 * i32::try_from(i).unwrap_or(0);
            chart.draw_series(std::iter::once(
                EmptyElement::at((m.x, y_hi)) + Text::new(m.label.clone(), (dx, dy), style),
            ))?;
        }

        let mut labelled = false;
        for (i, (label, pts)) in self.series.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            let drawn = chart.draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))?;
            if !label.is_empty() {
                labelled = true;
                drawn.label(*label).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 22, y)], color.stroke_width(3))
                });
            }
            if pts.len() <= DOT_LIMIT {
                chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))?;
            }
        }

        if labelled {
            chart
                .configure_series_labels()
                .position(self.legend.position())
                .margin(12)
                .label_font((FONT, LABEL_PX))
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK.mix(0.4))
                .draw()?;
        }
        Ok(())
    }
}

/// Corner of the plotting area for the legend.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Corner {
    UpperRight,
    UpperLeft,
    LowerRight,
    LowerLeft,
}

impl Corner {
    fn position(self) -> SeriesLabelPosition {
        match self {
            Corner::UpperRight => SeriesLabelPosition::UpperRight,
            Corner::UpperLeft => SeriesLabelPosition::UpperLeft,
            Corner::LowerRight => SeriesLabelPosition::LowerRight,
            Corner::LowerLeft => SeriesLabelPosition::LowerLeft,
        }
    }
}

/// The corner whose `box_w` × `box_h` box (fractions of the plotting area) covers the fewest
/// of `points` (normalised to [0, 1]², y up); ties prefer upper right, the usual spot.
fn legend_corner(points: &[(f64, f64)], box_w: f64, box_h: f64) -> Corner {
    let corners = [
        (Corner::UpperRight, 1.0 - box_w, 1.0, 1.0 - box_h, 1.0),
        (Corner::UpperLeft, 0.0, box_w, 1.0 - box_h, 1.0),
        (Corner::LowerRight, 1.0 - box_w, 1.0, 0.0, box_h),
        (Corner::LowerLeft, 0.0, box_w, 0.0, box_h),
    ];
    let mut best = (Corner::UpperRight, usize::MAX);
    for (corner, x0, x1, y0, y1) in corners {
        let hits = points
            .iter()
            .filter(|&&(x, y)| (x0..=x1).contains(&x) && (y0..=y1).contains(&y))
            .count();
        if hits < best.1 {
            best = (corner, hits);
        }
    }
    best.0
}

/// Points along a polyline, with segments subdivided so that a line crossing a corner
/// between two distant samples still counts as occupying it.
fn densify(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    const SUB: usize = 16;
    let mut out = Vec::with_capacity(points.len() * SUB + 1);
    for w in points.windows(2) {
        let ((x0, y0), (x1, y1)) = (w[0], w[1]);
        out.extend((0..SUB).map(|k| {
            let t = k as f64 / SUB as f64;
            (x0 + t * (x1 - x0), y0 + t * (y1 - y0))
        }));
    }
    out.extend(points.last().copied());
    out
}

// ---------------------------------------------------------------------------------------------
// Statistics

/// Finite values of `values`, sorted ascending.
fn finite_sorted(values: &[f64]) -> Vec<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    v
}

/// Quantile `p` ∈ [0, 1] of non-empty ascending `sorted`, by linear interpolation between
/// order statistics (numpy's default, "type 7").
fn quantile(sorted: &[f64], p: f64) -> f64 {
    let pos = p.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let i = pos.floor() as usize;
    let frac = pos - i as f64;
    match sorted.get(i + 1) {
        Some(&next) => sorted[i] + frac * (next - sorted[i]),
        None => sorted[i],
    }
}

/// Summary of ascending `sorted`, or `None` if it is empty.
fn summary(sorted: &[f64]) -> Option<Summary> {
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

/// Sample standard deviation (n − 1 denominator); 0 for fewer than two values.
fn std_dev(values: &[f64]) -> f64 {
    let n = values.len();
    if n < 2 {
        return 0.0;
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    let ss: f64 = values.iter().map(|v| (v - mean).powi(2)).sum();
    (ss / (n - 1) as f64).sqrt()
}

/// Silverman's rule of thumb, h = 0.9 · min(σ, IQR / 1.34) · n^(−1/5), for ascending
/// `sorted`. Falls back to σ when the IQR is zero but the data are not all equal (heavy ties),
/// and returns 0 for empty, single-valued or constant data.
fn silverman_bandwidth(sorted: &[f64]) -> f64 {
    if sorted.len() < 2 {
        return 0.0;
    }
    let sigma = std_dev(sorted);
    let iqr = quantile(sorted, 0.75) - quantile(sorted, 0.25);
    let spread = if iqr > 0.0 {
        sigma.min(iqr / 1.34)
    } else {
        sigma
    };
    if !(spread > 0.0 && spread.is_finite()) {
        return 0.0;
    }
    0.9 * spread * (sorted.len() as f64).powf(-0.2)
}

/// Gaussian kernel density estimate of `samples` with bandwidth `h > 0`, at `y`.
fn kde(samples: &[f64], h: f64, y: f64) -> f64 {
    let norm = 1.0 / (samples.len() as f64 * h * (2.0 * std::f64::consts::PI).sqrt());
    norm * samples
        .iter()
        .map(|&s| (-0.5 * ((y - s) / h).powi(2)).exp())
        .sum::<f64>()
}

/// `(y, density)` at `steps` evenly spaced points from `lo` to `hi` inclusive.
fn kde_profile(samples: &[f64], h: f64, lo: f64, hi: f64, steps: usize) -> Vec<(f64, f64)> {
    let steps = steps.max(2);
    (0..steps)
        .map(|k| {
            let y = lo + (hi - lo) * k as f64 / (steps - 1) as f64;
            (y, kde(samples, h, y))
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Axes

/// A linear `f64` axis whose ticks we choose ourselves (category positions, nice steps,
/// decades in log space). Plotters' own `with_key_points` wrapper cannot be used: it drops
/// the value formatter the mesh requires, even when a custom label formatter is given.
struct TickedAxis {
    inner: RangedCoordf64,
    major: Vec<f64>,
    minor: Vec<f64>,
}

impl TickedAxis {
    fn new(lo: f64, hi: f64, major: Vec<f64>, minor: Vec<f64>) -> Self {
        Self {
            inner: (lo..hi).into(),
            major,
            minor,
        }
    }
}

impl Ranged for TickedAxis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        self.inner.map(value, limit)
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            self.minor.clone()
        } else {
            self.major.clone()
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.inner.range()
    }
}

/// `(min, max)` of the finite values, or `None` if there are none.
fn extent(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// `(lo, hi)` widened by `frac` of its span on each side; a degenerate range gets ±10 % of
/// its value (±1 at zero) so the axis is never empty.
fn padded((lo, hi): (f64, f64), frac: f64) -> (f64, f64) {
    let span = hi - lo;
    if span > 0.0 {
        (lo - frac * span, hi + frac * span)
    } else {
        let pad = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        (lo - pad, hi + pad)
    }
}

/// Decade exponents `(lo, hi)`, `lo < hi`, with lo ≤ every finite value of `log10_values`
/// ≤ hi (the chart works in exponent space, so callers pass log10 of the data); `None` if
/// there is no finite value.
fn log_decades(log10_values: impl IntoIterator<Item = f64>) -> Option<(i32, i32)> {
    let (lo, hi) = extent(log10_values)?;
    // The slack absorbs rounding in log10 so that exact powers of ten do not gain a decade.
    let mut lo = (lo + 1e-9).floor() as i32;
    let mut hi = (hi - 1e-9).ceil() as i32;
    if hi <= lo {
        // Only when every value is the same power of ten: centre it in two decades.
        lo = lo.min(hi) - 1;
        hi = lo + 2;
    }
    Some((lo, hi))
}

/// Tick exponents for a log axis spanning decades `lo..hi`: `(major, minor)`. Short axes
/// (≤ 2 decades) also label 2× and 5×; long ones label only every k-th decade.
fn log_ticks(lo: i32, hi: i32) -> (Vec<f64>, Vec<f64>) {
    let decades = (hi - lo).max(1);
    let mut major = Vec::new();
    let mut minor = Vec::new();
    let every = (decades + 9) / 10; // at most ~10 decade labels
    for e in lo..=hi {
        if (e - lo) % every == 0 {
            major.push(f64::from(e));
        } else {
            minor.push(f64::from(e));
        }
        if e == hi {
            break;
        }
        for m in 2..=9 {
            let t = f64::from(e) + f64::from(m).log10();
            if decades <= 2 && (m == 2 || m == 5) {
                major.push(t);
            } else if decades <= 6 {
                minor.push(t);
            }
        }
    }
    (major, minor)
}

/// About `target` evenly spaced "nice" ticks (steps of 1, 2, 2.5 or 5 × 10^k) inside
/// `[lo, hi]`.
fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    let span = hi - lo;
    if !(span > 0.0 && span.is_finite()) {
        return vec![lo];
    }
    let raw = span / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|&s| s >= raw * (1.0 - 1e-9))
        .unwrap_or(10.0 * mag);
    // Integer multiples of the step avoid accumulating rounding error (0.30000000000000004).
    let first = (lo / step - 1e-9).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    (first..=last)
        .map(|k| {
            let v = k as f64 * step;
            if v.abs() < step * 1e-9 { 0.0 } else { v }
        })
        .collect()
}

/// Spacing of evenly spaced ticks (1 if there is only one).
fn tick_step(ticks: &[f64]) -> f64 {
    match ticks {
        [a, b, ..] => b - a,
        _ => 1.0,
    }
}

/// Tick label for `v` on a linear axis with tick spacing `step`: just enough decimals to
/// tell neighbours apart, scientific notation for very large or very small magnitudes.
fn format_linear(v: f64, step: f64) -> String {
    if v == 0.0 {
        return "0".to_owned();
    }
    let step = step.abs();
    if v.abs() >= 1e6 || step < 1e-4 {
        let digits = ((v.abs().log10() - step.log10()).floor().max(0.0) as usize).min(6);
        let s = format!("{v:.digits$e}");
        let (mantissa, exp) = s.split_once('e').unwrap_or((&s, "0"));
        return match exp.parse::<i32>() {
            Ok(0) | Err(_) => mantissa.to_owned(),
            Ok(n) => format!("{mantissa}×10{}", superscript(n)),
        };
    }
    let mut decimals = (-step.log10().floor()).max(0.0) as usize;
    // A step such as 0.25 needs one more decimal than its magnitude suggests.
    let scaled = step * 10f64.powi(decimals as i32);
    if (scaled - scaled.round()).abs() > 1e-6 {
        decimals += 1;
    }
    format!("{v:.decimals$}")
}

/// Tick label on a log axis for exponent `e` (the tick is at 10^e): plain numbers for
/// 10⁻³…10⁴, otherwise `m×10ⁿ` with superscript exponents.
fn format_log(e: f64) -> String {
    let n = (e + 1e-9).floor();
    let m = 10f64.powf(e - n).round();
    let n = n as i32;
    if (-3..=4).contains(&n) {
        let decimals = usize::try_from(-n).unwrap_or(0);
        return format!("{:.decimals$}", m * 10f64.powi(n));
    }
    let power = format!("10{}", superscript(n));
    if m == 1.0 {
        power
    } else {
        format!("{m}×{power}")
    }
}

/// `n` in Unicode superscript digits (DejaVu Sans has all of them).
fn superscript(n: i32) -> String {
    const DIGITS: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut s = String::new();
    if n < 0 {
        s.push('⁻');
    }
    for c in n.unsigned_abs().to_string().chars() {
        s.push(DIGITS[c.to_digit(10).unwrap_or(0) as usize]);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn quartiles_of_one_to_ten() {
        let v: Vec<f64> = (1..=10).map(f64::from).collect();
        assert!(close(quantile(&v, 0.25), 3.25, 1e-12));
        assert!(close(quantile(&v, 0.5), 5.5, 1e-12));
        assert!(close(quantile(&v, 0.75), 7.75, 1e-12));
        assert_eq!(quantile(&v, 0.0), 1.0);
        assert_eq!(quantile(&v, 1.0), 10.0);
        assert_eq!(quantile(&[4.0], 0.75), 4.0);
    }

    #[test]
    fn summary_whiskers_stop_at_outliers() {
        let v = finite_sorted(&[1.0, 2.0, 3.0, 4.0, 100.0, f64::NAN]);
        let s = summary(&v).unwrap();
        assert_eq!((s.min, s.median, s.max), (1.0, 3.0, 100.0));
        assert_eq!((s.q1, s.q3), (2.0, 4.0));
        assert_eq!((s.whisker_lo, s.whisker_hi), (1.0, 4.0));
        assert!(summary(&[]).is_none());
    }

    #[test]
    fn silverman_on_known_sample() {
        // σ = √2.5 ≈ 1.5811, IQR = 2 → IQR/1.34 ≈ 1.4925 is the smaller spread.
        let h = silverman_bandwidth(&[1.0, 2.0, 3.0, 4.0, 5.0]);
        let expected = 0.9 * (2.0 / 1.34) * 5f64.powf(-0.2);
        assert!(close(h, expected, 1e-12));
        assert!(close(h, 0.973_57, 1e-4));
    }

    #[test]
    fn silverman_degenerate_cases_are_zero_or_fallback() {
        assert_eq!(silverman_bandwidth(&[]), 0.0);
        assert_eq!(silverman_bandwidth(&[3.0]), 0.0);
        assert_eq!(silverman_bandwidth(&[2.0; 7]), 0.0);
        // Zero IQR but not constant: σ is used instead of collapsing to zero.
        let tied = finite_sorted(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 10.0]);
        assert!(silverman_bandwidth(&tied) > 0.0);
    }

    #[test]
    fn kde_integrates_to_one() {
        let samples = finite_sorted(&[0.3, 1.2, 1.9, 2.0, 2.4, 3.7, 5.1, 5.2]);
        let h = silverman_bandwidth(&samples);
        let grid = kde_profile(&samples, h, -10.0, 15.0, 5001);
        let integral: f64 = grid
            .windows(2)
            .map(|w| 0.5 * (w[0].1 + w[1].1) * (w[1].0 - w[0].0))
            .sum();
        assert!(close(integral, 1.0, 1e-6), "integral = {integral}");
    }

    #[test]
    fn violin_shapes_tolerate_degenerate_groups() {
        let empty = ViolinShape::new("e", &[]);
        assert!(empty.stats.is_none() && empty.outline.is_empty());
        let one = ViolinShape::new("one", &[2.5]);
        assert_eq!(one.stats.unwrap().median, 2.5);
        assert!(one.outline.is_empty());
        let flat = ViolinShape::new("flat", &[1.0; 5]);
        assert!(flat.outline.is_empty());
        let spread = ViolinShape::new("s", &[1.0, 2.0, 2.5, 3.0, 7.0]);
        assert_eq!(spread.outline.len(), KDE_STEPS);
        let widest = spread.outline.iter().map(|p| p.1).fold(0.0, f64::max);
        assert!(close(widest, VIOLIN_HALF_WIDTH, 1e-12));
    }

    #[test]
    fn log_decade_range() {
        let l = |v: &[f64]| log_decades(v.iter().map(|x| x.log10()));
        assert_eq!(l(&[0.003, 0.5, 42.0]), Some((-3, 2)));
        assert_eq!(l(&[1e-3, 1.0]), Some((-3, 0)));
        assert_eq!(l(&[100.0]), Some((1, 3)));
        assert_eq!(l(&[7.0]), Some((0, 1)));
        assert_eq!(l(&[]), None);
    }

    #[test]
    fn log_ticks_and_labels() {
        let (major, minor) = log_ticks(-1, 1);
        assert_eq!(major.len(), 3 + 4); // 0.1, 1, 10 and 2×, 5× in each of two decades
        assert!(minor.len() == 12);
        let (major, _) = log_ticks(-30, 0);
        assert!(major.len() <= 11);
        assert_eq!(format_log(-2.0), "0.01");
        assert_eq!(format_log(3.0), "1000");
        assert_eq!(format_log(2f64.log10()), "2");
        assert_eq!(format_log(-6.0), "10⁻⁶");
        assert_eq!(format_log(-6.0 + 5f64.log10()), "5×10⁻⁶");
    }

    #[test]
    fn nice_linear_ticks_and_labels() {
        let t = nice_ticks(-0.05, 1.05, 8);
        assert_eq!(t.first().copied(), Some(0.0));
        assert!(close(*t.last().unwrap(), 1.0, 1e-12));
        let step = tick_step(&t);
        assert!(close(step, 0.2, 1e-12) || close(step, 0.25, 1e-12));
        assert_eq!(format_linear(0.30000000000000004, 0.1), "0.3");
        assert_eq!(format_linear(0.25, 0.25), "0.25");
        assert_eq!(format_linear(40.0, 20.0), "40");
        assert_eq!(nice_ticks(3.0, 3.0, 8), vec![3.0]);
        assert_eq!(padded((2.0, 2.0), 0.05), (1.8, 2.2));
        assert_eq!(padded((0.0, 0.0), 0.05), (-1.0, 1.0));
    }

    #[test]
    fn legend_avoids_the_data() {
        // Data hugging the top right: the legend should move to the top left.
        let pts: Vec<(f64, f64)> = (0..50)
            .map(|i| (0.8 + 0.004 * f64::from(i), 0.95))
            .collect();
        assert_eq!(legend_corner(&pts, 0.2, 0.2), Corner::UpperLeft);
        assert_eq!(legend_corner(&[], 0.2, 0.2), Corner::UpperRight);
        // A segment crossing a corner without a sample there still counts.
        assert_eq!(densify(&[(0.0, 0.0), (1.0, 1.0)]).len(), 17);
    }

    #[test]
    fn suffix_keeps_dots_in_stem() {
        let p = with_suffix(Path::new("out/gamma_0.5"), "svg");
        assert_eq!(p, PathBuf::from("out/gamma_0.5.svg"));
    }

    /// Renders both chart types, with the awkward inputs (empty, single, constant groups;
    /// NaN and non-positive points on a log axis) and the project's Unicode labels.
    /// Set `SOSH_PLOT_SAMPLES=dir` to keep the images for inspection.
    #[test]
    fn renders_svg_and_png() {
        let keep = std::env::var_os("SOSH_PLOT_SAMPLES").map(PathBuf::from);
        let dir = keep.clone().unwrap_or_else(|| {
            let nanos = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_nanos())
                .unwrap_or(0);
            std::env::temp_dir().join(format!("sosh-plot-{}-{nanos}", std::process::id()))
        });

        let wave = |k: f64| (k * 0.7).sin().abs() + 0.05 * k;
        let groups = vec![
            (
                "nominal".to_owned(),
                (0..200).map(|k| wave(f64::from(k)) * 0.3 + 1.0).collect(),
            ),
            (
                "attacked γ=0.5".to_owned(),
                (0..200)
                    .map(|k| 2.0 + (f64::from(k) * 0.37).cos() * f64::from(k % 7) * 0.2)
                    .collect(),
            ),
            ("single".to_owned(), vec![1.7]),
            ("constant".to_owned(), vec![0.8; 10]),
            ("empty".to_owned(), vec![]),
        ];
        let title = "Violin: V̄[k] over Δt, runs ₀₋₁₀₀";
        let violin_stem = dir.join("violin");
        violin(&violin_stem, title, "V̄[k] (γ, Δt)", &groups).unwrap();

        let series = vec![
            Series {
                label: "‖e‖ nominal".to_owned(),
                points: (0..300)
                    .map(|k| (f64::from(k) * 0.1, (-f64::from(k) * 0.03).exp() * 5.0))
                    .collect(),
            },
            Series {
                label: "‖e‖ attacked, γ = 0.8".to_owned(),
                points: (0..300)
                    .map(|k| {
                        let t = f64::from(k) * 0.1;
                        let y = if t < 10.0 {
                            (-t * 0.3).exp() * 5.0
                        } else {
                            0.2 * (t - 9.0)
                        };
                        if k == 150 { (t, f64::NAN) } else { (t, y) }
                    })
                    .collect(),
            },
            Series {
                label: "zero & negative (skipped on log)".to_owned(),
                points: vec![(1.0, 0.0), (2.0, -1.0), (3.0, 1e-4), (4.0, 2e-4)],
            },
        ];
        let markers = vec![
            Marker {
                x: 10.0,
                label: "attack onset".to_owned(),
            },
            Marker {
                x: 27.5,
                label: "γ_cert".to_owned(),
            },
            Marker {
                x: f64::INFINITY,
                label: "ignored".to_owned(),
            },
        ];
        let line_stem = dir.join("line");
        let line_title = "Line: V̄[k], γ*, Δt, ₀₋₁₀₀";
        line_chart(
            &line_stem,
            line_title,
            "t [s] (Δt = 0.1)",
            "V̄[k]",
            &series,
            true,
            &markers,
        )
        .unwrap();
        let lin_stem = dir.join("line_linear");
        line_chart(&lin_stem, "linear", "x", "y", &series, false, &[]).unwrap();
        line_chart(&dir.join("line_empty"), "empty", "x", "y", &[], true, &[]).unwrap();
        violin(&dir.join("violin_empty"), "empty", "y", &[]).unwrap();

        for (stem, title) in [
            (&violin_stem, title),
            (&line_stem, line_title),
            (&lin_stem, "linear"),
        ] {
            let png = std::fs::read(with_suffix(stem, "png")).unwrap();
            assert!(
                png.starts_with(b"\x89PNG\r\n\x1a\n"),
                "{} is not a PNG",
                stem.display()
            );
            let svg = std::fs::read_to_string(with_suffix(stem, "svg")).unwrap();
            assert!(svg.contains(title), "{} lacks its title", stem.display());
        }
        if keep.is_none() {
            std::fs::remove_dir_all(&dir).unwrap();
        }
    }
}
