//! The map refined while localizing (`--refine-map`): on the same frames, a run whose map
//! is off from the true tags ends with a refined map closer to them and localizes better
//! than the run on the given map; a tag moved by 30 cm is flagged, and no other.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use tagnav::pipeline::{EstimatorConfig, MethodSpec, PipelineError, SimPipeline};
use tagnav::scenarios::{run_sim, SimSpec};
use tagnav_core::TagMap;
use tagnav_mapping::RefinerConfig;
use tagnav_sim::{
    driver_by_name, CameraKind, ErrorProfile, Fault, FaultParams, SimConfig, Simulator, World,
};

/// Simulated seconds: two refinements (at 10 s and 20 s of data).
const SECONDS: f64 = 25.0;

/// The home-made profile's map survey errors alone (the tags off by centimetres and
/// degrees), nothing else.
fn survey_errors_only() -> ErrorProfile {
    ErrorProfile {
        map: ErrorProfile::home_made().map,
        ..ErrorProfile::ideal()
    }
}

#[test]
fn refining_a_perturbed_map_lowers_tag_and_localization_errors() {
    let spec = SimSpec {
        seed: 2,
        camera: CameraKind::Geometric,
        errors: ("survey".to_string(), survey_errors_only()),
        ..SimSpec::new("small-arena", "circle", SECONDS)
    };
    let given = run_sim(&spec, |_| Ok(())).unwrap();
    let refined = run_sim(
        &SimSpec {
            refine_map: Some(RefinerConfig::default()),
            ..spec.clone()
        },
        |_| Ok(()),
    )
    .unwrap();
    // the same frames: the simulator does not depend on the estimator
    assert_eq!(given.metrics.frames, refined.metrics.frames);
    assert_eq!(given.log.truth.to_vec(), refined.log.truth.to_vec());
    assert!(given.metrics.map_refinement.is_empty());
    let r = refined.metrics.map_refinement.get("tagnav").unwrap();
    println!("{r}");
    assert!(r.summary.solves >= 2, "{r:?}");
    assert_eq!(r.summary.failures, 0, "{r:?}");
    let (before, after) = (r.given_map_error.unwrap(), r.refined_map_error.unwrap());
    assert_eq!(before.tags, after.tags);
    assert!(before.tags >= 6, "{before:?}");
    assert!(
        after.median_position_m < 0.5 * before.median_position_m,
        "refined {after:?}, given {before:?}"
    );
    assert!(
        after.max_position_m < before.max_position_m,
        "{after:?} {before:?}"
    );
    assert!(r.summary.moved.is_empty(), "{r:?}");
    let mae =
        |m: &tagnav::scenarios::Metrics| m.methods["tagnav"].ekf.as_ref().unwrap().mae_xy_mean_m;
    let (a, b) = (mae(&given.metrics), mae(&refined.metrics));
    println!(
        "tagnav EKF MAE: given map {:.2} cm, refined {:.2} cm",
        100.0 * a,
        100.0 * b
    );
    assert!(b < a, "refined {b} m, given {a} m");
    // the thesis method does not refine: its figures are the same
    assert_eq!(
        given.metrics.methods["thesis"],
        refined.metrics.methods["thesis"]
    );
}

#[test]
fn a_tag_moved_by_30_cm_is_flagged_and_no_other() {
    let world = World::builtin("small-arena").unwrap();
    let config = SimConfig {
        seed: 3,
        camera: CameraKind::Geometric,
        faults: vec![Fault::MovedTag],
        fault_params: FaultParams {
            moved_tag_index: 2,
            moved_tag_shift: 0.30,
            moved_tag_twist: 0.0,
            ..FaultParams::default()
        },
        ..SimConfig::default()
    };
    let sim = Simulator::new(world.clone(), config).unwrap();
    let moved = sim.true_tags()[2];
    let methods = EstimatorConfig {
        methods: vec![MethodSpec {
            map_refiner: Some(RefinerConfig::default()),
            ..MethodSpec::tagnav()
        }],
        odometry_only: false,
    };
    let mut pipeline = SimPipeline::with_config(sim, &methods).unwrap();
    let mut driver = driver_by_name("circle", &world, 3).unwrap();
    pipeline
        .run_driver(driver.as_mut(), SECONDS, |_| Ok::<(), PipelineError>(()))
        .unwrap();
    let refinements = pipeline.estimator.refinements();
    let (_, refiner) = refinements.first().unwrap();
    let summary = refiner.summary();
    println!("{summary:?}");
    assert_eq!(
        summary.moved,
        vec![format!("{} {}", moved.family, moved.id)],
        "{summary:?}"
    );
    // the refined map has the tag where it now is
    let last = refiner.last().unwrap();
    let at = last.map.get(moved.family, moved.id).unwrap();
    let off = (at.map_from_tag.translation - moved.map_from_tag.translation).norm();
    assert!(off < 0.03, "moved tag refined {off} m from where it is");
    let flagged = last.tags.iter().find(|t| t.moved).unwrap();
    assert!(flagged.position_change_m > 0.25, "{flagged:?}");
    let _: &TagMap = refiner.prior();
}

#[test]
fn localize_refine_map_reports_the_refinements_of_a_bag() {
    let dir = std::env::temp_dir().join(format!("tagnav-refine-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let bin = env!("CARGO_BIN_EXE_tagnav");
    let bag = dir.join("run.mcap");
    let run = |args: &[&str]| {
        let out = std::process::Command::new(bin).args(args).output().unwrap();
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).unwrap()
    };
    let p = |x: &std::path::Path| x.to_str().unwrap().to_string();
    run(&[
        "sim",
        "--camera",
        "geometric",
        "--errors",
        "home-made",
        "--duration",
        "22",
        "--bag-images",
        "off",
        "--export-bag",
        &p(&bag),
        "--out",
        &p(&dir.join("sim")),
    ]);
    let json = run(&[
        "localize",
        "--bag",
        &p(&bag),
        "--map",
        &p(&dir.join("run.map.yaml")),
        "--robot",
        &p(&dir.join("run.robot.yaml")),
        "--refine-map",
        "--json",
        "--out",
        &p(&dir.join("localized")),
    ]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let r = &v["map_refinement"]["tagnav"];
    assert!(r["solves"].as_u64().unwrap() >= 1, "{r}");
    assert_eq!(r["failures"].as_u64(), Some(0), "{r}");
    assert_eq!(r["tags_refined"].as_u64(), Some(9), "{r}");
    // a recording has no true tags to compare with
    assert!(r.get("refined_map_error").is_none(), "{r}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_bad_survey_sigma_is_named_and_nothing_is_written() {
    let out = std::env::temp_dir().join(format!("tagnav-refine-bad-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let r = std::process::Command::new(env!("CARGO_BIN_EXE_tagnav"))
        .args([
            "sim",
            "--camera",
            "geometric",
            "--refine-map",
            "--survey-sigma",
            "-1",
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(!r.status.success());
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(
        err.contains("--survey-sigma") && err.contains("prior_position_sigma"),
        "{err}"
    );
    assert!(!out.exists(), "{} was written", out.display());
}
