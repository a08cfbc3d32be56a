//! Simulator configuration: seed, camera, sensor rates and noise, faults.

use crate::{ErrorProfile, SimError};
use std::fmt;
use std::str::FromStr;
use tagnav_core::{CameraModel, Se2};

/// Physics rate (Hz): 150 Hz divides both the 30 Hz camera and the 5 Hz laser.
pub const DEFAULT_PHYSICS_HZ: f64 = 150.0;
/// Camera rate (Hz) of the thesis's D435 stream.
pub const DEFAULT_CAMERA_HZ: f64 = 30.0;
/// LDS-01 scan rate (Hz).
pub const DEFAULT_LASER_HZ: f64 = 5.0;

/// How camera frames are made.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CameraKind {
    /// Ray-traced 8-bit gray images for the real detector (the default pipeline).
    #[default]
    Rendered,
    /// No image: the projected corners of the visible tags plus Gaussian pixel noise, as
    /// `CameraFrame::detections` (fast; for planner work).
    Geometric,
}

impl CameraKind {
    /// "rendered" or "geometric".
    pub fn name(&self) -> &'static str {
        match self {
            CameraKind::Rendered => "rendered",
            CameraKind::Geometric => "geometric",
        }
    }
}

impl FromStr for CameraKind {
    type Err = SimError;
    fn from_str(s: &str) -> Result<Self, SimError> {
        match s {
            "rendered" => Ok(CameraKind::Rendered),
            "geometric" => Ok(CameraKind::Geometric),
            _ => Err(SimError::UnknownCamera(s.to_string())),
        }
    }
}

/// Faults for the reliability tests, switched on by kebab-case name. Their timing and
/// strength are in [`FaultParams`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Fault {
    /// `moved-tag`: one tag's true pose differs from `World::tag_map()` (it was knocked
    /// along its wall and twisted after the survey): the renderer draws it at the moved
    /// pose, the map still says the old one.
    MovedTag,
    /// `false-tags`: now and then a frame carries spurious detections of mapped ids at
    /// plausible but wrong places (quadrilaterals of a plausible size somewhere in the
    /// image), in `CameraFrame::detections`.
    FalseTags,
    /// `camera-dropout`: no frames at all during a span.
    CameraDropout,
    /// `wheel-slip`: during a span one wheel slips hard: its encoder counts more than the
    /// ground it covers.
    WheelSlip,
    /// `kidnap`: mid-run the robot is lifted and set down elsewhere; the encoders see
    /// nothing.
    Kidnap,
    /// `blur`: strong motion blur: a long exposure and camera shake on every frame.
    Blur,
}

impl Fault {
    /// Every fault.
    pub const ALL: [Fault; 6] = [
        Fault::MovedTag,
        Fault::FalseTags,
        Fault::CameraDropout,
        Fault::WheelSlip,
        Fault::Kidnap,
        Fault::Blur,
    ];
    /// The kebab-case name.
    pub fn name(&self) -> &'static str {
        match self {
            Fault::MovedTag => "moved-tag",
            Fault::FalseTags => "false-tags",
            Fault::CameraDropout => "camera-dropout",
            Fault::WheelSlip => "wheel-slip",
            Fault::Kidnap => "kidnap",
            Fault::Blur => "blur",
        }
    }
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Fault {
    type Err = SimError;
    fn from_str(s: &str) -> Result<Self, SimError> {
        Fault::ALL
            .iter()
            .copied()
            .find(|f| f.name() == s)
            .ok_or_else(|| SimError::UnknownFault(s.to_string()))
    }
}

/// When and how hard the faults strike (times in seconds of simulated time).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultParams {
    /// `moved-tag`: index (file order) of the moved tag.
    pub moved_tag_index: usize,
    /// `moved-tag`: shift along its face (m).
    pub moved_tag_shift: f64,
    /// `moved-tag`: twist about its normal (rad).
    pub moved_tag_twist: f64,
    /// `false-tags`: probability that a frame carries a spurious detection.
    pub false_tag_rate: f64,
    /// `camera-dropout`: the span without frames `[start, end)`.
    pub dropout: (f64, f64),
    /// `wheel-slip`: the span of slip `[start, end)`.
    pub slip: (f64, f64),
    /// `wheel-slip`: extra fraction the slipping (left) wheel's encoder counts.
    pub slip_fraction: f64,
    /// `kidnap`: when the robot is carried away.
    pub kidnap_time: f64,
    /// `kidnap`: where to; `None` = the world's place "kidnap" if it has one, else the
    /// start pose mirrored through the room's centre.
    pub kidnap_to: Option<Se2>,
    /// `blur`: exposure time (s) under the blur fault.
    pub blur_exposure: f64,
    /// `blur`: camera shake (rad/s, standard deviation of the extra yaw and pitch rate).
    pub blur_shake: f64,
}

