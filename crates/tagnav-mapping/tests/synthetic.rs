//! The mapper on seeded synthetic runs: accuracy against the known map, bad input.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use tagnav_core::{Se3, TagFamilyKind, TagMap, Trajectory};
use tagnav_mapping::compare::{aligned_map_errors, best_alignment, map_errors};
use tagnav_mapping::synthetic::{generate, SyntheticConfig};
use tagnav_mapping::{build_map, MapError, MapperConfig};

fn small() -> SyntheticConfig {
    SyntheticConfig {
        frames: 900,
        tags: 24,
        room_x: 6.0,
        room_y: 4.5,
        path_margin: 1.3,
        ..SyntheticConfig::default()
    }
}

fn anchor_of(truth: &TagMap, id: u32) -> TagMap {
    TagMap::new(vec![*truth.tags().iter().find(|t| t.id == id).unwrap()]).unwrap()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn max(v: &[f64]) -> f64 {
    v.iter().cloned().fold(0.0, f64::max)
}

/// Position errors (m) and rotation errors (rad) of a map, anchored and after the best
/// rigid alignment.
fn errors(map: &TagMap, truth: &TagMap) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let e = map_errors(map, truth);
    let al = best_alignment(map, truth).unwrap();
    let a = aligned_map_errors(map, truth, &al);
    (
        e.iter().map(|e| e.1).collect(),
        e.iter().map(|e| e.2).collect(),
        a.iter().map(|e| e.1).collect(),
    )
}

/// One 16 cm anchor tag fixes the map's heading only as well as its views fix its normal
/// (0.1-0.3 degrees here, seed to seed): far tags are off by that rotation, while the
/// map's shape (after the best rigid alignment) is right to about a millimetre.
#[test]
fn a_small_run_maps_within_millimetres() {
    let run = generate(&small());
    let anchor = anchor_of(&run.map, 0);
    for planar in [false, true] {
        let config = MapperConfig {
            planar,
            ..MapperConfig::default()
        };
        let out = build_map(
            &run.cameras,
            &run.observations,
            &run.odometry,
            Some(&anchor),
            &config,
        )
        .unwrap();
        let (pos, rot, aligned) = errors(&out.map, &run.map);
        eprintln!(
            "planar {planar}: {} tags, {} keyframes, {} views, {} iterations, rms {:.3} px, anchored median {:.4} max {:.4} m, aligned median {:.4} max {:.4} m, rot max {:.3} deg",
            out.map.len(),
            out.report.keyframes,
            out.report.views,
            out.report.iterations,
            out.report.rms_px,
            median(pos.clone()),
            max(&pos),
            median(aligned.clone()),
            max(&aligned),
            max(&rot).to_degrees(),
        );
        assert_eq!(out.map.len(), run.map.len(), "{:?}", out.report.rejected);
        assert!(out.report.rejected.is_empty());
        // 0.5 px noise per coordinate: 0.71 px RMS per corner
        assert!(
            (out.report.rms_px - 0.71).abs() < 0.05,
            "{}",
            out.report.rms_px
        );
        assert!(median(aligned.clone()) <= 0.005 && max(&aligned) <= 0.015);
        assert!(max(&rot) <= 1f64.to_radians(), "{rot:?}");
        // the anchor's heading error over ~5 m
        assert!(median(pos.clone()) <= 0.03 && max(&pos) <= 0.05, "{pos:?}");
        let anchor_out = out.map.get(TagFamilyKind::Tag36h11, 0).unwrap();
        assert_eq!(anchor_out.map_from_tag, anchor.tags()[0].map_from_tag);
        assert_eq!(out.report.tags.iter().filter(|t| t.fixed).count(), 1);
        assert!(out
            .report
            .tags
            .iter()
            .all(|t| t.fixed || t.position_sigma > 0.0));
        if planar {
            assert!(out
                .trajectory
                .poses
                .iter()
                .all(|p| p.value.translation.z.abs() < 1e-3));
        }
    }
}

/// Two anchors at opposite corners fix the heading: the anchored errors are millimetres.
#[test]
fn two_anchors_fix_the_heading() {
    let run = generate(&small());
    let anchor = TagMap::new(
        run.map
            .tags()
            .iter()
            .filter(|t| t.id == 0 || t.id == 12)
            .copied()
            .collect(),
    )
    .unwrap();
    let config = MapperConfig {
        planar: true,
        ..MapperConfig::default()
    };
    let out = build_map(
        &run.cameras,
        &run.observations,
        &run.odometry,
        Some(&anchor),
        &config,
    )
    .unwrap();
    let (pos, rot, _) = errors(&out.map, &run.map);
    eprintln!(
        "two anchors: median {:.4} max {:.4}",
        median(pos.clone()),
        max(&pos)
    );
    assert!(
        median(pos.clone()) <= 0.005 && max(&pos) <= 0.015,
        "{pos:?}"
    );
    assert!(max(&rot) <= 1f64.to_radians());
}

