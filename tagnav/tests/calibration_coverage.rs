#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Each calibration parameter the tagnav method's filter estimates converges to the true
//! simulated value within its reported 2-sigma in at least 95 % of seeded runs (issue
//! 22's test, over 20 seeds).
//!
//! The simulator (geometric camera, so each run is a fraction of a second) drives the
//! robot as it really is; the estimator is told a nominal robot whose camera mount, wheel
//! radius and wheel separation differ from it by errors drawn per seed, and the frames'
//! stamps are shifted by a time offset drawn per seed (stamp = true time + offset). The
//! simulator's own per-wheel scale errors are switched off, so the wheels' true scale is
//! the drawn radius error.

use tagnav::estimation::ekf::Estimate;
use tagnav::pipeline::{Estimator, EstimatorConfig, MethodSpec};
use tagnav_core::{Rng, RobotConfig, Se3};
use tagnav_sim::{driver_by_name, CameraKind, SimConfig, Simulator, World};

/// The true calibration of one run, in the filter's conventions.
#[derive(Debug, Clone, Copy)]
struct Truth {
    /// Both wheels: true travel / measured - 1.
    wheel: f64,
    /// True separation / nominal - 1.
    separation: f64,
    /// Stamp - true time (s).
    tau: f64,
    /// True camera yaw about its own vertical axis from the nominal mount (rad).
    delta: f64,
}

/// The robot description the estimator is told when the real robot is `real` with the
/// errors `t`: the mount turned back by `delta` about the camera, the wheel radius and
/// separation divided by the scales.
fn nominal(real: &RobotConfig, t: &Truth) -> RobotConfig {
    let back = Se3::from_xyz_rpy(0.0, 0.0, 0.0, 0.0, 0.0, -t.delta);
    let mount = real.base_from_camera;
    RobotConfig {
        base_from_camera: Se3::new(back.rotation * mount.rotation, mount.translation),
        wheel_radius: real.wheel_radius / (1.0 + t.wheel),
        wheel_separation: real.wheel_separation / (1.0 + t.separation),
        ..*real
    }
}

/// One run: the estimates of `(wheel left, wheel right, separation, tau, delta)`.
fn run(world: &World, driver: &str, seconds: f64, seed: u64, t: &Truth) -> [Estimate; 5] {
    let mut config = SimConfig {
        seed,
        camera: CameraKind::Geometric,
        laser: false,
        ..SimConfig::default()
    };
    config.odometry_noise.scale_sigma = 0.0;
    let mut sim = Simulator::new(world.clone(), config).unwrap();
    let robot = nominal(&sim.robot().config, t);
    let mut spec = MethodSpec::tagnav();
    if let Ok(only) = std::env::var("CAL_ONLY") {
        if !only.contains("tau") {
            spec.ekf.time_offset_sigma = None;
        }
        if !only.contains("sep") {
            spec.ekf.separation_scale_sigma = None;
        }
        if !only.contains("yaw") {
            spec.ekf.mount_yaw_sigma = None;
        }
    }
    let methods = EstimatorConfig {
        methods: vec![spec],
        odometry_only: false,
    };
    let mut estimator = Estimator::with_config(
        world.tag_map(),
        *sim.camera_model(),
        robot,
        None,
        sim.truth(),
        &methods,
    )
    .unwrap();
    estimator.odometry(&sim.initial_odometry()).unwrap();
    let mut driver = driver_by_name(driver, world, seed).unwrap();
    let mut command = tagnav_core::VelocityCommand::stop();
    let (mut se, mut ns) = (0.0, 0.0);
    while sim.time() < seconds && !driver.done() {
        let tick = sim.step(command).unwrap();
        estimator.odometry(&tick.odometry).unwrap();
        if let Some(f) = &tick.frame {
            estimator
                .frame(f.stamp + t.tau, None, f.detections.as_deref())
                .unwrap();
        }
        command = driver.command(tick.time, &tick.truth);
        if tick.time > 5.0 {
            let b = estimator.belief(0).unwrap().map_from_base;
            se += (b.x - tick.truth.x).powi(2) + (b.y - tick.truth.y).powi(2);
            ns += 1.0;
        }
    }
    if std::env::var("CAL_DEBUG").is_ok() {
        println!(
            "seed {seed}: ekf position rmse after 5 s {:.3} mm",
            1000.0 * (se / ns).sqrt()
        );
    }
    let c = estimator.calibration(0).unwrap();
    let z = Estimate {
        value: 0.0,
        sigma: 1.0,
    };
    [
        c.wheel_scale_left.unwrap_or(z),
        c.wheel_scale_right.unwrap_or(z),
        c.separation_scale.unwrap_or(z),
        c.time_offset_s.unwrap_or(z),
        c.mount_yaw_rad.unwrap_or(z),
    ]
}

const NAMES: [&str; 5] = [
    "wheel scale left",
    "wheel scale right",
    "separation scale",
    "time offset",
    "mount yaw",
];

fn coverage(world_name: &str, driver: &str, seconds: f64) {
    let world = World::builtin(world_name).unwrap();
    let seeds = 20u64;
    let mut inside = [0usize; 5];
    let mut sigma = [0.0f64; 5];
    let mut error = [0.0f64; 5];
    for seed in 1..=seeds {
        let mut rng = Rng::new(7700 + seed);
        // errors of the sizes issue 22 names: half a per cent on the wheels, a per cent on
        // the separation, tens of milliseconds, tenths of a degree
        let t = Truth {
            wheel: rng.gaussian(0.0, 0.005),
            separation: rng.gaussian(0.0, 0.01),
            tau: rng.gaussian(0.0, 0.02),
            delta: rng.gaussian(0.0, 0.005),
        };
        let want = [t.wheel, t.wheel, t.separation, t.tau, t.delta];
        let t = if std::env::var("CAL_ZERO").is_ok() {
            Truth {
                wheel: 0.0,
                separation: 0.0,
                tau: 0.0,
                delta: 0.0,
            }
        } else {
            t
        };
        let want = [t.wheel, t.wheel, t.separation, t.tau, t.delta];
        let est = run(&world, driver, seconds, seed, &t);
        if std::env::var("CAL_DEBUG").is_ok() {
            println!(
                "seed {seed}: {:?}",
                (0..5)
                    .map(|k| format!("{:+.4}/{:+.4}±{:.4}", want[k], est[k].value, est[k].sigma))
                    .collect::<Vec<_>>()
            );
        }
        for k in 0..5 {
            let e = est[k].value - want[k];
            if e.abs() <= 2.0 * est[k].sigma {
                inside[k] += 1;
            }
            sigma[k] += est[k].sigma / seeds as f64;
            error[k] += e * e / seeds as f64;
        }
    }
    for k in 0..5 {
        println!(
            "{world_name} {driver} {seconds} s: {:<17} within 2 sigma in {:2} of {seeds}, \
             mean sigma {:.5}, rms error {:.5}",
            NAMES[k],
            inside[k],
            sigma[k],
            error[k].sqrt()
        );
    }
    for k in 0..5 {
        assert!(
            inside[k] * 100 >= 95 * seeds as usize,
            "{world_name} {driver}: {} within 2 sigma in only {} of {seeds} runs",
            NAMES[k],
            inside[k]
        );
    }
}

#[test]
fn calibration_converges_within_two_sigma_small_arena_circle() {
    coverage("small-arena", "circle", 20.0);
}
