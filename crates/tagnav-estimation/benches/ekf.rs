#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! EKF cost: one odometry prediction plus one pose-measurement update, in steady state
//! (100 Hz ticks, a measurement between every two readings, 1.5 s of history kept), and the
//! same with the measurement arriving 100 ms late (10 odometry intervals replayed).

use criterion::{criterion_group, BatchSize, Criterion};
use nalgebra::Matrix3;
use std::hint::black_box;
use tagnav_core::{Odometry, OdometryReading, PoseMeasurement, Rng, RobotConfig, Se2};
use tagnav_estimation::ekf::{Ekf, EkfConfig};

const DT: f64 = 0.01;

/// A robot on a 1 m circle: its ticks and noisy pose measurements.
struct Feed {
    robot: RobotConfig,
    k: u64,
    rng: Rng,
}

impl Feed {
    fn new() -> Self {
        Self {
            robot: RobotConfig::turtlebot2(),
            k: 0,
            rng: Rng::new(1),
        }
    }
    fn truth(&self, t: f64) -> Se2 {
        // v = 1 m/s, w = 1 rad/s: the unit circle
        Se2::new(t.sin(), 1.0 - t.cos(), t)
    }
    fn odometry(&mut self) -> Odometry {
        let t = self.k as f64 * DT;
        self.k += 1;
        let (r, d) = (self.robot.wheel_radius, self.robot.wheel_separation);
        let (v, w) = (1.0, 1.0);
        let per_rad = self.robot.ticks_per_revolution / (2.0 * std::f64::consts::PI);
        Odometry {
            stamp: t,
            reading: OdometryReading::Ticks {
                left: ((v - w * d / 2.0) / r * t * per_rad).round() as i64,
                right: ((v + w * d / 2.0) / r * t * per_rad).round() as i64,
            },
        }
    }
    fn measurement(&mut self, stamp: f64) -> PoseMeasurement {
        let p = self.truth(stamp);
        PoseMeasurement {
            stamp,
            map_from_base: Se2::new(
                p.x + self.rng.gaussian(0.0, 0.03),
                p.y + self.rng.gaussian(0.0, 0.03),
                p.theta + self.rng.gaussian(0.0, 0.02),
            ),
            covariance: Matrix3::new(9e-4, 0.0, 0.0, 0.0, 9e-4, 0.0, 0.0, 0.0, 4e-4),
            tags_used: vec![3],
            tags_rejected: vec![],
            unknown_tags: 0,
            residual_rms_px: 0.3,
        }
    }
}

fn warmed_up(feed: &mut Feed) -> Ekf {
    let mut ekf = Ekf::new(EkfConfig::default(), feed.robot).unwrap();
    for _ in 0..300 {
        let o = feed.odometry();
        ekf.predict(&o).unwrap();
        let m = feed.measurement(o.stamp + 0.4 * DT);
        ekf.update(&m).unwrap();
    }
    ekf
}

/// Times predict + update with each measurement stamped `lag` s before the odometry
/// reading it arrives with (plus the fixed offset within the interval); returns the filter.
fn bench_predict_update(c: &mut Criterion, name: &str, lag: f64) -> Ekf {
    let mut feed = Feed::new();
    let mut ekf = warmed_up(&mut feed);
    c.bench_function(name, |b| {
        b.iter_batched(
            || {
                let o = feed.odometry();
                let m = feed.measurement(o.stamp - lag + 0.4 * DT);
                (o, m)
            },
            |(o, m)| {
                ekf.predict(&o).unwrap();
                let out = ekf.update(&m).unwrap();
                (m, out)
            },
            BatchSize::SmallInput,
        )
    });
    ekf
}

fn bench(c: &mut Criterion) {
    // The simulated inputs are made outside the timed routine (iter_batched), and the
    // measurement is handed back so that its drop is not timed either.
    let ekf = bench_predict_update(c, "ekf predict + update (in order)", 0.0);
    let s = ekf.stats();
    assert!(s.rejected * 20 < s.accepted, "{s:?}");

    let mut feed = Feed::new();
    let mut ekf = warmed_up(&mut feed);
    c.bench_function("ekf predict only", |b| {
        b.iter_batched(
            || feed.odometry(),
            |o| ekf.predict(&o).unwrap(),
            BatchSize::SmallInput,
        )
    });

    bench_predict_update(c, "ekf predict + update 100 ms late (replay)", 0.1);
}

criterion_group!(benches, bench);

/// `TAGNAV_EKF_ITERS=n` runs `n` in-order predict + update steps and exits, for counting
/// instructions under `valgrind --tool=callgrind` (a figure the load of a shared machine
/// does not move); otherwise the criterion benchmarks.
fn main() {
    if let Some(n) = std::env::var("TAGNAV_EKF_ITERS")
        .ok()
        .and_then(|s| s.parse::<u64>().ok())
    {
        let mut feed = Feed::new();
        let mut ekf = warmed_up(&mut feed);
        for _ in 0..n {
            let o = feed.odometry();
            ekf.predict(black_box(&o)).unwrap();
            let m = feed.measurement(o.stamp + 0.4 * DT);
            black_box(ekf.update(black_box(&m)).unwrap());
        }
        println!("{:?}", ekf.stats());
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
