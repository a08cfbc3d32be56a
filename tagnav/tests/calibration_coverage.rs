#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Each calibration parameter the tagnav method's filter estimates converges to the true
//! simulated value within its reported 2-sigma in at least 95 % of seeded runs (issue
//! 22's test, over 20 seeds).
//!
//! The simulator (geometric camera, so each run is a fraction of a second) draws the true
//! robot from an error profile of the sources the filter estimates (the mount's yaw and the
//! wheel radius, with the per-wheel encoder scales it always draws); the estimator is told
//! the nominal robot. The truth is `Simulator::calibration_truth`. The filter is the tagnav
//! method's with its mount yaw state on (off by default: it costs the ideal world a
//! little). The separation scale and the time offset are not tested here: on the circle
//! they are not observable, and they do not pass (ARCHITECTURE.md, "Self-calibration").

use tagnav::calibration::sim_truth;
use tagnav::estimation::ekf::{EkfConfig, Estimate, DEFAULT_MOUNT_YAW_SIGMA};
use tagnav::pipeline::{Estimator, EstimatorConfig, MethodSpec};
use tagnav_sim::errors::{CameraErrors, OdometryErrors};
use tagnav_sim::{driver_by_name, CameraKind, ErrorProfile, SimConfig, Simulator, World};

/// The calibration sources the test's filter estimates, at the sizes issue 22 names: the mount turned by tenths of a degree (0.5 degree), the wheel radius off by half
/// a per cent (with the per-wheel encoder scales the simulator always draws, 0.5 %).
fn default_states_profile() -> ErrorProfile {
    ErrorProfile {
        camera: CameraErrors {
            mount_yaw_sigma_rad: 0.5_f64.to_radians(),
            ..CameraErrors::default()
        },
        odometry: OdometryErrors {
            wheel_radius_sigma: 0.005,
            ..OdometryErrors::default()
        },
        ..ErrorProfile::ideal()
    }
}

const NAMES: [&str; 5] = [
    "wheel scale left",
    "wheel scale right",
    "separation scale",
    "time offset",
    "mount yaw",
];

/// One run: the estimates and the true values of `(wheel left, wheel right, separation,
/// tau, delta)`, `None` for what `ekf` does not estimate.
fn run(
    world: &World,
    driver: &str,
    seconds: f64,
    seed: u64,
    ekf: EkfConfig,
    profile: ErrorProfile,
) -> [Option<(Estimate, f64)>; 5] {
    let config = SimConfig {
        seed,
        camera: CameraKind::Geometric,
        laser: false,
        errors: profile,
        ..SimConfig::default()
    };
    let mut sim = Simulator::new(world.clone(), config).unwrap();
    let spec = MethodSpec {
        ekf,
        ..MethodSpec::tagnav()
    };
    let methods = EstimatorConfig {
        methods: vec![spec],
        odometry_only: false,
    };
    let mut estimator = Estimator::with_config(
        world.tag_map(),
        *sim.camera_model(),
        sim.robot().config,
        None,
        sim.truth(),
        &methods,
    )
    .unwrap();
    estimator.odometry(&sim.initial_odometry()).unwrap();
    let mut driver = driver_by_name(driver, world, seed).unwrap();
    let mut command = tagnav_core::VelocityCommand::stop();
    while sim.time() < seconds && !driver.done() {
        let tick = sim.step(command).unwrap();
        estimator.odometry(&tick.odometry).unwrap();
        if let Some(f) = &tick.frame {
            estimator
                .frame(f.stamp, None, f.detections.as_deref())
                .unwrap();
        }
        command = driver.command(tick.time, &tick.truth);
    }
    let c = estimator.calibration(0).unwrap();
    let t = sim_truth(&sim);
    let pair = |e: Option<Estimate>, t: Option<f64>| e.map(|e| (e, t.unwrap()));
    [
        pair(c.wheel_scale_left, t.wheel_scale_left),
        pair(c.wheel_scale_right, t.wheel_scale_right),
        pair(c.separation_scale, t.separation_scale),
        pair(c.time_offset_s, t.time_offset_s),
        pair(c.mount_yaw_rad, t.mount_yaw_rad),
    ]
}

/// Over seeds 1-20: how many runs end with each estimated parameter within 2 sigma of
/// the truth (printed with the mean sigma and the RMS error); asserts 95 % (19 of 20).
fn coverage(world_name: &str, driver: &str, seconds: f64, ekf: EkfConfig, profile: ErrorProfile) {
    let world = World::builtin(world_name).unwrap();
    let seeds = 20u64;
    let mut inside = [0usize; 5];
    let mut sigma = [0.0f64; 5];
    let mut error = [0.0f64; 5];
    let mut estimated = [false; 5];
    for seed in 1..=seeds {
        for (k, r) in run(&world, driver, seconds, seed, ekf, profile)
            .iter()
            .enumerate()
        {
            let Some((e, truth)) = r else { continue };
            estimated[k] = true;
            let d = e.value - truth;
            if d.abs() <= 2.0 * e.sigma {
                inside[k] += 1;
            }
            sigma[k] += e.sigma / seeds as f64;
            error[k] += d * d / seeds as f64;
        }
    }
    for k in (0..5).filter(|&k| estimated[k]) {
        println!(
            "{world_name} {driver} {seconds} s: {:<17} within 2 sigma in {:2} of {seeds}, \
             mean sigma {:.5}, rms error {:.5}",
            NAMES[k],
            inside[k],
            sigma[k],
            error[k].sqrt()
        );
    }
    assert!(estimated.iter().any(|e| *e), "nothing estimated");
    for k in (0..5).filter(|&k| estimated[k]) {
        assert!(
            inside[k] * 100 >= 95 * seeds as usize,
            "{world_name} {driver}: {} within 2 sigma in only {} of {seeds} runs",
            NAMES[k],
            inside[k]
        );
    }
}

#[test]
fn wheel_scales_and_mount_yaw_converge_within_two_sigma_small_arena_circle() {
    // the tagnav method with the mount yaw state switched on; measured: wheel scales 19
    // and 20 of 20, mount yaw 19 of 20
    let ekf = EkfConfig {
        mount_yaw_sigma: Some(DEFAULT_MOUNT_YAW_SIGMA),
        ..MethodSpec::tagnav().ekf
    };
    coverage("small-arena", "circle", 20.0, ekf, default_states_profile());
}