/// Without an anchor the first tag seen is the map frame: the map is the truth moved by
/// that tag's pose.
#[test]
fn without_an_anchor_the_first_tag_is_the_origin() {
    let run = generate(&small());
    let out = build_map(
        &run.cameras,
        &run.observations,
        &run.odometry,
        None,
        &MapperConfig::default(),
    )
    .unwrap();
    let first = run.observations[0].id;
    let origin = out.map.get(TagFamilyKind::Tag36h11, first).unwrap();
    assert_eq!(origin.map_from_tag, Se3::identity());
    let truth_from_origin = run
        .map
        .get(TagFamilyKind::Tag36h11, first)
        .unwrap()
        .map_from_tag;
    let (_, _, aligned) = errors(&out.map, &run.map);
    assert!(max(&aligned) <= 0.015);
    let moved = aligned_map_errors(&out.map, &run.map, &truth_from_origin);
    assert!(median(moved.iter().map(|e| e.1).collect()) <= 0.05);
}

/// A tag moved half-way through the run has views that disagree: it is rejected, named in
/// the report, and the others still map.
#[test]
fn a_moved_tag_is_rejected() {
    let run = generate(&small());
    let mut obs = run.observations.clone();
    let half = obs[obs.len() / 2].stamp;
    let mut moved = 0;
    for o in obs.iter_mut().filter(|o| o.id == 7 && o.stamp > half) {
        for c in o.corners.iter_mut() {
            c.x += 25.0;
        }
        moved += 1;
    }
    assert!(moved > 10);
    let anchor = anchor_of(&run.map, 0);
    let out = build_map(
        &run.cameras,
        &obs,
        &run.odometry,
        Some(&anchor),
        &MapperConfig::default(),
    )
    .unwrap();
    assert!(out.map.get(TagFamilyKind::Tag36h11, 7).is_none());
    let r = out.report.rejected.iter().find(|r| r.id == 7).unwrap();
    assert!(r.reason.contains("disagree"), "{}", r.reason);
    assert_eq!(out.map.len(), run.map.len() - 1);
}

#[test]
fn bad_input_is_an_error_naming_the_observation() {
    let run = generate(&small());
    let anchor = anchor_of(&run.map, 0);
    let cfg = MapperConfig::default();
    let map = |obs: &[tagnav_mapping::TagObservation],
               odom: &tagnav_mapping::OdometryPoses,
               a: &TagMap| { build_map(&run.cameras, obs, odom, Some(a), &cfg) };
    let mut obs = run.observations.clone();
    obs[10].camera = 5;
    assert!(matches!(
        map(&obs, &run.odometry, &anchor),
        Err(MapError::UnknownCamera {
            index: 10,
            camera: 5,
            cameras: 2
        })
    ));
    let mut obs = run.observations.clone();
    obs.swap(3, 200);
    assert!(matches!(
        map(&obs, &run.odometry, &anchor),
        Err(MapError::NonMonotonicStamp { index: 4, .. })
    ));
    let mut obs = run.observations.clone();
    obs[7].corners[2].y = f64::NAN;
    assert!(matches!(
        map(&obs, &run.odometry, &anchor),
        Err(MapError::NonFinite {
            index: 7,
            what: "corner"
        })
    ));
    let mut never = anchor.tags()[0];
    never.id = 500;
    let unseen = TagMap::new(vec![never]).unwrap();
    assert!(matches!(
        map(&run.observations, &run.odometry, &unseen),
        Err(MapError::AnchorNotSeen { id: 500, .. })
    ));
    assert!(matches!(
        map(&run.observations, &Trajectory::new(Vec::new()), &anchor),
        Err(MapError::NoOdometry)
    ));
}

/// An odometry gap drops the frames in it, warns, and starts a new chain segment that the
/// tags it sees place again.
#[test]
fn an_odometry_gap_is_a_warning_and_a_new_segment() {
    let run = generate(&small());
    let odom = Trajectory::new(
        run.odometry
            .poses
            .iter()
            .filter(|p| !(20.0..22.0).contains(&p.stamp))
            .copied()
            .collect(),
    );
    let anchor = anchor_of(&run.map, 0);
    let out = build_map(
        &run.cameras,
        &run.observations,
        &odom,
        Some(&anchor),
        &MapperConfig::default(),
    )
    .unwrap();
    assert_eq!(out.report.segments, 2);
    assert!(
        out.report.frames_dropped >= 25,
        "{}",
        out.report.frames_dropped
    );
    assert!(
        out.report
            .warnings
            .iter()
            .any(|w| w.contains("odometry gap")),
        "{:?}",
        out.report.warnings
    );
    let (_, _, aligned) = errors(&out.map, &run.map);
    assert!(max(&aligned) <= 0.015);
}

