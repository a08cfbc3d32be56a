//! Seeded closed-loop runs in the obstacle course: every planner reaches A, B and C without
//! touching anything, on the true pose and (DWA, Bug-2) on tagnav's own EKF estimate; the
//! course has a tag in the camera's view at every goal; on a course with only the original
//! sparse tags, the arrive-on-a-fresh-fix behaviour still brings EKF runs home that drifted
//! off near the goal; and the `--json` document has the fields the issue names.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use tagnav::nav::{self, Localization};
use tagnav::sim::World;

fn course() -> World {
    World::builtin("obstacle-course").unwrap()
}

fn goals(world: &World) -> Vec<nav::Goal> {
    ["A", "B", "C"]
        .iter()
        .map(|g| nav::parse_goal(world, g).unwrap())
        .collect()
}

fn check(records: &[nav::RunRecord]) {
    for r in records {
        assert!(
            !r.collided,
            "{} to {} seed {} collided",
            r.planner, r.goal, r.seed
        );
        assert!(
            r.reached,
            "{} to {} seed {} did not arrive in {:.0} s",
            r.planner, r.goal, r.seed, r.time_s
        );
        assert!(r.min_clearance_m > 0.0);
        // an arrival means the last true pose is within the tolerance of the goal
        let last = r.truth.poses.last().unwrap().value;
        let world = course();
        let g = nav::parse_goal(&world, &r.goal).unwrap().point;
        assert!((last.translation() - g.coords).norm() < nav::GOAL_TOLERANCE);
    }
}

#[test]
fn every_planner_reaches_a_b_c_on_the_true_pose() {
    let world = course();
    let planners: Vec<String> = tagnav_planning::PLANNER_NAMES
        .iter()
        .map(|s| s.to_string())
        .collect();
    let specs = nav::specs(&planners, &goals(&world), 1, 11, Localization::Truth);
    let records = nav::run_all(&world, &specs).unwrap();
    assert_eq!(records.len(), 12);
    check(&records);
    // DWA within 1.3x of the optimal time on each goal (issue target)
    for g in goals(&world) {
        let opt = nav::optimal_route(&world, &g).unwrap().time_s;
        let r = records
            .iter()
            .find(|r| r.planner == "dwa" && r.goal == g.name)
            .unwrap();
        assert!(
            r.time_s <= 1.3 * opt,
            "dwa {}: {:.1} s vs optimal {:.1} s",
            g.name,
            r.time_s,
            opt
        );
    }
}

#[test]
fn dwa_and_bug2_reach_a_b_c_on_the_ekf_estimate() {
    let world = course();
    let planners = vec!["dwa".to_string(), "bug2".to_string()];
    let specs = nav::specs(&planners, &goals(&world), 1, 21, Localization::Ekf);
    let records = nav::run_all(&world, &specs).unwrap();
    check(&records);
}

#[test]
fn every_goal_has_a_tag_in_the_cameras_view_along_the_last_leg() {
    // From each goal, facing along the last leg of the optimal path (how a robot arrives),
    // the simulator's geometric camera sees at least one tag: an estimate can be corrected
    // right where arrival is judged.
    let world = course();
    let robot = tagnav::sim::RobotSpec::by_name(world.robot_name()).unwrap();
    let camera = tagnav::core::CameraModel::d435_640x480();
    for g in goals(&world) {
        let path = nav::optimal_route(&world, &g).unwrap().path;
        let n = path.len();
        let leg = path[n - 1] - path[n - 2];
        let pose = tagnav::core::Se2::new(g.point.x, g.point.y, leg.y.atan2(leg.x));
        let map_from_camera = pose.to_se3() * robot.config.base_from_camera;
        let seen = world
            .tags()
            .iter()
            .filter(|t| {
                tagnav::sim::geometric::visible_corners(&world, t, &camera, &map_from_camera)
                    .is_some()
            })
            .count();
        assert!(seen >= 1, "goal {}: no tag in view", g.name);
    }
}

