//! Drawing one panel: its frame, bands, reference lines, curves, point labels, markers with
//! their labels above the data, the legend column and the note of an empty panel.

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::HPos;

use super::{DOT_LIMIT, PanelFigure, Prepared, PreparedPanel, legend};
use crate::plot::frame::{Chart, Frame};
use crate::plot::palette::{MARKER, NOTE};
use crate::plot::text::{Pen, TextSpec, VAlign};
use crate::plot::{LABEL_PX, LINE_PX};

/// Height of one row of marker labels above a panel's data.
const MARKER_ROW: i32 = 18;
/// Height of the line naming a panel's missing curves.
const MISSING_ROW: i32 = 17;

impl PanelFigure<'_> {
    /// Pixels above a panel's data: its title, then one row per marker label.
    fn top(&self, panel: &PreparedPanel) -> i32 {
        let title = if panel.title.is_empty() { 8 } else { 30 };
        // The same for every panel, so that all keep the same height.
        let missing = if self.panels.iter().any(|p| p.missing.is_some()) {
            MISSING_ROW
        } else {
            0
        };
        let rows = i32::try_from(self.markers.len()).unwrap_or(0);
        title + missing + rows * MARKER_ROW
    }

    pub(super) fn draw_panel<DB: DrawingBackend>(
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
            top: self.top(panel),
        };
        let mut chart = frame.draw(root, cell, pen)?;
        self.draw_data(&mut chart, panel)?;
        draw_point_labels(root, &chart, pen, panel)?;
        self.draw_markers(root, &mut chart, pen, panel)?;
        if let Some(missing) = &panel.missing {
            let (xs, ys) = chart.plotting_area().get_pixel_range();
            let spec = TextSpec {
                color: NOTE,
                ..TextSpec::new(LABEL_PX - 1.0, HPos::Center, VAlign::Top)
            };
            let y = ys.start - frame.top + 8 + MISSING_ROW + 4;
            pen.text(root, missing, ((xs.start + xs.end) / 2, y), spec)?;
        }
        if let Some(note) = &panel.note {
            let (xs, ys) = chart.plotting_area().get_pixel_range();
            let spec = TextSpec {
                color: NOTE,
                ..TextSpec::new(LABEL_PX, HPos::Center, VAlign::Middle)
            };
            let lines: Vec<&str> = note.lines().collect();
            let y0 = (ys.start + ys.end) / 2
                - LINE_PX * i32::try_from(lines.len().saturating_sub(1)).unwrap_or(0) / 2;
            for (k, line) in lines.iter().enumerate() {
                let dy = LINE_PX * i32::try_from(k).unwrap_or(0);
                pen.text(root, line, ((xs.start + xs.end) / 2, y0 + dy), spec)?;
            }
        }
        if self.legend_w > 0 {
            let (xs, ys) = chart.plotting_area().get_pixel_range();
            legend::draw_column(root, pen, panel, &self.h_lines, (xs.end + 12, ys.start + 4))?;
        }
        Ok(())
    }

    /// Bands, reference lines, halos, references and curves, in that order (later on top).
    fn draw_data<DB: DrawingBackend>(
        &self,
        chart: &mut Chart<'_, DB>,
        panel: &PreparedPanel,
    ) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        for c in &panel.curves {
            draw_band(chart, c)?;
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
        // Halos under everything, then references, so the panel's own curves are on top.
        for c in panel.curves.iter().filter(|c| c.halo) {
            chart.draw_series(LineSeries::new(
                c.points.clone(),
                c.color.mix(0.4).stroke_width(7),
            ))?;
        }
        let order = panel
            .curves
            .iter()
            .filter(|c| c.reference)
            .chain(panel.curves.iter().filter(|c| !c.reference && !c.halo));
        for c in order {
            if c.reference {
                chart.draw_series(DashedLineSeries::new(
                    c.points.clone(),
                    7,
                    4,
                    c.color.stroke_width(2),
                ))?;
            } else {
                draw_line(chart, c)?;
            }
            if c.points.len() <= DOT_LIMIT {
                chart.draw_series(
                    c.points
                        .iter()
                        .map(|&p| Circle::new(p, 3, c.color.filled())),
                )?;
            }
        }
        Ok(())
    }

    /// Dashed marker lines through the data, their labels above it, one row each, joined
    /// to their line by a dotted lead, so that no label covers a curve.
    fn draw_markers<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        chart: &mut Chart<'_, DB>,
        pen: Pen,
        panel: &PreparedPanel,
    ) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let (y_lo, y_hi) = panel.y.range;
        let (xs, ys) = chart.plotting_area().get_pixel_range();
        let n = i32::try_from(self.markers.len()).unwrap_or(0);
        // Rows from left to right: a label then never crosses the lead of a marker right of
        // it, whose lead starts lower down.
        let mut by_x: Vec<usize> = (0..self.markers.len()).collect();
        by_x.sort_by(|&a, &b| self.markers[a].0.total_cmp(&self.markers[b].0));
        for (i, &k) in by_x.iter().enumerate() {
            let (x, label) = &self.markers[k];
            chart.draw_series(DashedLineSeries::new(
                vec![(*x, y_lo), (*x, y_hi)],
                8,
                5,
                MARKER.stroke_width(2),
            ))?;
            // Labels near the right edge go left of their line so they stay inside.
            let i = i32::try_from(i).unwrap_or(0);
            let row_mid = ys.start - MARKER_ROW * (n - i) + MARKER_ROW / 2 - 2;
            let (px, _) = chart.backend_coord(&(*x, y_hi));
            let plot_w = f64::from(xs.end - xs.start);
            let (h, dx) = if f64::from(px - xs.start) < 0.7 * plot_w {
                (HPos::Left, 4)
            } else {
                (HPos::Right, -4)
            };
            root.draw(&PathElement::new(
                vec![(px, row_mid), (px, ys.start)],
                MARKER.mix(0.6).stroke_width(1),
            ))?;
            let spec = TextSpec {
                color: MARKER,
                ..TextSpec::new(LABEL_PX, h, VAlign::Middle)
            };
            pen.text(root, label, (px + dx, row_mid), spec)?;
        }
        Ok(())
    }
}

