//! Report figures (violin plots, line charts in panels), each written as SVG and PNG with an embedded font.
//!
//! The PNG backend rasterises text itself, so the DejaVu Sans file is compiled into the
//! binary: figures render identically on machines without any system fonts. All text is
//! placed by this module (not by plotters' mesh or legend) because plotters 0.3.7's ab_glyph
//! renderer drops each glyph's left side bearing; see `Pen`.
//!
//! Legends sit in their own column right of the data, never over it; colours are the
//! Okabe–Ito palette, which stays distinguishable under the common colour-vision deficiencies.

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
use sosh_sim::density::{gaussian_kde_grid, silverman_bandwidth};
use sosh_sim::stats::quantile;

/// The committed font file; `include_bytes!` gives it the `'static` lifetime plotters needs.
const FONT_BYTES: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Family name used for every piece of text. It is also written verbatim as the SVG
/// `font-family`, so it doubles as a CSS fallback list for viewers without DejaVu Sans.
pub(crate) const FONT: &str = "DejaVu Sans, sans-serif";

/// Width of every figure in pixels (SVG user units and PNG pixels alike): about the width
/// at which a README shows an image, so text is seen at its drawn size.
pub(crate) const WIDTH: u32 = 960;
/// Height of a single-panel figure.
const HEIGHT: u32 = 600;
/// Height of one row of a multi-panel figure.
const ROW_HEIGHT: u32 = 270;

/// Text sizes in plotters' unit (line height in pixels).
pub(crate) const TITLE_PX: f64 = 24.0;
pub(crate) const PANEL_TITLE_PX: f64 = 16.0;
pub(crate) const LABEL_PX: f64 = 15.0;
const AXIS_DESC_PX: f64 = 17.0;
/// Length of the axis tick marks, and the gap between a tick and its label.
const TICK_PX: i32 = 5;
const GAP_PX: i32 = 5;
/// Line spacing of multi-line tick labels.
const LINE_PX: i32 = 17;

/// Okabe & Ito's colour-blind-safe palette (black moved last, yellow left out: it vanishes on
/// white), then Paul Tol's muted colours for the rare figure with more series.
pub(crate) const PALETTE: [RGBColor; 12] = [
    RGBColor(0, 114, 178),   // blue
    RGBColor(213, 94, 0),    // vermillion
    RGBColor(0, 158, 115),   // bluish green
    RGBColor(204, 121, 167), // reddish purple
    RGBColor(230, 159, 0),   // orange
    RGBColor(86, 180, 233),  // sky blue
    RGBColor(0, 0, 0),       // black
    RGBColor(51, 34, 136),   // indigo
    RGBColor(136, 34, 85),   // wine
    RGBColor(68, 170, 153),  // teal
    RGBColor(153, 153, 51),  // olive
    RGBColor(204, 102, 119), // rose
];

/// Colour of reference curves (drawn dashed in every panel).
const REFERENCE: RGBColor = RGBColor(120, 120, 120);
/// Colour of the IQR bar and whiskers inside violins.
const INNER: RGBColor = RGBColor(51, 51, 51);
/// Colour of vertical markers, reference lines and their labels.
pub(crate) const MARKER: RGBColor = RGBColor(60, 60, 60);
/// Colour of subtitles and notes.
pub(crate) const NOTE: RGBColor = RGBColor(90, 90, 90);

/// Largest half-width of a violin, in category units (1.0 = distance between violins).
const VIOLIN_HALF_WIDTH: f64 = 0.4;
/// Number of density evaluations along each violin.
const KDE_STEPS: usize = 200;
/// Series with at most this many points also get a dot per point.
const DOT_LIMIT: usize = 40;
/// A violin axis goes logarithmic when the positive values span more than this ratio.
const LOG_SPAN: f64 = 100.0;

/// One named curve.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend text (an empty label keeps the series out of the legend).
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

/// A horizontal reference line (e.g. ρ = 1), drawn dashed and named in the legend.
#[derive(Debug, Clone, PartialEq)]
pub struct HLine {
    /// Position on the y axis (data units, also on a log axis).
    pub y: f64,
    /// Legend text.
    pub label: String,
}

/// One curve of a [`PanelChart`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Curve {
    /// Legend text (an empty label keeps the curve out of the legend).
    pub label: String,
    /// `(x, y)` points, drawn in the given order.
    pub points: Vec<(f64, f64)>,
    /// `(x, low, high)`: a translucent band under the curve (e.g. the IQR over trials).
    pub band: Vec<(f64, f64, f64)>,
    /// Text beside each point (empty, or one per point; empty strings are skipped).
    pub point_labels: Vec<String>,
    /// Drawn grey and dashed, as a reference repeated in every panel.
    pub reference: bool,
}

impl Curve {
    /// A plain labelled curve.
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.into(),
            points,
            ..Self::default()
        }
    }
}

/// One panel: a titled set of curves on the figure's common axes.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Panel {
    /// Text above the panel (may be empty).
    pub title: String,
    /// The curves, coloured in order.
    pub curves: Vec<Curve>,
}

/// A figure of one or more line-chart panels in a grid, sharing the x axis (and the y axis
/// when `shared_y`), each with its legend in a column to the right of its data.
#[derive(Debug, Clone, Copy)]
pub struct PanelChart<'a> {
    /// Figure title.
    pub title: &'a str,
    /// One line under the title saying how to read the figure (may be empty).
    pub subtitle: &'a str,
    /// x-axis title, written under the bottom row.
    pub x_label: &'a str,
    /// y-axis title, written left of the first column.
    pub y_label: &'a str,
    /// Logarithmic y axis (non-positive values are skipped).
    pub log_y: bool,
    /// Panels per row.
    pub columns: usize,
    /// One y range for all panels (else each panel fits its own data).
    pub shared_y: bool,
    /// Vertical markers drawn in every panel.
    pub markers: &'a [Marker],
    /// Horizontal reference lines drawn in every panel.
    pub h_lines: &'a [HLine],
    /// The panels, filled row by row.
    pub panels: &'a [Panel],
}

/// One group of a violin plot.
#[derive(Debug, Clone, PartialEq)]
pub struct ViolinGroup {
    /// Category label (wrapped at `_` when it is wider than its slot).
    pub name: String,
    /// Values; non-finite ones are ignored.
    pub values: Vec<f64>,
    /// Trials left out because they diverged, written under the label.
    pub diverged: usize,
    /// Palette index of the violin's colour (e.g. the method's family).
    pub color: usize,
    /// What the colour stands for, shown in a key under the title (empty: no key entry).
    pub color_label: String,
}

/// Violin plot: one violin per group (kernel density estimate, Gaussian kernel, Silverman
/// bandwidth, mirrored), with the median marked by a white dot and the IQR by a thick central
/// bar, like the classic seaborn/matplotlib violin. Writes `{stem}.svg` and `{stem}.png`.
///
/// Non-finite values are ignored. When the positive values span more than two decades the
/// y axis is logarithmic and the density is estimated on log10 of the values. Each violin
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
    let positive: Vec<f64> = groups
        .iter()
        .flat_map(|g| g.values.iter().copied())
        .filter(|v| v.is_finite())
        .collect();
    let lo = positive.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = positive.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let log_y = lo > 0.0 && hi / lo > LOG_SPAN;
    let shapes: Vec<ViolinShape> = groups.iter().map(|g| ViolinShape::new(g, log_y)).collect();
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
        log_y,
        key,
    };
    render(stem, &figure).with_context(|| format!("violin plot {title:?}"))
}

