//! The formation in the plane: a path figure with one panel per method, and a GIF animation
//! of one trial with all methods side by side, the spoofed broadcast and the hallucinated
//! "ghost" of the attacked agent drawn distinctly.
//!
//! Frames are drawn with plotters into an RGB buffer and encoded with the `gif` crate on one
//! fixed global palette: colours stay identical from frame to frame (no quantisation
//! flicker), and pixels unchanged since the previous frame are written as transparent, which
//! keeps the file small.

use std::path::Path;

use anyhow::{Context, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::HPos;
use sosh_sim::Experiment;

use crate::plot::{
    self, AxisSpec, Figure, Frame, LABEL_PX, MARKER, NOTE, PALETTE, Pen, TextSpec, VAlign, WIDTH,
};
use crate::trajectory::Trajectory;

/// Normal agents, the attacked agent's true state, its broadcast as received (spoofed) and
/// the value its neighbours used instead (the ghost).
const AGENT: RGBColor = PALETTE[0];
const ATTACKED: RGBColor = PALETTE[1];
const SPOOFED: RGBColor = PALETTE[3];
const GHOST: RGBColor = PALETTE[2];
/// The desired formation.
const DESIRED: RGBColor = RGBColor(150, 150, 150);

/// Animation size; four panels per row.
pub const GIF_SIZE: (u32, u32) = (800, 500);
const GIF_COLUMNS: usize = 4;
/// Frame delay in hundredths of a second, and the hold on the last frame.
const DELAY_CS: u16 = 6;
const HOLD_CS: u16 = 200;
/// Recorded frames of trail behind each agent in the animation.
const TRAIL: usize = 25;
/// A used value this far from the received one (in state units) counts as substituted.
const SUBSTITUTED: f64 = 1e-9;

/// What both figures draw: the trajectories of one trial (one per method) on common axes.
pub struct Scene<'a> {
    names: Vec<String>,
    trajs: Vec<&'a Trajectory>,
    /// Desired positions p_i (first two coordinates).
    desired: Vec<(f64, f64)>,
    dt: f64,
    /// Per method: extent of its states, broadcasts, used values and placed formation.
    extents: Vec<Ranges>,
}

fn xy(v: &[f64], row: usize, dim: usize) -> (f64, f64) {
    let y = if dim > 1 { v[row * dim + 1] } else { 0.0 };
    (v[row * dim], y)
}

