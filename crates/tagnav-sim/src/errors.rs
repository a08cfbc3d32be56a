//! # Error profiles: the world differs from what the robot is told
//!
//! Everything the robot software is given — the tag map (the world file's tags), the camera
//! model (`SimConfig::camera_model`), the robot description (`RobotConfig`: camera mount,
//! wheel radius and separation) and its clock — is the *nominal* description. An
//! [`ErrorProfile`] makes the simulated reality deviate from it, as a real robot's does:
//! the renderer, the encoders and the camera's clock use the drawn *true* values
//! ([`ErrorDraw`]), while the estimator is still handed the nominal ones. Ground truth stays
//! exact: it is the true pose, at the true time.
//!
//! Each source is drawn once per run from the run's seed (a stream of its own, so that an
//! ideal profile leaves every other random draw, and so every frame, as it was), except
//! the per-frame ones (stamp jitter, late and dropped frames, vibration).
//!
//! ## The sources and their models
//! - **Map** (survey error): each tag's true pose is `map_from_tag * delta`, `delta` a
//!   rotation about the tag's own axes, `N(0, rotation_sigma^2)` about its normal (stuck
//!   rotated on the wall) and `r_x, r_y ~ N(0, tilt_sigma^2)` about its in-plane axes (not
//!   flush, slightly bent), and a translation `N(0, position_sigma^2)` along each in-plane
//!   axis. A real tag cannot sink into its wall: along the normal it stands out by
//!   `|N(0, position_sigma^2)|` plus what its tilt needs to clear the wall,
//!   `size (|r_x| + |r_y|)` (so the map's error along the normal is one-sided).
//! - **Intrinsics** (calibration error): true `fx = fx_n (1 + e_f)`, `fy = fy_n (1 + e_f +
//!   e_a)` with `e_f ~ N(0, focal_sigma^2)`, `e_a ~ N(0, (focal_sigma / 4)^2)` (the aspect
//!   ratio is better determined than the scale), `cx, cy` off by `N(0, principal_sigma^2)`.
//!   The radial residual `e_k ~ N(0, distortion_sigma^2)` is on the robot's side: the lens
//!   is drawn as the nominal one and the calibration the robot is told
//!   ([`ErrorDraw::told_camera`]) has `k1 + e_k`. The mismatch is the same to first order,
//!   and an undistorted lens keeps the renderer on its fast path (a distorted one renders
//!   about 9x slower).
//! - **Mount** (`base_from_camera`): true `R = R_delta R_n`, `t = t_n + dt` with `R_delta`
//!   a rotation about the *base's* axes at the camera's origin: yaw `N(0, mount_yaw_sigma^2)`
//!   and roll, pitch `N(0, mount_tilt_sigma^2)`; `dt ~ N(0, mount_position_sigma^2 I_3)`.
//!   A localizer using the nominal mount then measures
//!   `map_from_base (R_delta, c - R_delta c)` (`c` the camera's position in the base), so the
//!   mount's yaw error `delta` moves a planar fix by `c - R(delta) c` and turns it by `delta`.
//! - **Vibration**: each frame the camera is tilted by `N(0, vibration_sigma^2)` in roll
//!   and pitch about its own origin (suspension bounce on a rough floor). With
//!   `vibration_hz = f > 0` the tilt is a sway at that frequency, caught at a random phase:
//!   it also turns at a rate `N(0, (2 pi f vibration_sigma)^2)` per axis (the rate of a
//!   sinusoid of RMS `vibration_sigma`), so the camera moves during the exposure (blur) and
//!   the readout (a rolling shutter's skew): the camera at `mid + dt` is tilted by
//!   `tilt + rate dt`.
//! - **Timing**: a frame's stamp is its true mid-exposure time plus `offset` (drawn per
//!   run, `N(camera_offset_s, camera_offset_sigma_s^2)`: frames stamped on arrival, after
//!   the USB transfer) plus jitter `N(0, jitter_s^2)`; a frame is dropped with probability
//!   `drop_rate`, and delivered `late_s` after it was taken with probability `late_rate`.
//! - **Odometry**: a common wheel radius error `e_r ~ N(0, wheel_radius_sigma^2)` (tyre
//!   load, wear; on top of the per-wheel `OdometryNoise::scale_sigma`) makes the encoders
//!   read `travel / (1 + e_r)`; the true separation is `b_n (1 + e_b)`,
//!   `e_b ~ N(0, wheel_separation_sigma^2)` (wide tyres: the contact points are not where
//!   the data sheet says). Slip: on turns the wheels turn `1 + turn_slip` times what the
//!   body's rotation needs (skid on carpet); on acceleration each wheel's encoder counts
//!   `accel_slip |dv|` more (m per m/s of speed change).
//! - **Floor**: a smooth height field `h(p) = a sum_i sin(k_i . p + phi_i)` of three waves
//!   of wavelength `wavelength_m` in seeded directions, scaled so that its slope has RMS
//!   `tilt_sigma` per axis; the base stands on it: `map_from_base3 = (x, y, h, roll,
//!   pitch, theta)` with pitch and roll the slope along and across the heading. The camera
//!   sees the tilt; the planar odometry does not.

