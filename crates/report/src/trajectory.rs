//! Recorded trajectories: per-agent states, broadcasts as received and the values agents used
//! in their place, for a few trials of every method, written as `trajectories.parquet`, with
//! the path figures (`paths.{svg,png}` on common axes, `paths_zoomed.{svg,png}` each panel
//! on its own) and the animation (`formation.gif`) of the first
//! recorded trial.
//!
//! `trajectories.parquet` is one long table, one row per (method, trial, k, agent, neighbor):
//! the row with `neighbor` null is the agent itself (`x`, `y`: its true state `x_i[k]`); each
//! row with `neighbor = j` is the link over which agent i receives j's broadcast
//! (`received_x/y`: the broadcast as i received it, spoofed if j is attacked; `used_x/y`: what
//! i used in its place, the hallucination where a method substitutes one; `flagged`: i has
//! disconnected j). `attacked` marks attacked agents (on links: the neighbour). Coordinates
//! beyond the plane are named `x2`, `x3`, ….

use std::path::Path;

use anyhow::Context;
use polars::prelude::Column;
use sosh_study::Experiment;

use crate::animate;
use crate::export::write_parquet;

pub use sosh_study::{Trajectory, TrajectoryFrame, TrajectorySpec as Recording};

/// Writes the recorded `trajectories` (trial-major, every method per trial, as
/// `sosh_study::RunResults` holds them) into `dir`: the parquet table, and the path figures
/// and the animation of the first recorded trial.
pub fn write_outputs(
    exp: &Experiment,
    trajectories: &[Trajectory],
    dir: &Path,
) -> anyhow::Result<()> {
    let names: Vec<String> = exp.methods.iter().map(|m| m.name()).collect();
    write_table(&dir.join("trajectories.parquet"), &names, trajectories)?;
    if let Some(first) = trajectories.first().map(|t| t.trial) {
        let shown: Vec<&Trajectory> = trajectories.iter().filter(|t| t.trial == first).collect();
        let scene = animate::Scene::new(exp, &names, &shown);
        animate::paths(&dir.join("paths"), &scene).context("drawing the path figure")?;
        animate::paths_zoomed(&dir.join("paths_zoomed"), &scene)
            .context("drawing the zoomed path figure")?;
        animate::gif(&dir.join("formation.gif"), &scene).context("writing the animation")?;
    }
    Ok(())
}

/// Column name of coordinate `c` with `prefix` (`x`, `y`, then `x2`, `x3`, …).
fn coord_name(prefix: &str, c: usize) -> String {
    let axis = match c {
        0 => "x".to_owned(),
        1 => "y".to_owned(),
        _ => format!("x{c}"),
    };
    if prefix.is_empty() {
        axis
    } else {
        format!("{prefix}_{axis}")
    }
}

/// `trajectories.parquet` (see the module docs for the layout).
pub fn write_table(path: &Path, names: &[String], trajs: &[Trajectory]) -> anyhow::Result<()> {
    write_parquet(path, table_columns(names, trajs))
}