/// Line chart of several series (distinct colours + legend beside the data), optional
/// log-scale y (non-positive or non-finite points are skipped on log scale, and NaN/inf
/// always), optional vertical markers. Writes `{stem}.svg` and `{stem}.png`.
///
/// Points are joined in the given order; series of at most 40 points also get a dot per
/// point so sweeps with few values stay readable. The x range includes the markers.
#[allow(dead_code)] // the one-panel entry point; today's figures all use `panel_chart`
pub fn line_chart(
    stem: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    log_y: bool,
    markers: &[Marker],
) -> Result<()> {
    let panel = Panel {
        title: String::new(),
        curves: series
            .iter()
            .map(|s| Curve::new(s.label.clone(), s.points.clone()))
            .collect(),
    };
    panel_chart(
        stem,
        &PanelChart {
            title,
            subtitle: "",
            x_label,
            y_label,
            log_y,
            columns: 1,
            shared_y: true,
            markers,
            h_lines: &[],
            panels: std::slice::from_ref(&panel),
        },
    )
}

/// Draws a [`PanelChart`] to `{stem}.svg` and `{stem}.png`.
pub fn panel_chart(stem: &Path, chart: &PanelChart) -> Result<()> {
    // Laying out the legend measures text, which needs the font.
    ensure_font()?;
    let figure = PanelFigure::new(chart)?;
    render(stem, &figure).with_context(|| format!("line chart {:?}", chart.title))
}

// ---------------------------------------------------------------------------------------------
// Rendering to both backends

/// A figure's drawing routine, generic over the backend. Closures cannot be generic, so each
/// figure is a small struct that `render` draws once per backend.
pub(crate) trait Figure {
    /// Size in pixels.
    fn size(&self) -> (u32, u32) {
        (WIDTH, HEIGHT)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, pen: Pen) -> Result<()>
    where
        DB::ErrorType: 'static;
}

/// Registers the embedded font under [`FONT`] (and `sans-serif`, so text whose family we
/// forgot to set still renders instead of failing) exactly once per process.
pub(crate) fn ensure_font() -> Result<()> {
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
pub(crate) fn with_suffix(stem: &Path, ext: &str) -> PathBuf {
    let mut s = OsString::from(stem.as_os_str());
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

/// Renders `figure` to `{stem}.svg` and `{stem}.png`, creating the parent directory.
pub(crate) fn render(stem: &Path, figure: &impl Figure) -> Result<()> {
    ensure_font()?;
    if let Some(dir) = stem.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("creating directory {}", dir.display()))?;
    }

    let svg = with_suffix(stem, "svg");
    {
        let root = SVGBackend::new(&svg, figure.size()).into_drawing_area();
        figure
            .draw(&root, Pen { per_glyph: false })
            .and_then(|()| Ok(root.present()?))
            .with_context(|| format!("writing {}", svg.display()))?;
    }

    let png = with_suffix(stem, "png");
    {
        let root = BitMapBackend::new(&png, figure.size()).into_drawing_area();
        figure
            .draw(&root, Pen { per_glyph: true })
            .and_then(|()| Ok(root.present()?))
            .with_context(|| format!("writing {}", png.display()))?;
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Text

/// Vertical meaning of a text anchor point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum VAlign {
    /// Top of the capital letters.
    Top,
    /// Half the capital height.
    Middle,
}

/// How one piece of text looks and where it hangs from its anchor point.
#[derive(Clone, Copy)]
pub(crate) struct TextSpec {
    pub(crate) size: f64,
    pub(crate) color: RGBColor,
    pub(crate) h: HPos,
    pub(crate) v: VAlign,
    /// Reads bottom to top (y-axis titles).
    pub(crate) rotated: bool,
}

impl TextSpec {
    pub(crate) fn new(size: f64, h: HPos, v: VAlign) -> Self {
        Self {
            size,
            color: BLACK,
            h,
            v,
            rotated: false,
        }
    }
}

/// Draws text identically placed on both backends.
///
/// SVG text is laid out by the viewer, so it is emitted as whole strings. For PNG, plotters
/// 0.3.7's ab_glyph renderer puts each glyph's ink box at the pen position, dropping the left
/// side bearing: letters jitter by a pixel or two ("con stant") and combining marks such as
/// the bar of V̄ land after their base letter. The PNG pen therefore draws glyph by glyph at
/// pen + bearing, with bearings read from the embedded font ([`FontMetrics`]).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Pen {
    pub(crate) per_glyph: bool,
}

impl Pen {
    pub(crate) fn text<DB: DrawingBackend>(
        self,
        area: &DrawingArea<DB, Shift>,
        text: &str,
        at: (i32, i32),
        spec: TextSpec,
    ) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        if text.is_empty() {
            return Ok(());
        }
        let m = FontMetrics::get();
        let font = FontDesc::new(FontFamily::Name(FONT), spec.size, FontStyle::Normal);
        let rotation = if spec.rotated {
            FontTransform::Rotate270
        } else {
            FontTransform::None
        };
        // Offsets are computed along the text (x) and across it (y, down) and then turned
        // into screen offsets; rotated text reads upwards.
        let place = |lx: i32, ly: i32| {
            if spec.rotated {
                (at.0 + ly, at.1 - lx)
            } else {
                (at.0 + lx, at.1 + ly)
            }
        };
        // The two backends size the em differently: SVG writes font-size = size / 1.24,
        // ab_glyph scales the font's ascent-to-descent height to `size`.
        let em = if self.per_glyph {
            spec.size * m.units_per_em / m.units_height
        } else {
            spec.size / 1.24
        };
        let cap = m.cap_height * em;
        let to_baseline = match spec.v {
            VAlign::Top => cap,
            VAlign::Middle => cap / 2.0,
        };

        if !self.per_glyph {
            // With VPos::Top the SVG backend sets dy = 0.76 em, i.e. the baseline sits
            // 0.76 em below the given point.
            let ly = (to_baseline - 0.76 * em).round() as i32;
            let style = font
                .color(&spec.color)
                .pos(Pos::new(spec.h, VPos::Top))
                .transform(rotation);
            area.draw(&Text::new(text, place(0, ly), style))?;
            return Ok(());
        }

