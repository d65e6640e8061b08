//! Line charts in panels: curves with bands, point labels, markers and reference lines, the
//! legend beside each panel or shared above the grid, never over the data.
//!
//! Laying a figure out (`PanelFigure::new`: chart-space points, the common x axis, each
//! panel's y axis within its bounds, the legend's size) is separate from drawing it
//! ([`draw`]) and from the legend ([`legend`]).

mod draw;
mod legend;

use std::path::Path;

use anyhow::{Context, Result};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::axis::{AxisSpec, extent};
use super::palette::{PALETTE, REFERENCE};
use super::render::{Figure, ensure_font, render};
use super::text::{draw_header, header_height};
use super::{
    Bounds, Curve, HEIGHT, Legend, Marker, Panel, PanelChart, ROW_HEIGHT, Series, WIDTH, XScale,
};
use legend::Key;

/// Series with at most this many points also get a dot per point.
pub(crate) const DOT_LIMIT: usize = 40;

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
        curves: series
            .iter()
            .map(|s| Curve::new(s.label.clone(), s.points.clone()))
            .collect(),
        ..Panel::default()
    };
    panel_chart(
        stem,
        &PanelChart {
            title,
            x_label,
            y_label,
            log_y,
            columns: 1,
            shared_y: true,
            markers,
            panels: std::slice::from_ref(&panel),
            ..PanelChart::default()
        },
    )
}

/// Draws a [`PanelChart`] to `{stem}.svg` and `{stem}.png`.
pub fn panel_chart(stem: &Path, chart: &PanelChart) -> Result<()> {
    let figure = PanelFigure::new(chart)?;
    render(stem, &figure).with_context(|| format!("line chart {:?}", chart.title))
}

/// A curve with its points in chart space (log10 on a log axis), finite only.
pub(crate) struct Prepared {
    pub(crate) label: String,
    pub(crate) points: Vec<(f64, f64)>,
    /// Per point of `points`: atypical (see [`Curve::atypical`]).
    pub(crate) atypical: Vec<bool>,
    pub(crate) band: Vec<(f64, f64, f64)>,
    pub(crate) point_labels: Vec<(f64, f64, String)>,
    pub(crate) reference: bool,
    pub(crate) halo: bool,
    pub(crate) color: RGBColor,
}

pub(crate) struct PreparedPanel {
    pub(crate) title: String,
    pub(crate) curves: Vec<Prepared>,
    pub(crate) y: AxisSpec,
    /// Written in the middle when no curve has a point to draw.
    pub(crate) note: Option<String>,
    /// Under the title, with a shared key: the figure's curves that have no point here.
    pub(crate) missing: Option<String>,
}

