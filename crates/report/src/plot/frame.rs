//! The frame around one panel's data: axes, grid, tick labels, axis titles, panel title.

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::HPos;

use super::axis::{AxisSpec, TickedAxis};
use super::text::{FONT, Pen, TextSpec, VAlign};
use super::{AXIS_DESC_PX, GAP_PX, LABEL_PX, LINE_PX, PANEL_TITLE_PX, TICK_PX};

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
