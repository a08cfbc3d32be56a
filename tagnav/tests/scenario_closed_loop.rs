#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Seeded closed-loop scenarios through the whole pipeline (renderer, detector, both
//! localizers and filters): the small-arena circle of the thesis, short.

use tagnav::scenarios::{run_sim, write_sim_outputs, SimSpec};
use tagnav_sim::CameraKind;

fn ekf_rmse(m: &tagnav::scenarios::Metrics, method: &str) -> f64 {
    m.methods[method].ekf.unwrap().rmse_pos_m
}

#[test]
fn small_arena_circle_rendered_tagnav_beats_thesis() {
    let spec = SimSpec {
        seed: 3,
        ..SimSpec::new("small-arena", "circle", 4.0)
    };
    let run = run_sim(&spec, |_| Ok(())).unwrap();
    let m = &run.metrics;
    println!("{}", tagnav::scenarios::metrics_table(m));
    assert_eq!(m.camera, "rendered");
    // The small arena is built so that a tag is in view in (nearly) every frame.
    assert!(m.frames >= 115, "{} frames", m.frames);
    assert!(
        m.frames_with_tags as f64 >= 0.9 * m.frames as f64,
        "{} of {} frames with tags",
        m.frames_with_tags,
        m.frames
    );
    // On the same frames, tagnav's tag-only poses are better than the thesis method's, and
    // its filter's worst error is smaller. (Over a few seconds with the simulator's good
    // odometry the thesis's heavily smoothed filter reaches a similar RMSE; over 60 s
    // tagnav's is lower: see the measurements in the report, not asserted here.)
    let tag = |name: &str| m.methods[name].tag_only.unwrap();
    let ekf = |name: &str| m.methods[name].ekf.unwrap();
    assert!(
        tag("tagnav").rmse_pos_m < tag("thesis").rmse_pos_m,
        "tag-only: tagnav {:?}, thesis {:?}",
        tag("tagnav"),
        tag("thesis")
    );
    assert!(
        ekf("tagnav").max_pos_m < ekf("thesis").max_pos_m,
        "ekf worst: tagnav {:?}, thesis {:?}",
        ekf("tagnav"),
        ekf("thesis")
    );
    // The target for the small arena: 1 cm.
    assert!(ekf_rmse(m, "tagnav") < 0.01, "{:?}", ekf("tagnav"));
    // Far below the thesis's own real-robot figure (5.34 cm total average error).
    let mae = m.methods["tagnav"].ekf.unwrap().mae_xy_mean_m;
    assert!(mae < 0.0534, "tagnav mae_xy_mean {mae}");
    // Both filters localized from the first frames, no prior given.
    for r in m.robustness.values() {
        assert!(r.first_fix_s.unwrap() < 1.0, "{r:?}");
    }
}