impl<'a> Scene<'a> {
    /// The scene of `trajs` (one trial), named by `names[t.method]`.
    pub fn new(exp: &Experiment, names: &[String], trajs: &[&'a Trajectory]) -> Self {
        let f = &exp.formation;
        let desired = (0..f.n_agents())
            .map(|i| xy(f.position(i), 0, f.dim()))
            .collect();
        Self::from_parts(
            trajs
                .iter()
                .map(|t| names.get(t.method).cloned().unwrap_or_default())
                .collect(),
            trajs.to_vec(),
            desired,
            exp.config.dt,
        )
    }

    fn from_parts(
        names: Vec<String>,
        trajs: Vec<&'a Trajectory>,
        desired: Vec<(f64, f64)>,
        dt: f64,
    ) -> Self {
        let mut scene = Self {
            names,
            trajs,
            desired,
            dt,
            extents: Vec::new(),
        };
        scene.extents = (0..scene.trajs.len())
            .map(|t| {
                let tr = scene.trajs[t];
                let mut xs = Vec::new();
                let mut ys = Vec::new();
                for fr in &tr.frames {
                    for v in [&fr.states, &fr.received, &fr.used] {
                        for row in 0..v.len() / tr.dim.max(1) {
                            let (a, b) = xy(v, row, tr.dim);
                            xs.push(a);
                            ys.push(b);
                        }
                    }
                }
                // The desired formation at its final placement is drawn too.
                for p in scene.placed(t) {
                    xs.push(p.0);
                    ys.push(p.1);
                }
                (span(&xs), span(&ys))
            })
            .collect();
        scene
    }

    /// The desired formation translated to best fit trajectory `t`'s final states.
    fn placed(&self, t: usize) -> Vec<(f64, f64)> {
        let tr = self.trajs[t];
        self.placed_at(&tr.final_states, tr.dim)
    }

    /// The desired formation translated to best fit `states` (the shift c minimising
    /// Σ‖x_i − p_i − c‖², i.e. the mean offset).
    fn placed_at(&self, states: &[f64], dim: usize) -> Vec<(f64, f64)> {
        let n = self.desired.len().min(states.len() / dim.max(1));
        if n == 0 {
            return Vec::new();
        }
        let (mut cx, mut cy) = (0.0, 0.0);
        for i in 0..n {
            let (a, b) = xy(states, i, dim);
            cx += a - self.desired[i].0;
            cy += b - self.desired[i].1;
        }
        let (cx, cy) = (cx / n as f64, cy / n as f64);
        self.desired[..n]
            .iter()
            .map(|&(a, b)| (a + cx, b + cy))
            .collect()
    }

    /// Frames of the animation: the longest recording (shorter ones hold their last frame).
    pub fn frames(&self) -> usize {
        self.trajs.iter().map(|t| t.frames.len()).max().unwrap_or(0)
    }

    /// Per attacked agent of `t`, the first link over which a normal agent receives it.
    fn watched_links(&self, t: usize) -> Vec<(usize, usize)> {
        let tr = self.trajs[t];
        tr.attackers
            .iter()
            .filter_map(|&a| {
                (0..tr.n)
                    .filter(|i| !tr.attackers.contains(i))
                    .find_map(|i| (tr.offsets[i]..tr.offsets[i + 1]).find(|&l| tr.targets[l] == a))
                    .map(|l| (a, l))
            })
            .collect()
    }

    /// Equal-aspect ranges for a plot of `w × h` pixels holding every method's data (the
    /// path figure: one set of axes for all panels).
    fn ranges(&self, w: f64, h: f64) -> Ranges {
        let union = self.extents.iter().fold(None, |acc: Option<Ranges>, e| {
            Some(match acc {
                None => *e,
                Some((x, y)) => (
                    (x.0.min(e.0.0), x.1.max(e.0.1)),
                    (y.0.min(e.1.0), y.1.max(e.1.1)),
                ),
            })
        });
        fit(union.unwrap_or(((0.0, 1.0), (0.0, 1.0))), w, h)
    }

    /// Per method, equal-aspect ranges for one animation panel holding that method's data:
    /// a formation that drifts away (no mitigation) must not shrink the others to dots.
    fn panel_ranges(&self) -> Vec<Ranges> {
        let rows = self.trajs.len().div_ceil(GIF_COLUMNS).max(1);
        let (w, h) = GIF_SIZE;
        let cell_w = f64::from(w - 8) / GIF_COLUMNS as f64 - 8.0;
        let cell_h = f64::from(h - 60) / rows as f64 - 42.0;
        self.extents
            .iter()
            .map(|e| fit(*e, cell_w, cell_h))
            .collect()
    }
}

/// `(x range, y range)`.
type Ranges = ((f64, f64), (f64, f64));

/// Ranges around `extent` with equal units per pixel on both axes for a `w × h` plot, 10 %
/// larger than the data.
fn fit(extent: Ranges, w: f64, h: f64) -> Ranges {
    let ((x0, x1), (y0, y1)) = extent;
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let per_px = ((x1 - x0) / w).max((y1 - y0) / h) * 1.1;
    let per_px = if per_px > 0.0 && per_px.is_finite() {
        per_px
    } else {
        1.0 / w
    };
    (
        (cx - 0.5 * w * per_px, cx + 0.5 * w * per_px),
        (cy - 0.5 * h * per_px, cy + 0.5 * h * per_px),
    )
}

/// `(min, max)` of the finite values, `(0, 1)` if none.
fn span(v: &[f64]) -> (f64, f64) {
    let f = v.iter().copied().filter(|x| x.is_finite());
    let lo = f.clone().fold(f64::INFINITY, f64::min);
    let hi = f.fold(f64::NEG_INFINITY, f64::max);
    if lo <= hi { (lo, hi) } else { (0.0, 1.0) }
}

// ---------------------------------------------------------------------------------------------
// Path figure

/// One panel per method: every agent's path (start ■, end ●), the attacked agent's true path
/// beside its spoofed broadcast and the ghost its neighbours used, and the desired formation
/// (○) at its final placement. Writes `{stem}.svg` and `{stem}.png`.
pub fn paths(stem: &Path, scene: &Scene) -> Result<()> {
    plot::render(
        stem,
        &PathFigure {
            scene,
            shared: true,
        },
    )
}

/// [`paths`] with each panel on its own (equal-aspect) axes, so methods that hold the
/// formation are not shrunk by one that drifts away.
pub fn paths_zoomed(stem: &Path, scene: &Scene) -> Result<()> {
    plot::render(
        stem,
        &PathFigure {
            scene,
            shared: false,
        },
    )
}

struct PathFigure<'a, 'b> {
    scene: &'a Scene<'b>,
    /// One set of axes for all panels (else each panel fits its method).
    shared: bool,
}

const PATH_COLUMNS: usize = 4;
const PATH_ROW: u32 = 290;
const PATH_HEADER: u32 = 80;

impl Figure for PathFigure<'_, '_> {
    fn size(&self) -> (u32, u32) {
        let rows = self.scene.trajs.len().div_ceil(PATH_COLUMNS).max(1);
        (
            WIDTH,
            PATH_HEADER + PATH_ROW * u32::try_from(rows).unwrap_or(1) + 10,
        )
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, pen: Pen) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let s = self.scene;
        root.fill(&WHITE)?;
        let trial = s.trajs.first().map_or(0, |t| t.trial);
        let title = if self.shared {
            format!("Agent paths in the plane, trial {trial}")
        } else {
            format!("Agent paths in the plane, trial {trial} (each panel on its own axes)")
        };
        plot::draw_header(root, pen, &title, "")?;
        legend_row(root, pen, 46, LABEL_PX)?;
        let body = root.margin(PATH_HEADER, 10, 0, 0);
        let (w, _) = body.dim_in_pixel();
        let col_w = w / u32::try_from(PATH_COLUMNS).unwrap_or(1);
        // Plot size inside a cell: the frame's tick labels, titles and margins take the rest.
        let (plot_w, plot_h) = (f64::from(col_w) - 95.0, f64::from(PATH_ROW) - 90.0);
        let shared = s.ranges(plot_w, plot_h);
        for t in 0..s.trajs.len() {
            let (xr, yr) = if self.shared {
                shared
            } else {
                fit(s.extents[t], plot_w, plot_h)
            };
            let (r, c) = (t / PATH_COLUMNS, t % PATH_COLUMNS);
            let cell = body.clone().shrink(
                (
                    col_w * u32::try_from(c).unwrap_or(0),
                    PATH_ROW * u32::try_from(r).unwrap_or(0),
                ),
                (col_w, PATH_ROW),
            );
            let frame = Frame {
                title: &s.names[t],
                // Every panel carries both axis titles so that all plots get the same pixel
                // size: with the same ranges, that keeps the axes equal and the aspect 1:1.
                x_label: "x",
                y_label: "y",
                x: AxisSpec::linear(xr, 0.0, 4),
                y: AxisSpec::linear(yr, 0.0, 4),
                x_grid: true,
                right: 0,
                top: 30,
            };
            let mut chart = frame.draw(root, &cell, pen)?;
            let tr = s.trajs[t];
            for p in s.placed(t) {
                chart.draw_series(std::iter::once(Circle::new(p, 7, DESIRED.stroke_width(2))))?;
            }
            for i in 0..tr.n {
                let color = if tr.attackers.contains(&i) {
                    ATTACKED
                } else {
                    AGENT
                };
                let pts: Vec<(f64, f64)> =
                    tr.frames.iter().map(|f| xy(&f.states, i, tr.dim)).collect();
                chart.draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))?;
                if let Some(&p0) = pts.first() {
                    let (px, py) = chart.backend_coord(&p0);
                    root.draw(&Rectangle::new(
                        [(px - 4, py - 4), (px + 4, py + 4)],
                        color.filled(),
                    ))?;
                }
                let end = xy(&tr.final_states, i, tr.dim);
                chart.draw_series(std::iter::once(Circle::new(end, 5, color.filled())))?;
            }
            for (_, l) in s.watched_links(t) {
                let received: Vec<(f64, f64)> = tr
                    .frames
                    .iter()
                    .map(|f| xy(&f.received, l, tr.dim))
                    .collect();
                chart.draw_series(DashedLineSeries::new(
                    received.clone(),
                    6,
                    4,
                    SPOOFED.stroke_width(2),
                ))?;
                if let Some(&last) = received.last() {
                    chart.draw_series(std::iter::once(Cross::new(
                        last,
                        6,
                        SPOOFED.stroke_width(2),
                    )))?;
                }
                // The ghost only where the value used differs from the one received.
                for run in substituted_runs(tr, l) {
                    chart.draw_series(DashedLineSeries::new(run, 2, 3, GHOST.stroke_width(3)))?;
                }
                if let Some(last) = tr.frames.last().filter(|f| substituted(f, l, tr.dim)) {
                    let p = xy(&last.used, l, tr.dim);
                    chart.draw_series(std::iter::once(Circle::new(p, 6, GHOST.stroke_width(2))))?;
                }
            }
        }
        Ok(())
    }
}

