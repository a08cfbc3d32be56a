#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! One DWA step with a 360-beam scan (aim: under 1 ms), and one full planner tick (grid
//! update from the scan, replanning, DWA), on the scan `tagnav bench` uses
//! (`tagnav::figures::cluttered_scan`: a box with a post, many points within reach).

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{Matrix3, Point2};
use std::hint::black_box;
use tagnav::figures::cluttered_scan;
use tagnav_core::{Belief, Footprint, LocalizationStatus, MotionLimits, Se2, VelocityCommand};
use tagnav_planning::shape::scan_points;
use tagnav_planning::{Dwa, DwaConfig, Planner};

fn bench(c: &mut Criterion) {
    let config = DwaConfig::new(MotionLimits::burger(), Footprint::burger());
    let scan = cluttered_scan();
    let points = scan_points(&scan);
    assert_eq!(points.len(), 360);
    let mut dwa = Dwa::new(config).unwrap();
    let current = VelocityCommand::new(0.15, 0.3);
    c.bench_function("dwa_evaluate_360_beams", |b| {
        b.iter(|| {
            let goal = Point2::new(2.0, 1.0);
            let choice = dwa.evaluate(black_box(current), 0.1, black_box(&points), goal);
            black_box(choice.best.command)
        })
    });
    let mut planner = Dwa::new(config).unwrap();
    let mut t = 0.0;
    c.bench_function("dwa_tick_grid_and_plan", |b| {
        b.iter(|| {
            t += 0.1;
            let mut s = scan.clone();
            s.stamp = t;
            let belief = Belief {
                stamp: t,
                map_from_base: Se2::new(0.0, 0.0, 0.0),
                covariance: Matrix3::identity() * 1e-4,
                status: LocalizationStatus::Localized,
            };
            black_box(planner.command(&belief, &s, Point2::new(3.0, 2.0)))
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
