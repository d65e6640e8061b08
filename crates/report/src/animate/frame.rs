//! One frame of the animation: the title with the step reached, the symbol key, and a panel
//! per method with its agents' recent trails, the spoofed broadcasts and ghosts, the desired
//! shape where it fits the agents, and a scale bar.

use plotters::coord::types::RangedCoordf64;

use super::*;
use sosh_study::TrajectoryFrame;

/// A panel's chart: plain axes, since the animation draws no ticks.
type PanelChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Draws frame `f` of the animation into `root`.
pub(super) fn draw_frame<DB: DrawingBackend>(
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
    pen.text(
        root,
        &frame_title(scene, f),
        (centre, 8),
        TextSpec::new(18.0, HPos::Center, VAlign::Top),
    )?;
    legend_row(root, pen, 40, 12.0)?;
    let body = root.margin(56, 4, 4, 4);
    let (bw, bh) = body.dim_in_pixel();
    let rows = scene.trajs.len().div_ceil(GIF_COLUMNS).max(1);
    let col_w = bw / u32::try_from(GIF_COLUMNS).unwrap_or(1);
    let row_h = bh / u32::try_from(rows).unwrap_or(1);
    for t in 0..scene.trajs.len() {
        let (r, c) = (t / GIF_COLUMNS, t % GIF_COLUMNS);
        let cell = body.clone().shrink(
            (
                col_w * u32::try_from(c).unwrap_or(0),
                row_h * u32::try_from(r).unwrap_or(0),
            ),
            (col_w, row_h),
        );
        draw_panel(root, &cell, pen, scene, t, f, ranges[t])?;
    }
    Ok(())
}

/// The title of frame `f`: the trial, the latest step any method has reached (a finished
/// method holds its last frame), the time and the frame number.
fn frame_title(scene: &Scene, f: usize) -> String {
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
    format!(
        "trial {trial} · step k = {k} of {last_k} · t = {:.2} · frame {} of {}",
        k as f64 * scene.dt,
        f + 1,
        scene.frames()
    )
}

/// Panel `t` (method `t`'s trajectory) of frame `f` in `cell`, on `ranges`; text and the
/// scale bar go on `root`, outside the plotting area.
fn draw_panel<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    cell: &DrawingArea<DB, Shift>,
    pen: Pen,
    scene: &Scene,
    t: usize,
    f: usize,
    ranges: Ranges,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let tr = scene.trajs[t];
    let ((x0, x1), (y0, y1)) = ranges;
    let mut chart = ChartBuilder::on(cell)
        .margin(4)
        .margin_top(34)
        .margin_bottom(16)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart.plotting_area().fill(&RGBColor(248, 248, 248))?;
    let Some(fr) = tr.frames.get(f).or(tr.frames.last()) else {
        return Ok(());
    };
    let done = f >= tr.frames.len();
    panel_header(root, &chart, pen, &scene.names[t], fr, done)?;
    // The desired shape where it fits the agents now: the gap is the formation error.
    for p in scene.placed_at(&fr.states, tr.dim) {
        chart.draw_series(std::iter::once(Circle::new(p, 6, DESIRED.stroke_width(1))))?;
    }
    scale_bar(root, &chart, pen, ranges)?;
    draw_trails(&mut chart, tr, f)?;
    for (a, l) in scene.watched_links(t) {
        draw_watched_link(&mut chart, tr, fr, a, l)?;
    }
    for i in 0..tr.n {
        let p = xy(&fr.states, i, tr.dim);
        chart.draw_series(std::iter::once(Circle::new(
            p,
            4,
            agent_color(tr, i).filled(),
        )))?;
    }
    Ok(())
}

/// The method's name and the formation error of frame `fr` above the plotting area; `done`
/// when the method's recording ended before this frame.
fn panel_header<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    chart: &PanelChart<DB>,
    pen: Pen,
    name: &str,
    fr: &TrajectoryFrame,
    done: bool,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let (xs, ys) = chart.plotting_area().get_pixel_range();
    let mid = (xs.start + xs.end) / 2;
    let title = TextSpec::new(13.0, HPos::Center, VAlign::Top);
    pen.text(root, name, (mid, ys.start - 32), title)?;
    let v = TextSpec {
        color: NOTE,
        ..TextSpec::new(12.0, HPos::Center, VAlign::Top)
    };
    let v_text = if done {
        format!("V = {} (stopped at k = {})", fmt_v(fr.v), fr.k)
    } else {
        format!("V[k] = {}", fmt_v(fr.v))
    };
    pen.text(root, &v_text, (mid, ys.start - 16), v)
}

/// A bar of a round length under the plotting area: panels have their own ranges, and the
/// bar tells their scales apart.
fn scale_bar<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    chart: &PanelChart<DB>,
    pen: Pen,
    ((x0, x1), (y0, _)): Ranges,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let (xs, ys) = chart.plotting_area().get_pixel_range();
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
    pen.text(root, &format!("{bar}"), (bx + px_len + 4, by), spec)
}

/// Every agent's last [`TRAIL`] recorded states up to frame `f` (a finished recording ends
/// at its last frame).
fn draw_trails<DB: DrawingBackend>(
    chart: &mut PanelChart<DB>,
    tr: &Trajectory,
    f: usize,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let last = f.min(tr.frames.len().saturating_sub(1));
    let first = last.saturating_sub(TRAIL);
    for i in 0..tr.n {
        let trail: Vec<(f64, f64)> = tr.frames[first..=last]
            .iter()
            .map(|q| xy(&q.states, i, tr.dim))
            .collect();
        chart.draw_series(LineSeries::new(
            trail,
            agent_color(tr, i).mix(0.5).stroke_width(1),
        ))?;
    }
    Ok(())
}

/// Attacked agent `a` seen over link `l` in frame `fr`: a dashed line from its true state to
/// the spoofed broadcast (×), and the ghost (○) where the value used was substituted.
fn draw_watched_link<DB: DrawingBackend>(
    chart: &mut PanelChart<DB>,
    tr: &Trajectory,
    fr: &TrajectoryFrame,
    a: usize,
    l: usize,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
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
    Ok(())
}

/// Agent `i`'s colour: attacked or normal.
fn agent_color(tr: &Trajectory, i: usize) -> RGBColor {
    if tr.attackers.contains(&i) {
        ATTACKED
    } else {
        AGENT
    }
}

/// The largest 1, 2 or 5 × 10ⁿ not above `x` (for scale bars).
pub(super) fn round_length(x: f64) -> f64 {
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

/// A formation error as a panel shows it: three decimals in a readable range, else
/// `m×10ⁿ`; `∞` when not finite.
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
