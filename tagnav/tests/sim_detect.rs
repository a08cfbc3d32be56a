#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! The simulator's rendered frames against the real detector: in small-arena frames of the
//! circle drive, every tag wholly in view within 2 m is decoded, with corners within 0.5 px
//! of the camera model's projection of the frame's true pose.
//!
//! The rate of render + detect is measured by `cargo bench -p tagnav --bench pipeline`.

use tagnav_core::Detection;
use tagnav_sim::{driver_by_name, SimConfig, Simulator, World};
use tagnav_vision::{Detector, DetectorConfig};

/// Largest tag distance (m) at which every tag must be decoded.
const MAX_RANGE: f64 = 2.0;
/// Largest corner error (px) against the projected truth.
const MAX_CORNER_ERROR_PX: f64 = 0.5;

#[test]
fn detector_decodes_every_tag_in_view_with_corners_at_the_projected_truth() {
    let world = World::builtin("small-arena").unwrap();
    let mut driver = driver_by_name("circle", &world, 1).unwrap();
    // One frame every 0.3 s (every 9th of the 30 Hz stream) to keep the test fast.
    let cfg = SimConfig {
        camera_hz: 10.0 / 3.0,
        ..SimConfig::default()
    };
    let mut sim = Simulator::new(world, cfg).unwrap();
    let mut det = Detector::new(DetectorConfig {
        refine_corners: true,
        ..DetectorConfig::default()
    })
    .unwrap();
    let mut plain = Detector::new(DetectorConfig {
        refine_corners: false,
        ..DetectorConfig::default()
    })
    .unwrap();
    let (mut errors, mut plain_errors) = (Vec::new(), Vec::new());
    let camera = *sim.camera_model();
    let base_from_camera = sim.robot().config.base_from_camera;
    let (mut frames, mut expected, mut worst) = (0usize, 0usize, 0.0f64);
    // One full circle (9.4 s).
    while sim.time() < 9.5 {
        let c = driver.command(sim.time(), &sim.truth());
        let tick = sim.step(c).unwrap();
        let Some(frame) = tick.frame else { continue };
        frames += 1;
        let image = frame.image.as_ref().unwrap();
        let found: Vec<Detection> = det.detect(image).unwrap();
        let found_plain: Vec<Detection> = plain.detect(image).unwrap();
        let map_from_camera = frame.truth.to_se3() * base_from_camera;
        for tag in sim.true_tags() {
            let dist = (tag.map_from_tag.translation - map_from_camera.translation).norm();
            let Some(truth) =
                tagnav_sim::geometric::visible_corners(sim.world(), tag, &camera, &map_from_camera)
            else {
                continue;
            };
            if dist > MAX_RANGE {
                continue;
            }
            expected += 1;
            let d = found.iter().find(|d| d.id == tag.id).unwrap_or_else(|| {
                panic!(
                    "t = {:.2}: tag {} at {dist:.2} m not decoded",
                    frame.stamp, tag.id
                )
            });
            let p = found_plain.iter().find(|p| p.id == tag.id);
            for (k, t) in truth.iter().enumerate() {
                let e = (d.corners[k] - t).norm();
                errors.push(e);
                if let Some(p) = p {
                    plain_errors.push((p.corners[k] - t).norm());
                }
                worst = worst.max(e);
                assert!(
                    e < MAX_CORNER_ERROR_PX,
                    "t = {:.2}: tag {} corner {k} off by {e:.3} px",
                    frame.stamp,
                    tag.id
                );
            }
        }
        // Nothing decoded that is not there.
        for d in &found {
            assert!(
                sim.true_tags().iter().any(|t| t.id == d.id),
                "spurious id {}",
                d.id
            );
        }
    }
    assert!(
        expected >= 25,
        "only {expected} tags in view in {frames} frames"
    );
    println!("{frames} frames, {expected} tags in view decoded; worst corner error {worst:.3} px");
    let stats = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        (v[v.len() / 2], v[v.len() * 95 / 100])
    };
    let (m, p95) = stats(&mut errors);
    let (pm, pp95) = stats(&mut plain_errors);
    println!(
        "corner error with the corner fit: median {m:.3} p95 {p95:.3} px; \
         without: median {pm:.3} p95 {pp95:.3} px"
    );
}
