//! The calibration states (time offset, mount yaw, wheel and separation scales) converge
//! to the simulated values within their reported uncertainty.

use super::sim::*;
use tagnav_core::RobotConfig;
use tagnav_estimation::ekf::{
    Ekf, EkfConfig, Estimate, DEFAULT_MOUNT_YAW_SIGMA, DEFAULT_SEPARATION_SCALE_SIGMA,
    DEFAULT_TIME_OFFSET_SIGMA,
};

/// The default filter with every calibration state on.
fn every_state() -> EkfConfig {
    EkfConfig {
        separation_scale_sigma: Some(DEFAULT_SEPARATION_SCALE_SIGMA),
        time_offset_sigma: Some(DEFAULT_TIME_OFFSET_SIGMA),
        mount_yaw_sigma: Some(DEFAULT_MOUNT_YAW_SIGMA),
        ..EkfConfig::default()
    }
}

/// The five calibration estimates of a filter, in the order of [`Calib`]'s fields.
fn estimates(ekf: &Ekf) -> [Estimate; 5] {
    let c = ekf.calibration();
    [
        c.wheel_scale_left.unwrap(),
        c.wheel_scale_right.unwrap(),
        c.separation_scale.unwrap(),
        c.time_offset_s.unwrap(),
        c.mount_yaw_rad.unwrap(),
    ]
}

const NAMES: [&str; 5] = ["eps_l", "eps_r", "eps_b", "tau", "delta"];

#[test]
fn known_calibration_errors_are_found_within_two_sigma() {
    // 40 s of a figure eight, the same calibration errors in every run (a camera 30 ms
    // late, turned by 0.6 degrees, wheels 0.5 % and -0.4 % off, the separation 2 % wider
    // than nominal), 20 seeds of noise: each parameter within 2 sigma of the truth in at
    // least 17 runs (95 % of 20 is 19; for a consistent filter P(X <= 16) is 1.6 %; over 60
    // seeds the five parameters measured 60, 60, 58, 57 and 57 of 60), its sigma well below
    // its prior, and the mean estimate near the truth.
    let robot = RobotConfig::turtlebot2();
    let truth = Calib {
        eps_l: 0.005,
        eps_r: -0.004,
        eps_b: 0.02,
        tau: 0.03,
        delta: 0.0105,
    };
    let want = [
        truth.eps_l,
        truth.eps_r,
        truth.eps_b,
        truth.tau,
        truth.delta,
    ];
    let config = every_state();
    let prior = [
        config.wheel_scale_sigma.unwrap(),
        config.wheel_scale_sigma.unwrap(),
        config.separation_scale_sigma.unwrap(),
        config.time_offset_sigma.unwrap(),
        config.mount_yaw_sigma.unwrap(),
    ];
    let runs = 20;
    let mut inside = [0usize; 5];
    let mut mean = [0.0f64; 5];
    let mut sigma = [0.0f64; 5];
    for seed in 0..runs {
        let mut sc = Scenario::new(9100 + seed, 40.0, Path::FigureEight);
        sc.calibration = Some(truth);
        let run = simulate(&sc, &robot);
        assert_eq!(run.calib, truth);
        let mut ekf = Ekf::new(config, robot).unwrap();
        run_in_order(&mut ekf, &run);
        for (k, e) in estimates(&ekf).iter().enumerate() {
            if (e.value - want[k]).abs() <= 2.0 * e.sigma {
                inside[k] += 1;
            }
            mean[k] += e.value / runs as f64;
            sigma[k] += e.sigma / runs as f64;
        }
    }
    for k in 0..5 {
        println!(
            "{:>5}: truth {:+.4}, mean estimate {:+.4}, mean sigma {:.4} (prior {:.4}), \
             within 2 sigma in {} of {runs}",
            NAMES[k], want[k], mean[k], sigma[k], prior[k], inside[k]
        );
    }
    for k in 0..5 {
        assert!(inside[k] >= 17, "{}: {} of {runs}", NAMES[k], inside[k]);
        assert!(
            sigma[k] < 0.5 * prior[k],
            "{}: sigma {}",
            NAMES[k],
            sigma[k]
        );
        // the mean of 20 runs is within a sigma of a single run of the truth
        assert!(
            (mean[k] - want[k]).abs() < sigma[k],
            "{}: {}",
            NAMES[k],
            mean[k]
        );
    }
}

#[test]
fn without_the_calibration_states_the_same_errors_cost_accuracy() {
    // The same runs with the camera's time and mount and the separation taken as given:
    // the position error is larger than with them estimated.
    let robot = RobotConfig::turtlebot2();
    let truth = Calib {
        eps_l: 0.005,
        eps_r: -0.004,
        eps_b: 0.02,
        tau: 0.03,
        delta: 0.0105,
    };
    let plain = EkfConfig {
        separation_scale_sigma: None,
        time_offset_sigma: None,
        mount_yaw_sigma: None,
        ..EkfConfig::default()
    };
    let (mut with, mut without) = (0.0, 0.0);
    let runs = 10;
    for seed in 0..runs {
        let mut sc = Scenario::new(9300 + seed, 40.0, Path::FigureEight);
        sc.calibration = Some(truth);
        let run = simulate(&sc, &robot);
        let mut a = Ekf::new(every_state(), robot).unwrap();
        let (ba, _) = run_in_order(&mut a, &run);
        let mut b = Ekf::new(plain, robot).unwrap();
        let (bb, _) = run_in_order(&mut b, &run);
        with += position_rmse(&ba, &run.truth, 10.0) / runs as f64;
        without += position_rmse(&bb, &run.truth, 10.0) / runs as f64;
    }
    println!(
        "position RMSE after 10 s: {with:.4} m estimating the calibration, {without:.4} m without"
    );
    assert!(with < without, "{with} vs {without}");
}