        // Widths measured at 64× size give the pen position to 1/64 px: plotters truncates
        // layout widths to whole pixels, which would add its own jitter.
        const FINE: f64 = 64.0;
        let fine = FontDesc::new(FontFamily::Name(FONT), spec.size * FINE, FontStyle::Normal);
        let advance = |s: &str| -> Result<f64> { Ok(f64::from(fine.box_size(s)?.0) / FINE) };
        let width = advance(text)?;
        let x0 = match spec.h {
            HPos::Left => 0.0,
            HPos::Center => -width / 2.0,
            HPos::Right => -width,
        };
        // ab_glyph puts the baseline size / 2 below the point it draws at.
        let ly = (to_baseline - spec.size / 2.0).round() as i32;
        let px_per_unit = spec.size / m.units_height;
        let style = font.color(&spec.color).transform(rotation);
        let mut prev: Option<char> = None;
        for (i, c) in text.char_indices() {
            let glyph = &text[i..i + c.len_utf8()];
            // Pen position of this glyph including its kerning with the previous one.
            let pen = advance(&text[..i + glyph.len()])? - advance(glyph)?;
            let bearing = (f64::from(m.left_bearing(c)) * px_per_unit).floor() as i32;
            // DejaVu's combining marks sit just above lowercase letters; the font's own
            // (GPOS) lift over capitals is not applied by ab_glyph, so do it here.
            let lift = if is_combining(c) && prev.is_some_and(is_tall) {
                ((m.cap_height - m.x_height) * m.units_per_em * px_per_unit).round() as i32
            } else {
                0
            };
            let lx = (x0 + pen).round() as i32 + bearing;
            area.draw(&Text::new(glyph, place(lx, ly - lift), style.clone()))?;
            if !is_combining(c) {
                prev = Some(c);
            }
        }
        Ok(())
    }

    /// Advance width of `text` in pixels at `size`.
    pub(crate) fn width(text: &str, size: f64) -> Result<i32> {
        let font = FontDesc::new(FontFamily::Name(FONT), size, FontStyle::Normal);
        Ok(i32::try_from(font.box_size(text)?.0).unwrap_or(i32::MAX))
    }
}

/// Combining diacritical marks (U+0300–U+036F), e.g. the overline of V̄.
fn is_combining(c: char) -> bool {
    ('\u{300}'..='\u{36f}').contains(&c)
}

/// Letters reaching cap height, over which combining marks must be lifted.
fn is_tall(c: char) -> bool {
    c.is_uppercase() || c.is_ascii_digit() || "bdfhklt".contains(c)
}

/// The few metrics of the embedded font the PNG pen needs (plotters does not expose them),
/// read with ttf-parser. Heights are fractions of the em.
#[derive(Debug)]
struct FontMetrics {
    units_per_em: f64,
    /// Ascender − descender: the height ab_glyph scales to the requested size.
    units_height: f64,
    cap_height: f64,
    x_height: f64,
    face: Option<ttf_parser::Face<'static>>,
}

impl FontMetrics {
    fn get() -> &'static FontMetrics {
        static METRICS: OnceLock<FontMetrics> = OnceLock::new();
        METRICS.get_or_init(|| {
            Self::parse(FONT_BYTES).unwrap_or(FontMetrics {
                // DejaVu Sans' values, so a broken font only loses the bearing correction.
                units_per_em: 2048.0,
                units_height: 2384.0,
                cap_height: 0.729,
                x_height: 0.547,
                face: None,
            })
        })
    }

    fn parse(font: &'static [u8]) -> Option<FontMetrics> {
        let face = ttf_parser::Face::parse(font, 0).ok()?;
        let units_per_em = f64::from(face.units_per_em());
        // DejaVu's OS/2 table predates sCapHeight/sxHeight, so measure the tops of H and x.
        let top = |c| {
            let g = face.glyph_index(c)?;
            Some(f64::from(face.glyph_bounding_box(g)?.y_max) / units_per_em)
        };
        Some(FontMetrics {
            units_per_em,
            units_height: f64::from(face.ascender()) - f64::from(face.descender()),
            cap_height: top('H')?,
            x_height: top('x')?,
            face: Some(face),
        })
    }

    /// Glyph index of `c`; 0 (`.notdef`) when unmapped.
    fn glyph(&self, c: char) -> u16 {
        self.face
            .as_ref()
            .and_then(|f| f.glyph_index(c))
            .map_or(0, |g| g.0)
    }

    /// Left side bearing of `c` in font units (0 when unknown).
    fn left_bearing(&self, c: char) -> i16 {
        let Some(face) = &self.face else { return 0 };
        face.glyph_hor_side_bearing(ttf_parser::GlyphId(self.glyph(c)))
            .unwrap_or(0)
    }
}

// ---------------------------------------------------------------------------------------------
// Axes frame shared by both chart types

/// A linear `f64` axis whose ticks we choose ourselves (category positions, nice steps,
/// decades in log space). Plotters' `with_key_points` wrapper cannot be used: it drops the
/// value formatter the mesh insists on.
pub(crate) struct TickedAxis {
    inner: RangedCoordf64,
    major: Vec<f64>,
    minor: Vec<f64>,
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

/// One axis: range and labelled ticks (labels may hold `\n` for several lines).
#[derive(Debug, Clone, Default)]
pub(crate) struct AxisSpec {
    pub(crate) range: (f64, f64),
    pub(crate) ticks: Vec<(f64, String)>,
    pub(crate) minor: Vec<f64>,
}

impl AxisSpec {
    /// Nice linear ticks over `range` padded by `pad`.
    pub(crate) fn linear(range: (f64, f64), pad: f64, target: usize) -> Self {
        let range = padded(range, pad);
        let ticks = nice_ticks(range.0, range.1, target);
        let step = tick_step(&ticks);
        Self {
            range,
            ticks: ticks.iter().map(|&v| (v, format_linear(v, step))).collect(),
            minor: Vec::new(),
        }
    }

    /// Decade ticks over log10 values `(lo, hi)` (the chart works in exponent space).
    fn log(range: (f64, f64)) -> Self {
        let (lo, hi) = log_decades([range.0, range.1]).unwrap_or((0, 1));
        let (major, minor) = log_ticks(lo, hi);
        let plain = lo >= -3 && hi <= 4;
        Self {
            range: (f64::from(lo), f64::from(hi)),
            ticks: major.iter().map(|&e| (e, format_log(e, plain))).collect(),
            minor,
        }
    }

    /// Most lines of any tick label.
    fn lines(&self) -> i32 {
        self.ticks
            .iter()
            .map(|(_, t)| i32::try_from(t.lines().count()).unwrap_or(1))
            .max()
            .unwrap_or(1)
    }
}

/// Everything around the data of one panel: its title, axes, grid, tick labels and axis
/// titles. It is drawn into a cell of the figure; text goes onto the whole figure at
/// absolute pixel positions (which is what plotters' `backend_coord` returns).
pub(crate) struct Frame<'a> {
    pub(crate) title: &'a str,
    pub(crate) x_label: &'a str,
    pub(crate) y_label: &'a str,
    pub(crate) x: AxisSpec,
    pub(crate) y: AxisSpec,
    /// Vertical grid lines (off for categorical axes).
    pub(crate) x_grid: bool,
    /// Pixels kept free right of the plot (for the legend).
    pub(crate) right: i32,
    /// Pixels above the plot (for the panel title and marker labels).
    pub(crate) top: i32,
}

pub(crate) type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<TickedAxis, TickedAxis>>;

