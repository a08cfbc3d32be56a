#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Rendering speed: one 640x480 small-arena frame with motion blur (one thread and the
//! rayon pool). A whole 60 s circle through the simulator (render time per frame) and the
//! detector is timed by `cargo bench -p tagnav --bench pipeline`.
//!
//! `TAGNAV_RENDER_EFFECTS=40 cargo bench -p tagnav-sim --bench render` prints the cost of
//! each camera effect (rolling shutter, lens blur, vignetting, light variation) against
//! none, alternated frame by frame.

use criterion::{black_box, Criterion};
use tagnav_core::{RobotConfig, Se2};
use tagnav_sim::render::Renderer;
use tagnav_sim::World;

fn frame_benches(c: &mut Criterion) {
    let world = World::builtin("small-arena").unwrap();
    let camera = tagnav_core::CameraModel::d435_640x480();
    let base_from_camera = RobotConfig::turtlebot2().base_from_camera;
    // Mid-circle pose; the exposure sweeps 0.4 rad/s * 16 ms of yaw (about 4 px of streak).
    let mid = Se2::new(1.0, 0.7, 0.0);
    let poses = [-0.008, 0.0, 0.008].map(|dt| {
        (Se2::new(mid.x + 0.2 * dt, mid.y, mid.theta + 0.67 * dt).to_se3()) * base_from_camera
    });
    for threads in [1usize, 0] {
        let sensor = tagnav_sim::CameraSensor {
            threads,
            ..Default::default()
        };
        let r = Renderer::new(&world, world.tags(), camera, sensor, 1).unwrap();
        let name = if threads == 1 {
            "render_640x480_blur_1_thread"
        } else {
            "render_640x480_blur_rayon"
        };
        c.bench_function(name, |b| {
            b.iter(|| black_box(r.render(&poses, 1.0, 0.016, 7).unwrap()));
        });
    }
}

/// With `TAGNAV_RENDER_DUMP=path`, writes a few frames' bytes to `path` (to compare
/// renderer versions byte for byte), the same frames with every pixel shaded (no
/// half-rate shading) to `path.exact`, prints how far apart the two are, and returns.
fn dump(path: &str) {
    let a = dump_frames(true);
    let b = dump_frames(false);
    let diff: Vec<i32> = a
        .iter()
        .zip(&b)
        .map(|(&x, &y)| x as i32 - y as i32)
        .collect();
    let max = diff.iter().map(|d| d.abs()).max().unwrap_or(0);
    let mean = diff.iter().map(|d| d.abs() as f64).sum::<f64>() / diff.len() as f64;
    let changed = diff.iter().filter(|&&d| d != 0).count();
    println!(
        "half-rate vs full-rate shading, {} px: mean |diff| {mean:.3} gray levels, max {max}, {:.1} % of pixels differ",
        diff.len(),
        100.0 * changed as f64 / diff.len() as f64
    );
    std::fs::write(path, a).unwrap();
    std::fs::write(format!("{path}.exact"), b).unwrap();
}

fn dump_frames(half_rate_shading: bool) -> Vec<u8> {
    let world = World::builtin("small-arena").unwrap();
    let camera = tagnav_core::CameraModel::d435_640x480();
    let base_from_camera = RobotConfig::turtlebot2().base_from_camera;
    // One thread (the bytes do not depend on it; timings printed by the renderer are cleaner).
    let sensor = tagnav_sim::CameraSensor {
        threads: 1,
        half_rate_shading,
        ..Default::default()
    };
    let r = Renderer::new(&world, world.tags(), camera, sensor, 1).unwrap();
    let mut bytes = Vec::new();
    for (k, mid) in [
        Se2::new(1.0, 0.7, 0.0),
        Se2::new(0.6, 1.2, 2.0),
        Se2::new(1.4, 1.4, -2.5),
        Se2::new(0.3, 0.3, 0.8),
    ]
    .into_iter()
    .enumerate()
    {
        let poses = [-0.008, 0.0, 0.008].map(|dt| {
            (Se2::new(mid.x + 0.2 * dt, mid.y, mid.theta + 0.67 * dt * k as f64).to_se3())
                * base_from_camera
        });
        let (img, _) = r.render(&poses, 1.0, 0.016, 7).unwrap();
        bytes.extend_from_slice(img.data());
    }
    bytes
}

