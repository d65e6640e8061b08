//! Drawing a violin plot: the colour key, the axis from its [`Scale`], each violin cut at
//! the axis edges with the values beyond them counted outside the data.

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::HPos;

use super::scale::Scale;
use super::{VIOLIN_HALF_WIDTH, ViolinShape};
use crate::plot::axis::{AxisSpec, format_log};
use crate::plot::frame::{Chart, Frame};
use crate::plot::palette::{INNER, NOTE, PALETTE};
use crate::plot::render::Figure;
use crate::plot::text::{Pen, TextSpec, VAlign, draw_header, wrap_label};
use crate::plot::{LABEL_PX, LINE_PX, WIDTH};

/// Room above the data for the counts of values beyond the top of the axis.
const ABOVE_PX: i32 = 2 * LINE_PX + 6;

pub(crate) struct ViolinFigure<'a> {
    pub(crate) title: &'a str,
    pub(crate) x_label: &'a str,
    pub(crate) y_label: &'a str,
    pub(crate) shapes: &'a [ViolinShape],
    pub(crate) scale: Scale,
    /// Colour key: palette index and meaning.
    pub(crate) key: Vec<(usize, &'a str)>,
}

impl ViolinFigure<'_> {
    /// The y axis, in chart space.
    fn y_axis(&self) -> AxisSpec {
        let to = |v: f64| if self.scale.log { v.log10() } else { v };
        let extent = self
            .scale
            .extent
            .map(|(lo, hi)| (to(lo), to(hi)))
            .unwrap_or((0.0, 1.0));
        if self.scale.log {
            AxisSpec::log(extent)
        } else {
            AxisSpec::linear(extent, 0.05, 8)
        }
    }

    /// Category labels, wrapped to their slot, with the diverged count and the values below
    /// the axis on lines of their own.
    fn tick_labels(&self, y_lo: f64) -> Result<Vec<(f64, String)>> {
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
                let below = s.sorted.iter().filter(|&&v| v < y_lo).count();
                if below > 0 {
                    text.push_str(&format!("\n(↓ {below} below)"));
                }
                Ok((i as f64, text))
            })
            .collect()
    }

    fn subtitle(&self) -> String {
        let mut s =
            String::from("white dot: median · bar: interquartile range · whiskers: 1.5 IQR");
        if self.scale.log {
            s.push_str(" · log scale");
        }
        if self.scale.clipped {
            s.push_str(" · axis fits the typical methods, ↑ n: trials above it");
        }
        s
    }

    /// The colour key under the header; returns its height.
    fn draw_key<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        pen: Pen,
        header: u32,
    ) -> Result<u32>
    where
        DB::ErrorType: 'static,
    {
        if self.key.is_empty() {
            return Ok(0);
        }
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
        Ok(20)
    }
}

impl Figure for ViolinFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, pen: Pen) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE)?;
        let mut header = draw_header(root, pen, self.title, &self.subtitle())?;
        header += self.draw_key(root, pen, header)?;
        let y = self.y_axis();
        let visible = y.range;
        let frame = Frame {
            title: "",
            x_label: self.x_label,
            y_label: self.y_label,
            x: AxisSpec {
                range: (-0.5, self.shapes.len().max(1) as f64 - 0.5),
                ticks: self.tick_labels(visible.0)?,
                minor: Vec::new(),
            },
            y,
            x_grid: false,
            right: 0,
            top: if self.scale.clipped { ABOVE_PX } else { 6 },
        };
        let cell = root.margin(header, 0, 0, 0);
        let chart = frame.draw(root, &cell, pen)?;
        for (i, shape) in self.shapes.iter().enumerate() {
            draw_violin(root, &chart, pen, i as f64, shape, visible, self.scale.log)?;
        }
        Ok(())
    }
}

/// `v` inside `(lo, hi)`.
fn clamp(v: f64, (lo, hi): (f64, f64)) -> f64 {
    v.max(lo).min(hi)
}

