//! Drivers: who holds the joystick when no planner does.
//!
//! - `circle`: constant `v` and `w = v / radius` (a circle of `radius` through the start).
//! - `waypoints`: pure pursuit on the true pose along a polyline (the world's `waypoints`,
//!   else its places A, B, C), stopping at the last point.
//! - `tour`: a pseudo-hand-driven path (the world's `tour`): go-to-point steering with a
//!   seeded, slowly wavering speed, stops (`pause`) and turns in place (`spin`).
//!
//! External commands need no driver: a planner calls `Simulator::step` with its own.
//!
//! Pure pursuit (Coulter 1992): with the look-ahead point at `(x_l, y_l)` in the base frame
//! and `L^2 = x_l^2 + y_l^2`, the arc through it has curvature `k = 2 y_l / L^2`; command
//! `w = v k`.

use crate::{SimError, World};
use nalgebra::Point2;
use tagnav_core::geometry::wrap_angle;
use tagnav_core::{Rng, Se2, VelocityCommand};

/// Default circle radius (m) of the small-arena drive: the largest for which the arena's
/// nine tags keep one wholly in view all the time (worlds/small-arena.yaml).
pub const DEFAULT_CIRCLE_RADIUS: f64 = 0.3;
/// Default circle speed (m/s).
pub const DEFAULT_CIRCLE_SPEED: f64 = 0.2;
/// Default cruise speed of the waypoint and tour drivers (m/s).
pub const DEFAULT_CRUISE_SPEED: f64 = 0.25;
/// Pure-pursuit look-ahead (m).
pub const DEFAULT_LOOKAHEAD: f64 = 0.3;
/// Distance at which a waypoint counts as reached (m).
pub const ARRIVAL_TOLERANCE: f64 = 0.05;

/// Something that picks a velocity command from the time and the true pose.
pub trait Driver: Send {
    /// The command for this step.
    fn command(&mut self, time: f64, truth: &Se2) -> VelocityCommand;
    /// True once the driver has nothing more to do.
    fn done(&self) -> bool {
        false
    }
}

/// Constant speed on a circle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CircleDriver {
    /// Radius (m, positive = counter-clockwise).
    pub radius: f64,
    /// Speed (m/s).
    pub speed: f64,
}

impl CircleDriver {
    /// A circle of `radius` (m, positive = counter-clockwise) at `speed` (m/s).
    pub fn new(radius: f64, speed: f64) -> Result<Self, SimError> {
        if !(radius.is_finite() && radius.abs() > 1e-3) {
            return Err(SimError::InvalidConfig {
                name: "radius",
                value: radius,
                reason: "circle radius must be finite and non-zero",
            });
        }
        if !speed.is_finite() {
            return Err(SimError::InvalidConfig {
                name: "speed",
                value: speed,
                reason: "must be finite",
            });
        }
        Ok(Self { radius, speed })
    }
}

impl Driver for CircleDriver {
    fn command(&mut self, _time: f64, _truth: &Se2) -> VelocityCommand {
        VelocityCommand::new(self.speed, self.speed / self.radius)
    }
}

/// Pure pursuit along a polyline, on the true pose.
#[derive(Debug, Clone, PartialEq)]
pub struct WaypointDriver {
    points: Vec<Point2<f64>>,
    speed: f64,
    lookahead: f64,
    next: usize,
    done: bool,
}

impl WaypointDriver {
    /// Follows `points` in order at `speed` with a look-ahead of `lookahead` metres.
    pub fn new(points: Vec<Point2<f64>>, speed: f64, lookahead: f64) -> Result<Self, SimError> {
        if points.is_empty() {
            return Err(SimError::UnknownDriver {
                name: "waypoints".into(),
                reason: "no waypoints (the world has neither `waypoints` nor places A, B, C)"
                    .into(),
            });
        }
        if !(speed.is_finite() && speed > 0.0 && lookahead.is_finite() && lookahead > 0.0) {
            return Err(SimError::InvalidConfig {
                name: "speed/lookahead",
                value: speed,
                reason: "must be positive",
            });
        }
        Ok(Self {
            points,
            speed,
            lookahead,
            next: 0,
            done: false,
        })
    }
}

