//! # tagnav-vision
//!
//! AprilTag detection (threshold, components, quads, decode, refine) and per-tag pose.
