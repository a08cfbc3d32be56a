//! `tagnav map` on the example in `examples/map/` (a seeded synthetic walk-through:
//! `TAGNAV_BLESS=1 cargo test -p tagnav --test map_cli` writes it again), and on bad input:
//! a clear error or warning, never a panic, never a half-written map.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::Command;
use tagnav_core::{RobotConfig, TagMap};
use tagnav_io::DetectionRecord;
use tagnav_mapping::compare::{aligned_map_errors, best_alignment, map_errors};
use tagnav_mapping::synthetic::{generate, SyntheticConfig};

fn example_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/map")
}

/// The example's files, from the generator.
fn example_files() -> Vec<(&'static str, String)> {
    let run = generate(&SyntheticConfig {
        seed: 7,
        frames: 450,
        tags: 12,
        cameras: 1,
        room_x: 4.0,
        room_y: 3.0,
        path_margin: 1.0,
        ..SyntheticConfig::default()
    });
    let records: Vec<DetectionRecord> = run
        .observations
        .iter()
        .map(|o| DetectionRecord {
            stamp: o.stamp,
            camera: o.camera,
            family: o.family,
            id: o.id,
            corners: o.corners.map(|c| {
                nalgebra::Point2::new((c.x * 1e4).round() / 1e4, (c.y * 1e4).round() / 1e4)
            }),
            size: o.size,
        })
        .collect();
    let first = run.observations[0].id;
    let anchor = TagMap::new(vec![*run
        .map
        .tags()
        .iter()
        .find(|t| t.id == first)
        .unwrap()])
    .unwrap();
    let robot = RobotConfig {
        base_from_camera: run.cameras[0].body_from_camera,
        ..RobotConfig::turtlebot2()
    };
    vec![
        (
            "detections.jsonl",
            tagnav_io::detections_jsonl(&records, &["cam0"]),
        ),
        ("camera.yaml", tagnav_io::camera_yaml(&run.cameras[0].model)),
        ("robot.yaml", tagnav_io::robot_yaml(&robot)),
        ("odom.tum", tagnav_io::tum::tum_text(&run.odometry)),
        ("anchor.yaml", tagnav_io::tag_map_yaml(&anchor)),
        ("truth.yaml", tagnav_io::tag_map_yaml(&run.map)),
    ]
}

