#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Per-tag pose and 9-tag robot pose timings (goals: < 20 us per tag, < 150 us per 9-tag
//! frame). Synthetic, seeded: 14 cm tags at 0.5-3 m, viewing angles up to 60 degrees,
//! 0.5 px corner noise, the D435 camera of the thesis on a TurtleBot 2.
//!
//! Measured 2026-12-12 on the shared 2-core CI box under load average ~15 (wall time per
//! iteration, and in brackets wall time x the CPU share `perf stat` reported, i.e. roughly
//! the CPU time): one tag 41 us (~12 us), 9-tag frame tagnav 358 us (~107 us), thesis
//! 411 us (~113 us). Re-measure on an idle machine before quoting absolute figures.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use nalgebra::{Matrix3, Point2, Vector3};
use std::f64::consts::PI;
use tagnav_core::tag_map::tag_corners;
use tagnav_core::{
    CameraModel, Detection, MappedTag, Rng, RobotConfig, Se2, Se3, TagFamilyKind, TagMap,
};
use tagnav_estimation::localizer::{Localizer, LocalizerConfig, LocalizerMethod};
use tagnav_estimation::tag_pose::estimate_tag_pose;

const SIZE: f64 = 0.14;

fn frame(ntags: usize, seed: u64) -> (TagMap, Vec<Detection>) {
    let cam = CameraModel::d435_640x480();
    let robot = RobotConfig::turtlebot2();
    let mut rng = Rng::new(seed);
    let truth = Se2::new(0.3, -0.2, 0.4);
    let mfc = truth.to_se3() * robot.base_from_camera;
    let mut tags = Vec::new();
    let mut dets = Vec::new();
    while tags.len() < ntags {
        let d = rng.range(0.5, 3.0);
        let bearing = rng.range(-0.35, 0.35);
        let elev = rng.range(-0.2, 0.2);
        let heading = truth.theta + bearing;
        let center = mfc.translation
            + Vector3::new(
                d * elev.cos() * heading.cos(),
                d * elev.cos() * heading.sin(),
                d * elev.sin(),
            );
        let normal = heading + PI + rng.range(-1.0, 1.0);
        let n = Vector3::new(normal.cos(), normal.sin(), 0.0);
        let y = Vector3::z();
        let map_from_tag = Se3::from_rt(&Matrix3::from_columns(&[y.cross(&n), y, n]), &center);
        let camera_from_tag = mfc.inverse() * map_from_tag;
        let mut corners = [Point2::origin(); 4];
        let mut ok = true;
        for (c, p) in corners.iter_mut().zip(tag_corners(SIZE)) {
            match cam.project(&camera_from_tag.transform_point(&p)) {
                Some(px) if cam.contains(&px) => {
                    *c = Point2::new(px.x + rng.gaussian(0.0, 0.5), px.y + rng.gaussian(0.0, 0.5))
                }
                _ => ok = false,
            }
        }
        if !ok {
            continue;
        }
        let id = tags.len() as u32;
        tags.push(MappedTag {
            family: TagFamilyKind::Tag36h11,
            id,
            size: SIZE,
            map_from_tag,
            position_sigma: None,
        });
        dets.push(Detection {
            family: TagFamilyKind::Tag36h11,
            id,
            hamming: 0,
            decision_margin: 50.0,
            corners,
            center: Point2::origin(),
            homography: Matrix3::identity(),
        });
    }
    (TagMap::new(tags).unwrap(), dets)
}

fn benches(c: &mut Criterion) {
    let cam = CameraModel::d435_640x480();
    let (map, dets) = frame(9, 42);
    c.bench_function("tag_pose (one tag, both branches + LM + covariance)", |b| {
        let mut i = 0;
        b.iter(|| {
            i = (i + 1) % dets.len();
            black_box(estimate_tag_pose(black_box(&dets[i]), SIZE, &cam, 0.5).unwrap())
        })
    });
    for (name, method) in [
        ("localize 9 tags (tagnav)", LocalizerMethod::Tagnav),
        ("localize 9 tags (thesis)", LocalizerMethod::Thesis),
    ] {
        let loc = Localizer::new(
            map.clone(),
            cam,
            RobotConfig::turtlebot2(),
            LocalizerConfig {
                method,
                pixel_sigma: 0.5,
                ..LocalizerConfig::default()
            },
        )
        .unwrap();
        c.bench_function(name, |b| {
            b.iter(|| black_box(loc.localize(0.0, black_box(&dets)).unwrap()))
        });
    }
}

criterion_group!(localize, benches);
criterion_main!(localize);