fn substituted(f: &crate::trajectory::TrajectoryFrame, l: usize, dim: usize) -> bool {
    (0..dim).any(|c| (f.used[l * dim + c] - f.received[l * dim + c]).abs() > SUBSTITUTED)
}

/// Maximal runs of frames in which link `l` used a substituted value, as `used` paths.
fn substituted_runs(tr: &Trajectory, l: usize) -> Vec<Vec<(f64, f64)>> {
    let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut open = false;
    for f in &tr.frames {
        if substituted(f, l, tr.dim) {
            if !open {
                runs.push(Vec::new());
                open = true;
            }
            if let Some(run) = runs.last_mut() {
                run.push(xy(&f.used, l, tr.dim));
            }
        } else {
            open = false;
        }
    }
    runs
}

/// The symbol key of both figures, one centred row at height `y`.
fn legend_row<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    pen: Pen,
    y: i32,
    size: f64,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let entries: [(&str, RGBColor, u8); 5] = [
        ("agent", AGENT, 0),
        ("attacked agent (true state)", ATTACKED, 0),
        ("spoofed broadcast", SPOOFED, 1),
        ("hallucinated ghost", GHOST, 2),
        ("desired formation", DESIRED, 3),
    ];
    let swatch = 26;
    let mut total = 0;
    for (label, _, _) in &entries {
        total += swatch + 6 + Pen::width(label, size)? + 18;
    }
    let (w, _) = root.dim_in_pixel();
    let mut x = (i32::try_from(w).unwrap_or(0) - total) / 2;
    let spec = TextSpec {
        color: NOTE,
        ..TextSpec::new(size, HPos::Left, VAlign::Middle)
    };
    for (label, color, kind) in entries {
        let c = (x + swatch / 2, y);
        match kind {
            0 => {
                root.draw(&PathElement::new(
                    vec![(x, y), (x + swatch, y)],
                    color.stroke_width(2),
                ))?;
                root.draw(&Circle::new(c, 4, color.filled()))?;
            }
            1 => {
                root.draw(&PathElement::new(
                    vec![(x, y), (x + 8, y)],
                    color.stroke_width(2),
                ))?;
                root.draw(&Cross::new(c, 5, color.stroke_width(2)))?;
                root.draw(&PathElement::new(
                    vec![(x + swatch - 8, y), (x + swatch, y)],
                    color.stroke_width(2),
                ))?;
            }
            2 => {
                for k in 0..4 {
                    let x0 = x + 7 * k;
                    root.draw(&PathElement::new(
                        vec![(x0, y), (x0 + 2, y)],
                        color.stroke_width(3),
                    ))?;
                }
                root.draw(&Circle::new(c, 5, color.stroke_width(2)))?;
            }
            _ => {
                root.draw(&Circle::new(c, 6, color.stroke_width(2)))?;
            }
        }
        pen.text(root, label, (x + swatch + 6, y), spec)?;
        x += swatch + 6 + Pen::width(label, size)? + 18;
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Animation

/// Draws frame `f` of the animation into `root`.
fn draw_frame<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    scene: &Scene,
    f: usize,
    ranges: &[Ranges],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let pen = Pen { per_glyph: true };
    root.fill(&WHITE)?;
    let (w, _) = root.dim_in_pixel();
    let centre = i32::try_from(w / 2).unwrap_or(0);
    let k = scene
        .trajs
        .iter()
        .filter_map(|t| t.frames.get(f).or(t.frames.last()))
        .map(|fr| fr.k)
        .max()
        .unwrap_or(0);
    let trial = scene.trajs.first().map_or(0, |t| t.trial);
    let last_k = scene
        .trajs
        .iter()
        .filter_map(|t| t.frames.last())
        .map(|fr| fr.k)
        .max()
        .unwrap_or(0);
    let title = format!(
        "trial {trial} · step k = {k} of {last_k} · t = {:.2} · frame {} of {}",
        k as f64 * scene.dt,
        f + 1,
        scene.frames()
    );
    pen.text(
        root,
        &title,
        (centre, 8),
        TextSpec::new(18.0, HPos::Center, VAlign::Top),
    )?;
    legend_row(root, pen, 40, 12.0)?;
    let body = root.margin(56, 4, 4, 4);
    let (bw, bh) = body.dim_in_pixel();
    let rows = scene.trajs.len().div_ceil(GIF_COLUMNS).max(1);
    let col_w = bw / u32::try_from(GIF_COLUMNS).unwrap_or(1);
    let row_h = bh / u32::try_from(rows).unwrap_or(1);
    for (t, tr) in scene.trajs.iter().enumerate() {
        let ((x0, x1), (y0, y1)) = ranges[t];
        let (r, c) = (t / GIF_COLUMNS, t % GIF_COLUMNS);
        let cell = body.clone().shrink(
            (
                col_w * u32::try_from(c).unwrap_or(0),
                row_h * u32::try_from(r).unwrap_or(0),
            ),
            (col_w, row_h),
        );
        let mut chart = ChartBuilder::on(&cell)
            .margin(4)
            .margin_top(34)
            .margin_bottom(16)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart.plotting_area().fill(&RGBColor(248, 248, 248))?;
        let Some(fr) = tr.frames.get(f).or(tr.frames.last()) else {
            continue;
        };
        let done = f >= tr.frames.len();
        let (xs, ys) = chart.plotting_area().get_pixel_range();
        let mid = (xs.start + xs.end) / 2;
        let title = TextSpec::new(13.0, HPos::Center, VAlign::Top);
        pen.text(root, &scene.names[t], (mid, ys.start - 32), title)?;
        let v = TextSpec {
            color: NOTE,
            ..TextSpec::new(12.0, HPos::Center, VAlign::Top)
        };
        let v_text = if done {
            format!("V = {} (stopped at k = {})", fmt_v(fr.v), fr.k)
        } else {
            format!("V[k] = {}", fmt_v(fr.v))
        };
        pen.text(root, &v_text, (mid, ys.start - 16), v)?;

        // The desired shape where it fits the agents now: the gap is the formation error.
        for p in scene.placed_at(&fr.states, tr.dim) {
            chart.draw_series(std::iter::once(Circle::new(p, 6, DESIRED.stroke_width(1))))?;
        }
        // Panels have their own ranges: a scale bar of a round length tells them apart.
        let bar = round_length(0.25 * (x1 - x0));
        let (bx, by) = (xs.start + 2, ys.end + 8);
        let px_len = chart.backend_coord(&(x0 + bar, y0)).0 - chart.backend_coord(&(x0, y0)).0;
        root.draw(&PathElement::new(
            vec![(bx, by), (bx + px_len, by)],
            MARKER.stroke_width(2),
        ))?;
        let spec = TextSpec {
            color: MARKER,
            ..TextSpec::new(11.0, HPos::Left, VAlign::Middle)
        };
        pen.text(root, &format!("{bar}"), (bx + px_len + 4, by), spec)?;
        let last = f.min(tr.frames.len().saturating_sub(1));
        let first = last.saturating_sub(TRAIL);
        for i in 0..tr.n {
            let color = if tr.attackers.contains(&i) {
                ATTACKED
            } else {
                AGENT
            };
            let trail: Vec<(f64, f64)> = tr.frames[first..=last]
                .iter()
                .map(|q| xy(&q.states, i, tr.dim))
                .collect();
            chart.draw_series(LineSeries::new(trail, color.mix(0.5).stroke_width(1)))?;
        }
        for (a, l) in scene.watched_links(t) {
            let truth = xy(&fr.states, a, tr.dim);
            let spoof = xy(&fr.received, l, tr.dim);
            chart.draw_series(DashedLineSeries::new(
                vec![truth, spoof],
                4,
                3,
                SPOOFED.stroke_width(1),
            ))?;
            chart.draw_series(std::iter::once(Cross::new(
                spoof,
                5,
                SPOOFED.stroke_width(2),
            )))?;
            if substituted(fr, l, tr.dim) {
                let ghost = xy(&fr.used, l, tr.dim);
                chart.draw_series(std::iter::once(Circle::new(
                    ghost,
                    6,
                    GHOST.stroke_width(2),
                )))?;
            }
        }
        for i in 0..tr.n {
            let color = if tr.attackers.contains(&i) {
                ATTACKED
            } else {
                AGENT
            };
            let p = xy(&fr.states, i, tr.dim);
            chart.draw_series(std::iter::once(Circle::new(p, 4, color.filled())))?;
        }
    }
    Ok(())
}

