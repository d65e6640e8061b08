//! Tests of the plotting stack: statistics, ticks, text metrics and rendering.

use std::path::{Path, PathBuf};

use plotters::prelude::IntoDrawingArea;
use sosh_study::stats::quantile;

use super::axis::*;
use super::render::*;
use super::text::*;
use super::violin::*;
use super::*;

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn quartiles_of_one_to_ten() {
    let v: Vec<f64> = (1..=10).map(f64::from).collect();
    assert!(close(quantile(&v, 0.25), 3.25, 1e-12));
    assert!(close(quantile(&v, 0.5), 5.5, 1e-12));
    assert!(close(quantile(&v, 0.75), 7.75, 1e-12));
    assert_eq!(quantile(&v, 0.0), 1.0);
    assert_eq!(quantile(&v, 1.0), 10.0);
    assert_eq!(quantile(&[4.0], 0.75), 4.0);
}

#[test]
fn summary_whiskers_stop_at_outliers() {
    let v = finite_sorted(&[1.0, 2.0, 3.0, 4.0, 100.0, f64::NAN]);
    let s = summary(&v).unwrap();
    assert_eq!((s.min, s.median, s.max), (1.0, 3.0, 100.0));
    assert_eq!((s.q1, s.q3), (2.0, 4.0));
    assert_eq!((s.whisker_lo, s.whisker_hi), (1.0, 4.0));
    assert!(summary(&[]).is_none());
}

#[test]
fn violin_shapes_tolerate_degenerate_groups() {
    let g = |values: &[f64]| ViolinGroup {
        name: "g".into(),
        values: values.to_vec(),
        diverged: 0,
        color: 0,
        color_label: String::new(),
    };
    let empty = ViolinShape::new(&g(&[]), false);
    assert!(empty.stats.is_none() && empty.outline.is_empty());
    let one = ViolinShape::new(&g(&[2.5]), false);
    assert_eq!(one.stats.unwrap().median, 2.5);
    assert!(one.outline.is_empty());
    let flat = ViolinShape::new(&g(&[1.0; 5]), false);
    assert!(flat.outline.is_empty());
    // On a log axis the shape lives in exponent space and drops non-positive values.
    let log = ViolinShape::new(&g(&[0.0, 1.0, 10.0, 100.0]), true);
    let s = log.stats.unwrap();
    assert_eq!((s.min, s.median, s.max), (0.0, 1.0, 2.0));
    let spread = ViolinShape::new(&g(&[1.0, 2.0, 2.5, 3.0, 7.0]), false);
    assert_eq!(spread.outline.len(), KDE_STEPS);
    let widest = spread.outline.iter().map(|p| p.1).fold(0.0, f64::max);
    assert!(close(widest, VIOLIN_HALF_WIDTH, 1e-12));
}

#[test]
fn log_decade_range() {
    let l = |v: &[f64]| log_decades(v.iter().map(|x| x.log10()));
    assert_eq!(l(&[0.003, 0.5, 42.0]), Some((-3, 2)));
    assert_eq!(l(&[1e-3, 1.0]), Some((-3, 0)));
    assert_eq!(l(&[100.0]), Some((1, 3)));
    assert_eq!(l(&[7.0]), Some((0, 1)));
    assert_eq!(l(&[]), None);
}

#[test]
fn log_ticks_and_labels() {
    let (major, minor) = log_ticks(-1, 1);
    assert_eq!(major.len(), 3 + 4); // 0.1, 1, 10 and 2×, 5× in each of two decades
    assert!(minor.len() == 12);
    let (major, _) = log_ticks(-30, 0);
    assert!(major.len() <= 11);
    assert_eq!(format_log(-2.0, true), "0.01");
    assert_eq!(format_log(3.0, true), "1000");
    assert_eq!(format_log(2f64.log10(), true), "2");
    assert_eq!(format_log(-2.0 + 5f64.log10(), true), "0.05");
    assert_eq!(format_log(-6.0, false), "10⁻⁶");
    assert_eq!(format_log(0.0, false), "10⁰");
    assert_eq!(format_log(12.0, false), "10¹²");
    assert_eq!(format_log(-6.0 + 5f64.log10(), false), "5×10⁻⁶");
}

