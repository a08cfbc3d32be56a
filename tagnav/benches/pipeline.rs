#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! One pipeline tick (sim -> vision -> estimation -> planning) in the small arena, circle
//! drive: a camera tick (physics step + render + detect + both localizers and filters) and
//! a plain physics tick (odometry only), rendered and geometric camera.

use criterion::{criterion_group, criterion_main, Criterion};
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

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
