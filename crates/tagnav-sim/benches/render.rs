#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Rendering speed: one 640x480 small-arena frame with motion blur (one thread and the
//! rayon pool). A whole 60 s circle through the simulator (render time per frame) and the
//! detector is timed by `cargo bench -p tagnav --bench pipeline`.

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

fn main() {
    if let Ok(path) = std::env::var("TAGNAV_RENDER_DUMP") {
        dump(&path);
        return;
    }
    let mut c = Criterion::default().sample_size(20).configure_from_args();
    frame_benches(&mut c);
    c.final_summary();
}
