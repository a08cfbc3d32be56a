//! What the mapper takes: the camera rig, the tag observations, the odometry, its settings.

use crate::MapError;
use nalgebra::Point2;
use tagnav_core::{CameraModel, Se3, Stamped, TagFamilyKind, Trajectory};

/// One camera of the rig: a name (as detections name it), its model, its mount.
///
/// A stand-in for a rig of named cameras (a camera chain): the mapper uses only the model's
/// `project` and `pixel_to_normalized`, so any lens model `CameraModel` has works.
#[derive(Debug, Clone, PartialEq)]
pub struct MapCamera {
    /// The camera's name (`cam0`, ...), as the observations name it.
    pub name: String,
    /// Intrinsics and lens model.
    pub model: CameraModel,
    /// Pose of the camera's optical frame in the body (base) frame.
    pub body_from_camera: Se3,
}

/// One detected tag in one camera frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TagObservation {
    /// Frame stamp (s). Observations with equal stamps are one frame.
    pub stamp: f64,
    /// Index of the camera in the rig.
    pub camera: usize,
    /// Tag family.
    pub family: TagFamilyKind,
    /// Tag id.
    pub id: u32,
    /// Corners in raw (distorted) pixels, in the detector's order: the tag's bottom-left,
    /// bottom-right, top-right, top-left (tagnav's pixel convention).
    pub corners: [Point2<f64>; 4],
    /// Black border edge (m), when the observation gives it.
    pub size: Option<f64>,
}

impl TagObservation {
    /// A detector's detection in frame `stamp` of camera `camera` (the map gives its size).
    pub fn from_detection(stamp: f64, camera: usize, d: &tagnav_core::Detection) -> Self {
        Self {
            stamp,
            camera,
            family: d.family,
            id: d.id,
            corners: d.corners,
            size: None,
        }
    }
}

/// The odometry: body poses `odom_from_body` in time order (6-DoF; planar odometry as
/// `z = 0`, roll = pitch = 0).
pub type OdometryPoses = Trajectory<Se3>;

/// Checks the observations: time order, finite numbers, known cameras.
pub fn check_observations(obs: &[TagObservation], cameras: usize) -> Result<(), MapError> {
    let mut previous = f64::NEG_INFINITY;
    for (index, o) in obs.iter().enumerate() {
        if !o.stamp.is_finite() {
            return Err(MapError::NonFinite {
                index,
                what: "stamp",
            });
        }
        if o.stamp < previous {
            return Err(MapError::NonMonotonicStamp {
                index,
                stamp: o.stamp,
                previous,
            });
        }
        previous = o.stamp;
        if o.camera >= cameras {
            return Err(MapError::UnknownCamera {
                index,
                camera: o.camera,
                cameras,
            });
        }
        if !o.corners.iter().all(|c| c.x.is_finite() && c.y.is_finite()) {
            return Err(MapError::NonFinite {
                index,
                what: "corner",
            });
        }
        if let Some(s) = o.size {
            if !(s.is_finite() && s > 0.0) {
                return Err(MapError::NonFinite {
                    index,
                    what: "size (must be positive and finite)",
                });
            }
        }
    }
    Ok(())
}

/// Checks the odometry: finite, in time order.
pub fn check_odometry(odom: &OdometryPoses) -> Result<(), MapError> {
    if odom.is_empty() {
        return Err(MapError::NoOdometry);
    }
    let mut previous = f64::NEG_INFINITY;
    for (index, Stamped { stamp, value }) in odom.poses.iter().enumerate() {
        let q = value.rotation.quaternion.coords;
        if !stamp.is_finite()
            || !value.translation.iter().all(|v| v.is_finite())
            || !q.iter().all(|v| v.is_finite())
        {
            return Err(MapError::BadOdometry {
                index,
                reason: "not finite",
            });
        }
        if *stamp <= previous {
            return Err(MapError::BadOdometry {
                index,
                reason: "stamp not after the previous pose's",
            });
        }
        previous = *stamp;
    }
    Ok(())
}