impl Frame<'_> {
    /// Draws the frame in `cell` (text on `root`) and returns the chart to draw the data into.
    pub(crate) fn draw<'r, DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        cell: &'r DrawingArea<DB, Shift>,
        pen: Pen,
    ) -> Result<Chart<'r, DB>>
    where
        DB::ErrorType: 'static,
    {
        let mut tick_w = 0;
        for (_, label) in &self.y.ticks {
            tick_w = tick_w.max(Pen::width(label, LABEL_PX)?);
        }
        let desc_w = if self.y_label.is_empty() { 0 } else { 30 };
        let tick_lines = TICK_PX + GAP_PX + LINE_PX * self.x.lines();
        let x_area = tick_lines + if self.x_label.is_empty() { 4 } else { 28 };
        let mut chart = ChartBuilder::on(cell)
            .margin_top(self.top)
            .margin_right(self.right + 12)
            .margin_left(8)
            .margin_bottom(4)
            .x_label_area_size(x_area)
            .y_label_area_size(tick_w + TICK_PX + GAP_PX + desc_w + 6)
            .build_cartesian_2d(
                TickedAxis {
                    inner: (self.x.range.0..self.x.range.1).into(),
                    major: self.x.ticks.iter().map(|t| t.0).collect(),
                    minor: self.x.minor.clone(),
                },
                TickedAxis {
                    inner: (self.y.range.0..self.y.range.1).into(),
                    major: self.y.ticks.iter().map(|t| t.0).collect(),
                    minor: self.y.minor.clone(),
                },
            )?;
        // Plotters draws the axes, ticks and grid; the labels are ours (see `Pen`).
        let blank = |_: &f64| String::new();
        let mut mesh = chart.configure_mesh();
        mesh.bold_line_style(BLACK.mix(0.15))
            .light_line_style(BLACK.mix(0.05))
            .set_all_tick_mark_size(TICK_PX)
            // Transparent text is skipped by both backends, so no empty <text> clutter.
            .label_style((FONT, LABEL_PX).into_font().color(&TRANSPARENT))
            .x_label_formatter(&blank)
            .y_label_formatter(&blank);
        if !self.x_grid {
            mesh.disable_x_mesh();
        }
        mesh.draw()?;

        let (xs, ys) = chart.plotting_area().get_pixel_range();
        let label = TextSpec::new(LABEL_PX, HPos::Center, VAlign::Top);
        for (x, text) in &self.x.ticks {
            let px = chart.backend_coord(&(*x, self.y.range.0)).0;
            for (i, line) in text.lines().enumerate() {
                let dy = LINE_PX * i32::try_from(i).unwrap_or(0);
                pen.text(root, line, (px, ys.end + TICK_PX + GAP_PX + dy), label)?;
            }
        }
        let label = TextSpec::new(LABEL_PX, HPos::Right, VAlign::Middle);
        for (y, text) in &self.y.ticks {
            let py = chart.backend_coord(&(self.x.range.0, *y)).1;
            pen.text(root, text, (xs.start - TICK_PX - GAP_PX, py), label)?;
        }
        let desc = TextSpec::new(AXIS_DESC_PX, HPos::Center, VAlign::Top);
        let x_mid = (xs.start + xs.end) / 2;
        pen.text(root, self.x_label, (x_mid, ys.end + tick_lines + 8), desc)?;
        let y_mid = (ys.start + ys.end) / 2;
        let y_desc_x = xs.start - TICK_PX - GAP_PX - tick_w - desc_w;
        let rotated = TextSpec {
            rotated: true,
            ..desc
        };
        pen.text(root, self.y_label, (y_desc_x, y_mid), rotated)?;
        let title = TextSpec::new(PANEL_TITLE_PX, HPos::Center, VAlign::Top);
        pen.text(root, self.title, (x_mid, ys.start - self.top + 8), title)?;
        Ok(chart)
    }
}

/// Draws the figure title (and an optional subtitle) and returns the height they take.
pub(crate) fn draw_header<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    pen: Pen,
    title: &str,
    subtitle: &str,
) -> Result<u32>
where
    DB::ErrorType: 'static,
{
    let (width, _) = root.dim_in_pixel();
    let centre = i32::try_from(width / 2).unwrap_or(0);
    pen.text(
        root,
        title,
        (centre, 14),
        TextSpec::new(TITLE_PX, HPos::Center, VAlign::Top),
    )?;
    if subtitle.is_empty() {
        return Ok(header_height(subtitle));
    }
    let spec = TextSpec {
        color: NOTE,
        ..TextSpec::new(LABEL_PX, HPos::Center, VAlign::Top)
    };
    pen.text(root, subtitle, (centre, 44), spec)?;
    Ok(header_height(subtitle))
}

pub(crate) fn header_height(subtitle: &str) -> u32 {
    if subtitle.is_empty() { 44 } else { 66 }
}

/// Splits `label` at `_` into lines no wider than `max_px` (a single part may be wider);
/// the underscores stay at the line ends so the name still reads as one identifier.
fn wrap_label(label: &str, max_px: i32) -> Result<String> {
    if Pen::width(label, LABEL_PX)? <= max_px {
        return Ok(label.to_owned());
    }
    let parts: Vec<String> = {
        let pieces: Vec<&str> = label.split('_').collect();
        let last = pieces.len().saturating_sub(1);
        pieces
            .iter()
            .enumerate()
            .map(|(i, p)| {
                if i < last {
                    format!("{p}_")
                } else {
                    (*p).to_owned()
                }
            })
            .collect()
    };
    let mut lines: Vec<String> = Vec::new();
    for part in parts {
        match lines.last_mut() {
            Some(line) if Pen::width(&format!("{line}{part}"), LABEL_PX)? <= max_px => {
                line.push_str(&part);
            }
            _ => lines.push(part),
        }
    }
    Ok(lines.join("\n"))
}

// ---------------------------------------------------------------------------------------------
// Violin plot

/// Everything needed to draw one violin, computed once for both backends. On a log axis
/// every value here is log10 of the data.
#[derive(Debug, Clone)]
struct ViolinShape {
    label: String,
    diverged: usize,
    color: usize,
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
    fn new(group: &ViolinGroup, log: bool) -> Self {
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
        shape
    }
}

struct ViolinFigure<'a> {
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
    shapes: &'a [ViolinShape],
    log_y: bool,
    /// Colour key: palette index and meaning.
    key: Vec<(usize, &'a str)>,
}

impl ViolinFigure<'_> {
    /// Category labels, wrapped to their slot, with the diverged count on a line of its own.
    fn tick_labels(&self) -> Result<Vec<(f64, String)>> {
        let slots = self.shapes.len().max(1) as f64;
        let slot_px = ((f64::from(WIDTH) - 140.0) / slots) as i32 - 6;
        self.shapes
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let mut text = wrap_label(&s.label, slot_px)?;
                if s.diverged > 0 {
                    text.push_str(&format!("\n({} diverged)", s.diverged));
                }
                Ok((i as f64, text))
            })
            .collect()
    }
}

