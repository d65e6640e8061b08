//! Faceted sweep figures: a metric against the first swept parameter, one line per method with
//! its Monte Carlo interval as a band, one panel per value of the second parameter. Written
//! as SVG and PNG with the embedded font.

use std::path::Path;

use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::plot::{FONT, ensure_font};

/// tab10 colours, then darker ones.
const PALETTE: [RGBColor; 14] = [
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
    RGBColor(0, 0, 0),
    RGBColor(0, 0, 128),
    RGBColor(128, 128, 0),
    RGBColor(0, 128, 128),
];

/// One method's line in one panel: `(x, value, low, high)`; NaN bounds draw no band there.
#[derive(Debug, Clone)]
pub struct Line {
    /// Legend text.
    pub label: String,
    /// Points in x order.
    pub points: Vec<(f64, f64, f64, f64)>,
}

/// One panel.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Panel title (the second parameter's value).
    pub title: String,
    /// One line per method (same order, hence colour, in every panel).
    pub lines: Vec<Line>,
}

/// How the x axis is read.
#[derive(Debug, Clone)]
pub enum XAxis {
    /// Numbers; logarithmic when `log`.
    Numeric {
        /// Log10 axis.
        log: bool,
    },
    /// Categories at x = 0, 1, ... with these names.
    Categories(Vec<String>),
}

/// A faceted figure.
#[derive(Debug, Clone)]
pub struct Facets {
    /// Figure title.
    pub title: String,
    /// X axis description.
    pub x_label: String,
    /// Y axis description.
    pub y_label: String,
    /// X axis kind.
    pub x: XAxis,
    /// Panels in order.
    pub panels: Vec<Panel>,
}

/// Whether positive values spanning at least two decades should go on a log axis.
pub fn spans_decades(values: impl IntoIterator<Item = f64>) -> bool {
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for v in values.into_iter().filter(|v| v.is_finite()) {
        if v <= 0.0 {
            return false;
        }
        lo = lo.min(v);
        hi = hi.max(v);
    }
    hi > 0.0 && hi / lo >= 100.0
}

