//! Mapping speed on seeded synthetic runs: 80 tags, two cameras, 1k / 4.5k / 20k frames
//! (15 Hz, 0.3 m/s around a 12 x 8 m room). The detections are generated once per size,
//! outside the timing. `cargo bench -p tagnav-mapping` (one core: `taskset -c 0`).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use criterion::{criterion_group, criterion_main, Criterion};
use tagnav_mapping::synthetic::{generate, SyntheticConfig};
use tagnav_mapping::{build_map, MapperConfig};

fn mapping(c: &mut Criterion) {
    let mut group = c.benchmark_group("map");
    group.sample_size(10);
    for frames in [1000, 4500, 20000] {
        let run = generate(&SyntheticConfig {
            frames,
            ..SyntheticConfig::default()
        });
        let anchor = tagnav_core::TagMap::new(vec![*run
            .map
            .tags()
            .iter()
            .find(|t| t.id == run.observations[0].id)
            .unwrap()])
        .expect("anchor");
        let config = MapperConfig {
            planar: true,
            ..MapperConfig::default()
        };
        group.bench_function(format!("{frames}_frames_80_tags_2_cameras"), |b| {
            b.iter(|| {
                build_map(
                    &run.cameras,
                    &run.observations,
                    &run.odometry,
                    Some(&anchor),
                    &config,
                )
                .unwrap()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, mapping);
criterion_main!(benches);
