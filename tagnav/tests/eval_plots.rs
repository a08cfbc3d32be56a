#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Plots of a hand-made run: every file is written, the PNGs decode, show the traces in
//! their colours, and the SVGs carry the titles and axis labels.

use tagnav::plots::{colors, write_run_plots, MapSketch, RunPlot, TagMark, Trace, TraceStyle};
use tagnav_core::{Rng, Se2};

fn circle_run() -> RunPlot {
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
                poses: noisy(0.05, &mut rng, 2),
            },
            Trace {
                label: "tagnav tag-only".into(),
                color: colors::TAGNAV_TAG,
                style: TraceStyle::Dots,
                poses: noisy(0.01, &mut rng, 2),
            },
            Trace {
                label: "thesis ekf".into(),
                color: colors::THESIS_EKF,
                style: TraceStyle::Line,
                poses: noisy(0.02, &mut rng, 1),
            },
            Trace {
                label: "tagnav ekf".into(),
                color: colors::TAGNAV_EKF,
                style: TraceStyle::Line,
                poses: noisy(0.003, &mut rng, 1),
            },
        ],
        truth,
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
            let has = |c: plotters::style::RGBColor| img.pixels().any(|p| p.0 == [c.0, c.1, c.2]);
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