pub(crate) struct PanelFigure<'a> {
    pub(crate) spec: &'a PanelChart<'a>,
    pub(crate) panels: Vec<PreparedPanel>,
    pub(crate) x: AxisSpec,
    /// Markers in chart space, with their labels.
    pub(crate) markers: Vec<(f64, &'a str)>,
    /// Reference lines in chart space.
    pub(crate) h_lines: Vec<(f64, &'a str)>,
    /// Width of the legend column right of each panel (0 with a shared key).
    pub(crate) legend_w: i32,
    /// The shared key above the panels (empty with per-panel legends).
    pub(crate) key: Key,
    pub(crate) rows: u32,
}

/// Maps data values into chart space (log10 on log axes) and says which are drawable.
#[derive(Clone, Copy)]
struct Space {
    log_x: bool,
    log_y: bool,
    bounds: Bounds,
}

impl Space {
    fn x(self, x: f64) -> f64 {
        if self.log_x { x.log10() } else { x }
    }
    fn y(self, y: f64) -> f64 {
        let y = self.bounds.clamp(y);
        if self.log_y { y.log10() } else { y }
    }
    fn ok(self, x: f64, y: f64) -> bool {
        x.is_finite() && y.is_finite() && (!self.log_x || x > 0.0) && (!self.log_y || y > 0.0)
    }
    fn ok_y(self, y: f64) -> bool {
        self.ok(if self.log_x { 1.0 } else { 0.0 }, y)
    }
}

/// One curve in chart space; `next` gives the next palette colour of its panel.
fn prepare(c: &Curve, s: Space, next: &mut usize) -> Prepared {
    let color = if c.reference {
        REFERENCE
    } else {
        let slot = c.color.unwrap_or(*next);
        *next += 1;
        PALETTE[slot % PALETTE.len()]
    };
    let flags = c.atypical.iter().copied().chain(std::iter::repeat(false));
    let (points, atypical): (Vec<(f64, f64)>, Vec<bool>) = c
        .points
        .iter()
        .zip(flags)
        .filter(|(p, _)| s.ok(p.0, p.1))
        .map(|(&(x, y), f)| ((s.x(x), s.y(y)), f))
        .unzip();
    let labels = c
        .point_labels
        .iter()
        .map(Some)
        .chain(std::iter::repeat(None));
    // A band is cut at the bounds before it is drawn, so an interval never shows values the
    // quantity cannot take.
    let band = c
        .band
        .iter()
        .filter(|b| s.ok(b.0, s.bounds.clamp(b.1)) && s.ok(b.0, s.bounds.clamp(b.2)))
        .map(|&(x, lo, hi)| (s.x(x), s.y(lo), s.y(hi)))
        .collect();
    Prepared {
        label: c.label.clone(),
        points,
        atypical,
        band,
        point_labels: c
            .points
            .iter()
            .zip(labels)
            .filter_map(|(&(x, y), l)| {
                let l = l.filter(|l| !l.is_empty())?;
                s.ok(x, y).then(|| (s.x(x), s.y(y), l.clone()))
            })
            .collect(),
        reference: c.reference,
        halo: c.halo,
        color,
    }
}

fn prepare_panel(p: &Panel, s: Space) -> PreparedPanel {
    let mut next = 0;
    let curves: Vec<Prepared> = p.curves.iter().map(|c| prepare(c, s, &mut next)).collect();
    let empty = curves
        .iter()
        .all(|c| c.points.is_empty() && c.band.is_empty());
    let note = empty.then(|| {
        if p.note.is_empty() {
            "no data".to_owned()
        } else {
            p.note.clone()
        }
    });
    PreparedPanel {
        title: p.title.clone(),
        curves,
        y: AxisSpec::default(),
        note,
        missing: None,
    }
}

/// The x values of a panel's points and bands (chart space).
fn xs_of(p: &PreparedPanel) -> Vec<f64> {
    p.curves
        .iter()
        .flat_map(|c| {
            c.points
                .iter()
                .map(|q| q.0)
                .chain(c.band.iter().map(|b| b.0))
        })
        .collect()
}

/// The y values of a panel's points and bands (chart space).
fn ys_of(p: &PreparedPanel) -> Vec<f64> {
    p.curves
        .iter()
        .flat_map(|c| {
            c.points
                .iter()
                .map(|q| q.1)
                .chain(c.band.iter().flat_map(|b| [b.1, b.2]))
        })
        .collect()
}

/// With one key for the whole grid, a curve absent from a panel is easy to miss: each panel
/// that lacks some of the figure's labelled curves names them (a count when that is long),
/// unless it is empty altogether (its note says so).
fn name_missing(panels: &mut [PreparedPanel]) {
    let mut labels: Vec<String> = Vec::new();
    for c in panels.iter().flat_map(|p| &p.curves) {
        if !c.reference && !c.label.is_empty() && !labels.contains(&c.label) {
            labels.push(c.label.clone());
        }
    }
    for p in panels.iter_mut().filter(|p| p.note.is_none()) {
        let missing: Vec<&str> = labels
            .iter()
            .filter(|l| {
                !p.curves
                    .iter()
                    .any(|c| &c.label == *l && !c.points.is_empty())
            })
            .map(String::as_str)
            .collect();
        p.missing = match missing.len() {
            0 => None,
            1 | 2 => Some(format!("no value: {}", missing.join(", "))),
            n => Some(format!("no value: {n} of {}", labels.len())),
        };
    }
}

impl<'a> PanelFigure<'a> {
    pub(crate) fn new(spec: &'a PanelChart<'a>) -> Result<Self> {
        // Laying out the legend measures text, which needs the font.
        ensure_font()?;
        let s = Space {
            log_x: spec.x_scale == XScale::Log,
            log_y: spec.log_y,
            bounds: spec.y_bounds,
        };
        let mut panels: Vec<PreparedPanel> =
            spec.panels.iter().map(|p| prepare_panel(p, s)).collect();
        if panels.is_empty() {
            panels.push(prepare_panel(&Panel::default(), s));
        }
        let markers: Vec<(f64, &str)> = spec
            .markers
            .iter()
            .filter(|m| s.ok(m.x, 1.0))
            .map(|m| (s.x(m.x), m.label.as_str()))
            .collect();
        let h_lines: Vec<(f64, &str)> = spec
            .h_lines
            .iter()
            .filter(|h| s.ok_y(h.y))
            .map(|h| (s.y(h.y), h.label.as_str()))
            .collect();
        // Markers widen the x range so that e.g. γ* outside a sweep is still visible.
        let x_ext = extent(
            panels
                .iter()
                .flat_map(xs_of)
                .chain(markers.iter().map(|m| m.0)),
        );
        let x = match spec.x_scale {
            XScale::Linear => AxisSpec::linear(x_ext.unwrap_or((0.0, 1.0)), 0.02, 9),
            XScale::Log => AxisSpec::log(x_ext.unwrap_or((0.0, 1.0))).widened(0.02),
            XScale::Categories(names) => AxisSpec::categories(names),
        };
        let y_axis = |values: Vec<f64>| {
            let ext = extent(values.into_iter().chain(h_lines.iter().map(|h| h.0)));
            if s.log_y {
                AxisSpec::log(ext.unwrap_or((0.0, 1.0)))
            } else {
                AxisSpec::bounded(ext, s.bounds, 7)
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
        if spec.legend == Legend::Shared {
            name_missing(&mut panels);
        }
        let key = match spec.legend {
            Legend::Shared => Key::new(&panels, &h_lines, WIDTH)?,
            Legend::PerPanel => Key::default(),
        };
        let legend_w = match spec.legend {
            Legend::Shared => 0,
            Legend::PerPanel => legend::column_width(&panels, &h_lines)?,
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
            key,
            rows,
        })
    }

    fn columns(&self) -> usize {
        self.spec.columns.max(1)
    }

    /// Height of the title, subtitle and shared key.
    fn header(&self) -> u32 {
        header_height(self.spec.subtitle) + self.key.height()
    }
}

impl Figure for PanelFigure<'_> {
    fn size(&self) -> (u32, u32) {
        if self.panels.len() == 1 {
            (WIDTH, HEIGHT + self.key.height())
        } else {
            (WIDTH, self.header() + self.rows * ROW_HEIGHT + 30)
        }
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, pen: super::Pen) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE)?;
        let header = draw_header(root, pen, self.spec.title, self.spec.subtitle)?;
        self.key.draw(root, pen, header)?;
        let body = root.margin(self.header(), 0, 0, 0);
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