#[test]
fn nice_linear_ticks_and_labels() {
    let t = nice_ticks(-0.05, 1.05, 8);
    assert_eq!(t.first().copied(), Some(0.0));
    assert!(close(*t.last().unwrap(), 1.0, 1e-12));
    let step = tick_step(&t);
    assert!(close(step, 0.2, 1e-12) || close(step, 0.25, 1e-12));
    assert_eq!(format_linear(0.30000000000000004, 0.1), "0.3");
    assert_eq!(format_linear(0.25, 0.25), "0.25");
    assert_eq!(format_linear(40.0, 20.0), "40");
    assert_eq!(nice_ticks(3.0, 3.0, 8), vec![3.0]);
    assert_eq!(padded((2.0, 2.0), 0.05), (1.8, 2.2));
    assert_eq!(padded((0.0, 0.0), 0.05), (-1.0, 1.0));
}

#[test]
fn long_labels_wrap_at_underscores() {
    ensure_font().unwrap();
    assert_eq!(wrap_label("none", 60).unwrap(), "none");
    let w = wrap_label("sosh_taylor2_w10_h10", 70).unwrap();
    assert_eq!(w.replace('\n', ""), "sosh_taylor2_w10_h10");
    assert!(w.lines().count() >= 2, "{w}");
    for line in w.lines() {
        assert!(
            Pen::width(line, LABEL_PX).unwrap() <= 70 || !line.contains('_'),
            "{w}"
        );
    }
}

#[test]
fn scientific_tick_labels_are_distinct() {
    let ticks = nice_ticks(0.0, 3.3e7, 8);
    let step = tick_step(&ticks);
    let labels: Vec<String> = ticks.iter().map(|&v| format_linear(v, step)).collect();
    let mut unique = labels.clone();
    unique.dedup();
    assert_eq!(unique, labels, "{labels:?}");
}

#[test]
fn font_metrics_match_ab_glyph() {
    // Expected values as reported by ab_glyph 0.2 (the renderer plotters uses) for the
    // committed DejaVu Sans.
    let m = FontMetrics::get();
    assert!(m.face.is_some());
    assert_eq!(m.units_height, 2384.0);
    for (c, id) in [
        ('V', 57),
        ('\u{304}', 693),
        ('₁', 2909),
        ('γ', 840),
        ('n', 81),
    ] {
        assert_eq!(m.glyph(c), id, "glyph of {c:?}");
    }
    assert_eq!(m.glyph('\u{10FFFF}'), 0);
    let px = |c| f64::from(m.left_bearing(c)) * 24.0 / m.units_height;
    assert!(close(px('n'), 1.872_483, 1e-3));
    assert!(close(px('\u{304}'), -8.124_161, 1e-3));
    // DejaVu Sans: capitals 1493 and lowercase 1120 units tall (of 2048).
    assert!(
        close(m.cap_height, 1493.0 / 2048.0, 0.01),
        "{}",
        m.cap_height
    );
    assert!(close(m.x_height, 1120.0 / 2048.0, 0.01), "{}", m.x_height);
}

#[test]
fn suffix_keeps_dots_in_stem() {
    let p = with_suffix(Path::new("out/gamma_0.5"), "svg");
    assert_eq!(p, PathBuf::from("out/gamma_0.5.svg"));
}

#[test]
fn errors_name_the_path() {
    // A regular file where the output directory should be: creating it must fail.
    let blocker = std::env::temp_dir().join(format!("sosh-plot-block-{}", std::process::id()));
    std::fs::write(&blocker, b"").unwrap();
    let stem = blocker.join("fig");
    let err = violin(&stem, "t", "x", "y", &[]).unwrap_err();
    let chain = format!("{err:#}");
    std::fs::remove_file(&blocker).unwrap();
    assert!(chain.contains(&blocker.display().to_string()), "{chain}");
}

