#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Writes a few frames of a world as PGM files: `cargo run -p tagnav-sim --example snap -- WORLD SECONDS OUT_PREFIX [DRIVER]`.
use std::io::Write;
use tagnav_sim::{driver_by_name, SimConfig, Simulator, World};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let world = World::builtin(args.get(1).map(String::as_str).unwrap_or("small-arena")).unwrap();
    let secs: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1.0);
    let out = args.get(3).cloned().unwrap_or("/tmp/snap".into());
    let driver = args.get(4).cloned().unwrap_or("circle".into());
    let mut d = driver_by_name(&driver, &world, 1).unwrap();
    let mut sim = Simulator::new(world, SimConfig::default()).unwrap();
    let mut k = 0;
    let mut last = None;
    while sim.time() < secs {
        let c = d.command(sim.time(), &sim.truth());
        let t = sim.step(c).unwrap();
        if let Some(f) = t.frame {
            last = Some(f);
            k += 1;
        }
    }
    let f = last.unwrap();
    let img = f.image.unwrap();
    let mut file = std::fs::File::create(format!("{out}.pgm")).unwrap();
    write!(file, "P5\n{} {}\n255\n", img.width(), img.height()).unwrap();
    file.write_all(img.data()).unwrap();
    println!(
        "{k} frames; last at {:.3} truth {:?} exposure {:.4}",
        f.stamp, f.truth, f.exposure
    );
}
