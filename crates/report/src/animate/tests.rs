//! Unit tests of `animate`.

use super::*;
use sosh_sim::Validate;
use sosh_study::TrajectoryFrame;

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