impl Figure for ViolinFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, pen: Pen) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE)?;
        let subtitle = if self.log_y {
            "white dot: median · bar: interquartile range · whiskers: 1.5 IQR · log scale"
        } else {
            "white dot: median · bar: interquartile range · whiskers: 1.5 IQR"
        };
        let mut header = draw_header(root, pen, self.title, subtitle)?;
        if !self.key.is_empty() {
            let mut total = 0;
            for (_, label) in &self.key {
                total += 20 + Pen::width(label, LABEL_PX)? + 22;
            }
            let (w, _) = root.dim_in_pixel();
            let mut x = (i32::try_from(w).unwrap_or(0) - total) / 2;
            let y = i32::try_from(header).unwrap_or(0) + 4;
            let spec = TextSpec::new(LABEL_PX, HPos::Left, VAlign::Middle);
            for (c, label) in &self.key {
                let color = PALETTE[c % PALETTE.len()];
                root.draw(&Rectangle::new(
                    [(x, y - 6), (x + 14, y + 6)],
                    color.mix(0.45).filled(),
                ))?;
                root.draw(&Rectangle::new([(x, y - 6), (x + 14, y + 6)], color))?;
                pen.text(root, label, (x + 20, y), spec)?;
                x += 20 + Pen::width(label, LABEL_PX)? + 22;
            }
            header += 20;
        }
        let extent = extent(
            self.shapes
                .iter()
                .filter_map(|s| s.stats)
                .flat_map(|s| [s.min, s.max]),
        )
        .unwrap_or((0.0, 1.0));
        let y = if self.log_y {
            AxisSpec::log(extent)
        } else {
            AxisSpec::linear(extent, 0.05, 8)
        };
        let frame = Frame {
            title: "",
            x_label: self.x_label,
            y_label: self.y_label,
            x: AxisSpec {
                range: (-0.5, self.shapes.len().max(1) as f64 - 0.5),
                ticks: self.tick_labels()?,
                minor: Vec::new(),
            },
            y,
            x_grid: false,
            right: 0,
            top: 6,
        };
        let cell = root.margin(header, 0, 0, 0);
        let chart = frame.draw(root, &cell, pen)?;
        let y_mid = 0.5 * (frame.y.range.0 + frame.y.range.1);

        for (i, shape) in self.shapes.iter().enumerate() {
            let c = i as f64;
            let Some(s) = shape.stats else {
                let text = if shape.diverged > 0 {
                    "all\ndiverged"
                } else {
                    "no data"
                };
                let (px, py) = chart.backend_coord(&(c, y_mid));
                let spec = TextSpec {
                    color: NOTE,
                    ..TextSpec::new(LABEL_PX, HPos::Center, VAlign::Middle)
                };
                for (k, line) in text.lines().enumerate() {
                    let dy = LINE_PX * i32::try_from(k).unwrap_or(0);
                    pen.text(root, line, (px, py + dy), spec)?;
                }
                continue;
            };
            let color = PALETTE[shape.color % PALETTE.len()];
            if shape.outline.is_empty() {
                // Zero bandwidth (one value, or all equal): the density is a spike; show it as
                // a flat line at full violin width.
                chart.plotting_area().draw(&PathElement::new(
                    vec![
                        (c - VIOLIN_HALF_WIDTH, s.median),
                        (c + VIOLIN_HALF_WIDTH, s.median),
                    ],
                    color.stroke_width(3),
                ))?;
            } else {
                let mut body: Vec<(f64, f64)> =
                    shape.outline.iter().map(|&(y, w)| (c - w, y)).collect();
                body.extend(shape.outline.iter().rev().map(|&(y, w)| (c + w, y)));
                chart
                    .plotting_area()
                    .draw(&Polygon::new(body.clone(), color.mix(0.45).filled()))?;
                body.push(body[0]);
                chart
                    .plotting_area()
                    .draw(&PathElement::new(body, color.stroke_width(2)))?;
            }
            // Zero-length thick segments are skipped: their direction is undefined.
            if s.whisker_hi > s.whisker_lo {
                chart.plotting_area().draw(&PathElement::new(
                    vec![(c, s.whisker_lo), (c, s.whisker_hi)],
                    INNER.stroke_width(2),
                ))?;
            }
            if s.q3 > s.q1 {
                chart.plotting_area().draw(&PathElement::new(
                    vec![(c, s.q1), (c, s.q3)],
                    INNER.stroke_width(9),
                ))?;
            } else {
                // No IQR bar to sit on: give the white median dot a dark ring to stay visible.
                chart
                    .plotting_area()
                    .draw(&Circle::new((c, s.median), 6, INNER.filled()))?;
            }
            chart
                .plotting_area()
                .draw(&Circle::new((c, s.median), 4, WHITE.filled()))?;
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// Line charts in panels

/// A curve with its points in chart space (log10 of y on a log axis), finite only.
struct Prepared {
    label: String,
    points: Vec<(f64, f64)>,
    band: Vec<(f64, f64, f64)>,
    point_labels: Vec<(f64, f64, String)>,
    reference: bool,
    color: RGBColor,
}

struct PreparedPanel {
    title: String,
    curves: Vec<Prepared>,
    y: AxisSpec,
}

struct PanelFigure<'a> {
    spec: &'a PanelChart<'a>,
    panels: Vec<PreparedPanel>,
    x: AxisSpec,
    markers: Vec<&'a Marker>,
    /// Reference lines in chart space.
    h_lines: Vec<(f64, &'a str)>,
    legend_w: i32,
    rows: u32,
}

/// Legend geometry.
const LEGEND_ROW: i32 = 21;
const SWATCH: i32 = 24;

impl<'a> PanelFigure<'a> {
    fn new(spec: &'a PanelChart<'a>) -> Result<Self> {
        let log = spec.log_y;
        let ty = |y: f64| if log { y.log10() } else { y };
        let ok = |x: f64, y: f64| x.is_finite() && y.is_finite() && (!log || y > 0.0);
        let mut panels: Vec<PreparedPanel> = spec
            .panels
            .iter()
            .map(|p| {
                let mut colour = 0;
                let curves = p
                    .curves
                    .iter()
                    .map(|c| {
                        let color = if c.reference {
                            REFERENCE
                        } else {
                            colour += 1;
                            PALETTE[(colour - 1) % PALETTE.len()]
                        };
                        let labels = c
                            .point_labels
                            .iter()
                            .map(Some)
                            .chain(std::iter::repeat(None));
                        Prepared {
                            label: c.label.clone(),
                            points: c
                                .points
                                .iter()
                                .filter(|p| ok(p.0, p.1))
                                .map(|&(x, y)| (x, ty(y)))
                                .collect(),
                            band: c
                                .band
                                .iter()
                                .filter(|b| ok(b.0, b.1) && ok(b.0, b.2))
                                .map(|&(x, lo, hi)| (x, ty(lo), ty(hi)))
                                .collect(),
                            point_labels: c
                                .points
                                .iter()
                                .zip(labels)
                                .filter_map(|(&(x, y), l)| {
                                    let l = l.filter(|l| !l.is_empty())?;
                                    ok(x, y).then(|| (x, ty(y), l.clone()))
                                })
                                .collect(),
                            reference: c.reference,
                            color,
                        }
                    })
                    .collect();
                PreparedPanel {
                    title: p.title.clone(),
                    curves,
                    y: AxisSpec::default(),
                }
            })
            .collect();
        if panels.is_empty() {
            panels.push(PreparedPanel {
                title: String::new(),
                curves: Vec::new(),
                y: AxisSpec::default(),
            });
        }
        let markers: Vec<&Marker> = spec.markers.iter().filter(|m| m.x.is_finite()).collect();
        let h_lines: Vec<(f64, &str)> = spec
            .h_lines
            .iter()
            .filter(|h| ok(0.0, h.y))
            .map(|h| (ty(h.y), h.label.as_str()))
            .collect();

        let xs_of = |p: &PreparedPanel| {
            p.curves
                .iter()
                .flat_map(|c| {
                    c.points
                        .iter()
                        .map(|q| q.0)
                        .chain(c.band.iter().map(|b| b.0))
                })
                .collect::<Vec<f64>>()
        };
        let ys_of = |p: &PreparedPanel| {
            p.curves
                .iter()
                .flat_map(|c| {
                    c.points
                        .iter()
                        .map(|q| q.1)
                        .chain(c.band.iter().flat_map(|b| [b.1, b.2]))
                })
                .chain(h_lines.iter().map(|h| h.0))
                .collect::<Vec<f64>>()
        };
        // Markers widen the x range so that e.g. γ* outside a sweep is still visible.
        let x_ext = extent(
            panels
                .iter()
                .flat_map(xs_of)
                .chain(markers.iter().map(|m| m.x)),
        );
        let x = AxisSpec::linear(x_ext.unwrap_or((0.0, 1.0)), 0.02, 9);
        let y_axis = |values: Vec<f64>| {
            let ext = extent(values);
            if log {
                AxisSpec::log(ext.unwrap_or((0.0, 1.0)))
            } else {
                // A panel whose data all sit at zero (e.g. detection at the onset step) shows
                // 0 to 1 rather than a symmetric range around a meaningless negative half.
                let ext = match ext {
                    None | Some((0.0, 0.0)) => (0.0, 1.0),
                    Some(e) => e,
                };
                AxisSpec::linear(ext, 0.05, 7)
            }
        };
        if spec.shared_y {
            let shared = y_axis(panels.iter().flat_map(ys_of).collect());
            for p in &mut panels {
                p.y = shared.clone();
            }
        } else {
            for p in &mut panels {
                p.y = y_axis(ys_of(p));
            }
        }

        let mut text_w = 0;
        for c in panels.iter().flat_map(|p| &p.curves) {
            if !c.label.is_empty() {
                text_w = text_w.max(Pen::width(&c.label, LABEL_PX)?);
            }
        }
        for (_, label) in &h_lines {
            text_w = text_w.max(Pen::width(label, LABEL_PX)?);
        }
        let legend_w = if text_w > 0 {
            SWATCH + 8 + text_w + 4
        } else {
            0
        };
        let columns = spec.columns.max(1);
        let rows = u32::try_from(panels.len().div_ceil(columns)).unwrap_or(1);
        Ok(Self {
            spec,
            panels,
            x,
            markers,
            h_lines,
            legend_w,
            rows,
        })
    }

    fn columns(&self) -> usize {
        self.spec.columns.max(1)
    }
}

impl Figure for PanelFigure<'_> {
    fn size(&self) -> (u32, u32) {
        let header = header_height(self.spec.subtitle);
        if self.panels.len() == 1 {
            (WIDTH, HEIGHT)
        } else {
            (WIDTH, header + self.rows * ROW_HEIGHT + 30)
        }
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, pen: Pen) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE)?;
        let header = draw_header(root, pen, self.spec.title, self.spec.subtitle)?;
        let body = root.margin(header, 0, 0, 0);
        let columns = self.columns();
        let (w, h) = body.dim_in_pixel();
        let rows = self.rows.max(1);
        // The bottom row also carries the x-axis title, so it gets the spare height.
        let spare = if rows > 1 { 30 } else { 0 };
        let row_h = (h - spare) / rows;
        let col_w = w / u32::try_from(columns).unwrap_or(1);
        for (i, panel) in self.panels.iter().enumerate() {
            let (r, c) = (i / columns, i % columns);
            let last_row =
                r + 1 == usize::try_from(rows).unwrap_or(1) || i + columns >= self.panels.len();
            let x0 = col_w * u32::try_from(c).unwrap_or(0);
            let y0 = row_h * u32::try_from(r).unwrap_or(0);
            let cell_h = row_h + if last_row { spare } else { 0 };
            let cell = body.clone().shrink((x0, y0), (col_w, cell_h));
            self.draw_panel(root, &cell, pen, panel, c == 0, last_row)?;
        }
        Ok(())
    }
}

