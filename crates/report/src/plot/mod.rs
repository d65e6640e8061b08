//! Report figures (violin plots, line charts in panels), each written as SVG and PNG with an embedded font.
//!
//! The PNG backend rasterises text itself, so the DejaVu Sans file is compiled into the
//! binary: figures render identically on machines without any system fonts. All text is
//! placed by this module (not by plotters' mesh or legend) because plotters 0.3.7's ab_glyph
//! renderer drops each glyph's left side bearing; see `Pen`.
//!
//! Legends sit in their own column right of the data, never over it; colours are the
//! Okabe–Ito palette, which stays distinguishable under the common colour-vision deficiencies.
//!
//! The modules follow the parts of a figure: `text` (the font and the pen that places every
//! piece of text), `palette`, `axis` (ranges, ticks and their labels), `frame` (the axes
//! around one panel's data), `render` (both backends), and the two kinds of figure, `violin`
//! and `panels`.

pub(crate) mod axis;
pub(crate) mod frame;
pub(crate) mod palette;
pub(crate) mod panels;
pub(crate) mod render;
#[cfg(test)]
mod tests;
pub(crate) mod text;
pub(crate) mod violin;

pub(crate) use axis::{AxisSpec, spans_decades, superscript};
pub(crate) use frame::Frame;
pub(crate) use palette::{MARKER, NOTE, PALETTE};
pub use panels::{line_chart, panel_chart};
pub(crate) use render::{Figure, ensure_font, render};
pub(crate) use text::{Pen, TextSpec, VAlign, draw_header};
pub use violin::violin;

/// Width of every figure in pixels (SVG user units and PNG pixels alike): about the width
/// at which a README shows an image, so text is seen at its drawn size.
pub(crate) const WIDTH: u32 = 960;
/// Height of a single-panel figure.
pub(crate) const HEIGHT: u32 = 600;
/// Height of one row of a multi-panel figure.
pub(crate) const ROW_HEIGHT: u32 = 270;

/// Text sizes in plotters' unit (line height in pixels).
pub(crate) const TITLE_PX: f64 = 24.0;
pub(crate) const PANEL_TITLE_PX: f64 = 16.0;
pub(crate) const LABEL_PX: f64 = 15.0;
pub(crate) const AXIS_DESC_PX: f64 = 17.0;
/// Length of the axis tick marks, and the gap between a tick and its label.
pub(crate) const TICK_PX: i32 = 5;
pub(crate) const GAP_PX: i32 = 5;
/// Line spacing of multi-line tick labels.
pub(crate) const LINE_PX: i32 = 17;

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
    /// Palette slot of the curve's colour. Give every curve of one thing (a method) the same
    /// slot in every figure of a study so that it keeps its colour; `None` takes the next
    /// colour in the panel's order.
    pub color: Option<usize>,
    /// Drawn as a wide translucent stroke under the other curves, so that a curve lying on
    /// top of it (e.g. a simulated rate on its linearisation) leaves it visible.
    pub halo: bool,
    /// Per point: whether it reads as atypical (e.g. a trial mean far outside the IQR band
    /// around it, set by a few trials). The curve is dotted where it joins such points.
    /// Empty, or one per point.
    pub atypical: Vec<bool>,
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
    /// The curves, coloured in order unless they name their colour.
    pub curves: Vec<Curve>,
    /// Written in the panel when it has nothing to draw (empty: "no data").
    pub note: String,
}

/// How the x axis maps its values.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub enum XScale<'a> {
    /// Linear.
    #[default]
    Linear,
    /// Logarithmic (non-positive x are skipped).
    Log,
    /// Categories at x = 0, 1, … with these names as tick labels.
    Categories(&'a [String]),
}

/// Where the legend goes; never over the data.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Legend {
    /// In a column right of each panel's data, listing that panel's curves.
    #[default]
    PerPanel,
    /// One key for the whole figure, in rows under the title: for grids of panels that show
    /// the same curves (one entry per label).
    Shared,
}

/// The feasible range of the y values (data units): axes, ticks and bands stay inside it
/// (a fraction in [0, 1], a delay ≥ 0), a constant or empty series still gets a readable
/// axis, and a band that an interval pushes past a bound is cut at the bound.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// Least feasible value (−∞: none).
    pub lo: f64,
    /// Greatest feasible value (+∞: none).
    pub hi: f64,
}

impl Bounds {
    /// Any real value.
    pub const ANY: Bounds = Bounds {
        lo: f64::NEG_INFINITY,
        hi: f64::INFINITY,
    };
    /// Counts, delays, errors, rates: at least zero.
    pub const NON_NEGATIVE: Bounds = Bounds {
        lo: 0.0,
        hi: f64::INFINITY,
    };
    /// Fractions and probabilities.
    pub const FRACTION: Bounds = Bounds { lo: 0.0, hi: 1.0 };

    /// `v` moved into the range (NaN stays NaN).
    pub fn clamp(self, v: f64) -> f64 {
        // f64::max would turn NaN into the bound: an undefined value must stay undefined.
        if v.is_nan() {
            v
        } else {
            v.max(self.lo).min(self.hi)
        }
    }
}

impl Default for Bounds {
    fn default() -> Self {
        Self::ANY
    }
}

/// A figure of one or more line-chart panels in a grid, sharing the x axis (and the y axis
/// when `shared_y`), with its legend outside the data ([`Legend`]). Fields left out take
/// their defaults (`..PanelChart::default()`): linear axes, no bounds, per-panel legends.
#[derive(Debug, Clone, Copy, Default)]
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
    /// How the x axis maps its values.
    pub x_scale: XScale<'a>,
    /// The feasible range of y.
    pub y_bounds: Bounds,
    /// Where the legend goes.
    pub legend: Legend,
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
