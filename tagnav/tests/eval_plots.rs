#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Plots of a hand-made run: every file is written, the PNGs decode, show the traces in
//! their colours, and the SVGs carry the titles and axis labels.

use std::borrow::Cow;
use tagnav::pipeline::Series;
use tagnav::plots::{colors, write_run_plots, MapSketch, RunPlot, TagMark, Trace, TraceStyle};
use tagnav_core::{Rng, Se2};

/// Poses owned by the plot.
fn owned(poses: Vec<(f64, Se2)>) -> Cow<'static, Series> {
    Cow::Owned(Series::from(poses))
}

fn circle_run() -> RunPlot<'static> {
    let mut rng = Rng::new(7);
    let truth: Vec<(f64, Se2)> = (0..600)
        .map(|i| {
            let t = i as f64 * 0.05;
            let a = 0.3 * t;
            (
                t,
                Se2::new(
                    a.cos() * 0.5,
                    a.sin() * 0.5,
                    a + std::f64::consts::FRAC_PI_2,
                ),
            )
        })
        .collect();
    let noisy = |s: f64, rng: &mut Rng, every: usize| -> Vec<(f64, Se2)> {
        truth
            .iter()
            .step_by(every)
            .map(|(t, p)| {
                (
                    *t,
                    Se2::new(
                        p.x + rng.gaussian(0.0, s),
                        p.y + rng.gaussian(0.0, s),
                        p.theta + rng.gaussian(0.0, s),
                    ),
                )
            })
            .collect()
    };
    let walls = vec![vec![(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]];
    let tags = (0..4)
        .map(|i| TagMark {
            id: i,
            center: [(0.0, 1.0), (1.0, 0.0), (0.0, -1.0), (-1.0, 0.0)][i as usize],
            along: [(-1.0, 0.0), (0.0, 1.0), (1.0, 0.0), (0.0, -1.0)][i as usize],
            size: 0.14,
        })
        .collect();
    RunPlot {
        title: "hand-made circle".into(),
        traces: vec![
            Trace {
                label: "thesis tag-only".into(),
                color: colors::THESIS_TAG,
                style: TraceStyle::Dots,
                poses: owned(noisy(0.05, &mut rng, 2)),
            },
            Trace {
                label: "tagnav tag-only".into(),
                color: colors::TAGNAV_TAG,
                style: TraceStyle::Dots,
                poses: owned(noisy(0.01, &mut rng, 2)),
            },
            Trace {
                label: "thesis ekf".into(),
                color: colors::THESIS_EKF,
                style: TraceStyle::Line,
                poses: owned(noisy(0.02, &mut rng, 1)),
            },
            Trace {
                label: "tagnav ekf".into(),
                color: colors::TAGNAV_EKF,
                style: TraceStyle::Line,
                poses: owned(noisy(0.003, &mut rng, 1)),
            },
        ],
        truth: owned(truth),
        map: Some(MapSketch {
            walls,
            obstacles: vec![],
            tags,
        }),
    }
}

#[test]
fn writes_every_plot_as_svg_and_png() {
    let dir = std::env::temp_dir().join(format!("tagnav-plots-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let run = circle_run();
    let files = write_run_plots(&run, &dir).unwrap();
    assert_eq!(files.len(), 6);
    for f in &files {
        let meta = std::fs::metadata(f).unwrap();
        assert!(meta.len() > 1000, "{} is {} bytes", f.display(), meta.len());
        if f.extension().unwrap() == "png" {
            let img = image::open(f).unwrap().to_rgb8();
            let has = |c: tagnav::plots::Rgb| img.pixels().any(|p| p.0 == [c.0, c.1, c.2]);
            assert!(
                has(colors::TAGNAV_EKF),
                "{}: no tagnav ekf pixel",
                f.display()
            );
            assert!(
                has(colors::THESIS_EKF),
                "{}: no thesis ekf pixel",
                f.display()
            );
        } else {
            let svg = std::fs::read_to_string(f).unwrap();
            assert!(
                svg.contains("hand-made circle"),
                "{}: no title",
                f.display()
            );
            assert!(
                svg.contains("(m)") || svg.contains("(cm)"),
                "{}: no units",
                f.display()
            );
        }
    }
    // Keep the plots for a look when asked.
    if std::env::var_os("TAGNAV_KEEP_PLOTS").is_none() {
        std::fs::remove_dir_all(&dir).unwrap();
    } else {
        eprintln!("plots in {}", dir.display());
    }
}

/// `(y, text)` of every `<text>` element of an SVG written by plotters (the text on the
/// line after the tag).
fn svg_texts(svg: &str) -> Vec<(f64, String)> {
    let lines: Vec<&str> = svg.lines().collect();
    let mut out = Vec::new();
    for (k, l) in lines.iter().enumerate() {
        if let (Some(start), Some(text)) = (l.find("<text"), lines.get(k + 1)) {
            let y = l[start..]
                .split(" y=\"")
                .nth(1)
                .and_then(|r| r.split('"').next())
                .and_then(|v| v.parse::<f64>().ok());
            if let Some(y) = y {
                out.push((y, text.trim().to_string()));
            }
        }
    }
    out
}

#[test]
fn legends_sit_above_the_panels_and_angle_ticks_are_whole_degrees() {
    let dir = std::env::temp_dir().join(format!("tagnav-plots-axes-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    write_run_plots(&circle_run(), &dir).unwrap();
    for name in ["pose_time.svg", "error_time.svg", "xy.svg"] {
        let texts = svg_texts(&std::fs::read_to_string(dir.join(name)).unwrap());
        let legend = texts
            .iter()
            .find(|(_, t)| t.starts_with("tagnav ekf"))
            .unwrap_or_else(|| panic!("{name}: no legend entry"));
        // Every tick label (a number) is below the legend: it covers no panel.
        let ticks: Vec<&(f64, String)> = texts
            .iter()
            .filter(|(_, t)| t.parse::<f64>().is_ok())
            .collect();
        assert!(!ticks.is_empty(), "{name}: no tick labels");
        for (y, t) in &ticks {
            assert!(
                *y > legend.0,
                "{name}: tick {t} at y {y} above the legend at {}",
                legend.0
            );
        }
    }
    // The wrapped yaw spans -180..180 deg, and a 30 s run's time ticks are whole seconds.
    let texts = svg_texts(&std::fs::read_to_string(dir.join("pose_time.svg")).unwrap());
    let has = |s: &str| texts.iter().any(|(_, t)| t == s);
    assert!(has("150") && has("-150") && has("10"), "{texts:?}");
    assert!(!has("200") && !has("-200.0") && !has("150.0") && !has("10.0"));
    std::fs::remove_dir_all(&dir).unwrap();
}
