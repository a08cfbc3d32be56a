//! The camera renderer (being written): for now a flat image.

use crate::config::CameraSensor;
use crate::{SimError, World};
use tagnav_core::{CameraModel, GrayImage, MappedTag, Se3};

/// Auto-exposure state: the product of exposure time and gain relative to nominal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExposureState {
    level: f64,
    nominal: f64,
    max_exposure: f64,
}

impl ExposureState {
    /// Nominal exposure, unit gain.
    pub fn new(sensor: &CameraSensor) -> Self {
        Self {
            level: 1.0,
            nominal: sensor.exposure,
            max_exposure: sensor.max_exposure,
        }
    }
    /// Exposure time (s).
    pub fn exposure(&self) -> f64 {
        (self.nominal * self.level).min(self.max_exposure)
    }
    /// Analog gain (>= 1 once the exposure is at its longest).
    pub fn gain(&self) -> f64 {
        self.nominal * self.level / self.exposure()
    }
    /// Moves toward the target level given the last frame's mean.
    pub fn update(&mut self, mean: f64, sensor: &CameraSensor) {
        if mean.is_finite() && mean > 1.0 {
            self.level = (self.level * (sensor.target_level / mean).powf(0.5)).clamp(0.05, 20.0);
        }
    }
}

/// Renders frames of one world.
pub struct Renderer {
    camera: CameraModel,
}

impl Renderer {
    /// Prepares textures and tag bitmaps.
    pub fn new(
        _world: &World,
        _tags: &[MappedTag],
        camera: CameraModel,
        _sensor: CameraSensor,
        _seed: u64,
    ) -> Result<Self, SimError> {
        Ok(Self { camera })
    }
    /// Renders one frame exposed from `map_from_camera[0]` to `[2]` (middle `[1]`); returns
    /// the image and its mean level.
    pub fn render(
        &mut self,
        _map_from_camera: &[Se3; 3],
        _gain: f64,
        _exposure: f64,
        _seed: u64,
    ) -> Result<(GrayImage, f64), SimError> {
        let img = GrayImage::filled(self.camera.width as usize, self.camera.height as usize, 115)?;
        Ok((img, 115.0))
    }
}
