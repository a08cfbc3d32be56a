//! The 360-degree laser (TurtleBot 3's LDS-01): a 2D ray cast from the base origin against
//! every wall and obstacle face (obstacles are taken to be taller than the laser).
//!
//! Noise: the datasheet's accuracy figures (+-15 mm below 0.5 m, +-5 % beyond) are taken
//! as 2-sigma bounds `b`: the error is Gaussian with `sigma = b / 2`, truncated at `+-b`
//! (redrawn). A beam with nothing within range, or a drop-out, reports `None`.

use crate::config::LaserConfig;
use crate::geom::ray_segment;
use crate::World;
use nalgebra::{Point2, Vector2};
use tagnav_core::{LaserScan, Rng, Se2};

/// Exact distance (m) along the ray from `origin` at map angle `angle` to the first face,
/// if any.
pub fn cast(world: &World, origin: &Point2<f64>, angle: f64) -> Option<f64> {
    let d = Vector2::new(angle.cos(), angle.sin());
    world
        .faces()
        .iter()
        .filter_map(|f| ray_segment(origin, &d, &f.a, &f.b))
        .min_by(|a, b| a.total_cmp(b))
}

/// The error bound (m) at true range `r`.
pub fn error_bound(config: &LaserConfig, r: f64) -> f64 {
    if r < config.near_limit {
        config.near_bound
    } else {
        config.far_bound * r
    }
}

/// One scan from the robot at `map_from_base`.
pub fn scan(
    world: &World,
    map_from_base: &Se2,
    stamp: f64,
    config: &LaserConfig,
    rng: &mut Rng,
) -> LaserScan {
    let n = config.beams;
    let inc = std::f64::consts::TAU / n as f64;
    let o = Point2::new(map_from_base.x, map_from_base.y);
    let ranges = (0..n)
        .map(|i| {
            let truth = cast(world, &o, map_from_base.theta + inc * i as f64)?;
            let noise = {
                let b = error_bound(config, truth);
                let mut e = rng.gaussian(0.0, 0.5 * b);
                let mut tries = 0;
                while e.abs() > b && tries < 8 {
                    e = rng.gaussian(0.0, 0.5 * b);
                    tries += 1;
                }
                e.clamp(-b, b)
            };
            let drop = rng.chance(config.dropout);
            let r = truth + noise;
            (!drop && r >= config.range_min && r <= config.range_max && truth <= config.range_max)
                .then_some(r)
        })
        .collect();
    LaserScan {
        stamp,
        angle_min: 0.0,
        angle_increment: inc,
        range_min: config.range_min,
        range_max: config.range_max,
        ranges,
    }
}
