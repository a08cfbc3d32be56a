//! Planners on hand-made scans: a wall ahead, a corridor, a concave trap, free space, and
//! the admissibility arithmetic checked against simulated braking.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
use common::*;
use tagnav_core::{Footprint, MotionLimits, Se2, VelocityCommand};
use tagnav_planning::dwa::arc;
use tagnav_planning::{
    is_admissible, planner_by_name, Dwa, DwaConfig, PlanningError, Shape, PLANNER_NAMES,
};

fn planner(name: &str) -> Box<dyn tagnav_planning::Planner> {
    planner_by_name(name, MotionLimits::burger(), Footprint::burger()).unwrap()
}

#[test]
fn unknown_planner_is_an_error() {
    assert!(matches!(
        planner_by_name("astar", MotionLimits::burger(), Footprint::burger()),
        Err(PlanningError::UnknownPlanner { name }) if name == "astar"
    ));
}

#[test]
fn wall_ahead_no_command_drives_into_it() {
    let shape = Shape::new(Footprint::burger());
    let wall = vec![(p(0.25, -2.0), p(0.25, 2.0))];
    for name in PLANNER_NAMES {
        let mut pl = planner(name);
        let pose = Se2::new(0.0, 0.0, 0.0);
        // the outline's front edge is 0.181 m from the wall; goal straight through it
        for k in 0..20 {
            let t = 0.1 * k as f64;
            let cmd = pl.command(&belief(pose, t), &scan(&wall, &pose, t), p(2.0, 0.0));
            // hold the command for a control period and 0.5 s more: never touches the wall
            for j in 1..=6 {
                let (x, y, th) = arc(cmd.v, cmd.w, 0.1 * j as f64);
                assert!(
                    !collides(&wall, &Se2::new(x, y, th), &shape),
                    "{name}: {cmd:?} drives into the wall"
                );
            }
        }
        // and closed loop it stops or turns, never hits
        let out = run(
            pl.as_mut(),
            &wall,
            Se2::new(0.0, 0.0, 0.0),
            p(2.0, 0.0),
            15.0,
        );
        assert!(!out.collided, "{name} hit the wall");
    }
}

#[test]
fn dwa_stops_or_turns_at_a_wall() {
    let mut dwa = Dwa::new(DwaConfig::new(MotionLimits::burger(), Footprint::burger())).unwrap();
    let wall = vec![(p(0.12, -2.0), p(0.12, 2.0))];
    let pose = Se2::new(0.0, 0.0, 0.0);
    let s = scan(&wall, &pose, 0.0);
    let pts = tagnav_planning::shape::scan_points(&s);
    // moving at top speed toward a wall 0.051 m beyond the front edge
    let choice = dwa.evaluate(VelocityCommand::new(0.22, 0.0), 0.1, &pts, p(2.0, 0.0));
    let c = choice.best.command;
    assert!(c.v < 0.22 - 1e-9 || c.w.abs() > 0.1, "{c:?}");
    assert!(
        c.v * 0.1 + c.v * c.v / (2.0 * 2.5) <= 0.051,
        "cannot stop in time: {c:?}"
    );
}

#[test]
fn corridor_stays_centred_and_goes_through() {
    // a 0.6 m wide, 3 m long corridor along x
    let segs = vec![(p(-0.5, 0.3), p(3.5, 0.3)), (p(-0.5, -0.3), p(3.5, -0.3))];
    for name in PLANNER_NAMES {
        let mut pl = planner(name);
        // on the centre line, but heading 0.15 rad toward the left wall
        let out = run(
            pl.as_mut(),
            &segs,
            Se2::new(0.0, 0.0, 0.15),
            p(3.0, 0.0),
            40.0,
        );
        assert!(
            out.reached && !out.collided,
            "{name}: reached {} collided {}",
            out.reached,
            out.collided
        );
        let worst = out.path.iter().map(|q| q.y.abs()).fold(0.0, f64::max);
        assert!(worst < 0.05, "{name} off centre by {worst:.3} m");
        // close to the straight-line time at 0.22 m/s
        assert!(out.time < 1.3 * 3.0 / 0.22, "{name} took {:.1} s", out.time);
    }
}

