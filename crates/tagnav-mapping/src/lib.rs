//! # tagnav-mapping: the tag map from one walk-through
//!
//! Tags stuck up at random places are mapped from one recording (tag detections and body
//! odometry), so nobody surveys them:
//!
//! 1. **Keyframes** ([`keyframes`]): each frame's body pose from the odometry
//!    (interpolated), chain segments at odometry gaps; the initialization and the first
//!    solves use a keyframe after 5 cm or 5 degrees of motion or a new tag (other frames'
//!    views join their keyframe), the final solve every frame that moved (a joined view
//!    would carry the odometry's error between the two frames).
//! 2. **Initialization** ([`init`]): both poses of each single-tag view (the planar
//!    ambiguity, [`single_tag`]); segments and tags placed outward from the anchor, each
//!    tag taking the candidate its other views agree with.
//! 3. **Global solve** ([`solver`], factors in [`factors`]): Levenberg-Marquardt over
//!    keyframe body poses and tag poses; corner reprojection factors per camera (Huber loss,
//!    pixel noise), odometry between-factors, the anchor tags held fixed, optionally the
//!    ground-robot plane. The normal equations are solved by a Schur complement onto the
//!    tags over a block-tridiagonal Cholesky of the poses: linear in the keyframes.
//! 4. **Rejection and statistics**: tags whose views disagree after the solve are rejected
//!    and the solve runs again; each tag gets its marginal covariance and view count.
//!
//! While localizing, a [`MapRefiner`] ([`refine`]) re-solves a given map now and then
//! with it as the prior, from the run's data so far, and flags tags that look moved.
//!
//! The entry point is [`build_map`]; [`synthetic`] makes seeded test data from a known map.
//!
//! Frames: `map` is the anchor's frame (z up, the floor at z = 0 for the planar mode);
//! `odom` the odometry's; `body` the robot base (or rig body) whose poses the odometry
//! gives; each camera's mount is `body_from_camera`.
#![warn(missing_docs)]

pub mod compare;
pub mod config;
pub mod error;
pub mod factors;
pub mod init;
pub mod input;
pub mod keyframes;
mod mapper;
pub mod refine;
pub mod report;
pub mod single_tag;
pub mod solver;
pub mod synthetic;

pub use compare::{compare_maps, MapComparison};
pub use config::MapperConfig;
pub use error::MapError;
pub use input::{MapCamera, OdometryPoses, TagObservation};
pub use mapper::{build_map, build_map_with_prior};
pub use refine::{MapRefiner, Refinement, RefinerConfig, TagRefinement};
pub use report::{MapReport, MapResult, RejectedTag, StageSeconds, TagStats};