impl Default for FaultParams {
    fn default() -> Self {
        Self {
            moved_tag_index: 0,
            moved_tag_shift: 0.15,
            moved_tag_twist: 0.15,
            false_tag_rate: 0.1,
            dropout: (10.0, 15.0),
            slip: (8.0, 12.0),
            slip_fraction: 0.5,
            kidnap_time: 20.0,
            kidnap_to: None,
            blur_exposure: 0.033,
            blur_shake: 0.6,
        }
    }
}

/// Wheel-encoder noise: per wheel, a scale error drawn once per run and a random walk in
/// travelled distance, then quantized to ticks.
///
/// The encoder's distance increment over a true wheel travel `dd` is
/// `dd (1 + scale) + N(0, walk^2 |dd|)`, so after a travel `L` a wheel's distance error has
/// variance `scale_sigma^2 L^2 + walk^2 L`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometryNoise {
    /// Standard deviation of each wheel's scale error (fraction), drawn once per run.
    pub scale_sigma: f64,
    /// Random walk of each wheel's distance (m per sqrt(m) travelled).
    pub walk: f64,
}

impl Default for OdometryNoise {
    /// 0.5 % scale and 3 mm/sqrt(m): heading drifts a few degrees per 10 m, as a Kobuki on
    /// a hard floor.
    fn default() -> Self {
        Self {
            scale_sigma: 0.005,
            walk: 0.003,
        }
    }
}

/// Largest lens blur (px) accepted: a wider Gaussian is no longer a lens's softness.
pub const MAX_DEFOCUS_SIGMA_PX: f64 = 8.0;
/// Rolling-shutter readout (s): off, a global shutter (today's frames; profiles set it).
pub const DEFAULT_READOUT_S: f64 = 0.0;
/// Lens blur (px): off, a sharp lens (today's frames; profiles set it).
pub const DEFAULT_DEFOCUS_SIGMA_PX: f64 = 0.0;
/// Vignetting at the corner: off (today's frames; profiles set it).
pub const DEFAULT_VIGNETTING: f64 = 0.0;
/// Lighting variation across the arena: off, uniform light (today's frames).
pub const DEFAULT_LIGHT_VARIATION: f64 = 0.0;

/// The rendered camera's sensor and exposure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraSensor {
    /// Exposure time (s) at nominal light; auto-exposure lengthens it in the dark up to
    /// `max_exposure`, then raises the gain.
    pub exposure: f64,
    /// Longest exposure auto-exposure may pick (s).
    pub max_exposure: f64,
    /// Target mean level of auto-exposure (0..255).
    pub target_level: f64,
    /// Read noise (standard deviation, gray levels at unit gain).
    pub read_noise: f64,
    /// Shot noise: variance per gray level of signal (gray levels).
    pub shot_noise: f64,
    /// Motion blur: each pixel averaged along its image motion during the exposure (see
    /// the renderer's module docs).
    pub blur: bool,
    /// Supersampling grid (n x n) at geometric edges (silhouettes, the floor line).
    pub edge_supersampling: u32,
    /// Half-rate shading of smooth surfaces (level cameras): a pixel between two pixels of
    /// one wall, floor or background (along its row; along its column too for every other
    /// row, walls and background only) takes their mean instead of its own texture sample,
    /// where the texture is smooth there (no step over 6 gray levels, no thin line between
    /// them). Tags and geometric edges are always shaded (and supersampled). It cuts a
    /// frame's work by about a quarter and moves no pixel by more than a few gray levels
    /// (a test holds four views under a mean of 0.1 and a max of 4; measured 0.02 and 2).
    pub half_rate_shading: bool,
    /// Worker threads for rendering (0 = rayon's global pool, 1 = this thread only).
    pub threads: usize,
    /// Rolling shutter: time (s) from the middle of the first row's exposure to the middle
    /// of the last row's; row `j` of `H` is exposed centred at
    /// `mid + (j / (H - 1) - 1/2) readout_s`. 0 = a global shutter (the default, today's
    /// frames). The D435's colour sensor (OmniVision OV2740, Intel D400 data sheet) is
    /// rolling-shutter and its skew follows the frame period, not the exposure
    /// (librealsense issue #3554); consumer 30 Hz rolling-shutter sensors measure 30-32 ms
    /// (Forssén and Ringaby, CVPR 2010, LED-panel measurements). At 640 x 480 and 30 Hz a
    /// realistic figure is 0.025 s; the renderer shifts each row by the image velocity
    /// times its time offset (`render::Readout`), the geometric camera projects each
    /// corner at its row's time.
    pub readout_s: f64,
    /// Lens softness: standard deviation (px) of a Gaussian blur of the optics, applied to
    /// the image before noise. 0 = sharp (the default). The D435 colour module has a small
    /// fixed-focus lens; its 640 x 480 stream is scaled down from the OV2740's 1920 x 1080
    /// 1.4 um pixels. A fixed-focus M12 lens of MTF50 about 0.25 cycles per sensor pixel is
    /// a Gaussian of 0.75 sensor px; the down-scaling filter and defocus away from the
    /// focus distance bring it to about 0.5-1.0 px of the 640 x 480 image: 0.7 px is a
    /// typical figure (an estimate from those numbers, not a data-sheet figure).
    pub defocus_sigma_px: f64,
    /// Vignetting: relative fall-off (0..1) of light at the image corner, with the
    /// `cos^4` profile of the field angle `theta` scaled to reach it there: a pixel gets
    /// `1 - vignetting (1 - cos^4 theta) / (1 - cos^4 theta_corner)` of its light.
    /// 0 = none (the default). A bare `cos^4` at the D435 colour camera's corner (33 deg
    /// off the axis) is a 51 % fall-off; lens designs recover part of it, and the relative
    /// illumination curves of small wide-angle M12 lenses show 20-40 % at the corner: 0.3
    /// is typical.
    pub vignetting: f64,
    /// Lighting across the arena: relative amplitude of a smooth, seeded variation of the
    /// illumination over the floor plan (walls, floor and tags lit by
    /// `1 + light_variation f(x, y)`, `f` in `[-1, 1]` a sum of three plane waves of 3-6 m
    /// wavelength with seeded directions and phases), so tags in one part of the room are
    /// darker than in another. 0 = uniform (the default). Indoor lighting standards ask a
    /// uniformity `E_min / E_mean` of at least 0.4-0.7 over a room (EN 12464-1); a lab
    /// under ceiling lights measures about 0.7-0.8, i.e. an amplitude of 0.2-0.3: 0.25 is
    /// typical. The camera's auto-exposure follows the mean level, as on the robot.
    pub light_variation: f64,
}