use crate::SimError;
use serde::{Deserialize, Serialize};
use tagnav_core::{CameraModel, MappedTag, Rng, Se2, Se3};

/// Degrees to radians, for the profiles' figures (stated in degrees where the sources give
/// degrees).
const DEG: f64 = std::f64::consts::PI / 180.0;

/// Survey error of the tag map.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MapErrors {
    /// Each tag's position error, per axis (m, standard deviation).
    pub position_sigma_m: f64,
    /// Rotation of each tag about its normal (rad, standard deviation).
    pub rotation_sigma_rad: f64,
    /// Tilt of each tag about each of its in-plane axes (rad, standard deviation).
    pub tilt_sigma_rad: f64,
}

/// Camera calibration and mount errors.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraErrors {
    /// Relative focal-length error (fraction, standard deviation).
    pub focal_sigma: f64,
    /// Principal-point error per axis (px, standard deviation).
    pub principal_sigma_px: f64,
    /// Radial distortion residual: error of `k1` (standard deviation).
    pub distortion_sigma: f64,
    /// Mount position error per axis (m, standard deviation).
    pub mount_position_sigma_m: f64,
    /// Mount yaw error about the base's vertical (rad, standard deviation).
    pub mount_yaw_sigma_rad: f64,
    /// Mount roll and pitch error (rad, standard deviation each).
    pub mount_tilt_sigma_rad: f64,
    /// Per-frame camera tilt from vibration, roll and pitch (rad, standard deviation).
    pub vibration_sigma_rad: f64,
    /// Frequency of the vibration's sway (Hz); 0 = a tilt that holds still over a frame.
    pub vibration_hz: f64,
}

/// Clock errors between the camera and the odometry.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TimingErrors {
    /// Mean offset of the frames' stamps after their true mid-exposure time (s).
    pub camera_offset_s: f64,
    /// Run-to-run spread of that offset (s, standard deviation).
    pub camera_offset_sigma_s: f64,
    /// Per-frame stamp jitter (s, standard deviation).
    pub jitter_s: f64,
    /// Probability that a frame arrives late.
    pub late_rate: f64,
    /// How late a late frame arrives (s after it was taken).
    pub late_s: f64,
    /// Probability that a frame is dropped.
    pub drop_rate: f64,
}

/// Wheel-odometry errors beyond the encoder noise (`OdometryNoise`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OdometryErrors {
    /// Common wheel-radius error (fraction, standard deviation).
    pub wheel_radius_sigma: f64,
    /// Wheel-separation error (fraction, standard deviation).
    pub wheel_separation_sigma: f64,
    /// Extra wheel turning on rotation (fraction of the rotation's wheel travel).
    pub turn_slip: f64,
    /// Extra encoder travel per change of speed (m per m/s).
    pub accel_slip_s: f64,
}

/// The camera's image formation: what the renderer makes of the light (see
/// `CameraSensor`'s fields of the same names, which these set).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OpticsErrors {
    /// Rolling-shutter readout, first row to last (s).
    pub readout_s: f64,
    /// Lens blur (px, Gaussian standard deviation).
    pub defocus_sigma_px: f64,
    /// Light lost at the image corner (fraction).
    pub vignetting: f64,
    /// Relative amplitude of the illumination's variation across the room.
    pub light_variation: f64,
}

impl OpticsErrors {
    /// Sets the sensor's fields that this section switches on (others stay as they are).
    pub fn apply(&self, sensor: &mut crate::CameraSensor) {
        if self.readout_s > 0.0 {
            sensor.readout_s = self.readout_s;
        }
        if self.defocus_sigma_px > 0.0 {
            sensor.defocus_sigma_px = self.defocus_sigma_px;
        }
        if self.vignetting > 0.0 {
            sensor.vignetting = self.vignetting;
        }
        if self.light_variation > 0.0 {
            sensor.light_variation = self.light_variation;
        }
    }
}

/// An uneven floor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FloorErrors {
    /// RMS slope of the floor per axis (rad).
    pub tilt_sigma_rad: f64,
    /// Wavelength of the floor's undulation (m).
    pub wavelength_m: f64,
}