/// The largest 1, 2 or 5 × 10ⁿ not above `x` (for scale bars).
fn round_length(x: f64) -> f64 {
    if !(x > 0.0 && x.is_finite()) {
        return 1.0;
    }
    let mag = 10f64.powf(x.log10().floor());
    [5.0, 2.0, 1.0]
        .into_iter()
        .map(|m| m * mag)
        .find(|&v| v <= x)
        .unwrap_or(mag)
}

fn fmt_v(v: f64) -> String {
    if !v.is_finite() {
        "∞".into()
    } else if v == 0.0 || (0.01..1000.0).contains(&v.abs()) {
        format!("{v:.3}")
    } else {
        let s = format!("{v:.2e}");
        match s.split_once('e').map(|(m, e)| (m, e.parse::<i32>())) {
            Some((m, Ok(e))) => format!("{m}×10{}", plot::superscript(e)),
            _ => s,
        }
    }
}

/// The fixed palette: white, greys, and each figure colour blended with white at several
/// strengths (antialiased edges and the translucent trails land on these).
fn palette() -> Vec<RGBColor> {
    let mut p = vec![WHITE, RGBColor(248, 248, 248)];
    for g in [0u8, 40, 60, 90, 120, 150, 180, 205, 225, 240] {
        p.push(RGBColor(g, g, g));
    }
    let base = [AGENT, ATTACKED, SPOOFED, GHOST, DESIRED, MARKER];
    for c in base {
        for a in [1.0, 0.8, 0.6, 0.45, 0.3, 0.15] {
            let mix = |v: u8| (f64::from(v) * a + 248.0 * (1.0 - a)).round() as u8;
            p.push(RGBColor(mix(c.0), mix(c.1), mix(c.2)));
        }
    }
    p
}

