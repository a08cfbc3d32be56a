//! `tagnav map --bag`: a bag that `tagnav sim --export-bag` wrote (apriltag detection arrays,
//! CameraInfo, joint states, /tf_static) mapped through the bag reader `localize --bag`
//! uses, against the world's tags; and the errors of a bag the mapper cannot use.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::Command;
use tagnav_core::TagMap;

/// Largest tag position error, anchored on one tag (m; measured 2.4 mm, median 1.5 mm).
const MAX_ERROR_M: f64 = 0.01;

fn tagnav(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_tagnav"))
        .args(args)
        .output()
        .unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tagnav-map-bag-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn a_simulated_bag_maps_through_the_bag_reader() {
    let root = temp("geometric");
    let bag = root.join("run.mcap");
    let o = tagnav(&[
        "sim",
        "--world",
        "small-arena",
        "--camera",
        "geometric",
        "--duration",
        "20",
        "--seed",
        "2",
        "--out",
        s(&root.join("sim")),
        "--export-bag",
        s(&bag),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let truth = tagnav_io::load_tag_map(&root.join("run.map.yaml")).unwrap();
    let anchor = TagMap::new(vec![truth.tags()[0]]).unwrap();
    tagnav_io::write_atomic(
        &root.join("anchor.yaml"),
        tagnav_io::tag_map_yaml(&anchor).as_bytes(),
    )
    .unwrap();
    let o = tagnav(&[
        "map",
        "--bag",
        s(&bag),
        "--anchor",
        s(&root.join("anchor.yaml")),
        "--robot",
        s(&root.join("run.robot.yaml")),
        "--planar",
        "--size",
        "0.14",
        "--out",
        s(&root.join("map.yaml")),
        "--report",
        s(&root.join("report.json")),
        "--compare",
        s(&root.join("run.map.yaml")),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    eprintln!("{}", String::from_utf8_lossy(&o.stdout));
    let built = tagnav_io::load_tag_map(&root.join("map.yaml")).unwrap();
    assert_eq!(built.len(), truth.len());
    let errors = tagnav_mapping::compare::map_errors(&built, &truth);
    assert!(errors.iter().all(|e| e.1 < MAX_ERROR_M), "{errors:?}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root.join("report.json")).unwrap()).unwrap();
    assert!(report["odometry"].as_str().unwrap().contains("run.mcap"));
    // without a size for the tags the anchor does not give, a clear error and no map
    let o = tagnav(&[
        "map",
        "--bag",
        s(&bag),
        "--anchor",
        s(&root.join("anchor.yaml")),
        "--robot",
        s(&root.join("run.robot.yaml")),
        "--out",
        s(&root.join("nosize.yaml")),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("size"));
    assert!(!root.join("nosize.yaml").exists());
    // not a bag: an error naming the file
    let o = tagnav(&[
        "map",
        "--bag",
        s(&root.join("anchor.yaml")),
        "--anchor",
        s(&root.join("anchor.yaml")),
        "--out",
        s(&root.join("bad.yaml")),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("anchor.yaml"));
    assert!(!root.join("bad.yaml").exists());
    std::fs::remove_dir_all(&root).unwrap();
}