impl Default for FloorErrors {
    fn default() -> Self {
        Self {
            tilt_sigma_rad: 0.0,
            wavelength_m: DEFAULT_FLOOR_WAVELENGTH_M,
        }
    }
}

/// A floor's undulation wavelength (m): a slab's waviness and tile joints repeat over about
/// a metre (DIN 18202 tolerances are stated over 0.1-4 m measuring spans).
pub const DEFAULT_FLOOR_WAVELENGTH_M: f64 = 1.0;

/// Every error source, with its magnitude; all zero is [`ErrorProfile::ideal`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ErrorProfile {
    /// The tag map's survey.
    pub map: MapErrors,
    /// Camera intrinsics and mount.
    pub camera: CameraErrors,
    /// Camera clock.
    pub timing: TimingErrors,
    /// Wheels.
    pub odometry: OdometryErrors,
    /// Floor.
    pub floor: FloorErrors,
    /// Image formation (rendered camera; the geometric camera takes the rolling shutter).
    pub optics: OpticsErrors,
}

/// The built-in profiles' names, in the order `--help` lists them.
pub const PROFILE_NAMES: [&str; 3] = ["ideal", "thesis-lab", "home-made"];

impl ErrorProfile {
    /// No error at all: the simulator as it has always been.
    pub fn ideal() -> Self {
        Self::default()
    }

    /// The thesis's lab: a TurtleBot 2, a RealSense D435 colour camera with its factory
    /// calibration, the mount taken from the robot's description, tags surveyed with
    /// Vicon, a lab floor, frames stamped by the ROS driver on arrival.
    pub fn thesis_lab() -> Self {
        Self {
            // Vicon: sub-millimetre marker positions, but the tag's centre and plane come
            // from 3-4 markers stuck beside it by hand (thesis 3.2.3): a few mm, half a
            // degree.
            map: MapErrors {
                position_sigma_m: 0.003,
                rotation_sigma_rad: 0.5 * DEG,
                tilt_sigma_rad: 0.5 * DEG,
            },
            camera: CameraErrors {
                // The data-sheet intrinsics (fx = fy = 615, principal point at the centre:
                // the model REFERENCE.md gives the thesis's camera) against a unit's own:
                // D435 colour units at 640x480 report fx of about 605-620 and a principal
                // point several pixels off the centre, so 1.5 % and 4 px. The colour
                // stream's distortion is reported as zero; the lens has a small residual.
                focal_sigma: 0.015,
                principal_sigma_px: 4.0,
                distortion_sigma: 0.02,
                // The mount from the robot's URDF, measured with a ruler: ~1 cm, 1.5
                // degrees of yaw, half a degree of tilt on the bracket.
                mount_position_sigma_m: 0.01,
                mount_yaw_sigma_rad: 1.5 * DEG,
                mount_tilt_sigma_rad: 0.5 * DEG,
                // Kobuki's suspension on a lab floor: the thesis names vibration and bumps
                // as the cause of its noisy tag poses (thesis 3.3.2).
                vibration_sigma_rad: 0.3 * DEG,
                // The thesis: "vibrations in the camera frame caused by the bumps on the
                // surface or sudden acceleration and deceleration lead to blur in the camera
                // output image". A camera on the TurtleBot 2's stacked plates sways in its
                // first bending mode, a few hertz (an estimate, not a measured figure).
                vibration_hz: 6.0,
            },
            timing: TimingErrors {
                // Frames stamped on arrival at the host: the D435's exposure, readout,
                // on-board processing and USB transfer make colour frames 60-100 ms old
                // (realsense-ros without the device's global time).
                camera_offset_s: 0.080,
                camera_offset_sigma_s: 0.020,
                jitter_s: 0.003,
                late_rate: 0.02,
                late_s: 0.15,
                drop_rate: 0.01,
            },
            odometry: OdometryErrors {
                // Kobuki: nominal radius 35 mm; rubber tyres under a 6 kg load differ by
                // about 1 %; the effective separation of 230 mm by about 1 %.
                wheel_radius_sigma: 0.01,
                wheel_separation_sigma: 0.01,
                turn_slip: 0.02,
                accel_slip_s: 0.005,
            },
            floor: FloorErrors {
                // A lab floor within DIN 18202 line 3: a few mm over a metre, ~0.3 deg.
                tilt_sigma_rad: 0.3 * DEG,
                wavelength_m: DEFAULT_FLOOR_WAVELENGTH_M,
            },
            optics: OpticsErrors {
                // The D435 colour sensor (OV2740) is rolling-shutter; a 30 Hz consumer
                // sensor reads out in 25-32 ms (Forssen and Ringaby, CVPR 2010).
                readout_s: 0.025,
                // An M12 lens at MTF50 ~0.25 cycles/px, scaled to 640x480 (an estimate).
                defocus_sigma_px: 0.7,
                // Small wide-angle lenses lose 20-40 % at the corner.
                vignetting: 0.3,
                // Ceiling lights: EN 12464-1 uniformity 0.7-0.8.
                light_variation: 0.25,
            },
        }
    }

