//! Bad input, yaw wrapping and the thesis filter's measurement noise.

use nalgebra::{Matrix3, Vector3};
use tagnav_core::{Odometry, OdometryReading, PoseMeasurement, RobotConfig, Se2};
use tagnav_estimation::ekf::{Ekf, EkfConfig, UpdateOutcome};
use tagnav_estimation::EstimationError;

#[test]
fn bad_input_is_an_error_and_leaves_the_filter_unchanged() {
    let robot = RobotConfig::turtlebot2();
    let mut ekf = Ekf::new(EkfConfig::default(), robot).unwrap();
    ekf.set_pose(
        0.0,
        Se2::new(1.0, 1.0, 0.0),
        Matrix3::from_diagonal_element(0.01),
    )
    .unwrap();
    let twist = |stamp, v, w| Odometry {
        stamp,
        reading: OdometryReading::Twist { v, w },
    };
    ekf.predict(&twist(0.0, 0.1, 0.0)).unwrap();
    ekf.predict(&twist(0.1, 0.1, 0.0)).unwrap();
    let before = ekf.belief();
    for bad in [
        twist(0.2, f64::NAN, 0.0),
        twist(0.2, 0.1, f64::INFINITY),
        twist(f64::NAN, 0.1, 0.0),
        Odometry {
            stamp: 0.2,
            reading: OdometryReading::WheelSpeeds {
                left: f64::NAN,
                right: 1.0,
            },
        },
        Odometry {
            stamp: 0.2,
            reading: OdometryReading::Pose(Se2 {
                x: f64::NAN,
                y: 0.0,
                theta: 0.0,
            }),
        },
    ] {
        let err = ekf.predict(&bad).unwrap_err();
        assert!(matches!(err, EstimationError::NonFinite { .. }), "{err:?}");
        assert_eq!(ekf.belief(), before);
    }
    // finite input whose motion noise overflows: refused, and the history restored
    let err = ekf.predict(&twist(0.2, 1e300, 0.0)).unwrap_err();
    assert!(matches!(err, EstimationError::Numerical { .. }), "{err:?}");
    assert_eq!(ekf.belief(), before);
    let err = ekf.predict(&twist(0.05, 0.1, 0.0)).unwrap_err();
    assert!(
        matches!(err, EstimationError::OdometryOutOfOrder { .. }),
        "{err:?}"
    );
    assert_eq!(ekf.belief(), before);

    let good = PoseMeasurement {
        stamp: 0.1,
        map_from_base: Se2::new(1.01, 1.0, 0.0),
        covariance: Matrix3::from_diagonal_element(0.01),
        tags_used: vec![1],
        tags_rejected: vec![],
        unknown_tags: 0,
        residual_rms_px: 0.2,
    };
    let mut m = good.clone();
    m.map_from_base.x = f64::NAN;
    assert!(matches!(
        ekf.update(&m),
        Err(EstimationError::NonFinite { .. })
    ));
    let mut m = good.clone();
    m.covariance[(1, 1)] = f64::NAN;
    assert!(matches!(
        ekf.update(&m),
        Err(EstimationError::NonFinite { .. })
    ));
    let mut m = good.clone();
    m.covariance = Matrix3::zeros();
    assert!(matches!(
        ekf.update(&m),
        Err(EstimationError::Numerical { .. })
    ));
    let mut m = good.clone();
    m.stamp = f64::INFINITY;
    assert!(matches!(
        ekf.update(&m),
        Err(EstimationError::NonFinite { .. })
    ));
    // a camera clock 10 s ahead of the odometry
    let mut m = good.clone();
    m.stamp = 10.0;
    assert!(matches!(
        ekf.update(&m),
        Err(EstimationError::MeasurementAhead { .. })
    ));
    assert_eq!(ekf.belief(), before);
    assert_eq!(ekf.stats().accepted + ekf.stats().rejected, 0);
    // and it still works
    assert_eq!(ekf.update(&good).unwrap(), UpdateOutcome::Accepted);
    ekf.predict(&twist(0.2, 0.1, 0.0)).unwrap();
    let b = ekf.belief();
    assert!(b.map_from_base.to_vector().iter().all(|v| v.is_finite()));

    // bad configuration
    let c = EkfConfig {
        gate_chi2: Some(-1.0),
        ..EkfConfig::default()
    };
    assert!(matches!(
        Ekf::new(c, robot),
        Err(EstimationError::InvalidConfig { .. })
    ));
    let mut c = EkfConfig::default();
    c.process.alpha[2] = f64::NAN;
    assert!(matches!(
        Ekf::new(c, robot),
        Err(EstimationError::InvalidConfig { .. })
    ));
    let mut c = EkfConfig::default();
    c.process.wheel_walk = -1e-6;
    assert!(matches!(
        Ekf::new(c, robot),
        Err(EstimationError::InvalidConfig { .. })
    ));
    // kidnap recovery without a gate
    let c = EkfConfig {
        gate_chi2: None,
        ..EkfConfig::default()
    };
    assert!(matches!(
        Ekf::new(c, robot),
        Err(EstimationError::InvalidConfig { .. })
    ));
}

#[test]
fn yaw_innovation_is_wrapped() {
    let robot = RobotConfig::turtlebot2();
    // without the mount yaw state, which would take a share of the yaw innovation
    let config = EkfConfig {
        mount_yaw_sigma: None,
        ..EkfConfig::default()
    };
    let mut ekf = Ekf::new(config, robot).unwrap();
    let cov = Matrix3::from_diagonal(&Vector3::new(0.01, 0.01, 0.01));
    ekf.set_pose(0.0, Se2::new(0.0, 0.0, 3.1), cov).unwrap();
    let m = PoseMeasurement {
        stamp: 0.0,
        map_from_base: Se2::new(0.0, 0.0, -3.1), // 0.083 rad away across +-pi
        covariance: cov,
        tags_used: vec![1],
        tags_rejected: vec![],
        unknown_tags: 0,
        residual_rms_px: 0.2,
    };
    assert_eq!(ekf.update(&m).unwrap(), UpdateOutcome::Accepted);
    let th = ekf.belief().map_from_base.theta;
    // halfway between 3.1 and -3.1 the short way round: pi
    assert!((th.abs() - std::f64::consts::PI).abs() < 1e-9, "{th}");
}

#[test]
fn thesis_config_ignores_the_measurement_covariance() {
    let robot = RobotConfig::turtlebot2();
    let mk = |sigma: f64| PoseMeasurement {
        stamp: 0.0,
        map_from_base: Se2::new(1.0, 2.0, 0.3),
        covariance: Matrix3::from_diagonal_element(sigma * sigma),
        tags_used: vec![1],
        tags_rejected: vec![],
        unknown_tags: 0,
        residual_rms_px: 0.2,
    };
    for config in [EkfConfig::thesis(), EkfConfig::default()] {
        let mut a = Ekf::new(config, robot).unwrap();
        let mut b = Ekf::new(config, robot).unwrap();
        a.update(&mk(0.01)).unwrap();
        b.update(&mk(0.5)).unwrap();
        let same = a.belief().covariance == b.belief().covariance;
        assert_eq!(same, config == EkfConfig::thesis());
    }
}