#[test]
fn bug1_and_bug2_reach_c_on_the_ekf_estimate_where_they_once_circled() {
    // Bug-1, seed 16, once circled the long wall for the whole run: the hit was at the U's
    // corner, the loop it then followed did not pass the hit position (loop closure).
    // Bug-2, seed 60 (start jittered 0.13 m low), once circled the U: the M-line crosses
    // the U's top where the long wall, 0.3 m above, leaves less than the full leave
    // distance free toward the goal.
    let world = course();
    let g = nav::parse_goal(&world, "C").unwrap();
    let mut specs = Vec::new();
    for (planner, seed) in [("bug1", 16), ("bug2", 60)] {
        specs.extend(nav::specs(
            &[planner.to_string()],
            std::slice::from_ref(&g),
            1,
            seed,
            Localization::Ekf,
        ));
    }
    check(&nav::run_all(&world, &specs).unwrap());
}

#[test]
fn with_sparse_tags_ekf_runs_get_a_fix_before_arriving() {
    // The course with only its original ten tags (none in view near A and C when arriving):
    // these runs once stopped 0.14-0.24 m from the goal where the drifted estimate put it.
    let mut doc = course().doc().clone();
    doc.tags.retain(|t| t.id < 10);
    let world = World::from_doc(doc, "sparse obstacle course").unwrap();
    let mut specs = Vec::new();
    for (planner, goal, seed) in [("dwa", "C", 7), ("bug0", "C", 7), ("bug0", "A", 11)] {
        let g = nav::parse_goal(&world, goal).unwrap();
        specs.extend(nav::specs(
            &[planner.to_string()],
            std::slice::from_ref(&g),
            1,
            seed,
            Localization::Ekf,
        ));
    }
    let records = nav::run_all(&world, &specs).unwrap();
    for r in &records {
        assert!(!r.collided, "{} to {} collided", r.planner, r.goal);
        assert!(
            r.reached,
            "{} to {} seed {} did not arrive",
            r.planner, r.goal, r.seed
        );
    }
}

#[test]
fn json_report_has_the_issue_fields() {
    let world = course();
    let g = nav::parse_goal(&world, "A").unwrap();
    let specs = nav::specs(
        &["dwa".to_string()],
        std::slice::from_ref(&g),
        1,
        3,
        Localization::Truth,
    );
    let records = nav::run_all(&world, &specs).unwrap();
    let opt = nav::optimal_route(&world, &g).unwrap();
    let summary = nav::summarize(&records, std::slice::from_ref(&opt));
    let v: serde_json::Value = serde_json::to_value(nav::Report {
        runs: &records,
        summary: &summary,
    })
    .unwrap();
    let run = &v["runs"][0];
    let keys: Vec<&str> = run
        .as_object()
        .unwrap()
        .keys()
        .map(|k| k.as_str())
        .collect();
    for k in [
        "planner",
        "goal",
        "seed",
        "reached",
        "collided",
        "time_s",
        "path_m",
        "min_clearance_m",
    ] {
        assert!(keys.contains(&k), "runs lacks {k}");
    }
    assert_eq!(keys.len(), 8, "{keys:?}");
    let s = v["summary"][0].as_object().unwrap();
    for k in [
        "planner",
        "goal",
        "runs",
        "success_rate",
        "t_min_s",
        "t_max_s",
        "t_mean_s",
        "optimal_time_s",
    ] {
        assert!(s.contains_key(k), "summary lacks {k}");
    }
    assert_eq!(s.len(), 8);
    // the straight line from start to A bounds the optimal time from below
    let start = world.place("start").unwrap();
    assert!(opt.time_s * 0.22 >= (g.point.coords - start.translation()).norm());
}

#[test]
fn outputs_are_written() {
    let world = course();
    let g = nav::parse_goal(&world, "A").unwrap();
    let specs = nav::specs(
        &["bug0".to_string()],
        std::slice::from_ref(&g),
        1,
        5,
        Localization::Truth,
    );
    let records = nav::run_all(&world, &specs).unwrap();
    let optimal = nav::optimal_route(&world, &g).unwrap();
    let dir = std::env::temp_dir().join(format!("tagnav-nav-test-{}", std::process::id()));
    nav::write_outputs(&dir, &world, &records, Localization::Truth, &[optimal]).unwrap();
    let svg = std::fs::read_to_string(dir.join("paths_truth.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("</svg>"));
    let tum = std::fs::read_to_string(dir.join("bug0_A_truth_seed5_truth.tum")).unwrap();
    assert!(tum.lines().count() > 10);
    std::fs::remove_dir_all(&dir).ok();
}
