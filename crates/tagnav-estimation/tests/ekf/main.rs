#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Seeded simulations of a differential-drive robot (encoder ticks, pose measurements with
//! covariance) checking the EKF against the simulated truth.
//!
//! The simulator here is independent of the filter's code: it integrates commanded wheel
//! speeds into cumulative encoder ticks, and draws the true motion from the odometry with
//! each wheel's scale error (drawn once per run) and random walk (variance proportional to
//! its travel), the alpha model of
//! *Probabilistic Robotics* (`sample_motion_model_odometry`, table 5.6) and a
//! time-proportional floor, i.e. the noise the filter claims to model. Measurements
//! are the true pose plus Gaussian noise of a covariance drawn per frame.

mod calibration;
mod consistency;
mod inputs;
mod late;
mod odometry;
mod sim;