impl PanelFigure<'_> {
    #[allow(clippy::too_many_arguments)]
    fn draw_panel<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        cell: &DrawingArea<DB, Shift>,
        pen: Pen,
        panel: &PreparedPanel,
        first_column: bool,
        last_row: bool,
    ) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let frame = Frame {
            title: &panel.title,
            x_label: if last_row { self.spec.x_label } else { "" },
            y_label: if first_column { self.spec.y_label } else { "" },
            x: self.x.clone(),
            y: panel.y.clone(),
            x_grid: true,
            right: self.legend_w,
            top: if panel.title.is_empty() { 8 } else { 30 },
        };
        let mut chart = frame.draw(root, cell, pen)?;
        let (y_lo, y_hi) = panel.y.range;
        let (xs, ys) = chart.plotting_area().get_pixel_range();

        for c in panel.curves.iter().filter(|c| c.band.len() >= 2) {
            let mut poly: Vec<(f64, f64)> = c.band.iter().map(|b| (b.0, b.2)).collect();
            poly.extend(c.band.iter().rev().map(|b| (b.0, b.1)));
            chart.draw_series(std::iter::once(Polygon::new(
                poly,
                c.color.mix(0.2).filled(),
            )))?;
        }
        for (y, _) in &self.h_lines {
            let (x_lo, x_hi) = self.x.range;
            chart.draw_series(DashedLineSeries::new(
                vec![(x_lo, *y), (x_hi, *y)],
                6,
                4,
                MARKER.stroke_width(2),
            ))?;
        }
        // References first, so the panel's own curves are drawn over them.
        let order = panel
            .curves
            .iter()
            .filter(|c| c.reference)
            .chain(panel.curves.iter().filter(|c| !c.reference));
        for c in order {
            if c.reference {
                chart.draw_series(DashedLineSeries::new(
                    c.points.clone(),
                    7,
                    4,
                    c.color.stroke_width(2),
                ))?;
            } else {
                chart.draw_series(LineSeries::new(c.points.clone(), c.color.stroke_width(2)))?;
            }
            if c.points.len() <= DOT_LIMIT {
                chart.draw_series(
                    c.points
                        .iter()
                        .map(|&p| Circle::new(p, 3, c.color.filled())),
                )?;
            }
        }

        // Point labels: skipped where an earlier one already covers the spot, so points that
        // coincide are labelled once.
        let mut boxes: Vec<(i32, i32, i32, i32)> = Vec::new();
        for c in &panel.curves {
            for (x, y, text) in &c.point_labels {
                let (px, py) = chart.backend_coord(&(*x, *y));
                let w = Pen::width(text, LABEL_PX - 2.0)?;
                // Near the right edge the label goes left of its point, so it stays inside.
                let left = if px + 5 + w > xs.end {
                    px - 5 - w
                } else {
                    px + 5
                };
                let b = (left, py - 20, left + w, py - 6);
                const PAD: i32 = 4;
                if boxes.iter().any(|o| {
                    b.0 < o.2 + PAD && o.0 < b.2 + PAD && b.1 < o.3 + PAD && o.1 < b.3 + PAD
                }) {
                    continue;
                }
                boxes.push(b);
                let spec = TextSpec {
                    color: c.color,
                    ..TextSpec::new(LABEL_PX - 2.0, HPos::Left, VAlign::Top)
                };
                pen.text(root, text, (b.0, b.1 + 2), spec)?;
            }
        }

        for (i, m) in self.markers.iter().enumerate() {
            chart.draw_series(DashedLineSeries::new(
                vec![(m.x, y_lo), (m.x, y_hi)],
                8,
                5,
                MARKER.stroke_width(2),
            ))?;
            // Labels near the right edge go left of their line so they stay inside; each
            // further label steps down so close markers do not overprint each other.
            let (px, _) = chart.backend_coord(&(m.x, y_hi));
            let plot_w = f64::from(xs.end - xs.start);
            let (h, dx) = if f64::from(px - xs.start) < 0.75 * plot_w {
                (HPos::Left, 5)
            } else {
                (HPos::Right, -5)
            };
            let top = ys.start + 6 + 18 * i32::try_from(i).unwrap_or(0);
            let spec = TextSpec {
                color: MARKER,
                ..TextSpec::new(LABEL_PX, h, VAlign::Top)
            };
            // A white backing keeps the label legible over curves and grid.
            let w = Pen::width(&m.label, LABEL_PX)?;
            let x0 = if dx > 0 { px + dx - 2 } else { px + dx - w - 2 };
            root.draw(&Rectangle::new(
                [(x0, top - 3), (x0 + w + 4, top + 14)],
                WHITE.mix(0.85).filled(),
            ))?;
            pen.text(root, &m.label, (px + dx, top), spec)?;
        }

        // The legend: its own column right of the plot, never over the data.
        let mut y = ys.start + 4;
        let x0 = xs.end + 12;
        let text = TextSpec::new(LABEL_PX, HPos::Left, VAlign::Middle);
        for c in panel.curves.iter().filter(|c| !c.label.is_empty()) {
            let yc = y + LEGEND_ROW / 2;
            if !c.band.is_empty() {
                root.draw(&Rectangle::new(
                    [(x0, yc - 7), (x0 + SWATCH, yc + 7)],
                    c.color.mix(0.2).filled(),
                ))?;
            }
            let line = vec![(x0, yc), (x0 + SWATCH, yc)];
            if c.reference {
                root.draw(&PathElement::new(
                    vec![(x0, yc), (x0 + 9, yc)],
                    c.color.stroke_width(2),
                ))?;
                root.draw(&PathElement::new(
                    vec![(x0 + 14, yc), (x0 + SWATCH, yc)],
                    c.color.stroke_width(2),
                ))?;
            } else {
                root.draw(&PathElement::new(line, c.color.stroke_width(3)))?;
            }
            pen.text(root, &c.label, (x0 + SWATCH + 8, yc), text)?;
            y += LEGEND_ROW;
        }
        for (_, label) in &self.h_lines {
            let yc = y + LEGEND_ROW / 2;
            root.draw(&PathElement::new(
                vec![(x0, yc), (x0 + 9, yc)],
                MARKER.stroke_width(2),
            ))?;
            root.draw(&PathElement::new(
                vec![(x0 + 14, yc), (x0 + SWATCH, yc)],
                MARKER.stroke_width(2),
            ))?;
            pen.text(root, label, (x0 + SWATCH + 8, yc), text)?;
            y += LEGEND_ROW;
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// Statistics

/// Finite values of `values`, sorted ascending.
fn finite_sorted(values: &[f64]) -> Vec<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    v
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

// ---------------------------------------------------------------------------------------------
// Axes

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
        // Enough mantissa decimals to resolve the step at this tick's own exponent (1.5×10⁷
        // and 2×10⁷ must not both print as 2×10⁷), trailing zeros dropped.
        let exp10 = v.abs().log10().floor();
        let mstep = step / 10f64.powf(exp10);
        let mut digits = (-mstep.log10().floor()).max(0.0) as usize;
        let scaled = mstep * 10f64.powi(digits as i32);
        if (scaled - scaled.round()).abs() > 1e-6 {
            digits += 1;
        }
        let digits = digits.min(6);
        let s = format!("{v:.digits$e}");
        let (mantissa, exp) = s.split_once('e').unwrap_or((&s, "0"));
        let mantissa = if mantissa.contains('.') {
            mantissa.trim_end_matches('0').trim_end_matches('.')
        } else {
            mantissa
        };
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

/// Tick label on a log axis for exponent `e` (the tick is at 10^e): a plain number when
/// `plain` (axes within 10⁻³…10⁴, chosen per axis so labels stay uniform), otherwise
/// `m×10ⁿ` with superscript exponents.
fn format_log(e: f64, plain: bool) -> String {
    let n = (e + 1e-9).floor();
    let m = 10f64.powf(e - n).round();
    let n = n as i32;
    if plain {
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
pub(crate) fn superscript(n: i32) -> String {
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
    fn violin_shapes_tolerate_degenerate_groups() {
        let g = |values: &[f64]| ViolinGroup {
            name: "g".into(),
            values: values.to_vec(),
            diverged: 0,
            color: 0,
            color_label: String::new(),
        };
        let empty = ViolinShape::new(&g(&[]), false);
        assert!(empty.stats.is_none() && empty.outline.is_empty());
        let one = ViolinShape::new(&g(&[2.5]), false);
        assert_eq!(one.stats.unwrap().median, 2.5);
        assert!(one.outline.is_empty());
        let flat = ViolinShape::new(&g(&[1.0; 5]), false);
        assert!(flat.outline.is_empty());
        // On a log axis the shape lives in exponent space and drops non-positive values.
        let log = ViolinShape::new(&g(&[0.0, 1.0, 10.0, 100.0]), true);
        let s = log.stats.unwrap();
        assert_eq!((s.min, s.median, s.max), (0.0, 1.0, 2.0));
        let spread = ViolinShape::new(&g(&[1.0, 2.0, 2.5, 3.0, 7.0]), false);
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
        assert_eq!(format_log(-2.0, true), "0.01");
        assert_eq!(format_log(3.0, true), "1000");
        assert_eq!(format_log(2f64.log10(), true), "2");
        assert_eq!(format_log(-2.0 + 5f64.log10(), true), "0.05");
        assert_eq!(format_log(-6.0, false), "10⁻⁶");
        assert_eq!(format_log(0.0, false), "10⁰");
        assert_eq!(format_log(12.0, false), "10¹²");
        assert_eq!(format_log(-6.0 + 5f64.log10(), false), "5×10⁻⁶");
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
    fn long_labels_wrap_at_underscores() {
        ensure_font().unwrap();
        assert_eq!(wrap_label("none", 60).unwrap(), "none");
        let w = wrap_label("sosh_taylor2_w10_h10", 70).unwrap();
        assert_eq!(w.replace('\n', ""), "sosh_taylor2_w10_h10");
        assert!(w.lines().count() >= 2, "{w}");
        for line in w.lines() {
            assert!(
                Pen::width(line, LABEL_PX).unwrap() <= 70 || !line.contains('_'),
                "{w}"
            );
        }
    }

    #[test]
    fn scientific_tick_labels_are_distinct() {
        let ticks = nice_ticks(0.0, 3.3e7, 8);
        let step = tick_step(&ticks);
        let labels: Vec<String> = ticks.iter().map(|&v| format_linear(v, step)).collect();
        let mut unique = labels.clone();
        unique.dedup();
        assert_eq!(unique, labels, "{labels:?}");
    }

    #[test]
    fn font_metrics_match_ab_glyph() {
        // Expected values as reported by ab_glyph 0.2 (the renderer plotters uses) for the
        // committed DejaVu Sans.
        let m = FontMetrics::get();
        assert!(m.face.is_some());
        assert_eq!(m.units_height, 2384.0);
        for (c, id) in [
            ('V', 57),
            ('\u{304}', 693),
            ('₁', 2909),
            ('γ', 840),
            ('n', 81),
        ] {
            assert_eq!(m.glyph(c), id, "glyph of {c:?}");
        }
        assert_eq!(m.glyph('\u{10FFFF}'), 0);
        let px = |c| f64::from(m.left_bearing(c)) * 24.0 / m.units_height;
        assert!(close(px('n'), 1.872_483, 1e-3));
        assert!(close(px('\u{304}'), -8.124_161, 1e-3));
        // DejaVu Sans: capitals 1493 and lowercase 1120 units tall (of 2048).
        assert!(
            close(m.cap_height, 1493.0 / 2048.0, 0.01),
            "{}",
            m.cap_height
        );
        assert!(close(m.x_height, 1120.0 / 2048.0, 0.01), "{}", m.x_height);
    }

    #[test]
    fn suffix_keeps_dots_in_stem() {
        let p = with_suffix(Path::new("out/gamma_0.5"), "svg");
        assert_eq!(p, PathBuf::from("out/gamma_0.5.svg"));
    }

    #[test]
    fn errors_name_the_path() {
        // A regular file where the output directory should be: creating it must fail.
        let blocker = std::env::temp_dir().join(format!("sosh-plot-block-{}", std::process::id()));
        std::fs::write(&blocker, b"").unwrap();
        let stem = blocker.join("fig");
        let err = violin(&stem, "t", "x", "y", &[]).unwrap_err();
        let chain = format!("{err:#}");
        std::fs::remove_file(&blocker).unwrap();
        assert!(chain.contains(&blocker.display().to_string()), "{chain}");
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
        let group = |name: &str, values: Vec<f64>, diverged: usize| ViolinGroup {
            name: name.to_owned(),
            values,
            diverged,
            color: usize::from(diverged > 0),
            color_label: if diverged > 0 {
                "some diverged"
            } else {
                "none diverged"
            }
            .into(),
        };
        let groups = vec![
            group(
                "nominal",
                (0..200).map(|k| wave(f64::from(k)) * 0.3 + 1.0).collect(),
                0,
            ),
            group(
                "attacked γ=0.5",
                (0..200)
                    .map(|k| 2.0 + (f64::from(k) * 0.37).cos() * f64::from(k % 7) * 0.2)
                    .collect(),
                3,
            ),
            group("single", vec![1.7], 0),
            group("constant", vec![0.8; 10], 0),
            group("empty", vec![], 0),
            group("all_diverged_method_name", vec![], 30),
        ];
        let title = "Violin: V̄[k] over Δt, runs ₀₋₁₀₀";
        let violin_stem = dir.join("violin");
        violin(&violin_stem, title, "method", "V̄[k] (γ, Δt)", &groups).unwrap();
        // Values over seven decades: a log axis.
        let wide = vec![
            group("small", vec![1.0, 2.0, 3.0, 2.5], 0),
            group("huge_outlier_method", vec![2.0, 3.0, 3e7], 0),
        ];
        violin(&dir.join("violin_log"), "log", "method", "AUC", &wide).unwrap();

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
        violin(&dir.join("violin_empty"), "empty", "x", "y", &[]).unwrap();

        let k: Vec<f64> = (0..100).map(f64::from).collect();
        let decay = |r: f64| -> Curve {
            Curve {
                label: format!("decay {r}"),
                points: k.iter().map(|&x| (x, (-r * x).exp())).collect(),
                band: k
                    .iter()
                    .map(|&x| (x, 0.5 * (-r * x).exp(), 2.0 * (-r * x).exp()))
                    .collect(),
                ..Curve::default()
            }
        };
        let reference = Curve {
            reference: true,
            ..Curve::new("no mitigation", k.iter().map(|&x| (x, 0.5)).collect())
        };
        let panels = vec![
            Panel {
                title: "fast".into(),
                curves: vec![reference.clone(), decay(0.1), decay(0.2)],
            },
            Panel {
                title: "slow, labelled points".into(),
                curves: vec![
                    reference,
                    Curve {
                        point_labels: vec!["κ = 2".into(), "κ = 3".into(), String::new()],
                        ..Curve::new("few", vec![(10.0, 0.1), (10.0, 0.1), (50.0, 0.01)])
                    },
                ],
            },
            Panel::default(),
        ];
        let panel_stem = dir.join("panels");
        let panel_title = "Panels: V[k], IQR band";
        panel_chart(
            &panel_stem,
            &PanelChart {
                title: panel_title,
                subtitle: "lines: trial mean · bands: IQR",
                x_label: "step k",
                y_label: "V[k]",
                log_y: true,
                columns: 2,
                shared_y: true,
                markers: &markers,
                h_lines: &[HLine {
                    y: 1.0,
                    label: "ρ = 1".into(),
                }],
                panels: &panels,
            },
        )
        .unwrap();
        let svg = std::fs::read_to_string(with_suffix(&panel_stem, "svg")).unwrap();
        for text in [
            "fast",
            "slow, labelled points",
            "ρ = 1",
            "κ = 2",
            "no mitigation",
        ] {
            assert!(svg.contains(text), "panel figure lacks {text:?}");
        }
        // Coinciding points are labelled once.
        assert!(!svg.contains("κ = 3"));
        // Two rows of panels: taller than one panel of the same width.
        assert!(svg.contains(&format!("height=\"{}\"", 66 + 2 * ROW_HEIGHT + 30)));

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
