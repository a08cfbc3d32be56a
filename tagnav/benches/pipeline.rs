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
use tagnav_sim::{driver_by_name, CameraKind, SimConfig, Simulator, World};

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
/// thread only (`tagnav::figures::render_and_detect_one_thread`, a row of `tagnav bench`).
fn render_and_detect_on_one_thread(seconds: f64) {
    let cpu0 = thread_cpu_seconds();
    let run = tagnav::figures::render_and_detect_one_thread(seconds).unwrap();
    let cpu = match (cpu0, thread_cpu_seconds()) {
        (Some(a), Some(b)) => format!(
            "; thread CPU {:.2} s: {:.2}x real time",
            b - a,
            seconds / (b - a)
        ),
        _ => String::new(),
    };
    let n = run.frames as f64;
    println!(
        "small-arena circle {seconds} s on one thread ({}): {} frames, sim+render {:.2} s ({:.2} ms/frame), detect {:.2} s ({:.2} ms/frame, {:.2} tags/frame), {:.2}x real time (wall){cpu}",
        tagnav::figures::build_name(),
        run.frames,
        run.render_s,
        1e3 * run.render_s / n,
        run.detect_s,
        1e3 * run.detect_s / n,
        run.tags as f64 / n,
        run.real_time_factor(),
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