impl Default for CameraSensor {
    fn default() -> Self {
        Self {
            exposure: 0.008,
            max_exposure: 0.030,
            target_level: 115.0,
            read_noise: 1.5,
            shot_noise: 0.04,
            blur: true,
            edge_supersampling: 3,
            half_rate_shading: true,
            threads: 0,
            readout_s: DEFAULT_READOUT_S,
            defocus_sigma_px: DEFAULT_DEFOCUS_SIGMA_PX,
            vignetting: DEFAULT_VIGNETTING,
            light_variation: DEFAULT_LIGHT_VARIATION,
        }
    }
}

/// Laser noise (LDS-01: +-15 mm below 0.5 m, +-5 % beyond; treated as 2-sigma bounds of a
/// Gaussian truncated at the bound).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaserConfig {
    /// Beams over 360 degrees.
    pub beams: usize,
    /// Shortest reported range (m).
    pub range_min: f64,
    /// Longest reported range (m).
    pub range_max: f64,
    /// Error bound below `near_limit` (m).
    pub near_bound: f64,
    /// Range below which `near_bound` applies (m).
    pub near_limit: f64,
    /// Relative error bound beyond `near_limit`.
    pub far_bound: f64,
    /// Probability that a beam returns nothing.
    pub dropout: f64,
    /// Scan rate (Hz).
    pub hz: f64,
}

impl Default for LaserConfig {
    fn default() -> Self {
        Self {
            beams: 360,
            range_min: 0.12,
            range_max: 3.5,
            near_bound: 0.015,
            near_limit: 0.5,
            far_bound: 0.05,
            dropout: 0.005,
            hz: DEFAULT_LASER_HZ,
        }
    }
}

/// Everything the simulator is told besides the world.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// Seeds every random source (noise, faults, textures' per-run parts).
    pub seed: u64,
    /// Rendered images or geometric detections.
    pub camera: CameraKind,
    /// The camera's intrinsics; mounted at the robot's `base_from_camera`.
    pub camera_model: CameraModel,
    /// Frame rate (Hz); rounded to a whole number of physics steps.
    pub camera_hz: f64,
    /// Whether to produce laser scans.
    pub laser: bool,
    /// Faults switched on.
    pub faults: Vec<Fault>,
    /// Start pose; `None` = the world's place "start".
    pub start: Option<Se2>,
    /// Physics rate (Hz).
    pub physics_hz: f64,
    /// Laser model.
    pub laser_config: LaserConfig,
    /// Encoder noise.
    pub odometry_noise: OdometryNoise,
    /// Camera sensor.
    pub sensor: CameraSensor,
    /// Pixel noise of the geometric camera (px, standard deviation per corner coordinate).
    pub geometric_pixel_sigma: f64,
    /// Fault timing and strength.
    pub fault_params: FaultParams,
    /// Robot override; `None` = the world's robot.
    pub robot: Option<String>,
    /// How the simulated world deviates from what the robot is told (map, camera, mount,
    /// clock, wheels, floor); [`ErrorProfile::ideal`] = not at all.
    pub errors: ErrorProfile,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            seed: 1,
            camera: CameraKind::Rendered,
            camera_model: CameraModel::d435_640x480(),
            camera_hz: DEFAULT_CAMERA_HZ,
            laser: true,
            faults: Vec::new(),
            start: None,
            physics_hz: DEFAULT_PHYSICS_HZ,
            laser_config: LaserConfig::default(),
            odometry_noise: OdometryNoise::default(),
            sensor: CameraSensor::default(),
            geometric_pixel_sigma: 0.3,
            fault_params: FaultParams::default(),
            robot: None,
            errors: ErrorProfile::ideal(),
        }
    }
}

