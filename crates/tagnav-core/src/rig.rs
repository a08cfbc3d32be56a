//! A camera rig: one or more calibrated cameras mounted on one body.
//!
//! Each camera has a name (Kalibr's `cam0`, `cam1`, ...), its [`CameraModel`] and its
//! mount `body_from_camera` (the body being the IMU / odometry frame the rig's poses are
//! given in). Readers (`tagnav_io::read_camchain`) document how the mounts are derived
//! from their files.

use crate::{CameraModel, Se3};

/// One camera of a [`CameraRig`].
#[derive(Debug, Clone, PartialEq)]
pub struct RigCamera {
    /// The camera's name (unique in its rig), e.g. `cam0`.
    pub name: String,
    /// Its intrinsics and lens.
    pub model: CameraModel,
    /// Its mount: camera optical frame to the rig's body frame.
    pub body_from_camera: Se3,
}

/// Cameras by name, in the order of their file.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CameraRig {
    /// The cameras.
    pub cameras: Vec<RigCamera>,
}

impl CameraRig {
    /// The camera called `name`.
    pub fn get(&self, name: &str) -> Option<&RigCamera> {
        self.cameras.iter().find(|c| c.name == name)
    }

    /// The cameras' names, in order.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.cameras.iter().map(|c| c.name.as_str())
    }

    /// A rig of one camera called `name` at `body_from_camera`.
    pub fn single(name: &str, model: CameraModel, body_from_camera: Se3) -> Self {
        Self {
            cameras: vec![RigCamera {
                name: name.to_string(),
                model,
                body_from_camera,
            }],
        }
    }
}