#[test]
fn same_seed_same_figures_and_files_are_written() {
    let spec = SimSpec {
        seed: 5,
        camera: CameraKind::Geometric,
        ..SimSpec::new("small-arena", "circle", 4.0)
    };
    let a = run_sim(&spec, |_| Ok(())).unwrap();
    let b = run_sim(&spec, |_| Ok(())).unwrap();
    assert_eq!(a.metrics.methods, b.metrics.methods);
    assert_eq!(a.metrics.odometry, b.metrics.odometry);
    let tagnav = ekf_rmse(&a.metrics, "tagnav");
    let thesis = ekf_rmse(&a.metrics, "thesis");
    assert!(
        tagnav < thesis,
        "geometric: tagnav {tagnav}, thesis {thesis}"
    );

    let dir = std::env::temp_dir().join(format!("tagnav-scenario-{}", std::process::id()));
    let files = write_sim_outputs(&a, &dir).unwrap();
    for name in [
        "ground_truth.tum",
        "odometry.tum",
        "thesis_tag_only.tum",
        "thesis_ekf.tum",
        "tagnav_tag_only.tum",
        "tagnav_ekf.tum",
        "metrics.json",
        "xy.png",
        "xy.svg",
        "pose_time.png",
        "error_time.svg",
    ] {
        assert!(files.contains(&dir.join(name)), "{name} missing");
    }
    // metrics.json has the shape.
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap();
    for key in [
        "world",
        "seed",
        "duration_s",
        "wall_s",
        "frames",
        "frames_with_tags",
        "camera",
        "odometry",
    ] {
        assert!(v.get(key).is_some(), "metrics.json lacks {key}");
    }
    for method in ["thesis", "tagnav"] {
        for kind in ["tag_only", "ekf"] {
            let e = &v["methods"][method][kind];
            for key in [
                "n",
                "rmse_x_m",
                "rmse_y_m",
                "rmse_pos_m",
                "rmse_yaw_deg",
                "mae_x_m",
                "mae_y_m",
                "mae_xy_mean_m",
                "max_pos_m",
            ] {
                assert!(e.get(key).is_some(), "{method}.{kind} lacks {key}");
            }
        }
    }
    // The TUM files give the same figure through the evo-compatible evaluation.
    let gt = tagnav_io::read_tum(&dir.join("ground_truth.tum"))
        .unwrap()
        .to_pairs();
    let est = tagnav_io::read_tum(&dir.join("tagnav_ekf.tum"))
        .unwrap()
        .to_pairs();
    let r = tagnav::eval::ape(&gt, &est, tagnav::eval::ApeOptions::default()).unwrap();
    assert!(
        (r.stats.rmse - tagnav).abs() < 1e-6,
        "{} vs {tagnav}",
        r.stats.rmse
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `SimPipeline::run_driver` (detection of frame k beside the simulation of the steps to
/// frame k + 1) gives exactly what the plain tick loop gives, false-tags fault included
/// (its injected detections take the same path).
#[test]
fn overlapped_driver_run_equals_the_tick_loop() {
    use tagnav::pipeline::{Commander, SimPipeline};
    use tagnav_sim::{driver_by_name, Fault, SimConfig, Simulator, World};
    let world = World::builtin("small-arena").unwrap();
    let config = SimConfig {
        seed: 5,
        faults: vec![Fault::FalseTags],
        ..SimConfig::default()
    };
    let end_s = 2.0;
    let new_pipeline =
        || SimPipeline::new(Simulator::new(world.clone(), config.clone()).unwrap()).unwrap();
    // The plain loop.
    let mut plain = new_pipeline();
    let mut driver = driver_by_name("circle", &world, 5).unwrap();
    let mut commander = Commander::Driver(driver.as_mut());
    let mut plain_ticks = Vec::new();
    while plain.sim.time() + 1e-9 < end_s {
        plain_ticks.push(plain.tick(&mut commander).unwrap());
    }
    // The overlapped run.
    let mut overlapped = new_pipeline();
    let mut driver = driver_by_name("circle", &world, 5).unwrap();
    let mut ticks = Vec::new();
    overlapped
        .run_driver::<tagnav::pipeline::PipelineError>(driver.as_mut(), end_s, |view| {
            ticks.push(view.tick.clone());
            Ok(())
        })
        .unwrap();
    assert_eq!(ticks.len(), plain_ticks.len());
    assert!(ticks == plain_ticks, "the simulator's ticks differ");
    let (a, b) = (&plain.log, &overlapped.log);
    assert!(a.frames > 50, "{} frames", a.frames);
    assert_eq!(
        (a.frames, a.frames_with_tags),
        (b.frames, b.frames_with_tags)
    );
    assert_eq!(a.truth, b.truth);
    assert_eq!(a.odometry, b.odometry);
    for (ma, mb) in a.methods.iter().zip(&b.methods) {
        assert!(!ma.tag_only.is_empty());
        assert_eq!(ma.tag_only, mb.tag_only);
        assert_eq!(ma.ekf, mb.ekf);
        assert_eq!(ma.status, mb.status);
        assert_eq!(
            (ma.rejected, ma.reinitialized),
            (mb.rejected, mb.reinitialized)
        );
    }
}