/// Wheel odometry whose heading drifts 1.7 degrees a metre (unequal wheel radii), eight
/// tags in the room: the mapper estimates the drift with the map (`odometry_calibration`),
/// and the map's shape is clearly better than with the drift taken as noise.
#[test]
fn a_systematic_heading_drift_is_calibrated() {
    let bias = 0.03;
    let run = generate(&SyntheticConfig {
        odom_yaw_per_m: bias,
        tags: 8,
        ..small()
    });
    let anchor = anchor_of(&run.map, 0);
    let mut shape = Vec::new();
    for calibrate in [true, false] {
        let config = MapperConfig {
            planar: true,
            odometry_calibration: calibrate,
            ..MapperConfig::default()
        };
        let out = build_map(
            &run.cameras,
            &run.observations,
            &run.odometry,
            Some(&anchor),
            &config,
        )
        .unwrap();
        let (_, _, aligned) = errors(&out.map, &run.map);
        eprintln!(
            "calibrate {calibrate}: {:?}, aligned median {:.4} max {:.4} m",
            out.report.odometry_calibration,
            median(aligned.clone()),
            max(&aligned)
        );
        if calibrate {
            let c = out.report.odometry_calibration.unwrap();
            assert!((c[1] - bias).abs() < 0.004, "{c:?}");
            assert!(median(aligned.clone()) <= 0.005 && max(&aligned) <= 0.015);
        } else {
            assert!(out.report.odometry_calibration.is_none());
        }
        shape.push(median(aligned));
    }
    assert!(shape[0] < 0.8 * shape[1], "{shape:?}");
}

/// A surveyed map with errors of centimetres (seeded) as the prior, no anchor: the solve
/// corrects each tag toward the truth (the frame is the survey's, so the errors left are
/// the survey's mean offset and turn, spread over all tags, plus the mapping's own).
#[test]
fn a_prior_map_is_corrected_toward_the_truth() {
    let run = generate(&small());
    let mut rng = tagnav_core::Rng::new(11);
    let survey = TagMap::new(
        run.map
            .tags()
            .iter()
            .map(|t| {
                let mut s = *t;
                let d = Se3::from_xyz_rpy(
                    rng.gaussian(0.0, 0.03),
                    rng.gaussian(0.0, 0.03),
                    rng.gaussian(0.0, 0.03),
                    rng.gaussian(0.0, 0.03),
                    rng.gaussian(0.0, 0.03),
                    rng.gaussian(0.0, 0.03),
                );
                s.map_from_tag = s.map_from_tag * d;
                s.position_sigma = Some(0.05);
                s
            })
            .collect(),
    )
    .unwrap();
    let before: Vec<f64> = map_errors(&survey, &run.map).iter().map(|e| e.1).collect();
    let config = MapperConfig {
        planar: true,
        ..MapperConfig::default()
    };
    let out = tagnav_mapping::build_map_with_prior(
        &run.cameras,
        &run.observations,
        &run.odometry,
        None,
        Some(&survey),
        &config,
    )
    .unwrap();
    assert_eq!(out.map.len(), run.map.len(), "{:?}", out.report.rejected);
    assert!(out.report.tags.iter().all(|t| !t.fixed));
    let after: Vec<f64> = map_errors(&out.map, &run.map).iter().map(|e| e.1).collect();
    let (_, _, aligned) = errors(&out.map, &run.map);
    eprintln!(
        "survey median {:.4} max {:.4} m; refined median {:.4} max {:.4} m, aligned median {:.4} m",
        median(before.clone()),
        max(&before),
        median(after.clone()),
        max(&after),
        median(aligned.clone())
    );
    assert!(median(after.clone()) < 0.5 * median(before.clone()));
    assert!(max(&after) < 0.5 * max(&before));
    assert!(median(aligned) <= 0.005);
}

/// Wheel encoders' random walk (3 mm/sqrt(m) per wheel, as the simulator's: ~18 mrad of
/// heading per sqrt(m), 4 mrad over 5 cm) is large between frames. Views joined to an
/// earlier keyframe through that odometry reproject a pixel off whatever the solve does;
/// with every moving frame a pose the residuals are the corner noise (0.1 px per
/// coordinate: 0.14 px RMS per corner) and the shape is right to millimetres.
#[test]
fn encoder_random_walk_leaves_the_residuals_at_the_corner_noise() {
    let run = generate(&SyntheticConfig {
        pixel_noise: 0.1,
        odom_walk: 0.003,
        cameras: 1,
        ..small()
    });
    let anchor = anchor_of(&run.map, 0);
    let config = MapperConfig {
        planar: true,
        ..MapperConfig::default()
    };
    let out = build_map(
        &run.cameras,
        &run.observations,
        &run.odometry,
        Some(&anchor),
        &config,
    )
    .unwrap();
    let (_, _, aligned) = errors(&out.map, &run.map);
    eprintln!(
        "{} keyframes, {} views, rms {:.3} px, aligned median {:.4} max {:.4} m",
        out.report.keyframes,
        out.report.views,
        out.report.rms_px,
        median(aligned.clone()),
        max(&aligned)
    );
    assert_eq!(out.map.len(), run.map.len(), "{:?}", out.report.rejected);
    assert!(out.report.rms_px < 0.2, "{}", out.report.rms_px);
    assert!(median(aligned.clone()) <= 0.003 && max(&aligned) <= 0.01);
}