/// Renders both chart types, with the awkward inputs (empty, single, constant groups;
/// NaN and non-positive points on a log axis) and the project's Unicode labels.
/// Set `SOSH_PLOT_SAMPLES=dir` to keep the images for inspection.
#[test]
fn renders_svg_and_png() {
    let keep = std::env::var_os("SOSH_PLOT_SAMPLES").map(PathBuf::from);
    let dir = keep.clone().unwrap_or_else(|| {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        std::env::temp_dir().join(format!("sosh-plot-{}-{nanos}", std::process::id()))
    });

    let wave = |k: f64| (k * 0.7).sin().abs() + 0.05 * k;
    let group = |name: &str, values: Vec<f64>, diverged: usize| ViolinGroup {
        name: name.to_owned(),
        values,
        diverged,
        color: usize::from(diverged > 0),
        color_label: if diverged > 0 {
            "some diverged"
        } else {
            "none diverged"
        }
        .into(),
    };
    let groups = vec![
        group(
            "nominal",
            (0..200).map(|k| wave(f64::from(k)) * 0.3 + 1.0).collect(),
            0,
        ),
        group(
            "attacked γ=0.5",
            (0..200)
                .map(|k| 2.0 + (f64::from(k) * 0.37).cos() * f64::from(k % 7) * 0.2)
                .collect(),
            3,
        ),
        group("single", vec![1.7], 0),
        group("constant", vec![0.8; 10], 0),
        group("empty", vec![], 0),
        group("all_diverged_method_name", vec![], 30),
    ];
    let title = "Violin: V̄[k] over Δt, runs ₀₋₁₀₀";
    let violin_stem = dir.join("violin");
    violin(&violin_stem, title, "method", "V̄[k] (γ, Δt)", &groups).unwrap();
    // Values over seven decades: a log axis.
    let wide = vec![
        group("small", vec![1.0, 2.0, 3.0, 2.5], 0),
        group("huge_outlier_method", vec![2.0, 3.0, 3e7], 0),
    ];
    violin(&dir.join("violin_log"), "log", "method", "AUC", &wide).unwrap();

    let series = vec![
        Series {
            label: "‖e‖ nominal".to_owned(),
            points: (0..300)
                .map(|k| (f64::from(k) * 0.1, (-f64::from(k) * 0.03).exp() * 5.0))
                .collect(),
        },
        Series {
            label: "‖e‖ attacked, γ = 0.8".to_owned(),
            points: (0..300)
                .map(|k| {
                    let t = f64::from(k) * 0.1;
                    let y = if t < 10.0 {
                        (-t * 0.3).exp() * 5.0
                    } else {
                        0.2 * (t - 9.0)
                    };
                    if k == 150 { (t, f64::NAN) } else { (t, y) }
                })
                .collect(),
        },
        Series {
            label: "zero & negative (skipped on log)".to_owned(),
            points: vec![(1.0, 0.0), (2.0, -1.0), (3.0, 1e-4), (4.0, 2e-4)],
        },
    ];
    let markers = vec![
        Marker {
            x: 10.0,
            label: "attack onset".to_owned(),
        },
        Marker {
            x: 27.5,
            label: "γ_cert".to_owned(),
        },
        Marker {
            x: f64::INFINITY,
            label: "ignored".to_owned(),
        },
    ];
    let line_stem = dir.join("line");
    let line_title = "Line: V̄[k], γ*, Δt, ₀₋₁₀₀";
    line_chart(
        &line_stem,
        line_title,
        "t [s] (Δt = 0.1)",
        "V̄[k]",
        &series,
        true,
        &markers,
    )
    .unwrap();
    let lin_stem = dir.join("line_linear");
    line_chart(&lin_stem, "linear", "x", "y", &series, false, &[]).unwrap();
    line_chart(&dir.join("line_empty"), "empty", "x", "y", &[], true, &[]).unwrap();
    violin(&dir.join("violin_empty"), "empty", "x", "y", &[]).unwrap();

    let k: Vec<f64> = (0..100).map(f64::from).collect();
    let decay = |r: f64| -> Curve {
        Curve {
            label: format!("decay {r}"),
            points: k.iter().map(|&x| (x, (-r * x).exp())).collect(),
            band: k
                .iter()
                .map(|&x| (x, 0.5 * (-r * x).exp(), 2.0 * (-r * x).exp()))
                .collect(),
            ..Curve::default()
        }
    };
    let reference = Curve {
        reference: true,
        ..Curve::new("no mitigation", k.iter().map(|&x| (x, 0.5)).collect())
    };
    let panels = vec![
        Panel {
            title: "fast".into(),
            curves: vec![reference.clone(), decay(0.1), decay(0.2)],
            ..Panel::default()
        },
        Panel {
            title: "slow, labelled points".into(),
            curves: vec![
                reference,
                Curve {
                    point_labels: vec!["κ = 2".into(), "κ = 3".into(), String::new()],
                    ..Curve::new("few", vec![(10.0, 0.1), (10.0, 0.1), (50.0, 0.01)])
                },
            ],
            ..Panel::default()
        },
        Panel::default(),
    ];
    let panel_stem = dir.join("panels");
    let panel_title = "Panels: V[k], IQR band";
    panel_chart(
        &panel_stem,
        &PanelChart {
            title: panel_title,
            subtitle: "lines: trial mean · bands: IQR",
            x_label: "step k",
            y_label: "V[k]",
            log_y: true,
            columns: 2,
            shared_y: true,
            markers: &markers,
            h_lines: &[HLine {
                y: 1.0,
                label: "ρ = 1".into(),
            }],
            panels: &panels,
            ..PanelChart::default()
        },
    )
    .unwrap();
    let svg = std::fs::read_to_string(with_suffix(&panel_stem, "svg")).unwrap();
    for text in [
        "fast",
        "slow, labelled points",
        "ρ = 1",
        "κ = 2",
        "no mitigation",
    ] {
        assert!(svg.contains(text), "panel figure lacks {text:?}");
    }
    // Coinciding points are labelled once.
    assert!(!svg.contains("κ = 3"));
    // Two rows of panels: taller than one panel of the same width.
    assert!(svg.contains(&format!("height=\"{}\"", 66 + 2 * ROW_HEIGHT + 30)));

    for (stem, title) in [
        (&violin_stem, title),
        (&line_stem, line_title),
        (&lin_stem, "linear"),
    ] {
        let png = std::fs::read(with_suffix(stem, "png")).unwrap();
        assert!(
            png.starts_with(b"\x89PNG\r\n\x1a\n"),
            "{} is not a PNG",
            stem.display()
        );
        let svg = std::fs::read_to_string(with_suffix(stem, "svg")).unwrap();
        assert!(svg.contains(title), "{} lacks its title", stem.display());
    }
    if keep.is_none() {
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

/// Renders `text` with the PNG pen into an in-memory bitmap and returns, per run of inked
/// columns (one glyph each for digits and `.`), the lowest inked row.
fn glyph_bottoms(text: &str) -> Vec<usize> {
    ensure_font().unwrap();
    let (w, h) = (200usize, 60usize);
    let mut buf = vec![255u8; w * h * 3];
    {
        let root = plotters::prelude::BitMapBackend::with_buffer(&mut buf, (w as u32, h as u32))
            .into_drawing_area();
        let spec = TextSpec::new(
            LABEL_PX,
            plotters::style::text_anchor::HPos::Left,
            VAlign::Top,
        );
        Pen { per_glyph: true }
            .text(&root, text, (10, 20), spec)
            .unwrap();
        root.present().unwrap();
    }
    // Dark enough to be the glyph's body, not its anti-aliased fringe.
    let ink = |x: usize, y: usize| buf[(y * w + x) * 3] < 128;
    let mut bottoms = Vec::new();
    let mut current: Option<usize> = None;
    for x in 0..w {
        let lowest = (0..h).rev().find(|&y| ink(x, y));
        match (lowest, current) {
            (Some(y), Some(b)) => current = Some(b.max(y)),
            (Some(y), None) => current = Some(y),
            (None, Some(b)) => {
                bottoms.push(b);
                current = None;
            }
            (None, None) => {}
        }
    }
    bottoms.extend(current);
    bottoms
}

#[test]
fn png_decimal_point_sits_on_the_baseline() {
    // At the label size (15 px, an odd size) ab_glyph's truncation used to lift the point
    // a pixel above the digits: "0·25". '2' and '5' end flat on the baseline.
    for text in ["0.25", "1.5", "3.75"] {
        let b = glyph_bottoms(text);
        assert_eq!(b.len(), text.chars().count(), "{text}: {b:?}");
        let dot = text.find('.').unwrap();
        assert_eq!(b[dot], b[dot + 1], "{text}: point and digit bottoms {b:?}");
    }
}

#[test]
fn bounds_clamp_values_but_keep_nan() {
    assert_eq!(Bounds::FRACTION.clamp(-0.2), 0.0);
    assert_eq!(Bounds::FRACTION.clamp(1.2), 1.0);
    assert_eq!(Bounds::NON_NEGATIVE.clamp(-500.0), 0.0);
    assert!(Bounds::NON_NEGATIVE.clamp(f64::NAN).is_nan());
}

#[test]
fn constant_series_get_a_readable_axis() {
    for (ext, bounds) in [
        (Some((0.0, 0.0)), Bounds::NON_NEGATIVE),
        (Some((2.5, 2.5 + 1e-15)), Bounds::ANY),
        (Some((3.0, 3.0)), Bounds::ANY),
        (None, Bounds::NON_NEGATIVE),
    ] {
        let a = AxisSpec::bounded(ext, bounds, 7);
        let span = a.range.1 - a.range.0;
        assert!(span >= 0.5, "{ext:?}: {:?}", a.range);
        assert!(a.ticks.len() >= 3, "{ext:?}: {:?}", a.ticks);
        // No tick below a lower bound of zero, and zero itself is shown.
        if bounds.lo == 0.0 {
            assert!(a.ticks.iter().all(|t| t.0 >= 0.0), "{:?}", a.ticks);
            assert!(a.ticks.iter().any(|t| t.0 == 0.0), "{:?}", a.ticks);
        }
    }
}

#[test]
fn axes_and_bands_stay_in_the_feasible_range() {
    // A detected fraction whose interval reaches −0.2…1.2 and a delay whose interval
    // reaches −500: bands are cut at the bounds, ticks stay inside them, and the drawn range
    // passes a bound by the small margin only.
    for (bounds, points, band) in [
        (
            Bounds::FRACTION,
            vec![(1.0, 0.5), (2.0, 1.0)],
            vec![(1.0, -0.2, 1.2), (2.0, 0.9, 1.1)],
        ),
        (
            Bounds::NON_NEGATIVE,
            vec![(1.0, 40.0), (2.0, 0.0)],
            vec![(1.0, -500.0, 560.0), (2.0, 0.0, 0.0)],
        ),
    ] {
        let panels = [Panel {
            curves: vec![Curve {
                band,
                ..Curve::new("m", points)
            }],
            ..Panel::default()
        }];
        let chart = PanelChart {
            panels: &panels,
            y_bounds: bounds,
            shared_y: true,
            ..PanelChart::default()
        };
        let fig = panels::PanelFigure::new(&chart).unwrap();
        let y = &fig.panels[0].y;
        for b in &fig.panels[0].curves[0].band {
            assert!(
                b.1 >= bounds.lo && b.2 <= bounds.hi,
                "{bounds:?}: band {b:?}"
            );
        }
        assert!(y.ticks.iter().all(|t| t.0 >= bounds.lo && t.0 <= bounds.hi));
        let margin = axis::BOUND_MARGIN * (y.range.1 - y.range.0) + 1e-9;
        assert!(y.range.0 >= bounds.lo - margin, "{bounds:?}: {:?}", y.range);
        assert!(y.range.1 <= bounds.hi + margin || bounds.hi.is_infinite());
        if bounds == Bounds::FRACTION {
            assert_eq!((y.ticks[0].0, y.ticks.last().unwrap().0), (0.0, 1.0));
        }
    }
}

#[test]
fn a_curve_keeps_its_colour_whatever_else_is_in_the_panel() {
    // Method 4 is the first curve of one panel and the third of another: it is drawn in its
    // own palette slot in both, not in the panel's next colour.
    let curve = |slot: usize| Curve {
        color: Some(slot),
        ..Curve::new(format!("m{slot}"), vec![(0.0, 1.0), (1.0, 2.0)])
    };
    let a = [Panel {
        curves: vec![curve(4)],
        ..Panel::default()
    }];
    let b = [Panel {
        curves: vec![curve(0), curve(2), curve(4)],
        ..Panel::default()
    }];
    let colour_of_4 = |panels: &[Panel]| {
        let chart = PanelChart {
            panels,
            ..PanelChart::default()
        };
        let fig = panels::PanelFigure::new(&chart).unwrap();
        let c = fig.panels[0]
            .curves
            .iter()
            .find(|c| c.label == "m4")
            .unwrap();
        c.color
    };
    assert_eq!(colour_of_4(&a), PALETTE[4]);
    assert_eq!(colour_of_4(&b), PALETTE[4]);
}

#[test]
fn empty_panels_carry_a_note_and_shared_keys_list_each_label_once() {
    let dir = std::env::temp_dir().join(format!("sosh-plot-notes-{}", std::process::id()));
    let full = Panel {
        title: "with data".into(),
        curves: vec![
            Curve::new("alpha", vec![(0.0, 1.0), (1.0, 2.0)]),
            Curve::new("beta", vec![(0.0, 2.0), (1.0, 1.0)]),
        ],
        ..Panel::default()
    };
    let empty = Panel {
        title: "without".into(),
        curves: vec![Curve::new("alpha", vec![(0.0, f64::NAN)])],
        note: "no delay at any point".into(),
    };
    let partial = Panel {
        title: "alpha only".into(),
        curves: vec![Curve::new("alpha", vec![(0.0, 1.0), (1.0, 3.0)])],
        ..Panel::default()
    };
    let panels = [full.clone(), empty, full, partial];
    let stem = dir.join("notes");
    panel_chart(
        &stem,
        &PanelChart {
            title: "notes",
            panels: &panels,
            columns: 3,
            legend: Legend::Shared,
            ..PanelChart::default()
        },
    )
    .unwrap();
    let svg = std::fs::read_to_string(with_suffix(&stem, "svg")).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(svg.contains("no delay at any point"));
    // A panel without one of the figure's curves says so; the empty one has its note only.
    assert_eq!(svg.matches("no value: beta").count(), 1, "{svg}");
    assert!(!svg.contains("no value: alpha"));
    // One key for the figure: each label once, not once per panel.
    assert_eq!(svg.matches("\nalpha\n").count(), 1, "{svg}");
    assert_eq!(svg.matches("\nbeta\n").count(), 1);
}