/// With `TAGNAV_RENDER_EFFECTS=rounds`, times one-thread frames with each camera effect
/// on alone, all of them, and none, alternating the configurations frame by frame (so
/// that other load on the machine spreads over all of them), and prints each one's
/// median and its cost against the first (none).
fn effects(rounds: usize) {
    use std::time::Instant;
    let world = World::builtin("small-arena").unwrap();
    let camera = tagnav_core::CameraModel::d435_640x480();
    let base_from_camera = RobotConfig::turtlebot2().base_from_camera;
    let off = tagnav_sim::CameraSensor {
        threads: 1,
        ..Default::default()
    };
    let configs = [
        ("off", off),
        (
            "readout_s 0.025",
            tagnav_sim::CameraSensor {
                readout_s: 0.025,
                ..off
            },
        ),
        (
            "defocus_sigma_px 0.7",
            tagnav_sim::CameraSensor {
                defocus_sigma_px: 0.7,
                ..off
            },
        ),
        (
            "vignetting 0.3",
            tagnav_sim::CameraSensor {
                vignetting: 0.3,
                ..off
            },
        ),
        (
            "light_variation 0.25",
            tagnav_sim::CameraSensor {
                light_variation: 0.25,
                ..off
            },
        ),
        (
            "all four",
            tagnav_sim::CameraSensor {
                readout_s: 0.025,
                defocus_sigma_px: 0.7,
                vignetting: 0.3,
                light_variation: 0.25,
                ..off
            },
        ),
    ];
    // `TAGNAV_RENDER_EFFECTS_ONLY=off` (a name's start) times only the matching ones.
    let only = std::env::var("TAGNAV_RENDER_EFFECTS_ONLY").unwrap_or_default();
    let configs: Vec<_> = configs
        .into_iter()
        .filter(|(name, _)| name.starts_with(only.as_str()))
        .collect();
    let renderers: Vec<Renderer> = configs
        .iter()
        .map(|(_, s)| Renderer::new(&world, world.tags(), camera, *s, 1).unwrap())
        .collect();
    // The views of `dump`, turning at 0.67 rad/s over a 16 ms exposure.
    let views: Vec<[tagnav_core::Se3; 3]> = [
        Se2::new(1.0, 0.7, 0.0),
        Se2::new(0.6, 1.2, 2.0),
        Se2::new(1.4, 1.4, -2.5),
        Se2::new(0.3, 0.3, 0.8),
    ]
    .iter()
    .map(|mid| {
        [-0.008, 0.0, 0.008].map(|dt| {
            Se2::new(mid.x + 0.2 * dt, mid.y, mid.theta + 0.67 * dt).to_se3() * base_from_camera
        })
    })
    .collect();
    let mut times = vec![Vec::new(); configs.len()];
    for round in 0..rounds + 1 {
        for (k, r) in renderers.iter().enumerate() {
            let v = &views[round % views.len()];
            let t = Instant::now();
            black_box(r.render(v, 1.0, 0.016, 7).unwrap());
            // (Round 0 warms the buffers and caches.)
            if round > 0 {
                times[k].push(t.elapsed().as_secs_f64() * 1e3);
            }
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(|a, b| a.total_cmp(b));
        v[v.len() / 2]
    };
    let base = median(&mut times[0].clone());
    for ((name, _), t) in configs.iter().zip(&mut times) {
        let m = median(t);
        println!(
            "{name:<22} {m:7.2} ms/frame (median of {rounds}, one thread)  {:+6.2} ms vs off",
            m - base
        );
    }
}

fn main() {
    if let Ok(path) = std::env::var("TAGNAV_RENDER_DUMP") {
        dump(&path);
        return;
    }
    if let Ok(rounds) = std::env::var("TAGNAV_RENDER_EFFECTS") {
        effects(rounds.parse().unwrap_or(40));
        return;
    }
    let mut c = Criterion::default().sample_size(20).configure_from_args();
    frame_benches(&mut c);
    c.final_summary();
}
