//! One timed mapping of the benchmark's synthetic run per size (a quick look at the growth
//! and where the time goes; the benchmark is `cargo bench -p tagnav-mapping`):
//! `cargo run --release -p tagnav-mapping --example map_timing -- 1000 4500 20000`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use tagnav_mapping::build_map;
use tagnav_mapping::compare::{aligned_map_errors, best_alignment, map_errors};
use tagnav_mapping::synthetic::benchmark_run;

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
        let case = benchmark_run(frames).expect("the synthetic run sees tags");
        let run = &case.run;
        let t0 = std::time::Instant::now();
        let out = build_map(
            &run.cameras,
            &run.observations,
            &run.odometry,
            Some(&case.anchor),
            &case.config,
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
        let s = &out.report.stage_seconds;
        for r in out.report.rejected.iter().take(3) {
            eprintln!("rejected {} {}", r.id, r.reason);
        }
        println!(
            "{frames} frames: {} detections, {} keyframes, {} tags, {} iterations, {:.3} s ({:.2} ms/frame; keyframes {:.3} s, initialization {:.3} s, solves {:.3} s, branch re-check {:.3} s, covariances {:.3} s), rms {:.3} px, anchored median {:.4} m max {:.4} m, aligned median {:.4} m max {:.4} m",
            run.observations.len(), out.report.keyframes, out.map.len(), out.report.iterations, wall, 1000.0 * wall / frames as f64,
            s.keyframes, s.initialization, s.solves, s.recheck, s.covariances, out.report.rms_px,
            pos[pos.len() / 2], pos[pos.len() - 1], apos[apos.len() / 2], apos[apos.len() - 1]
        );
    }
}