/// Maps RGB pixels to the nearest palette entry, through a table over all 2²⁴ colours filled
/// on first sight (one load per pixel; the table's pages are touched only for the few
/// colours a frame contains). Runs of one colour, most of a frame, cost a comparison.
struct Quantizer {
    palette: Vec<RGBColor>,
    /// Palette index per colour `r << 16 | g << 8 | b`, [`Quantizer::UNSEEN`] until seen.
    table: Vec<u8>,
}

impl Quantizer {
    /// Marks a colour not looked up yet (palettes hold fewer than 128 entries).
    const UNSEEN: u8 = u8::MAX;

    fn new(palette: Vec<RGBColor>) -> Self {
        Self {
            palette,
            table: vec![Self::UNSEEN; 1 << 24],
        }
    }

    fn index(&mut self, px: [u8; 3]) -> u8 {
        let key = (usize::from(px[0]) << 16) | (usize::from(px[1]) << 8) | usize::from(px[2]);
        let slot = self.table[key];
        if slot != Self::UNSEEN {
            return slot;
        }
        let d = |c: &RGBColor| {
            let dr = i32::from(c.0) - i32::from(px[0]);
            let dg = i32::from(c.1) - i32::from(px[1]);
            let db = i32::from(c.2) - i32::from(px[2]);
            dr * dr + dg * dg + db * db
        };
        let best = (0..self.palette.len())
            .min_by_key(|&i| d(&self.palette[i]))
            .unwrap_or(0);
        let best = u8::try_from(best).unwrap_or(0);
        self.table[key] = best;
        best
    }

