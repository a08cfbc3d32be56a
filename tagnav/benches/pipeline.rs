#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! One pipeline tick (sim -> vision -> estimation -> planning) in the small arena, circle
//! drive: a camera tick (physics step + render + detect + both localizers and filters) and
//! a plain physics tick (odometry only), rendered and geometric camera. Then, once, a whole
//! 60 s small-arena circle through render + detect at 30 Hz on one thread (issue 5's
//! figure), printed with its real-time factor (wall clock and this thread's CPU time, since
//! the machine may be shared); `--test` (CI's smoke run) makes it 1 s, and
//! `TAGNAV_BENCH_SECONDS` sets it.

use criterion::Criterion;
use tagnav::pipeline::{Commander, SimPipeline};
use tagnav_core::TagFamilyKind;
use tagnav_sim::{driver_by_name, CameraKind, SimConfig, Simulator, World};
use tagnav_vision::{Detector, DetectorConfig};

fn pipeline(camera: CameraKind) -> (SimPipeline, Box<dyn tagnav_sim::Driver>) {
    let world = World::builtin("small-arena").unwrap();
    let driver = driver_by_name("circle", &world, 1).unwrap();
    let config = SimConfig {
        seed: 1,
        camera,
        ..SimConfig::default()
    };
    (
        SimPipeline::new(Simulator::new(world, config).unwrap()).unwrap(),
        driver,
    )
}

fn bench(c: &mut Criterion) {
    for (camera, name) in [
        (CameraKind::Rendered, "rendered"),
        (CameraKind::Geometric, "geometric"),
    ] {
        let (mut p, mut driver) = pipeline(camera);
        let mut commander = Commander::Driver(driver.as_mut());
        // One camera period: the physics steps up to and including the next frame.
        c.bench_function(&format!("pipeline_camera_period_{name}"), |b| {
            b.iter(|| loop {
                let tick = p.tick(&mut commander).unwrap();
                if tick.frame.is_some() {
                    break;
                }
            })
        });
    }
}

/// CPU time of this thread (s), from /proc (Linux); `None` elsewhere.
fn thread_cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/stat").ok()?;
    let rest = &s[s.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let utime: f64 = f.get(11)?.parse().ok()?;
    let stime: f64 = f.get(12)?.parse().ok()?;
    Some((utime + stime) / 100.0)
}

/// A `seconds` small-arena circle: simulator (render, laser, odometry) and detector on this
/// thread only.
fn render_and_detect_on_one_thread(seconds: f64) {
    let world = World::builtin("small-arena").unwrap();
    let mut driver = driver_by_name("circle", &world, 1).unwrap();
    let mut cfg = SimConfig::default();
    cfg.sensor.threads = 1;
    let mut sim = Simulator::new(world, cfg).unwrap();
    let mut det = Detector::new(DetectorConfig {
        families: vec![TagFamilyKind::Tag36h11],
        threads: 1,
        ..DetectorConfig::default()
    })
    .unwrap();
    let (mut render, mut detect, mut n, mut decoded) = (0.0, 0.0, 0usize, 0usize);
    let cpu0 = thread_cpu_seconds();
    while sim.time() < seconds {
        let c = driver.command(sim.time(), &sim.truth());
        let t0 = std::time::Instant::now();
        let tick = sim.step(c).unwrap();
        render += t0.elapsed().as_secs_f64();
        if let Some(f) = tick.frame {
            let t1 = std::time::Instant::now();
            decoded += det.detect(f.image.as_ref().unwrap()).unwrap().len();
            detect += t1.elapsed().as_secs_f64();
            n += 1;
        }
    }
    let cpu = match (cpu0, thread_cpu_seconds()) {
        (Some(a), Some(b)) => format!(
            "; thread CPU {:.2} s: {:.2}x real time",
            b - a,
            seconds / (b - a)
        ),
        _ => String::new(),
    };
    // The code that ran: a whole build for AVX2 (`RUSTFLAGS="-C target-cpu=x86-64-v3"` or
    // `native`), or the portable build with its x86-64-v3 one-thread paths picked at run
    // time, or without them (README, "Building for your CPU").
    let build = if cfg!(target_feature = "avx2") {
        "AVX2 build"
    } else if tagnav_core::simd::fast_path_active() {
        "portable build, x86-64-v3 paths"
    } else {
        "portable build, baseline paths"
    };
    println!(
        "small-arena circle {seconds} s on one thread ({build}): {n} frames, sim+render {render:.2} s ({:.2} ms/frame), detect {detect:.2} s ({:.2} ms/frame, {:.2} tags/frame), {:.2}x real time (wall){cpu}",
        1e3 * render / n as f64,
        1e3 * detect / n as f64,
        decoded as f64 / n as f64,
        seconds / (render + detect),
    );
}

fn main() {
    let mut c = Criterion::default().sample_size(20).configure_from_args();
    bench(&mut c);
    c.final_summary();
    let quick = std::env::args().any(|a| a == "--test");
    // `TAGNAV_BENCH_SECONDS` sets the run's length (e.g. a few seconds under a profiler).
    let seconds = std::env::var("TAGNAV_BENCH_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(if quick { 1.0 } else { 60.0 });
    render_and_detect_on_one_thread(seconds);
}
