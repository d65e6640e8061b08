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
use sosh_study::Experiment;

use crate::plot::{
    self, AxisSpec, Figure, Frame, LABEL_PX, MARKER, NOTE, PALETTE, Pen, TextSpec, VAlign, WIDTH,
};
use sosh_study::Trajectory;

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

fn substituted(f: &sosh_study::TrajectoryFrame, l: usize, dim: usize) -> bool {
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

mod encode;
mod frame;
mod paths;
#[cfg(test)]
mod tests;

pub use encode::gif;
#[cfg(test)]
use encode::*;
use frame::draw_frame;
#[cfg(test)]
use frame::round_length;
pub use paths::{paths, paths_zoomed};