fn tagnav(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_tagnav"))
        .args(args)
        .output()
        .unwrap()
}

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tagnav-map-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `tagnav map` on files in `dir` (the example's unless replaced), output in `out`.
fn map_cmd(ex: &Path, det: &Path, odom: &Path, anchor: &Path, out: &Path) -> std::process::Output {
    tagnav(&[
        "map",
        "--detections",
        p(det),
        "--cameras",
        p(&ex.join("camera.yaml")),
        "--robot",
        p(&ex.join("robot.yaml")),
        "--odom",
        p(odom),
        "--anchor",
        p(anchor),
        "--planar",
        "--out",
        p(&out.join("map.yaml")),
        "--report",
        p(&out.join("report.json")),
        "--trajectory",
        p(&out.join("traj.tum")),
    ])
}

#[test]
fn the_example_maps() {
    let ex = example_dir();
    if std::env::var("TAGNAV_BLESS").is_ok_and(|v| v == "1") {
        std::fs::create_dir_all(&ex).unwrap();
        for (name, text) in example_files() {
            std::fs::write(ex.join(name), text).unwrap();
        }
    }
    let out = scratch("example");
    let o = map_cmd(
        &ex,
        &ex.join("detections.jsonl"),
        &ex.join("odom.tum"),
        &ex.join("anchor.yaml"),
        &out,
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    let built = tagnav_io::load_tag_map(&out.join("map.yaml")).unwrap();
    let truth = tagnav_io::load_tag_map(&ex.join("truth.yaml")).unwrap();
    assert_eq!(built.len(), truth.len());
    let al = best_alignment(&built, &truth).unwrap();
    let aligned = aligned_map_errors(&built, &truth, &al);
    assert!(aligned.iter().all(|e| e.1 < 0.01), "{aligned:?}");
    let anchored = map_errors(&built, &truth);
    assert!(
        anchored
            .iter()
            .all(|e| e.1 < 0.05 && e.2 < 1f64.to_radians()),
        "{anchored:?}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let rms = report["result"]["rms_px"].as_f64().unwrap();
    assert!((0.5..1.0).contains(&rms), "{rms}");
    assert_eq!(
        report["result"]["tags"].as_array().unwrap().len(),
        truth.len()
    );
    let traj = tagnav_io::read_tum(&out.join("traj.tum")).unwrap();
    assert!(traj.len() > 20);
    let text = std::fs::read_to_string(out.join("map.yaml")).unwrap();
    assert!(text.contains("covariance: [") && text.contains("views: "));
}

/// Writes `lines` (edited example detections) and returns the path.
fn edited(dir: &Path, name: &str, edit: impl Fn(&mut Vec<String>)) -> PathBuf {
    let mut lines: Vec<String> = std::fs::read_to_string(example_dir().join("detections.jsonl"))
        .unwrap()
        .lines()
        .map(String::from)
        .collect();
    edit(&mut lines);
    let path = dir.join(name);
    std::fs::write(&path, lines.join("\n")).unwrap();
    path
}

#[test]
fn bad_input_is_a_clear_error_and_no_map() {
    let ex = example_dir();
    let dir = scratch("bad");
    let odom = ex.join("odom.tum");
    let anchor = ex.join("anchor.yaml");
    let cases: Vec<(PathBuf, PathBuf, PathBuf, &str)> = vec![
        (
            edited(&dir, "camera.jsonl", |l| {
                l[3] = l[3].replace("\"cam0\"", "\"cam7\"")
            }),
            odom.clone(),
            anchor.clone(),
            "camera.jsonl:4: camera 'cam7' is not in the rig",
        ),
        (
            edited(&dir, "order.jsonl", |l| {
                let last = l.len() - 1;
                l.swap(2, last)
            }),
            odom.clone(),
            anchor.clone(),
            "order.jsonl:4: t = ",
        ),
        (
            edited(&dir, "nan.jsonl", |l| {
                let k = l[5].find("[[").unwrap();
                l[5].replace_range(k + 2..k + 3, "NaN, 1");
            }),
            odom.clone(),
            anchor.clone(),
            "nan.jsonl:6: not a detection",
        ),
        (
            ex.join("detections.jsonl"),
            odom.clone(),
            {
                let a = dir.join("unseen.yaml");
                let text = std::fs::read_to_string(&anchor).unwrap();
                let id_line = text
                    .lines()
                    .find(|l| l.contains("- id:"))
                    .unwrap()
                    .to_string();
                std::fs::write(&a, text.replace(&id_line, "  - id: 500")).unwrap();
                a
            },
            "anchor tag tag36h11 id 500 is never seen",
        ),
    ];
    for (det, odom, anchor, expect) in cases {
        let out = dir.join("out");
        let _ = std::fs::remove_dir_all(&out);
        std::fs::create_dir_all(&out).unwrap();
        let o = map_cmd(&ex, &det, &odom, &anchor, &out);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{expect}: {stderr}");
        assert!(stderr.contains(expect), "expected {expect:?} in {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert!(!out.join("map.yaml").exists() && !out.join("report.json").exists());
        assert_eq!(
            std::fs::read_dir(&out).unwrap().count(),
            0,
            "{expect}: files left"
        );
    }
}

#[test]
fn an_odometry_gap_is_a_warning() {
    let ex = example_dir();
    let dir = scratch("gap");
    let text = std::fs::read_to_string(ex.join("odom.tum")).unwrap();
    let kept: Vec<&str> = text
        .lines()
        .filter(|l| {
            l.split_whitespace()
                .next()
                .and_then(|t| t.parse::<f64>().ok())
                .is_none_or(|t| !(10.0..12.0).contains(&t))
        })
        .collect();
    let odom = dir.join("gap.tum");
    std::fs::write(&odom, kept.join("\n")).unwrap();
    let o = map_cmd(
        &ex,
        &ex.join("detections.jsonl"),
        &odom,
        &ex.join("anchor.yaml"),
        &dir,
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(stderr.contains("warning: odometry gap of 2."), "{stderr}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["result"]["segments"].as_u64(), Some(2));
}

#[test]
fn the_help_has_an_example() {
    let o = tagnav(&["map", "--help"]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("tagnav map --detections examples/map/detections.jsonl"),
        "{text}"
    );
}

/// `--prior`: the example's true map with centimetres of seeded survey error (each tag
/// moved along its own face, so the survey stays a plausible wall map) is refined toward
/// the truth, without an anchor; a prior tag that is never seen is not in the result.
#[test]
fn a_prior_survey_is_refined_toward_the_truth() {
    let ex = example_dir();
    let out = scratch("prior");
    let truth = tagnav_io::load_tag_map(&ex.join("truth.yaml")).unwrap();
    let mut rng = tagnav_core::Rng::new(5);
    let mut tags: Vec<tagnav_core::MappedTag> = truth
        .tags()
        .iter()
        .map(|t| {
            let mut s = *t;
            let d = tagnav_core::Se3::from_xyz_rpy(
                rng.gaussian(0.0, 0.03),
                rng.gaussian(0.0, 0.03),
                0.0,
                0.0,
                0.0,
                rng.gaussian(0.0, 0.03),
            );
            s.map_from_tag = s.map_from_tag * d;
            s.position_sigma = Some(0.05);
            s
        })
        .collect();
    let mut unseen = tags[0];
    unseen.id = 400;
    tags.push(unseen);
    let survey = tagnav_core::TagMap::new(tags).unwrap();
    std::fs::write(out.join("survey.yaml"), tagnav_io::tag_map_yaml(&survey)).unwrap();
    let o = tagnav(&[
        "map",
        "--detections",
        p(&ex.join("detections.jsonl")),
        "--cameras",
        p(&ex.join("camera.yaml")),
        "--robot",
        p(&ex.join("robot.yaml")),
        "--odom",
        p(&ex.join("odom.tum")),
        "--prior",
        p(&out.join("survey.yaml")),
        "--planar",
        "--out",
        p(&out.join("map.yaml")),
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(
        stderr.contains("never seen") && stderr.contains(" 400"),
        "{stderr}"
    );
    let built = tagnav_io::load_tag_map(&out.join("map.yaml")).unwrap();
    assert_eq!(built.len(), truth.len());
    let mean = |m: &tagnav_core::TagMap| {
        let e = map_errors(m, &truth);
        e.iter().map(|e| e.1).sum::<f64>() / e.len() as f64
    };
    let (before, after) = (mean(&survey), mean(&built));
    assert!(
        after < 0.6 * before,
        "survey {before:.4} m, refined {after:.4} m"
    );
}