/// Writes `{stem}.svg` and `{stem}.png`.
pub fn facets(stem: &Path, fig: &Facets) -> Result<()> {
    ensure_font()?;
    let cols = fig.panels.len().clamp(1, 3);
    let rows = fig.panels.len().div_ceil(cols).max(1);
    let size = (40 + 420 * cols as u32, 70 + 330 * rows as u32);
    let svg = stem.with_extension("svg");
    draw(SVGBackend::new(&svg, size).into_drawing_area(), fig, cols)
        .map_err(|e| anyhow!("writing {}: {e}", svg.display()))?;
    let png = stem.with_extension("png");
    draw(
        BitMapBackend::new(&png, size).into_drawing_area(),
        fig,
        cols,
    )
    .map_err(|e| anyhow!("writing {}: {e}", png.display()))?;
    Ok(())
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    fig: &Facets,
    cols: usize,
) -> Result<(), Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let root = root.titled(&fig.title, (FONT, 22))?;
    let rows = fig.panels.len().div_ceil(cols).max(1);
    let areas = root.split_evenly((rows, cols));
    let log_x = matches!(fig.x, XAxis::Numeric { log: true });
    let tx = |x: f64| if log_x { x.log10() } else { x };
    // One y scale for every panel, so panels compare at a glance.
    let finite = |v: f64| v.is_finite();
    let ys: Vec<f64> = fig
        .panels
        .iter()
        .flat_map(|p| &p.lines)
        .flat_map(|l| &l.points)
        .flat_map(|&(_, v, lo, hi)| [v, lo, hi])
        .filter(|v| finite(*v))
        .collect();
    let log_y = spans_decades(ys.iter().copied());
    let ty = |y: f64| if log_y { y.log10() } else { y };
    let (mut y0, mut y1) = ys
        .iter()
        .map(|&y| ty(y))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
            (a.min(y), b.max(y))
        });
    if !y0.is_finite() {
        (y0, y1) = (0.0, 1.0);
    }
    let pad = ((y1 - y0) * 0.06).max(1e-9);
    let (y0, y1) = (y0 - pad, y1 + pad);
    let xs: Vec<f64> = fig
        .panels
        .iter()
        .flat_map(|p| &p.lines)
        .flat_map(|l| &l.points)
        .map(|p| tx(p.0))
        .filter(|x| x.is_finite())
        .collect();
    let (mut x0, mut x1) = xs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    if !x0.is_finite() {
        (x0, x1) = (0.0, 1.0);
    }
    let xpad = ((x1 - x0) * 0.05).max(0.5 * f64::from(u8::from(x1 == x0)));
    let (x0, x1) = (x0 - xpad, x1 + xpad);
    let names = match &fig.x {
        XAxis::Categories(c) => c.clone(),
        XAxis::Numeric { .. } => Vec::new(),
    };
    let fmt_x = |v: &f64| -> String {
        if !names.is_empty() {
            let i = v.round();
            if (v - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < names.len() {
                return names[i as usize].clone();
            }
            return String::new();
        }
        fmt_tick(if log_x { 10f64.powf(*v) } else { *v })
    };
    let fmt_y = |v: &f64| fmt_tick(if log_y { 10f64.powf(*v) } else { *v });
    for (k, (area, panel)) in areas.iter().zip(&fig.panels).enumerate() {
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, (FONT, 15))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(62)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        let mut mesh = chart.configure_mesh();
        mesh.x_desc(fig.x_label.as_str())
            .y_desc(fig.y_label.as_str())
            .label_style((FONT, 12))
            .axis_desc_style((FONT, 13))
            .x_label_formatter(&fmt_x)
            .y_label_formatter(&fmt_y)
            .light_line_style(WHITE.mix(0.0));
        if !names.is_empty() {
            mesh.x_labels(names.len() * 2 + 1);
        }
        mesh.draw()?;
        for (li, line) in panel.lines.iter().enumerate() {
            let color = PALETTE[li % PALETTE.len()];
            let pts: Vec<(f64, f64, f64, f64)> = line
                .points
                .iter()
                .filter(|p| p.1.is_finite())
                .map(|&(x, v, lo, hi)| (tx(x), ty(v), ty(lo), ty(hi)))
                .collect();
            let band: Vec<&(f64, f64, f64, f64)> = pts
                .iter()
                .filter(|p| p.2.is_finite() && p.3.is_finite())
                .collect();
            if band.len() >= 2 {
                let mut poly: Vec<(f64, f64)> = band.iter().map(|p| (p.0, p.3)).collect();
                poly.extend(band.iter().rev().map(|p| (p.0, p.2)));
                chart.draw_series(std::iter::once(Polygon::new(
                    poly,
                    color.mix(0.15).filled(),
                )))?;
            }
            // Whiskers show a lone interval, or intervals where the band is interrupted.
            chart.draw_series(band.iter().map(|p| {
                PathElement::new(vec![(p.0, p.2), (p.0, p.3)], color.mix(0.5).stroke_width(1))
            }))?;
            let series = chart.draw_series(LineSeries::new(
                pts.iter().map(|p| (p.0, p.1)),
                color.stroke_width(2),
            ))?;
            if k == 0 {
                series.label(line.label.as_str()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                });
            }
            chart.draw_series(
                pts.iter()
                    .map(|p| Circle::new((p.0, p.1), 3, color.filled())),
            )?;
        }
        if k == 0 {
            chart
                .configure_series_labels()
                .label_font((FONT, 11))
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK.mix(0.4))
                .position(SeriesLabelPosition::UpperRight)
                .draw()?;
        }
    }
    root.present()?;
    Ok(())
}

/// Short tick text: 3 significant digits, scientific outside [1e-3, 1e4).
pub fn fmt_tick(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e4).contains(&a) {
        return format!("{v:.1e}");
    }
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}