    /// A home-made setup: tags placed by hand and measured with a tape measure, the camera
    /// calibrated once with a printed checkerboard, the mount measured with a ruler.
    pub fn home_made() -> Self {
        let lab = Self::thesis_lab();
        Self {
            // Tape measure from two walls: 1-2 cm; a tag stuck by eye: 2 degrees.
            map: MapErrors {
                position_sigma_m: 0.015,
                rotation_sigma_rad: 2.0 * DEG,
                tilt_sigma_rad: 1.5 * DEG,
            },
            camera: CameraErrors {
                // One OpenCV checkerboard session with a printed board (not flat, few
                // views): ~1 % focal, 4 px principal point, k1 residual 0.03.
                focal_sigma: 0.01,
                principal_sigma_px: 4.0,
                distortion_sigma: 0.03,
                mount_position_sigma_m: 0.01,
                mount_yaw_sigma_rad: 2.0 * DEG,
                mount_tilt_sigma_rad: 1.0 * DEG,
                vibration_sigma_rad: 0.3 * DEG,
                vibration_hz: lab.camera.vibration_hz,
            },
            timing: lab.timing,
            odometry: OdometryErrors {
                wheel_radius_sigma: 0.02,
                wheel_separation_sigma: 0.02,
                turn_slip: 0.03,
                accel_slip_s: 0.005,
            },
            floor: FloorErrors {
                tilt_sigma_rad: 0.5 * DEG,
                wavelength_m: DEFAULT_FLOOR_WAVELENGTH_M,
            },
            // The same camera; home lighting varies more (window, lamps).
            optics: OpticsErrors {
                light_variation: 0.35,
                ..lab.optics
            },
        }
    }

    /// A built-in profile by name ([`PROFILE_NAMES`]).
    pub fn by_name(name: &str) -> Result<Self, SimError> {
        match name {
            "ideal" => Ok(Self::ideal()),
            "thesis-lab" => Ok(Self::thesis_lab()),
            "home-made" => Ok(Self::home_made()),
            _ => Err(SimError::UnknownErrorProfile(name.to_string())),
        }
    }

    /// A profile from YAML text (the fields of [`ErrorProfile`], each section optional,
    /// missing fields zero); `file` names it in errors.
    pub fn from_yaml(text: &str, file: &str) -> Result<Self, SimError> {
        let p: ErrorProfile = serde_saphyr::from_str(text).map_err(|e| SimError::Yaml {
            file: file.to_string(),
            line: None,
            message: e.to_string(),
        })?;
        p.validate().map_err(|e| match e {
            SimError::InvalidConfig {
                name,
                value,
                reason,
            } => SimError::World {
                file: file.to_string(),
                line: None,
                entry: "errors".into(),
                field: name.to_string(),
                message: format!("{value}: {reason}"),
            },
            other => other,
        })?;
        Ok(p)
    }

    /// The profile as YAML (the form [`ErrorProfile::from_yaml`] reads).
    pub fn to_yaml(&self) -> String {
        serde_saphyr::to_string(self).unwrap_or_else(|e| format!("# cannot serialize: {e}\n"))
    }

    /// True when no source is on (the ideal world).
    pub fn is_ideal(&self) -> bool {
        let floor = FloorErrors {
            wavelength_m: self.floor.wavelength_m,
            ..FloorErrors::default()
        };
        self.map == MapErrors::default()
            && self.camera == CameraErrors::default()
            && self.timing == TimingErrors::default()
            && self.odometry == OdometryErrors::default()
            && self.floor == floor
            && self.optics == OpticsErrors::default()
    }

