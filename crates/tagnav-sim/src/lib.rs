//! # tagnav-sim
//!
//! Deterministic simulator: worlds, robot, camera renderer, laser, odometry noise, faults.
