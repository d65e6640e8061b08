//! Legends, always outside the data: a column right of each panel, or one key in rows under
//! the figure's title shared by a grid of panels that show the same curves.

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::HPos;

use super::{Prepared, PreparedPanel};
use crate::plot::LABEL_PX;
use crate::plot::palette::MARKER;
use crate::plot::text::{Pen, TextSpec, VAlign};

/// Height of one legend row.
const ROW: i32 = 21;
/// Length of a legend swatch.
const SWATCH: i32 = 24;
/// Space between entries of one key row.
const ENTRY_GAP: i32 = 22;

/// How an entry's swatch looks.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Swatch {
    /// A curve: dashed for a reference, wide for a halo, over a band patch when it has one.
    Curve {
        color: RGBColor,
        reference: bool,
        halo: bool,
        band: bool,
    },
    /// A horizontal reference line.
    Line,
}

#[derive(Debug, Clone, PartialEq)]
struct Entry {
    label: String,
    swatch: Swatch,
}

fn curve_entry(c: &Prepared) -> Entry {
    Entry {
        label: c.label.clone(),
        swatch: Swatch::Curve {
            color: c.color,
            reference: c.reference,
            halo: c.halo,
            band: !c.band.is_empty(),
        },
    }
}

fn line_entry(label: &str) -> Entry {
    Entry {
        label: label.to_owned(),
        swatch: Swatch::Line,
    }
}

/// The entries of one panel: its labelled curves, then the reference lines.
fn entries<'a>(
    curves: impl IntoIterator<Item = &'a Prepared>,
    h_lines: &[(f64, &str)],
) -> Vec<Entry> {
    curves
        .into_iter()
        .filter(|c| !c.label.is_empty())
        .map(curve_entry)
        .chain(h_lines.iter().map(|h| line_entry(h.1)))
        .collect()
}

/// Width of the legend column right of each panel (0 when nothing is labelled).
pub(super) fn column_width(panels: &[PreparedPanel], h_lines: &[(f64, &str)]) -> Result<i32> {
    let mut text_w = 0;
    for e in entries(panels.iter().flat_map(|p| &p.curves), h_lines) {
        text_w = text_w.max(Pen::width(&e.label, LABEL_PX)?);
    }
    Ok(if text_w > 0 {
        SWATCH + 8 + text_w + 4
    } else {
        0
    })
}

/// Draws a panel's legend column with its first row's top at `(x, y)`.
pub(super) fn draw_column<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    pen: Pen,
    panel: &PreparedPanel,
    h_lines: &[(f64, &str)],
    (x, mut y): (i32, i32),
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    for e in entries(&panel.curves, h_lines) {
        draw_entry(root, pen, &e, (x, y + ROW / 2))?;
        y += ROW;
    }
    Ok(())
}

/// A shared key: every distinct label of the figure once, packed into centred rows.
#[derive(Debug, Clone, Default)]
pub(crate) struct Key {
    /// Rows of (entry, width in pixels).
    rows: Vec<Vec<(Entry, i32)>>,
}

impl Key {
    /// The key of `panels` for a figure `width` pixels wide.
    pub(super) fn new(
        panels: &[PreparedPanel],
        h_lines: &[(f64, &str)],
        width: u32,
    ) -> Result<Self> {
        let mut seen: Vec<Entry> = Vec::new();
        for e in entries(panels.iter().flat_map(|p| &p.curves), h_lines) {
            if !seen.iter().any(|s| s.label == e.label) {
                seen.push(e);
            }
        }
        let max = i32::try_from(width).unwrap_or(i32::MAX) - 40;
        let mut rows: Vec<Vec<(Entry, i32)>> = Vec::new();
        let mut used = 0;
        for e in seen {
            let w = SWATCH + 8 + Pen::width(&e.label, LABEL_PX)? + ENTRY_GAP;
            match rows.last_mut() {
                Some(row) if used + w <= max => {
                    row.push((e, w));
                    used += w;
                }
                _ => {
                    rows.push(vec![(e, w)]);
                    used = w;
                }
            }
        }
        Ok(Self { rows })
    }

    /// Height the key takes under the header (0 when empty).
    pub(super) fn height(&self) -> u32 {
        let rows = u32::try_from(self.rows.len()).unwrap_or(0);
        if rows == 0 {
            0
        } else {
            rows * ROW.unsigned_abs() + 8
        }
    }

    /// Draws the key under a header of height `top`.
    pub(super) fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        pen: Pen,
        top: u32,
    ) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let (width, _) = root.dim_in_pixel();
        let width = i32::try_from(width).unwrap_or(0);
        let mut y = i32::try_from(top).unwrap_or(0) + ROW / 2;
        for row in &self.rows {
            let total: i32 = row.iter().map(|(_, w)| w).sum::<i32>() - ENTRY_GAP;
            let mut x = (width - total) / 2;
            for (e, w) in row {
                draw_entry(root, pen, e, (x, y))?;
                x += w;
            }
            y += ROW;
        }
        Ok(())
    }
}

/// One entry: its swatch from `x` and its label after it, centred on row middle `yc`.
fn draw_entry<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    pen: Pen,
    e: &Entry,
    (x, yc): (i32, i32),
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let dashed = |color: RGBColor| -> Result<()> {
        root.draw(&PathElement::new(
            vec![(x, yc), (x + 9, yc)],
            color.stroke_width(2),
        ))?;
        root.draw(&PathElement::new(
            vec![(x + 14, yc), (x + SWATCH, yc)],
            color.stroke_width(2),
        ))?;
        Ok(())
    };
    match e.swatch {
        Swatch::Line => dashed(MARKER)?,
        Swatch::Curve {
            color,
            reference,
            halo,
            band,
        } => {
            if band {
                root.draw(&Rectangle::new(
                    [(x, yc - 7), (x + SWATCH, yc + 7)],
                    color.mix(0.2).filled(),
                ))?;
            }
            if reference {
                dashed(color)?;
            } else if halo {
                root.draw(&PathElement::new(
                    vec![(x, yc), (x + SWATCH, yc)],
                    color.mix(0.4).stroke_width(7),
                ))?;
            } else {
                root.draw(&PathElement::new(
                    vec![(x, yc), (x + SWATCH, yc)],
                    color.stroke_width(3),
                ))?;
            }
        }
    }
    let text = TextSpec::new(LABEL_PX, HPos::Left, VAlign::Middle);
    pen.text(root, &e.label, (x + SWATCH + 8, yc), text)?;
    Ok(())
}