    /// Palette indices of an RGB buffer, into `out` (cleared first).
    fn indices(&mut self, rgb: &[u8], out: &mut Vec<u8>) {
        out.clear();
        out.reserve(rgb.len() / 3);
        let mut last: Option<([u8; 3], u8)> = None;
        for p in rgb.chunks_exact(3) {
            let px = [p[0], p[1], p[2]];
            let i = match last {
                Some((c, i)) if c == px => i,
                _ => {
                    let i = self.index(px);
                    last = Some((px, i));
                    i
                }
            };
            out.push(i);
        }
    }
}

thread_local! {
    /// One quantiser per thread: its table depends only on the fixed palette, so every
    /// thread maps a colour to the same index.
    static QUANTIZER: std::cell::RefCell<Option<Quantizer>> =
        const { std::cell::RefCell::new(None) };
}

/// Frames drawn, quantised and compressed together (in parallel) before they are written in
/// order; bounds the memory to a few frames' indices.
const GIF_BATCH: usize = 16;

/// Frame `f` of `scene` as palette indices.
fn frame_indices(
    scene: &Scene,
    f: usize,
    ranges: &[Ranges],
    (w, h): (u32, u32),
) -> Result<Vec<u8>> {
    let mut rgb = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        draw_frame(&root, scene, f, ranges)?;
        root.present()?;
    }
    let mut indices = Vec::new();
    QUANTIZER.with(|q| {
        q.borrow_mut()
            .get_or_insert_with(|| Quantizer::new(palette()))
            .indices(&rgb, &mut indices);
    });
    Ok(indices)
}