#[test]
fn concave_trap_escapes() {
    // a U open toward -x: the robot starts inside, facing the bottom; goal behind the U
    let segs = vec![
        (p(-0.2, 0.6), p(1.2, 0.6)),
        (p(1.2, 0.6), p(1.2, -0.6)),
        (p(1.2, -0.6), p(-0.2, -0.6)),
    ];
    for name in PLANNER_NAMES {
        let mut pl = planner(name);
        let out = run(
            pl.as_mut(),
            &segs,
            Se2::new(0.3, 0.0, 0.0),
            p(2.5, 0.0),
            110.0,
        );
        assert!(!out.collided, "{name} collided");
        assert!(out.reached, "{name} stuck in the trap");
    }
}

#[test]
fn free_space_heads_for_the_goal_at_top_speed() {
    for name in PLANNER_NAMES {
        let mut pl = planner(name);
        let out = run(pl.as_mut(), &[], Se2::new(0.0, 0.0, 0.0), p(3.0, 0.0), 30.0);
        assert!(out.reached && !out.collided, "{name}");
        // straight line at 0.22 m/s, allowing the acceleration ramp
        assert!(out.time < 3.0 / 0.22 + 0.5, "{name} took {:.2} s", out.time);
        let drift = out.path.iter().map(|q| q.y.abs()).fold(0.0, f64::max);
        assert!(drift < 0.01, "{name} wandered {drift}");
    }
    // goal to the left: DWA turns toward it
    let mut pl = planner("dwa");
    let pose = Se2::new(0.0, 0.0, 0.0);
    let cmd = pl.command(&belief(pose, 0.0), &scan(&[], &pose, 0.0), p(0.0, 3.0));
    assert!(cmd.w > 0.0);
}

#[test]
fn admissibility_matches_simulated_braking() {
    let (acc_v, acc_w, dt) = (2.5, 3.2, 0.1);
    let mut rng = tagnav_core::Rng::new(7);
    for _ in 0..2000 {
        let v = rng.range(0.0, 0.5);
        let dist = rng.range(0.0, 0.2);
        // drive one period at v, then brake at acc_v in small steps; distance covered
        let mut s = v * dt;
        let mut u = v;
        let h = 1e-5;
        while u > 0.0 {
            s += u * h;
            u -= acc_v * h;
        }
        let stops = s <= dist;
        let adm = is_admissible(v, 0.0, dist, f64::INFINITY, dt, acc_v, acc_w);
        if (s - dist).abs() > 1e-3 {
            assert_eq!(adm, stops, "v {v} dist {dist} braking distance {s}");
        }
    }
    // the window's own formula: v <= sqrt(2 dist acc) on what is left after the period
    assert!(is_admissible(0.2, 0.0, 0.1, 0.0, 0.1, 2.5, 3.2));
    assert!(!is_admissible(0.2, 0.0, 0.02, 0.0, 0.1, 2.5, 3.2));
    assert!(!is_admissible(0.0, 1.0, 0.0, 0.05, 0.1, 2.5, 3.2));
    assert!(is_admissible(0.0, 0.0, 0.0, 0.0, 0.1, 2.5, 3.2));
}

#[test]
fn dwa_commands_stay_in_the_dynamic_window() {
    let mut dwa = Dwa::new(DwaConfig::new(MotionLimits::burger(), Footprint::burger())).unwrap();
    let segs = boxed(-1.0, -1.0, 1.0, 1.0);
    let pose = Se2::new(0.0, 0.0, 0.0);
    let pts = tagnav_planning::shape::scan_points(&scan(&segs, &pose, 0.0));
    let cur = VelocityCommand::new(0.1, 0.5);
    let choice = dwa.evaluate(cur, 0.1, &pts, p(0.0, -3.0));
    let c = choice.best.command;
    assert!((c.v - cur.v).abs() <= 2.5 * 0.1 + 1e-9 && c.v >= 0.0 && c.v <= 0.22 + 1e-9);
    assert!((c.w - cur.w).abs() <= 3.2 * 0.1 + 1e-9);
    assert!(choice.admissible > 0 && choice.evaluated >= choice.admissible);
}