impl SimConfig {
    /// Whether a fault is on.
    pub fn has(&self, fault: Fault) -> bool {
        self.faults.contains(&fault)
    }

    /// Checks ranges once (called by `Simulator::new`).
    pub fn validate(&self) -> Result<(), SimError> {
        let bad = |name, value, reason| {
            Err(SimError::InvalidConfig {
                name,
                value,
                reason,
            })
        };
        self.camera_model.validate()?;
        self.errors.validate()?;
        if !(self.physics_hz.is_finite() && (10.0..=10_000.0).contains(&self.physics_hz)) {
            return bad("physics_hz", self.physics_hz, "must be within 10..10000 Hz");
        }
        if !(self.camera_hz.is_finite()
            && self.camera_hz > 0.0
            && self.camera_hz <= self.physics_hz)
        {
            return bad(
                "camera_hz",
                self.camera_hz,
                "must be positive and at most physics_hz",
            );
        }
        let l = &self.laser_config;
        if !(l.hz.is_finite() && l.hz > 0.0 && l.hz <= self.physics_hz) {
            return bad(
                "laser_config.hz",
                l.hz,
                "must be positive and at most physics_hz",
            );
        }
        if l.beams == 0 || l.beams > 100_000 {
            return bad(
                "laser_config.beams",
                l.beams as f64,
                "must be within 1..100000",
            );
        }
        if !(l.range_min >= 0.0 && l.range_max > l.range_min && l.range_max.is_finite()) {
            return bad(
                "laser_config.range_max",
                l.range_max,
                "must exceed range_min",
            );
        }
        for (name, v) in [
            ("laser_config.near_bound", l.near_bound),
            ("laser_config.far_bound", l.far_bound),
            ("laser_config.dropout", l.dropout),
            (
                "odometry_noise.scale_sigma",
                self.odometry_noise.scale_sigma,
            ),
            ("odometry_noise.walk", self.odometry_noise.walk),
            ("geometric_pixel_sigma", self.geometric_pixel_sigma),
            ("sensor.read_noise", self.sensor.read_noise),
            ("sensor.shot_noise", self.sensor.shot_noise),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(name, v, "must be finite and non-negative");
            }
        }
        let s = &self.sensor;
        if !(s.exposure > 0.0 && s.max_exposure >= s.exposure && s.max_exposure < 1.0) {
            return bad(
                "sensor.exposure",
                s.exposure,
                "must be positive and at most max_exposure (< 1 s)",
            );
        }
        if !(s.readout_s.is_finite() && (0.0..1.0).contains(&s.readout_s)) {
            return bad("sensor.readout_s", s.readout_s, "must be within 0..1 s");
        }
        if !(s.defocus_sigma_px.is_finite()
            && (0.0..=MAX_DEFOCUS_SIGMA_PX).contains(&s.defocus_sigma_px))
        {
            return bad(
                "sensor.defocus_sigma_px",
                s.defocus_sigma_px,
                "must be within 0..8 px",
            );
        }
        for (name, v) in [
            ("sensor.vignetting", s.vignetting),
            ("sensor.light_variation", s.light_variation),
        ] {
            if !(v.is_finite() && (0.0..1.0).contains(&v)) {
                return bad(name, v, "must be within 0..1 (a fraction, below 1)");
            }
        }
        if !(1..=16).contains(&s.edge_supersampling) {
            return bad(
                "sensor.edge_supersampling",
                s.edge_supersampling as f64,
                "must be within 1..16",
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faults_parse_by_kebab_name() {
        for f in Fault::ALL {
            assert_eq!(f.name().parse::<Fault>(), Ok(f));
        }
        assert!(matches!(
            "slip".parse::<Fault>(),
            Err(SimError::UnknownFault(_))
        ));
    }
}
