//! One DWA step with a 360-beam scan (aim: under 1 ms), and one full planner tick (grid
//! update from the scan, replanning, DWA) for reference.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{Matrix3, Point2};
use std::hint::black_box;
use tagnav_core::{
    Belief, Footprint, LaserScan, LocalizationStatus, MotionLimits, Se2, VelocityCommand,
};
use tagnav_planning::shape::scan_points;
use tagnav_planning::{Dwa, DwaConfig, Planner};

/// A 360-beam scan from inside a 1.2 m x 1.0 m box with a post 0.35 m ahead-left: many
/// points within the rollouts' reach, the expensive case.
fn cluttered_scan() -> LaserScan {
    let inc = 2.0 * std::f64::consts::PI / 360.0;
    let ranges = (0..360)
        .map(|i| {
            let a = inc * i as f64;
            let (c, s) = (a.cos(), a.sin());
            let mut r = f64::INFINITY;
            // box walls x = +-0.6, y = +-0.5
            if c.abs() > 1e-9 {
                r = r.min(0.6 / c.abs());
            }
            if s.abs() > 1e-9 {
                r = r.min(0.5 / s.abs());
            }
            // post: disc radius 0.05 at (0.35, 0.15)
            let (px, py, pr) = (0.35, 0.15, 0.05);
            let b = c * px + s * py;
            let disc = b * b - (px * px + py * py - pr * pr);
            if disc >= 0.0 && b - disc.sqrt() > 0.0 {
                r = r.min(b - disc.sqrt());
            }
            (0.12..=3.5).contains(&r).then_some(r)
        })
        .collect();
    LaserScan {
        stamp: 0.0,
        angle_min: 0.0,
        angle_increment: inc,
        range_min: 0.12,
        range_max: 3.5,
        ranges,
    }
}

fn bench(c: &mut Criterion) {
    let config = DwaConfig::new(MotionLimits::burger(), Footprint::burger());
    let scan = cluttered_scan();
    let points = scan_points(&scan);
    assert_eq!(points.len(), 360);
    let mut dwa = Dwa::new(config).unwrap();
    let current = VelocityCommand::new(0.15, 0.3);
    c.bench_function("dwa_evaluate_360_beams", |b| {
        b.iter(|| {
            let choice = dwa.evaluate(
                black_box(current),
                0.1,
                black_box(&points),
                Point2::new(2.0, 1.0),
            );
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
