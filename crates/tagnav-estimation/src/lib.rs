//! # tagnav-estimation
//!
//! Robot pose from tag observations (multi-tag localizer) and the odometry/tag EKF.