/// The translucent band of a curve, or a whisker where it has a single interval.
fn draw_band<DB: DrawingBackend>(chart: &mut Chart<'_, DB>, c: &Prepared) -> Result<()>
where
    DB::ErrorType: 'static,
{
    match c.band.as_slice() {
        [] => {}
        [(x, lo, hi)] => {
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(*x, *lo), (*x, *hi)],
                c.color.mix(0.5).stroke_width(2),
            )))?;
        }
        band => {
            let mut poly: Vec<(f64, f64)> = band.iter().map(|b| (b.0, b.2)).collect();
            poly.extend(band.iter().rev().map(|b| (b.0, b.1)));
            chart.draw_series(std::iter::once(Polygon::new(
                poly,
                c.color.mix(0.2).filled(),
            )))?;
        }
    }
    Ok(())
}

/// A curve: solid, dotted along the stretches that join atypical points.
fn draw_line<DB: DrawingBackend>(chart: &mut Chart<'_, DB>, c: &Prepared) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let style = c.color.stroke_width(2);
    let mut start = 0;
    while start + 1 < c.points.len() {
        let odd = |k: usize| c.atypical[k] || c.atypical[k + 1];
        let kind = odd(start);
        let mut end = start + 1;
        while end + 1 < c.points.len() && odd(end) == kind {
            end += 1;
        }
        let run = c.points[start..=end].to_vec();
        if kind {
            chart.draw_series(DashedLineSeries::new(run, 3, 4, style))?;
        } else {
            chart.draw_series(LineSeries::new(run, style))?;
        }
        start = end;
    }
    Ok(())
}

/// Point labels: skipped where an earlier one already covers the spot, so points that
/// coincide are labelled once.
fn draw_point_labels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    chart: &Chart<'_, DB>,
    pen: Pen,
    panel: &PreparedPanel,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let (xs, _) = chart.plotting_area().get_pixel_range();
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
            if boxes
                .iter()
                .any(|o| b.0 < o.2 + PAD && o.0 < b.2 + PAD && b.1 < o.3 + PAD && o.1 < b.3 + PAD)
            {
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
    Ok(())
}