/// Writes the animation of `scene` to `path`; returns the number of frames.
///
/// Frames are drawn, quantised and LZW-compressed in parallel, `GIF_BATCH` at a time, and
/// written in order: the file's bytes do not depend on the thread count.
pub fn gif(path: &Path, scene: &Scene) -> Result<usize> {
    use rayon::prelude::*;

    plot::ensure_font()?;
    let (w, h) = GIF_SIZE;
    let (w16, h16) = (u16::try_from(w)?, u16::try_from(h)?);
    let frames = scene.frames();
    anyhow::ensure!(frames > 0, "no recorded frames to animate");
    let ranges = scene.panel_ranges();

    let palette = palette();
    anyhow::ensure!(palette.len() < 128, "palette too large");
    let transparent = u8::try_from(palette.len()).context("palette too large")?;
    // A GIF palette has a power-of-two size; the spare entries (one is the transparent
    // index) are white.
    let mut table: Vec<u8> = palette.iter().flat_map(|c| [c.0, c.1, c.2]).collect();
    table.resize(3 * 128, 255);

    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("creating directory {}", dir.display()))?;
    }
    let file =
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut encoder = gif::Encoder::new(std::io::BufWriter::new(file), w16, h16, &table)?;
    encoder.set_repeat(gif::Repeat::Infinite)?;

    let mut previous: Option<Vec<u8>> = None;
    for start in (0..frames).step_by(GIF_BATCH) {
        let batch: Vec<usize> = (start..frames.min(start + GIF_BATCH)).collect();
        let indices = batch
            .par_iter()
            .map(|&f| frame_indices(scene, f, &ranges, (w, h)))
            .collect::<Result<Vec<_>>>()?;
        // Unchanged pixels become transparent: the previous frame shows through.
        let encoded: Vec<gif::Frame<'static>> = batch
            .par_iter()
            .enumerate()
            .map(|(b, &f)| {
                let before = if b == 0 {
                    previous.as_ref()
                } else {
                    Some(&indices[b - 1])
                };
                let now = &indices[b];
                let pixels: Vec<u8> = match before {
                    Some(prev) => now
                        .iter()
                        .zip(prev)
                        .map(|(&i, &p)| if i == p { transparent } else { i })
                        .collect(),
                    None => now.clone(),
                };
                let mut frame = gif::Frame::from_indexed_pixels(
                    w16,
                    h16,
                    pixels,
                    before.is_some().then_some(transparent),
                );
                frame.dispose = gif::DisposalMethod::Keep;
                frame.delay = if f + 1 == frames { HOLD_CS } else { DELAY_CS };
                frame.make_lzw_pre_encoded();
                frame
            })
            .collect();
        for frame in &encoded {
            encoder.write_lzw_pre_encoded_frame(frame)?;
        }
        previous = indices.into_iter().last();
    }
    encoder.into_inner()?;
    Ok(frames)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::TrajectoryFrame;

    /// Three agents on a triangle, agent 2 spoofed by +[1, 0] from frame 3 on and replaced by
    /// a ghost from frame 5 on.
    pub(crate) fn synthetic(method: usize, frames: usize) -> Trajectory {
        let n = 3;
        let offsets = vec![0, 2, 4, 6];
        let targets = vec![1, 2, 0, 2, 0, 1];
        let frames: Vec<TrajectoryFrame> = (0..frames)
            .map(|f| {
                let s = f as f64 / frames as f64;
                let states: Vec<f64> = (0..n)
                    .flat_map(|i| {
                        let a = 2.0 * std::f64::consts::PI * i as f64 / n as f64;
                        [a.cos() * (2.0 - s), a.sin() * (2.0 - s)]
                    })
                    .collect();
                let mut received = Vec::new();
                let mut used = Vec::new();
                for &j in &targets {
                    let (x, y) = (states[2 * j], states[2 * j + 1]);
                    let spoof = if j == 2 && f >= 3 { 1.0 } else { 0.0 };
                    received.extend([x + spoof, y]);
                    let ghost = if j == 2 && f >= 5 { 0.1 } else { spoof };
                    used.extend([x + ghost, y]);
                }
                TrajectoryFrame {
                    k: 2 * f,
                    v: 1.0 - s,
                    states,
                    received,
                    used,
                    flagged: targets.iter().map(|&j| j == 2 && f >= 5).collect(),
                }
            })
            .collect();
        let frames_len = frames.len();
        let final_states = frames.last().map(|f| f.states.clone()).unwrap_or_default();
        Trajectory {
            method,
            trial: 0,
            n,
            dim: 2,
            attackers: vec![2],
            offsets,
            targets,
            frames,
            final_states,
            final_step: 2 * frames_len,
        }
    }

    fn triangle() -> Vec<(f64, f64)> {
        (0..3)
            .map(|i| {
                let a = 2.0 * std::f64::consts::PI * f64::from(i) / 3.0;
                (a.cos(), a.sin())
            })
            .collect()
    }

    #[test]
    fn desired_formation_is_placed_at_the_final_centroid() {
        let mut t = synthetic(0, 4);
        t.final_states = vec![11.0, 0.0, 9.5, 0.87, 9.5, -0.87];
        let scene = Scene::from_parts(vec!["a".into()], vec![&t], triangle(), 0.05);
        let placed = scene.placed(0);
        let (cx, cy) = placed
            .iter()
            .fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
        assert!((cx / 3.0 - 10.0).abs() < 1e-9 && (cy / 3.0).abs() < 1e-9);
        // The watched link is a normal agent's link from agent 2.
        let links = scene.watched_links(0);
        assert_eq!(links.len(), 1);
        assert_eq!(t.targets[links[0].1], 2);
        assert_eq!(substituted_runs(&t, links[0].1).len(), 0);
    }

    #[test]
    fn scale_bars_are_round() {
        assert_eq!(round_length(0.7), 0.5);
        assert_eq!(round_length(3.0), 2.0);
        assert_eq!(round_length(12.0), 10.0);
        assert_eq!(round_length(0.0), 1.0);
    }

    #[test]
    fn ghost_runs_cover_only_substituted_frames() {
        let t = synthetic(0, 10);
        let l = 1; // agent 0 receives from 2
        let runs = substituted_runs(&t, l);
        // Frames 3 and 4 use the spoofed value (no substitution), 5..10 the ghost.
        assert_eq!(runs.len(), 1);
        assert_eq!(runs[0].len(), 5);
    }

    /// Real trajectories of the paper's setup: every method's ghost and spoofed broadcast are
    /// inside the drawn ranges, and frames render (set `SOSH_PLOT_SAMPLES=dir` to keep PNGs
    /// of a few frames for inspection).
    #[test]
    fn paper_frames_render() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let exp = sosh_sim::ExperimentConfig::load(&root.join("configs/paper.toml"))
            .unwrap()
            .validate()
            .unwrap();
        let trajs: Vec<Trajectory> = (0..exp.methods.len())
            .map(|m| sosh_sim::record_trajectory(&exp, m, 0, 10))
            .collect();
        let names: Vec<String> = exp.methods.iter().map(|m| m.name()).collect();
        let refs: Vec<&Trajectory> = trajs.iter().collect();
        let scene = Scene::new(&exp, &names, &refs);
        assert_eq!(scene.frames(), exp.config.steps / 10);
        // The oracle substitutes the attacked agent's broadcast: a ghost is drawn.
        let oracle = names.iter().position(|n| n == "sosh_oracle").unwrap();
        let (_, l) = scene.watched_links(oracle)[0];
        assert!(!substituted_runs(&trajs[oracle], l).is_empty());
        let keep = std::env::var_os("SOSH_PLOT_SAMPLES").map(std::path::PathBuf::from);
        plot::ensure_font().unwrap();
        let (w, h) = GIF_SIZE;
        for f in [0, 5, scene.frames() - 1] {
            let mut rgb = vec![0u8; (w * h * 3) as usize];
            {
                let area = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
                draw_frame(&area, &scene, f, &scene.panel_ranges()).unwrap();
                area.present().unwrap();
            }
            assert!(rgb.iter().any(|&c| c != 255));
            if let Some(dir) = &keep {
                std::fs::create_dir_all(dir).unwrap();
                let path = dir.join(format!("frame_{f:03}.png"));
                let area = BitMapBackend::new(&path, (w, h)).into_drawing_area();
                draw_frame(&area, &scene, f, &scene.panel_ranges()).unwrap();
                area.present().unwrap();
            }
        }
    }

    /// The animation decodes to one frame per recorded step at the documented size, and the
    /// path figure renders.
    #[test]
    fn animation_bytes_do_not_depend_on_the_thread_count() {
        let dir = std::env::temp_dir().join(format!("sosh-anim-threads-{}", std::process::id()));
        // More frames than one batch, so that a batch starts from the previous batch's frame.
        let a = synthetic(0, GIF_BATCH + 5);
        let b = synthetic(1, 9);
        let scene = Scene::from_parts(
            vec!["first".into(), "second".into()],
            vec![&a, &b],
            triangle(),
            0.05,
        );
        let bytes = |threads: usize| {
            let path = dir.join(format!("t{threads}.gif"));
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| gif(&path, &scene))
                .unwrap();
            std::fs::read(&path).unwrap()
        };
        let one = bytes(1);
        assert_eq!(one, bytes(3));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn animation_has_one_frame_per_recorded_step() {
        let dir = std::env::temp_dir().join(format!("sosh-anim-{}", std::process::id()));
        let a = synthetic(0, 12);
        let b = synthetic(1, 8); // stopped early: holds its last frame
        let scene = Scene::from_parts(
            vec!["first".into(), "second".into()],
            vec![&a, &b],
            triangle(),
            0.05,
        );
        let path = dir.join("formation.gif");
        assert_eq!(gif(&path, &scene).unwrap(), 12);
        let mut opts = gif::DecodeOptions::new();
        opts.set_color_output(gif::ColorOutput::Indexed);
        let mut decoder = opts
            .read_info(std::io::BufReader::new(std::fs::File::open(&path).unwrap()))
            .unwrap();
        assert_eq!(
            (u32::from(decoder.width()), u32::from(decoder.height())),
            GIF_SIZE
        );
        let table = decoder.global_palette().unwrap().to_vec();
        let mut count = 0;
        let mut delays = Vec::new();
        // Composited image: each frame's transparent pixels keep the previous frame's.
        let mut shown = vec![0u8; (GIF_SIZE.0 * GIF_SIZE.1) as usize];
        while let Some(frame) = decoder.read_next_frame().unwrap() {
            count += 1;
            delays.push(frame.delay);
            for (dst, &src) in shown.iter_mut().zip(frame.buffer.iter()) {
                if Some(src) != frame.transparent {
                    *dst = src;
                }
            }
        }
        assert_eq!(count, 12);
        assert_eq!(delays.last(), Some(&HOLD_CS));
        // The composited last frame is the last frame as drawn, up to quantisation.
        let (w, h) = GIF_SIZE;
        let mut rgb = vec![0u8; (w * h * 3) as usize];
        {
            let area = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
            draw_frame(&area, &scene, 11, &scene.panel_ranges()).unwrap();
            area.present().unwrap();
        }
        let mut quant = Quantizer::new(palette());
        let expected: Vec<u8> = rgb
            .chunks_exact(3)
            .map(|p| quant.index([p[0], p[1], p[2]]))
            .collect();
        assert!(
            shown == expected,
            "composited GIF differs from the drawn frame"
        );
        // Ink: darker than the white page and the light panel background.
        let ink = shown
            .iter()
            .filter(|&&i| table[3 * usize::from(i)] < 240)
            .count();
        assert!(ink > 1000, "last frame is nearly blank");
        paths(&dir.join("paths"), &scene).unwrap();
        paths_zoomed(&dir.join("paths_zoomed"), &scene).unwrap();
        let svg = std::fs::read_to_string(dir.join("paths.svg")).unwrap();
        assert!(svg.contains("second") && svg.contains("hallucinated ghost"));
        std::fs::remove_dir_all(&dir).ok();
    }
}
