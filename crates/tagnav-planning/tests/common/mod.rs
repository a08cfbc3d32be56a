//! A tiny independent closed-loop world for the planner tests: line-segment obstacles, a
//! ray-cast 360-beam laser, a unicycle obeying the acceleration limits, and a footprint
//! collision check against the segments.
#![allow(dead_code)]

use nalgebra::Point2;
use tagnav_core::{
    Belief, Footprint, LaserScan, LocalizationStatus, MotionLimits, Se2, VelocityCommand,
};
use tagnav_planning::{Planner, Shape};

pub type Seg = (Point2<f64>, Point2<f64>);

pub fn p(x: f64, y: f64) -> Point2<f64> {
    Point2::new(x, y)
}

/// Axis-aligned box outline as four segments.
pub fn boxed(x0: f64, y0: f64, x1: f64, y1: f64) -> Vec<Seg> {
    vec![
        (p(x0, y0), p(x1, y0)),
        (p(x1, y0), p(x1, y1)),
        (p(x1, y1), p(x0, y1)),
        (p(x0, y1), p(x0, y0)),
    ]
}

pub fn belief(pose: Se2, stamp: f64) -> Belief {
    Belief {
        stamp,
        map_from_base: pose,
        covariance: nalgebra::Matrix3::identity() * 1e-4,
        status: LocalizationStatus::Localized,
    }
}

/// A 360-beam scan (0.12-3.5 m, as the LDS-01) of the segments from `pose`.
pub fn scan(segs: &[Seg], pose: &Se2, stamp: f64) -> LaserScan {
    let n = 360;
    let inc = 2.0 * std::f64::consts::PI / n as f64;
    let (range_min, range_max) = (0.12, 3.5);
    let o = p(pose.x, pose.y);
    let ranges = (0..n)
        .map(|i| {
            let a = pose.theta + inc * i as f64;
            let d = nalgebra::Vector2::new(a.cos(), a.sin());
            let mut best = f64::INFINITY;
            for (s0, s1) in segs {
                let e = s1 - s0;
                let den = d.x * e.y - d.y * e.x;
                if den.abs() < 1e-12 {
                    continue;
                }
                let w = s0 - o;
                let t = (w.x * e.y - w.y * e.x) / den;
                let u = (w.x * d.y - w.y * d.x) / den;
                if t > 0.0 && (0.0..=1.0).contains(&u) {
                    best = best.min(t);
                }
            }
            (best >= range_min && best <= range_max).then_some(best)
        })
        .collect();
    LaserScan {
        stamp,
        angle_min: 0.0,
        angle_increment: inc,
        range_min,
        range_max,
        ranges,
    }
}

/// Whether the outline at `pose` overlaps a segment (sampled every 5 mm).
pub fn collides(segs: &[Seg], pose: &Se2, shape: &Shape) -> bool {
    let inv = pose.inverse();
    segs.iter().any(|(a, b)| {
        let len = (b - a).norm();
        let k = (len / 0.005).ceil().max(1.0) as usize;
        (0..=k).any(|i| {
            let q = inv.transform_point(&(a + (b - a) * (i as f64 / k as f64)));
            shape.distance(q.x, q.y) < 0.0
        })
    })
}

pub struct Outcome {
    pub reached: bool,
    pub collided: bool,
    pub time: f64,
    pub path: Vec<Se2>,
}

/// Drives `planner` from `start` to `goal` at 10 Hz for at most `t_max` seconds.
pub fn run(
    planner: &mut dyn Planner,
    segs: &[Seg],
    start: Se2,
    goal: Point2<f64>,
    t_max: f64,
) -> Outcome {
    let limits = MotionLimits::burger();
    let shape = Shape::new(Footprint::burger());
    let dt = 0.1;
    let mut pose = start;
    let mut vel = VelocityCommand::stop();
    let mut t = 0.0;
    let mut path = vec![pose];
    while t < t_max {
        if (p(pose.x, pose.y) - goal).norm() < 0.1 {
            return Outcome {
                reached: true,
                collided: false,
                time: t,
                path,
            };
        }
        let s = scan(segs, &pose, t);
        let cmd = planner.command(&belief(pose, t), &s, goal);
        if std::env::var("TRACE").is_ok() {
            let pts = tagnav_planning::shape::scan_points(&s);
            let near = pts
                .iter()
                .map(|q| q.coords.norm())
                .fold(f64::INFINITY, f64::min);
            println!("t {t:5.1} pose {:6.3} {:6.3} {:5.2} cmd {:5.3} {:5.2} nearest {near:.3} clear {:.3}", pose.x, pose.y, pose.theta, cmd.v, cmd.w, shape.clearance(&pts));
        }
        assert!(cmd.v.is_finite() && cmd.w.is_finite());
        // the base follows the command within its acceleration limits
        vel.v += (cmd.v.clamp(-limits.max_v, limits.max_v) - vel.v)
            .clamp(-limits.max_acc_v * dt, limits.max_acc_v * dt);
        vel.w += (cmd.w.clamp(-limits.max_w, limits.max_w) - vel.w)
            .clamp(-limits.max_acc_w * dt, limits.max_acc_w * dt);
        let sub = 10;
        for _ in 0..sub {
            let h = dt / sub as f64;
            pose = Se2::new(
                pose.x + vel.v * h * (pose.theta + 0.5 * vel.w * h).cos(),
                pose.y + vel.v * h * (pose.theta + 0.5 * vel.w * h).sin(),
                pose.theta + vel.w * h,
            );
            if collides(segs, &pose, &shape) {
                path.push(pose);
                return Outcome {
                    reached: false,
                    collided: true,
                    time: t,
                    path,
                };
            }
        }
        t += dt;
        path.push(pose);
    }
    Outcome {
        reached: false,
        collided: false,
        time: t,
        path,
    }
}
