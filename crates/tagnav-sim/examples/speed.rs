#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Times a small-arena circle run: `cargo run --release -p tagnav-sim --example speed -- SECONDS THREADS`.
use tagnav_sim::{driver_by_name, SimConfig, Simulator, World};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let secs: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(10.0);
    let threads: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let world = World::builtin("small-arena").unwrap();
    let mut d = driver_by_name("circle", &world, 1).unwrap();
    let mut cfg = SimConfig::default();
    cfg.sensor.threads = threads;
    if let Some(ss) = args.get(3).and_then(|s| s.parse().ok()) {
        cfg.sensor.edge_supersampling = ss;
    }
    if args.get(4).is_some() {
        cfg.sensor.blur = false;
    }
    let mut sim = Simulator::new(world, cfg).unwrap();
    let t0 = std::time::Instant::now();
    let mut frames = 0;
    while sim.time() < secs {
        let c = d.command(sim.time(), &sim.truth());
        if sim.step(c).unwrap().frame.is_some() {
            frames += 1;
        }
    }
    let el = t0.elapsed().as_secs_f64();
    println!(
        "{frames} frames in {el:.2} s: {:.2} ms/frame, {:.1}x real time",
        1e3 * el / frames as f64,
        secs / el
    );
}
