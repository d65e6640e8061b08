//! The path figures: every method's agents over the whole trial, on common axes or each
//! panel on its own.

use super::*;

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

/// [`paths`](fn@paths) with each panel on its own (equal-aspect) axes, so methods that hold the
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

pub(super) struct PathFigure<'a, 'b> {
    pub(super) scene: &'a Scene<'b>,
    /// One set of axes for all panels (else each panel fits its method).
    pub(super) shared: bool,
}

pub(super) const PATH_COLUMNS: usize = 4;
pub(super) const PATH_ROW: u32 = 290;
pub(super) const PATH_HEADER: u32 = 80;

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
