//! One timed mapping of a synthetic run per size (a quick look at the growth; the
//! benchmark is `cargo bench -p tagnav-mapping`): `cargo run --release -p tagnav-mapping
//! --example map_timing -- 1000 4500 20000`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use tagnav_mapping::compare::{aligned_map_errors, best_alignment, map_errors};
use tagnav_mapping::synthetic::{generate, SyntheticConfig};
use tagnav_mapping::{build_map, MapperConfig};

fn main() {
    let sizes: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    for frames in if sizes.is_empty() {
        vec![1000, 4500]
    } else {
        sizes
    } {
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
        .unwrap();
        let config = MapperConfig {
            planar: true,
            ..MapperConfig::default()
        };
        let t0 = std::time::Instant::now();
        let out = build_map(
            &run.cameras,
            &run.observations,
            &run.odometry,
            Some(&anchor),
            &config,
        )
        .unwrap();
        let wall = t0.elapsed().as_secs_f64();
        let mut pos: Vec<f64> = map_errors(&out.map, &run.map).iter().map(|e| e.1).collect();
        pos.sort_by(f64::total_cmp);
        let al = best_alignment(&out.map, &run.map).unwrap();
        let mut apos: Vec<f64> = aligned_map_errors(&out.map, &run.map, &al)
            .iter()
            .map(|e| e.1)
            .collect();
        apos.sort_by(f64::total_cmp);
        println!(
            "{frames} frames: {} detections, {} keyframes, {} tags, {} iterations, {:.3} s ({:.2} ms/frame), rms {:.3} px, anchored median {:.4} m max {:.4} m, aligned median {:.4} m max {:.4} m",
            run.observations.len(), out.report.keyframes, out.map.len(), out.report.iterations, wall, 1000.0 * wall / frames as f64, out.report.rms_px,
            pos[pos.len() / 2], pos[pos.len() - 1], apos[apos.len() / 2], apos[apos.len() - 1]
        );
    }
}
