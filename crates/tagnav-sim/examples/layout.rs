#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Searches small-arena tag positions so that a tag is in view in every frame of the circle.
use tagnav_core::{CameraModel, RobotConfig, Se2};
use tagnav_sim::World;

/// Tag on the square [0,2]^2 wall where the ray from the centre at angle t hits.
fn on_wall(t: f64) -> (usize, f64) {
    let (c, s) = (t.cos(), t.sin());
    let k = 1.0 / c.abs().max(s.abs());
    let (x, y) = (1.0 + c * k, 1.0 + s * k);
    if (y - 0.0).abs() < 1e-9 {
        (0, x)
    } else if (x - 2.0).abs() < 1e-9 {
        (1, y)
    } else if (y - 2.0).abs() < 1e-9 {
        (2, 2.0 - x)
    } else {
        (3, 2.0 - y)
    }
}

fn main() {
    let cam = CameraModel::d435_640x480();
    let b2c = RobotConfig::turtlebot2().base_from_camera;
    let mut best = (0usize, 0.0, 0.0, String::new(), 0.0);
    for ri in 0..6 {
        let r = 0.3 + 0.1 * ri as f64;
        for oi in 0..40 {
            let off = oi as f64 * 1.0f64.to_radians();
            let mut s = String::from("name: t\nrobot: turtlebot2\nwalls: {height: 0.5, points: [[0, 0], [2, 0], [2, 2], [0, 2]]}\nplaces: {start: {x: 1.5, y: 1.0, theta: 1.5708}}\ntags:\n");
            for k in 0..9 {
                let (e, al) = on_wall(off + k as f64 * 40f64.to_radians());
                let al = al.clamp(0.1, 1.9);
                s += &format!("  - {{id: {k}, family: tag36h11, size: 0.14, on: {{edge: {e}, along: {al:.3}, z: 0.25}}}}\n");
            }
            let Ok(w) = World::from_yaml(&s, "x") else {
                continue;
            };
            let mut minc = usize::MAX;
            let mut total = 0;
            for k in 0..628 {
                let phi = k as f64 * 0.01;
                let base = Se2::new(
                    1.0 + r * phi.cos(),
                    1.0 + r * phi.sin(),
                    phi + std::f64::consts::FRAC_PI_2,
                );
                let m = base.to_se3() * b2c;
                let n = w
                    .tags()
                    .iter()
                    .filter(|t| tagnav_sim::geometric::visible_corners(&w, t, &cam, &m).is_some())
                    .count();
                minc = minc.min(n);
                total += n;
            }
            let mean = total as f64 / 628.0;
            if minc > best.0 || (minc == best.0 && mean > best.4) {
                best = (minc, r, off, s.clone(), mean);
                println!(
                    "min {minc} r {r:.2} off {:.0} mean {mean:.2}",
                    off.to_degrees()
                );
            }
        }
    }
    println!("{}", best.3);
}