/// The columns of `trajectories.parquet` ([`write_table`]), as written (before NaN and ±inf
/// become null); `names[m]` names method `m`.
pub fn table_columns(names: &[String], trajs: &[Trajectory]) -> Vec<Column> {
    let dim = trajs.iter().map(|t| t.dim).max().unwrap_or(2);
    let rows: usize = trajs
        .iter()
        .map(|t| t.frames.len() * (t.n + t.targets.len()))
        .sum();
    let mut method: Vec<&str> = Vec::with_capacity(rows);
    let mut trial: Vec<u32> = Vec::with_capacity(rows);
    let mut k: Vec<u32> = Vec::with_capacity(rows);
    let mut agent: Vec<u32> = Vec::with_capacity(rows);
    let mut neighbor: Vec<Option<u32>> = Vec::with_capacity(rows);
    let mut attacked: Vec<bool> = Vec::with_capacity(rows);
    let mut flagged: Vec<Option<bool>> = Vec::with_capacity(rows);
    let mut state: Vec<Vec<Option<f64>>> = vec![Vec::with_capacity(rows); dim];
    let mut received: Vec<Vec<Option<f64>>> = vec![Vec::with_capacity(rows); dim];
    let mut used: Vec<Vec<Option<f64>>> = vec![Vec::with_capacity(rows); dim];
    for t in trajs {
        let name = names.get(t.method).map_or("", String::as_str);
        for f in &t.frames {
            for i in 0..t.n {
                // The agent's own row, then one row per incoming link.
                let links = t.offsets[i]..t.offsets[i + 1];
                for l in std::iter::once(None).chain(links.map(Some)) {
                    method.push(name);
                    trial.push(t.trial as u32);
                    k.push(f.k as u32);
                    agent.push(i as u32);
                    let j = l.map(|l| t.targets[l]);
                    neighbor.push(j.map(|j| j as u32));
                    attacked.push(t.attackers.contains(&j.unwrap_or(i)));
                    flagged.push(l.map(|l| f.flagged[l]));
                    for c in 0..dim {
                        let at = |v: &[f64], row: usize| (c < t.dim).then(|| v[row * t.dim + c]);
                        state[c].push(if l.is_none() { at(&f.states, i) } else { None });
                        received[c].push(l.and_then(|l| at(&f.received, l)));
                        used[c].push(l.and_then(|l| at(&f.used, l)));
                    }
                }
            }
        }
    }
    let mut columns = vec![
        Column::new("method".into(), method),
        Column::new("trial".into(), trial),
        Column::new("k".into(), k),
        Column::new("agent".into(), agent),
        Column::new("neighbor".into(), neighbor),
        Column::new("attacked".into(), attacked),
    ];
    for (prefix, values) in [("", state), ("received", received), ("used", used)] {
        for (c, v) in values.into_iter().enumerate() {
            columns.push(Column::new(coord_name(prefix, c).into(), v));
        }
    }
    columns.push(Column::new("flagged".into(), flagged));
    columns
}

#[cfg(test)]
mod tests {
    use super::*;
    use sosh_sim::Validate;

    /// The paper's setup, recorded every 20 steps: one table row per agent and link per
    /// frame, the documented columns, and an animation with one frame per recorded step.
    #[test]
    fn paper_outputs_have_the_documented_shape() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let exp = sosh_sim::ExperimentConfig::load(&root.join("configs/paper.toml"))
            .unwrap()
            .validate()
            .unwrap();
        let dir = std::env::temp_dir().join(format!("sosh-traj-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let trajs: Vec<Trajectory> = (0..exp.methods.len())
            .map(|m| sosh_sim::record_trajectory(&exp, m, 1, 20))
            .collect();
        assert!(trajs.iter().all(|t| t.trial == 1 && t.frames.len() == 10));
        write_outputs(&exp, &trajs, &dir).unwrap();
        let (cols, rows) =
            crate::export::parquet_columns(&dir.join("trajectories.parquet")).unwrap();
        assert_eq!(
            cols,
            [
                "method",
                "trial",
                "k",
                "agent",
                "neighbor",
                "attacked",
                "x",
                "y",
                "received_x",
                "received_y",
                "used_x",
                "used_y",
                "flagged"
            ]
        );
        // K5: 5 agents and 20 links per frame.
        assert_eq!(rows, exp.methods.len() * 10 * (5 + 20));
        let gif = std::fs::File::open(dir.join("formation.gif")).unwrap();
        let mut decoder = gif::DecodeOptions::new().read_info(gif).unwrap();
        let mut frames = 0;
        while decoder.read_next_frame().unwrap().is_some() {
            frames += 1;
        }
        assert_eq!(frames, 10);
        assert!(dir.join("paths.png").exists() && dir.join("paths.svg").exists());
        std::fs::remove_dir_all(&dir).ok();
    }
}
