//! What the mapper gives back: the map, per-tag statistics, the keyframe trajectory and a
//! report of the solve.

use nalgebra::Matrix6;
use serde::Serialize;
use tagnav_core::{Se3, TagFamilyKind, TagMap, Trajectory};

/// One mapped tag's statistics.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TagStats {
    /// Family.
    #[serde(serialize_with = "family_name")]
    pub family: TagFamilyKind,
    /// Id.
    pub id: u32,
    /// Black border edge (m).
    pub size: f64,
    /// Number of views (one tag in one camera frame) in the solve.
    pub views: usize,
    /// RMS corner reprojection error over its views (px).
    pub rms_px: f64,
    /// Held fixed (an anchor tag, or the tag defining the map frame).
    pub fixed: bool,
    /// Position sigma (m): `sqrt(trace / 3)` of the position covariance.
    pub position_sigma: f64,
    /// Covariance (6x6, row-major) of `(x, y, z, rx, ry, rz)`: the position and a small
    /// rotation vector, both in the map frame (`map_from_tag <- exp(d) map_from_tag` for
    /// the rotation); zero for fixed tags.
    #[serde(serialize_with = "row_major")]
    pub covariance: Matrix6<f64>,
}

/// A tag seen but left out of the map, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RejectedTag {
    /// Family.
    #[serde(serialize_with = "family_name")]
    pub family: TagFamilyKind,
    /// Id.
    pub id: u32,
    /// Views it had.
    pub views: usize,
    /// Why it is not in the map.
    pub reason: String,
}

/// The report of one mapping run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MapReport {
    /// Frames read (distinct stamps).
    pub frames: usize,
    /// Frames dropped for lack of odometry.
    pub frames_dropped: usize,
    /// Keyframes in the solve.
    pub keyframes: usize,
    /// Views (tag-in-frame observations) in the solve.
    pub views: usize,
    /// Odometry chain segments (a gap starts a new one).
    pub segments: usize,
    /// Levenberg-Marquardt iterations (all solves).
    pub iterations: usize,
    /// Robust cost at the initialization.
    pub initial_cost: f64,
    /// Robust cost at the solution.
    pub final_cost: f64,
    /// RMS corner reprojection error over all views (px).
    pub rms_px: f64,
    /// Per mapped tag.
    pub tags: Vec<TagStats>,
    /// Tags seen but not mapped.
    pub rejected: Vec<RejectedTag>,
    /// Warnings (odometry gaps, dropped views).
    pub warnings: Vec<String>,
    /// The odometry calibration estimated with the map (`MapperConfig::odometry_calibration`):
    /// distance scale error (fraction), heading error per metre (rad/m) and per radian
    /// turned (fraction); the odometry's motion is corrected by these.
    pub odometry_calibration: Option<[f64; 3]>,
    /// Wall time of each stage (s).
    pub stage_seconds: StageSeconds,
}

/// Wall time of the mapper's stages (s), as measured on this run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct StageSeconds {
    /// Input checks and keyframe selection.
    pub keyframes: f64,
    /// Single-tag candidates and the initial map.
    pub initialization: f64,
    /// The global solves (the first, and the one after rejecting tags).
    pub solves: f64,
    /// The other ambiguity branch of each tag tried, and its solve when one is kept.
    pub recheck: f64,
    /// Marginal covariances and statistics of the tags.
    pub covariances: f64,
}

/// The mapper's result.
#[derive(Debug, Clone)]
pub struct MapResult {
    /// The tag map (the anchor tags at their given poses).
    pub map: TagMap,
    /// The keyframes' body poses `map_from_body`.
    pub trajectory: Trajectory<Se3>,
    /// Statistics and warnings.
    pub report: MapReport,
}

fn family_name<S: serde::Serializer>(f: &TagFamilyKind, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(f)
}

fn row_major<S: serde::Serializer>(m: &Matrix6<f64>, s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(m.transpose().iter())
}