    /// Checks every magnitude once: finite, non-negative, probabilities within 0..1, and
    /// below a bound past which the "error" would be a different robot.
    pub fn validate(&self) -> Result<(), SimError> {
        let (m, c, t, o, f) = (
            &self.map,
            &self.camera,
            &self.timing,
            &self.odometry,
            &self.floor,
        );
        let op = &self.optics;
        let checks: [(&'static str, f64, f64); 26] = [
            ("map.position_sigma_m", m.position_sigma_m, 1.0),
            ("map.rotation_sigma_rad", m.rotation_sigma_rad, 0.5),
            ("map.tilt_sigma_rad", m.tilt_sigma_rad, 0.5),
            ("camera.focal_sigma", c.focal_sigma, 0.2),
            ("camera.principal_sigma_px", c.principal_sigma_px, 100.0),
            ("camera.distortion_sigma", c.distortion_sigma, 0.5),
            (
                "camera.mount_position_sigma_m",
                c.mount_position_sigma_m,
                0.2,
            ),
            ("camera.mount_yaw_sigma_rad", c.mount_yaw_sigma_rad, 0.5),
            ("camera.mount_tilt_sigma_rad", c.mount_tilt_sigma_rad, 0.5),
            ("camera.vibration_sigma_rad", c.vibration_sigma_rad, 0.2),
            ("camera.vibration_hz", c.vibration_hz, 100.0),
            ("timing.camera_offset_s", t.camera_offset_s.abs(), 1.0),
            ("timing.camera_offset_sigma_s", t.camera_offset_sigma_s, 1.0),
            ("timing.jitter_s", t.jitter_s, 0.1),
            ("timing.late_rate", t.late_rate, 1.0),
            ("timing.late_s", t.late_s, 2.0),
            ("timing.drop_rate", t.drop_rate, 1.0),
            ("odometry.wheel_radius_sigma", o.wheel_radius_sigma, 0.2),
            (
                "odometry.wheel_separation_sigma",
                o.wheel_separation_sigma,
                0.2,
            ),
            ("odometry.turn_slip", o.turn_slip, 0.5),
            ("odometry.accel_slip_s", o.accel_slip_s, 0.5),
            ("floor.tilt_sigma_rad", f.tilt_sigma_rad, 0.2),
            ("optics.readout_s", op.readout_s, 1.0),
            ("optics.defocus_sigma_px", op.defocus_sigma_px, 8.0),
            ("optics.vignetting", op.vignetting, 1.0),
            ("optics.light_variation", op.light_variation, 1.0),
        ];
        for (name, value, max) in checks {
            if !(value.is_finite() && (0.0..=max).contains(&value)) {
                return Err(SimError::InvalidConfig {
                    name,
                    value,
                    reason: if value.is_finite() && value > max {
                        "is beyond what this error source can mean"
                    } else {
                        "must be finite and non-negative"
                    },
                });
            }
        }
        if !t.camera_offset_s.is_finite() {
            return Err(SimError::InvalidConfig {
                name: "timing.camera_offset_s",
                value: t.camera_offset_s,
                reason: "must be finite",
            });
        }
        if !(f.wavelength_m.is_finite() && (0.05..=100.0).contains(&f.wavelength_m)) {
            return Err(SimError::InvalidConfig {
                name: "floor.wavelength_m",
                value: f.wavelength_m,
                reason: "must be within 0.05..100 m",
            });
        }
        Ok(())
    }
}

/// The true values a run's profile drew: what the world really is, where the robot is told
/// the nominal values.
#[derive(Debug, Clone, PartialEq)]
pub struct ErrorDraw {
    /// The true camera model (the renderer's and the geometric camera's).
    pub camera: CameraModel,
    /// The calibration the robot is told: the nominal model with the distortion residual.
    pub told_camera: CameraModel,
    /// The true `base_from_camera`.
    pub base_from_camera: Se3,
    /// The true tag poses.
    pub tags: Vec<MappedTag>,
    /// What the robot should estimate to undo the draw ([`CalibrationTruth`]).
    pub calibration: CalibrationTruth,
    floor: FloorField,
    wheel_radius_error: f64,
}

/// The calibration parameters a run's errors set, as an estimator would name them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationTruth {
    /// Mean camera stamp minus true mid-exposure time (s), jitter aside.
    pub camera_time_offset_s: f64,
    /// Yaw of the true mount against the nominal one, about the base's vertical at the
    /// camera's origin (rad): `base_from_camera_true = (R_z(yaw) ..) base_from_camera_nominal`.
    pub mount_yaw_rad: f64,
    /// True radius over nominal, common to both wheels (the per-wheel encoder scale of
    /// `OdometryNoise` comes on top: see [`CalibrationTruth::wheel_travel_scale`]).
    pub wheel_radius_scale: f64,
    /// True separation over nominal.
    pub wheel_separation_scale: f64,
    /// Per wheel (left, right): true travel over the travel the encoders report, turn slip
    /// and noise aside; an EKF's wheel-scale state `1 + eps` estimates this.
    pub wheel_travel_scale: [f64; 2],
}

