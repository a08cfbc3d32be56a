#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Estimator costs on the seeded inputs `tagnav bench` uses (`tagnav::figures`): one tag's
//! pose, the robot pose from a 9-tag frame (both methods), and the EKF's predict + update in
//! steady state (100 Hz odometry, a measurement between every two readings) and with the
//! measurement 100 ms late (10 odometry intervals replayed).
//!
//! `TAGNAV_EKF_ITERS=n` runs `n` in-order predict + update steps and exits, for counting
//! instructions under `valgrind --tool=callgrind` (a figure the machine's load does not
//! move); otherwise the criterion benchmarks.

use criterion::{criterion_group, BatchSize, Criterion};
use std::hint::black_box;
use tagnav::figures::{tag_frame, CircleFeed, ODOMETRY_DT_S, TAG_SIZE_M};
use tagnav_core::{CameraModel, RobotConfig};
use tagnav_estimation::ekf::{Ekf, EkfConfig};
use tagnav_estimation::localizer::{Localizer, LocalizerConfig, LocalizerMethod};
use tagnav_estimation::tag_pose::estimate_tag_pose;

/// Seed of every synthetic input here.
const SEED: u64 = 1;
/// Where within an odometry interval a measurement is stamped (fraction of the period).
const MEASUREMENT_PHASE: f64 = 0.4;

fn poses(c: &mut Criterion) {
    let cam = CameraModel::d435_640x480();
    let (map, dets) = tag_frame(9, SEED).expect("a 9-tag frame");
    c.bench_function("tag pose (one tag)", |b| {
        b.iter(|| black_box(estimate_tag_pose(black_box(&dets[0]), TAG_SIZE_M, &cam, 0.5).unwrap()))
    });
    for (name, method) in [
        ("localize 9 tags (tagnav)", LocalizerMethod::Tagnav),
        ("localize 9 tags (thesis)", LocalizerMethod::Thesis),
    ] {
        let config = LocalizerConfig {
            method,
            pixel_sigma: 0.5,
            ..LocalizerConfig::default()
        };
        let loc = Localizer::new(map.clone(), cam, RobotConfig::turtlebot2(), config).unwrap();
        c.bench_function(name, |b| {
            b.iter(|| black_box(loc.localize(0.0, black_box(&dets)).unwrap()))
        });
    }
}

/// A filter after 3 s of the feed.
fn warmed_up(feed: &mut CircleFeed) -> Ekf {
    let mut ekf = Ekf::new(EkfConfig::default(), feed.robot).unwrap();
    for _ in 0..300 {
        let o = feed.odometry();
        ekf.predict(&o).unwrap();
        ekf.update(&feed.measurement(o.stamp + MEASUREMENT_PHASE * ODOMETRY_DT_S))
            .unwrap();
    }
    ekf
}

/// Times predict + update with each measurement stamped `lag` s before the reading it
/// arrives with; the inputs are made, and the measurement dropped, outside the timing.
fn bench_predict_update(c: &mut Criterion, name: &str, lag: f64) -> Ekf {
    let mut feed = CircleFeed::new(SEED);
    let mut ekf = warmed_up(&mut feed);
    c.bench_function(name, |b| {
        b.iter_batched(
            || {
                let o = feed.odometry();
                let m = feed.measurement(o.stamp - lag + MEASUREMENT_PHASE * ODOMETRY_DT_S);
                (o, m)
            },
            |(o, m)| {
                ekf.predict(&o).unwrap();
                let out = ekf.update(&m).unwrap();
                (m, out)
            },
            BatchSize::SmallInput,
        )
    });
    ekf
}

fn filter(c: &mut Criterion) {
    let ekf = bench_predict_update(c, "ekf predict + update (in order)", 0.0);
    let s = ekf.stats();
    assert!(s.rejected * 20 < s.accepted, "{s:?}");
    let mut feed = CircleFeed::new(SEED);
    let mut ekf = warmed_up(&mut feed);
    c.bench_function("ekf predict only", |b| {
        b.iter_batched(
            || feed.odometry(),
            |o| ekf.predict(&o).unwrap(),
            BatchSize::SmallInput,
        )
    });
    bench_predict_update(c, "ekf predict + update 100 ms late (replay)", 0.1);
}

criterion_group!(benches, poses, filter);

fn main() {
    if let Some(n) = std::env::var("TAGNAV_EKF_ITERS")
        .ok()
        .and_then(|s| s.parse::<u64>().ok())
    {
        let mut feed = CircleFeed::new(SEED);
        let mut ekf = warmed_up(&mut feed);
        for _ in 0..n {
            let o = feed.odometry();
            ekf.predict(black_box(&o)).unwrap();
            let m = feed.measurement(o.stamp + MEASUREMENT_PHASE * ODOMETRY_DT_S);
            black_box(ekf.update(black_box(&m)).unwrap());
        }
        println!("{:?}", ekf.stats());
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