impl Driver for WaypointDriver {
    fn command(&mut self, _time: f64, truth: &Se2) -> VelocityCommand {
        if self.done {
            return VelocityCommand::stop();
        }
        let p = Point2::new(truth.x, truth.y);
        // Advance past reached points.
        while self.next < self.points.len() {
            let d = (self.points[self.next] - p).norm();
            let last = self.next + 1 == self.points.len();
            if (last && d < ARRIVAL_TOLERANCE) || (!last && d < self.lookahead) {
                self.next += 1;
            } else {
                break;
            }
        }
        if self.next >= self.points.len() {
            self.done = true;
            return VelocityCommand::stop();
        }
        // Look-ahead point: on the segment (previous point or robot) -> next, `lookahead` away.
        let target = self.points[self.next];
        let base_from_map = truth.inverse();
        let local = base_from_map.transform_point(&target);
        let l2 = local.coords.norm_squared().max(1e-9);
        let dist = l2.sqrt();
        let last = self.next + 1 == self.points.len();
        // Slow down on the final approach; turn in place when the goal is behind.
        let mut v = self.speed;
        if last {
            v = v.min(0.8 * dist + 0.02);
        }
        if local.x < 0.0 {
            let w = 1.5 * local.y.atan2(local.x);
            return VelocityCommand::new(0.0, w);
        }
        let k = 2.0 * local.y / l2;
        VelocityCommand::new(v, v * k)
    }
    fn done(&self) -> bool {
        self.done
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum TourPhase {
    Drive,
    Pause { until: f64 },
    Spin { remaining: f64, last_theta: f64 },
}

/// A pseudo-hand-driven tour through stops.
#[derive(Debug, Clone, PartialEq)]
pub struct TourDriver {
    stops: Vec<crate::world::TourDoc>,
    next: usize,
    phase: TourPhase,
    speed: f64,
    waver_phase: f64,
    done: bool,
}

impl TourDriver {
    /// Drives through `stops` at about `speed`; the seed sets how the speed wavers.
    pub fn new(stops: Vec<crate::world::TourDoc>, speed: f64, seed: u64) -> Result<Self, SimError> {
        if stops.is_empty() {
            return Err(SimError::UnknownDriver {
                name: "tour".into(),
                reason: "the world has no `tour`".into(),
            });
        }
        if !(speed.is_finite() && speed > 0.0) {
            return Err(SimError::InvalidConfig {
                name: "speed",
                value: speed,
                reason: "must be positive",
            });
        }
        let mut rng = Rng::new(seed ^ 0x7041_5452);
        Ok(Self {
            stops,
            next: 0,
            phase: TourPhase::Drive,
            speed,
            waver_phase: rng.range(0.0, std::f64::consts::TAU),
            done: false,
        })
    }
}

impl Driver for TourDriver {
    fn command(&mut self, time: f64, truth: &Se2) -> VelocityCommand {
        if self.done {
            return VelocityCommand::stop();
        }
        let Some(stop) = self.stops.get(self.next).copied() else {
            self.done = true;
            return VelocityCommand::stop();
        };
        match self.phase {
            TourPhase::Drive => {
                let local = truth
                    .inverse()
                    .transform_point(&Point2::new(stop.x, stop.y));
                let dist = local.coords.norm();
                if dist < 0.08 {
                    self.phase = TourPhase::Pause {
                        until: time + stop.pause,
                    };
                    return VelocityCommand::stop();
                }
                let err = local.y.atan2(local.x);
                // A hand on a joystick: speed wavers by +-15 % over ~20 s.
                let waver = 1.0 + 0.15 * (0.3 * time + self.waver_phase).sin();
                let v = self.speed * waver * err.cos().max(0.0).powi(2) * (dist / 0.4).min(1.0);
                VelocityCommand::new(v.max(0.0), (2.0 * err).clamp(-1.5, 1.5))
            }
            TourPhase::Pause { until } => {
                if time >= until {
                    self.phase = TourPhase::Spin {
                        remaining: stop.spin,
                        last_theta: truth.theta,
                    };
                }
                VelocityCommand::stop()
            }
            TourPhase::Spin {
                remaining,
                last_theta,
            } => {
                let remaining = remaining - wrap_angle(truth.theta - last_theta);
                if remaining.abs() < 0.03 {
                    self.next += 1;
                    self.phase = TourPhase::Drive;
                    if self.next >= self.stops.len() {
                        self.done = true;
                    }
                    return VelocityCommand::stop();
                }
                self.phase = TourPhase::Spin {
                    remaining,
                    last_theta: truth.theta,
                };
                VelocityCommand::new(0.0, (1.5 * remaining).clamp(-0.8, 0.8))
            }
        }
    }
    fn done(&self) -> bool {
        self.done
    }
}

/// A driver by name: "circle" (optionally "circle:RADIUS,SPEED"), "waypoints", "tour".
pub fn driver_by_name(name: &str, world: &World, seed: u64) -> Result<Box<dyn Driver>, SimError> {
    let (base, params) = match name.split_once(':') {
        Some((b, p)) => (b, Some(p)),
        None => (name, None),
    };
    let bad = |reason: &str| SimError::UnknownDriver {
        name: name.to_string(),
        reason: reason.to_string(),
    };
    let nums: Vec<f64> = match params {
        None => Vec::new(),
        Some(p) => p
            .split(',')
            .map(|s| s.trim().parse::<f64>())
            // "circle:" (no parameter) is an empty list, as "circle"
            .filter(|r| r.is_ok() || !p.trim().is_empty())
            .collect::<Result<_, _>>()
            .map_err(|_| bad("parameters must be numbers, e.g. circle:0.5,0.2"))?,
    };
    let max_params = match base {
        "circle" => 2,
        "waypoints" | "tour" => 1,
        _ => 0,
    };
    if nums.len() > max_params {
        return Err(bad(match base {
            "circle" => "circle takes at most 2 parameters: circle:RADIUS,SPEED (m, m/s)",
            "waypoints" => "waypoints takes at most 1 parameter: waypoints:SPEED (m/s)",
            _ => "tour takes at most 1 parameter: tour:SPEED (m/s)",
        }));
    }
    if let Some(v) = nums.iter().find(|v| !v.is_finite()) {
        return Err(bad(&format!("parameter {v} is not a finite number")));
    }
    match base {
        "circle" => {
            let radius = nums.first().copied().unwrap_or(DEFAULT_CIRCLE_RADIUS);
            let speed = nums.get(1).copied().unwrap_or(DEFAULT_CIRCLE_SPEED);
            Ok(Box::new(CircleDriver::new(radius, speed)?))
        }
        "waypoints" => {
            let speed = nums.first().copied().unwrap_or(DEFAULT_CRUISE_SPEED);
            let pts: Vec<Point2<f64>> = if !world.doc().waypoints.is_empty() {
                world
                    .doc()
                    .waypoints
                    .iter()
                    .map(|p| Point2::new(p[0], p[1]))
                    .collect()
            } else {
                ["A", "B", "C"]
                    .iter()
                    .filter_map(|n| world.place(n))
                    .map(|p| Point2::new(p.x, p.y))
                    .collect()
            };
            Ok(Box::new(WaypointDriver::new(
                pts,
                speed,
                DEFAULT_LOOKAHEAD,
            )?))
        }
        "tour" => {
            let speed = nums.first().copied().unwrap_or(DEFAULT_CRUISE_SPEED);
            Ok(Box::new(TourDriver::new(
                world.doc().tour.clone(),
                speed,
                seed,
            )?))
        }
        _ => Err(bad(
            "known drivers: circle[:radius,speed], waypoints[:speed], tour[:speed]",
        )),
    }
}