impl ErrorDraw {
    /// Draws the true world from `profile` with `rng` (a stream of its own), given the
    /// nominal camera, mount and tags, and the per-wheel encoder scales the simulator drew.
    pub fn draw(
        profile: &ErrorProfile,
        rng: &mut Rng,
        camera: &CameraModel,
        base_from_camera: &Se3,
        tags: &[MappedTag],
        encoder_scale: [f64; 2],
    ) -> Result<ErrorDraw, SimError> {
        profile.validate()?;
        // Always the same number of draws in the same order, whatever is zero, so that
        // switching one source on does not reshuffle the others.
        let g = |rng: &mut Rng, s: f64| {
            let n = rng.normal();
            n * s
        };
        // Intrinsics.
        let c = &profile.camera;
        let e_f = g(rng, c.focal_sigma);
        let e_a = g(rng, 0.25 * c.focal_sigma);
        let dcx = g(rng, c.principal_sigma_px);
        let dcy = g(rng, c.principal_sigma_px);
        let dk1 = g(rng, c.distortion_sigma);
        let mut true_camera = *camera;
        if profile.camera.focal_sigma > 0.0 || profile.camera.principal_sigma_px > 0.0 {
            true_camera.fx *= 1.0 + e_f;
            true_camera.fy *= 1.0 + e_f + e_a;
            true_camera.cx += dcx;
            true_camera.cy += dcy;
            true_camera.validate()?;
        }
        let mut told_camera = *camera;
        if profile.camera.distortion_sigma > 0.0
            && matches!(camera.lens, tagnav_core::Lens::Pinhole)
        {
            told_camera.distortion.k1 += dk1;
            told_camera.validate()?;
        }
        // Mount.
        let yaw = g(rng, c.mount_yaw_sigma_rad);
        let roll = g(rng, c.mount_tilt_sigma_rad);
        let pitch = g(rng, c.mount_tilt_sigma_rad);
        let dt = nalgebra::Vector3::new(
            g(rng, c.mount_position_sigma_m),
            g(rng, c.mount_position_sigma_m),
            g(rng, c.mount_position_sigma_m),
        );
        let turned = c.mount_yaw_sigma_rad > 0.0 || c.mount_tilt_sigma_rad > 0.0;
        let r_delta = tagnav_core::So3::from_rpy(roll, pitch, yaw);
        let mut true_mount = *base_from_camera;
        if turned {
            true_mount = Se3::new(
                r_delta * base_from_camera.rotation,
                base_from_camera.translation,
            );
        }
        if c.mount_position_sigma_m > 0.0 {
            true_mount = Se3::new(true_mount.rotation, true_mount.translation + dt);
        }
        // Timing.
        let t = &profile.timing;
        let offset = t.camera_offset_s + g(rng, t.camera_offset_sigma_s);
        // Odometry.
        let o = &profile.odometry;
        let e_r = g(rng, o.wheel_radius_sigma);
        let e_b = g(rng, o.wheel_separation_sigma);
        // Floor.
        let floor = FloorField::draw(&profile.floor, rng);
        // Map: one draw per tag, in file order.
        let m = &profile.map;
        let mut true_tags = tags.to_vec();
        for tag in &mut true_tags {
            let (px, py, pz) = (
                g(rng, m.position_sigma_m),
                g(rng, m.position_sigma_m),
                g(rng, m.position_sigma_m),
            );
            let (rx, ry, rz) = (
                g(rng, m.tilt_sigma_rad),
                g(rng, m.tilt_sigma_rad),
                g(rng, m.rotation_sigma_rad),
            );
            if *m != MapErrors::default() {
                // In the tag's own frame: in-plane shift, out of the wall only, turns about
                // its axes.
                let out = pz.abs() + tag.size * (rx.abs() + ry.abs());
                let tag_from_true = Se3::from_xyz_rpy(px, py, out, rx, ry, rz);
                tag.map_from_tag = tag.map_from_tag * tag_from_true;
            }
        }
        let calibration = CalibrationTruth {
            camera_time_offset_s: offset,
            mount_yaw_rad: if turned {
                // The yaw part of `R_delta` as seen in the plane.
                let m = r_delta.matrix();
                m[(1, 0)].atan2(m[(0, 0)])
            } else {
                0.0
            },
            wheel_radius_scale: 1.0 + e_r,
            wheel_separation_scale: 1.0 + e_b,
            wheel_travel_scale: encoder_scale.map(|s| (1.0 + e_r) / (1.0 + s)),
        };
        Ok(ErrorDraw {
            camera: true_camera,
            told_camera,
            base_from_camera: true_mount,
            tags: true_tags,
            calibration,
            floor,
            wheel_radius_error: e_r,
        })
    }

    /// The common wheel radius error `e_r` (true radius = nominal `(1 + e_r)`).
    pub fn wheel_radius_error(&self) -> f64 {
        self.wheel_radius_error
    }