/// A value of chart space as text (10^e on a log axis).
fn value_text(v: f64, log: bool) -> String {
    if log {
        format_log(v, false)
    } else {
        // Three significant digits.
        let digits = (2 - v.abs().log10().floor() as i32).max(0) as usize;
        format!("{v:.digits$}")
    }
}

/// One violin at category `c`, cut to the visible y range `vis`; the values above it are
/// counted over the data, its median given when that is beyond it too.
fn draw_violin<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    chart: &Chart<'_, DB>,
    pen: Pen,
    c: f64,
    shape: &ViolinShape,
    vis: (f64, f64),
    log: bool,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let note = TextSpec {
        color: NOTE,
        ..TextSpec::new(LABEL_PX, HPos::Center, VAlign::Middle)
    };
    let Some(s) = shape.stats else {
        let text = if shape.diverged > 0 {
            "all\ndiverged"
        } else {
            "no data"
        };
        let (px, py) = chart.backend_coord(&(c, 0.5 * (vis.0 + vis.1)));
        for (k, line) in text.lines().enumerate() {
            let dy = LINE_PX * i32::try_from(k).unwrap_or(0);
            pen.text(root, line, (px, py + dy), note)?;
        }
        return Ok(());
    };
    let above = shape.sorted.iter().filter(|&&v| v > vis.1).count();
    if above > 0 {
        let (px, top) = chart.backend_coord(&(c, vis.1));
        let mut lines = vec![format!("↑ {above}")];
        if s.median > vis.1 {
            lines.push(format!("med {}", value_text(s.median, log)));
        }
        for (k, line) in lines.iter().rev().enumerate() {
            let dy = LINE_PX * i32::try_from(k).unwrap_or(0);
            pen.text(root, line, (px, top - LINE_PX / 2 - 2 - dy), note)?;
        }
    }
    let area = chart.plotting_area();
    let color = PALETTE[shape.color % PALETTE.len()];
    let outline: Vec<(f64, f64)> = shape
        .outline
        .iter()
        .filter(|p| p.0 >= vis.0 && p.0 <= vis.1)
        .copied()
        .collect();
    if outline.len() >= 2 {
        let mut body: Vec<(f64, f64)> = outline.iter().map(|&(y, w)| (c - w, y)).collect();
        body.extend(outline.iter().rev().map(|&(y, w)| (c + w, y)));
        area.draw(&Polygon::new(body.clone(), color.mix(0.45).filled()))?;
        body.push(body[0]);
        area.draw(&PathElement::new(body, color.stroke_width(2)))?;
    } else if shape.outline.is_empty() && s.median >= vis.0 && s.median <= vis.1 {
        // Zero bandwidth (one value, or all equal): the density is a spike; show it as a
        // flat line at full violin width.
        area.draw(&PathElement::new(
            vec![
                (c - VIOLIN_HALF_WIDTH, s.median),
                (c + VIOLIN_HALF_WIDTH, s.median),
            ],
            color.stroke_width(3),
        ))?;
    }
    // Zero-length thick segments are skipped: their direction is undefined.
    let (w_lo, w_hi) = (clamp(s.whisker_lo, vis), clamp(s.whisker_hi, vis));
    if w_hi > w_lo {
        area.draw(&PathElement::new(
            vec![(c, w_lo), (c, w_hi)],
            INNER.stroke_width(2),
        ))?;
    }
    let (q1, q3) = (clamp(s.q1, vis), clamp(s.q3, vis));
    if s.median < vis.0 || s.median > vis.1 {
        return Ok(());
    }
    if q3 > q1 {
        area.draw(&PathElement::new(
            vec![(c, q1), (c, q3)],
            INNER.stroke_width(9),
        ))?;
    } else {
        // No IQR bar to sit on: give the white median dot a dark ring to stay visible.
        area.draw(&Circle::new((c, s.median), 6, INNER.filled()))?;
    }
    area.draw(&Circle::new((c, s.median), 4, WHITE.filled()))?;
    Ok(())
}
