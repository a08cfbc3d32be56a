//! Mapping speed on seeded synthetic runs: 80 tags, two cameras, 1k / 4.5k / 20k frames
//! (15 Hz, 0.3 m/s around a 12 x 8 m room, `synthetic::benchmark_run`). The detections are
//! generated once per size, outside the timing. `cargo bench -p tagnav-mapping` (one core:
//! `taskset -c 0`).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use criterion::{criterion_group, criterion_main, Criterion};
use tagnav_mapping::build_map;
use tagnav_mapping::synthetic::benchmark_run;

fn mapping(c: &mut Criterion) {
    let mut group = c.benchmark_group("map");
    group.sample_size(10);
    for frames in [1000, 4500, 20000] {
        let case = benchmark_run(frames).expect("the synthetic run sees tags");
        group.bench_function(format!("{frames}_frames_80_tags_2_cameras"), |b| {
            b.iter(|| {
                build_map(
                    &case.run.cameras,
                    &case.run.observations,
                    &case.run.odometry,
                    Some(&case.anchor),
                    &case.config,
                )
                .unwrap()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, mapping);
criterion_main!(benches);