    /// The base's 3-D pose on the floor at planar pose `map_from_base`: the floor's height
    /// and slope under it (the identity lift when the floor is flat).
    pub fn map_from_base3(&self, map_from_base: &Se2) -> Se3 {
        self.floor.lift(map_from_base)
    }
}

/// The floor's height field (see the module docs); flat when `amplitude` is zero.
#[derive(Debug, Clone, Copy, PartialEq)]
struct FloorField {
    amplitude: f64,
    /// Wave vectors (rad/m) and phases.
    waves: [(f64, f64, f64); 3],
}

impl FloorField {
    fn draw(f: &FloorErrors, rng: &mut Rng) -> FloorField {
        let k = std::f64::consts::TAU / f.wavelength_m;
        let mut waves = [(0.0, 0.0, 0.0); 3];
        for w in &mut waves {
            let dir = rng.range(0.0, std::f64::consts::TAU);
            let phase = rng.range(0.0, std::f64::consts::TAU);
            *w = (k * dir.cos(), k * dir.sin(), phase);
        }
        // Slope of one wave along x: a k_x cos(.), mean square a^2 k_x^2 / 2; summed over
        // three waves in random directions the expected mean square per axis is
        // a^2 k^2 3 / 4, so a = tilt / (k sqrt(3/4)).
        let amplitude = f.tilt_sigma_rad / (k * 0.75f64.sqrt());
        FloorField { amplitude, waves }
    }

    fn lift(&self, b: &Se2) -> Se3 {
        if self.amplitude == 0.0 {
            return b.to_se3();
        }
        let (mut h, mut gx, mut gy) = (0.0, 0.0, 0.0);
        for &(kx, ky, phase) in &self.waves {
            let arg = kx * b.x + ky * b.y + phase;
            h += self.amplitude * arg.sin();
            gx += self.amplitude * kx * arg.cos();
            gy += self.amplitude * ky * arg.cos();
        }
        // Slope along the heading lifts the nose: a negative pitch about the base's y
        // (x forward, z up); slope to the left lowers the right side: a positive roll.
        let (c, s) = (b.theta.cos(), b.theta.sin());
        let along = gx * c + gy * s;
        let across = -gx * s + gy * c;
        Se3::from_xyz_rpy(b.x, b.y, h, across.atan(), -along.atan(), b.theta)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tagnav_core::TagFamilyKind;

    fn tag() -> MappedTag {
        MappedTag {
            family: TagFamilyKind::Tag36h11,
            id: 1,
            size: 0.14,
            map_from_tag: Se3::from_xyz_rpy(1.0, 0.0, 0.3, 0.0, 0.0, 0.0),
            position_sigma: None,
        }
    }

    #[test]
    fn ideal_draw_is_the_nominal_world() {
        let cam = CameraModel::d435_640x480();
        let mount = Se3::from_xyz_rpy(0.1, 0.0, 0.3, -1.5, 0.0, -1.5);
        let mut rng = Rng::new(7);
        let d = ErrorDraw::draw(
            &ErrorProfile::ideal(),
            &mut rng,
            &cam,
            &mount,
            &[tag()],
            [0.0; 2],
        )
        .unwrap();
        assert_eq!(d.camera, cam);
        assert_eq!(d.told_camera, cam);
        assert_eq!(d.base_from_camera, mount);
        assert_eq!(d.tags, vec![tag()]);
        assert_eq!(d.calibration.camera_time_offset_s, 0.0);
        assert_eq!(d.calibration.wheel_travel_scale, [1.0, 1.0]);
        let b = Se2::new(0.3, -0.2, 0.7);
        assert_eq!(d.map_from_base3(&b), b.to_se3());
    }

    #[test]
    fn draws_are_seeded_and_sized_as_the_profile_says() {
        let cam = CameraModel::d435_640x480();
        let mount = Se3::from_xyz_rpy(0.1, 0.0, 0.3, -1.5, 0.0, -1.5);
        let p = ErrorProfile::thesis_lab();
        let draw = |seed| {
            let mut rng = Rng::new(seed);
            ErrorDraw::draw(&p, &mut rng, &cam, &mount, &[tag()], [0.0; 2]).unwrap()
        };
        assert_eq!(draw(3), draw(3));
        assert_ne!(draw(3), draw(4));
        // Over many draws the spreads match the profile's sigmas.
        let n = 2000;
        let (mut f2, mut yaw2, mut off, mut pos2) = (0.0, 0.0, 0.0, 0.0);
        for s in 0..n {
            let d = draw(s);
            f2 += (d.camera.fx / cam.fx - 1.0).powi(2);
            yaw2 += d.calibration.mount_yaw_rad.powi(2);
            off += d.calibration.camera_time_offset_s;
            // In the wall's plane (the test tag's frame is the map's): the normal part is
            // one-sided and lifted to clear the tilt.
            let shift = d.tags[0].map_from_tag.translation - tag().map_from_tag.translation;
            pos2 += shift.x * shift.x + shift.y * shift.y;
        }
        let n = n as f64;
        let rel = |got: f64, want: f64| (got / want - 1.0).abs();
        assert!(rel((f2 / n).sqrt(), p.camera.focal_sigma) < 0.1);
        assert!(rel((yaw2 / n).sqrt(), p.camera.mount_yaw_sigma_rad) < 0.1);
        assert!(rel(off / n, p.timing.camera_offset_s) < 0.05);
        assert!(rel((pos2 / (2.0 * n)).sqrt(), p.map.position_sigma_m) < 0.1);
    }

    #[test]
    fn the_floor_has_the_slope_it_was_given() {
        let f = FloorErrors {
            tilt_sigma_rad: 0.01,
            wavelength_m: 1.0,
        };
        let mut sum2 = 0.0;
        let mut n = 0.0;
        for seed in 0..40 {
            let field = FloorField::draw(&f, &mut Rng::new(seed));
            for i in 0..50 {
                let b = Se2::new(0.173 * i as f64, 0.071 * i as f64, 0.0);
                let lifted = field.lift(&b);
                let (roll, pitch, _) = lifted.rotation.to_rpy();
                sum2 += roll * roll + pitch * pitch;
                n += 2.0;
            }
        }
        let rms = (sum2 / n).sqrt();
        assert!((rms / 0.01 - 1.0).abs() < 0.15, "rms slope {rms}");
    }

    #[test]
    fn profiles_parse_back_and_bad_values_name_the_field() {
        for name in PROFILE_NAMES {
            let p = ErrorProfile::by_name(name).unwrap();
            assert_eq!(ErrorProfile::from_yaml(&p.to_yaml(), "x.yaml").unwrap(), p);
        }
        assert!(ErrorProfile::ideal().is_ideal());
        assert!(!ErrorProfile::thesis_lab().is_ideal());
        let e = ErrorProfile::from_yaml("timing:\n  drop_rate: 1.5\n", "e.yaml").unwrap_err();
        let text = e.to_string();
        assert!(
            text.contains("e.yaml") && text.contains("timing.drop_rate"),
            "{text}"
        );
        let e = ErrorProfile::from_yaml("camera:\n  focal: 0.1\n", "e.yaml").unwrap_err();
        assert!(e.to_string().contains("focal"), "{e}");
        assert!(matches!(
            ErrorProfile::by_name("lab"),
            Err(SimError::UnknownErrorProfile(_))
        ));
    }
}

#[cfg(test)]
mod example_files {
    use super::*;

    /// Every number of two profiles, in one order (the YAML's).
    fn numbers(p: &ErrorProfile) -> Vec<f64> {
        let (m, c, t, o, f) = (&p.map, &p.camera, &p.timing, &p.odometry, &p.floor);
        vec![
            m.position_sigma_m,
            m.rotation_sigma_rad,
            m.tilt_sigma_rad,
            c.focal_sigma,
            c.principal_sigma_px,
            c.distortion_sigma,
            c.mount_position_sigma_m,
            c.mount_yaw_sigma_rad,
            c.mount_tilt_sigma_rad,
            c.vibration_sigma_rad,
            c.vibration_hz,
            t.camera_offset_s,
            t.camera_offset_sigma_s,
            t.jitter_s,
            t.late_rate,
            t.late_s,
            t.drop_rate,
            o.wheel_radius_sigma,
            o.wheel_separation_sigma,
            o.turn_slip,
            o.accel_slip_s,
            f.tilt_sigma_rad,
            f.wavelength_m,
            p.optics.readout_s,
            p.optics.defocus_sigma_px,
            p.optics.vignetting,
            p.optics.light_variation,
        ]
    }

    /// The example files under `examples/errors/` say what the built-in profiles are (to
    /// the 6 digits the files give angles in).
    #[test]
    fn the_example_files_are_the_built_in_profiles() {
        for (name, text) in [
            (
                "thesis-lab",
                include_str!("../../../examples/errors/thesis-lab.yaml"),
            ),
            (
                "home-made",
                include_str!("../../../examples/errors/home-made.yaml"),
            ),
        ] {
            let file = ErrorProfile::from_yaml(text, name).unwrap();
            let builtin = ErrorProfile::by_name(name).unwrap();
            for (a, b) in numbers(&file).iter().zip(numbers(&builtin)) {
                assert!(
                    (a - b).abs() <= 1e-5 * b.abs().max(1e-3),
                    "{name}: {a} vs {b}"
                );
            }
        }
    }
}
