//! The camera renderer: per-pixel ray casting of the room's planes.
//!
//! A frame is rendered in passes, each in its own module (their docs carry the model):
//! 1. `view`: the frame's camera pose, each pixel's ray `D = R (x_n, y_n, 1)` (through the
//!    camera's lens model: pinhole with plumb_bob, or equidistant fisheye up to 85 degrees
//!    off the axis), and the tags' projected boxes; for a level undistorted camera the per-column tables
//!    (`level`: the faces a column's rays meet, shared by all of its rows).
//! 2. `centre`: pass 1, the centre sample of every pixel, its surface (`surface`) and
//!    depth: the nearest face or floor (`shade`, `level`), textured (`texture`), and
//!    the tags in front of it, box-filtered (`tag`); with half-rate shading a level
//!    camera interpolates between agreeing exact samples (`half_rate`).
//! 3. `supersample`: pass 2, the pixels where the surface changes are supersampled, and
//!    each final row's prefix sums are built for the blur.
//! 4. `motion_blur` and `sensor`: pass 3, each row averaged along its pixels' streaks
//!    over the exposure, then noise and quantization to 8 bits.
//!
//! One body serves both builds: `Renderer::render_with` is generic over `POOL` and
//! inlined into [`Renderer::render`] (portable, any thread count) and into
//! `Renderer::render_v3` (one thread, compiled for x86-64-v3 through
//! [`tagnav_core::x86_64_v3`]); the passes' hot helpers are `#[inline(always)]` so that
//! they are compiled inside each build. The two give the same frames bit for bit (Rust
//! never fuses a multiply and an add by itself and keeps the order of every sum).
//! `fast_math` holds the float-to-integer helpers the passes share.

mod centre;
mod fast_math;
mod half_rate;
mod level;
mod lighting;
mod motion_blur;
mod optics;
mod rolling_shutter;
mod sensor;
mod shade;
mod supersample;
mod surface;
mod tag;
mod texture;
mod view;

pub use rolling_shutter::{rolling_projection, Readout};
pub use sensor::ExposureState;
pub use tag::{TAG_BLACK, TAG_WHITE};

use crate::config::CameraSensor;
use crate::world::{Face, Light};
use crate::{SimError, World};
use centre::CentrePass;
use level::{Columns, LevelTables};
use lighting::LightField;
use motion_blur::Motion;
use nalgebra::{Point2, Vector2};
use rolling_shutter::ReadoutMotion;
use std::sync::Mutex;
use surface::SurfaceId;
use tag::RTag;
use tagnav_core::{CameraModel, GrayImage, Lens, MappedTag, Se3};
use texture::Texture;

/// Renders frames of one world.
pub struct Renderer {
    camera: CameraModel,
    sensor: CameraSensor,
    faces: Vec<Face>,
    tags: Vec<RTag>,
    light: Light,
    texture_seed: u32,
    floor: Texture,
    floor_origin: Point2<f64>,
    walls: Vec<Texture>,
    /// The background's value noise baked over azimuth (+ pi) and elevation slope
    /// (+ its largest baked slope, see `texture`).
    sky: Texture,
    /// Standard normals for the sensor noise (see `sensor::noise_table`).
    noise: Vec<f32>,
    /// `(1 / fx, 1 / fy)`.
    inv_f: Vector2<f64>,
    /// Undistorted normalized coordinates at pixel corners, `(W+1) x (H+1)`.
    corners_n: Vec<Vector2<f64>>,
    undistorted: bool,
    /// `0..tags.len()`.
    all_tags: Vec<u16>,
    /// Each face's [`Face::direction`].
    directions: Vec<Vector2<f64>>,
    /// Frame buffers for [`Renderer::render`], one set per frame being rendered at once
    /// (taken out for a frame, put back after: frames may render concurrently).
    scratch: Mutex<Vec<Scratch>>,
    /// Whether one-thread frames may take the x86-64-v3 build ([`Renderer::set_fast_path`]).
    fast_path: bool,
    /// The light across the arena (`CameraSensor::light_variation`), baked in.
    light_field: Option<LightField>,
    /// Per-pixel vignetting gains (`CameraSensor::vignetting`), `w x h`.
    vignette: Option<Vec<f32>>,
    /// The defocus kernel's taps (`CameraSensor::defocus_sigma_px`; `[1]` for none).
    defocus: Vec<f32>,
}

/// The widest angle off the optical axis (rad, 85 degrees) at which a fisheye's pixels are
/// drawn: the ray table holds `(X/Z, Y/Z)`, which grows without bound toward 90 degrees.
const FISHEYE_MAX_RENDER_THETA: f64 = 85.0 * std::f64::consts::PI / 180.0;

/// A fisheye pixel's normalized coordinates `(X/Z, Y/Z)` for the ray table: its ray, or for
/// rays more than [`FISHEYE_MAX_RENDER_THETA`] off the axis (including those behind the
/// camera plane) the ray at that angle in the same azimuth. `None` outside the lens model.
fn fisheye_normalized(camera: &CameraModel, px: &Point2<f64>) -> Option<Vector2<f64>> {
    let d = camera.pixel_to_ray(px)?;
    let (r, z) = (d.x.hypot(d.y), d.z);
    let max_tan = FISHEYE_MAX_RENDER_THETA.tan();
    if z > 0.0 && r <= max_tan * z {
        return Some(Vector2::new(d.x / z, d.y / z));
    }
    Some(Vector2::new(d.x, d.y) * (max_tan / r))
}

/// The buffers one frame is rendered in (refilled each frame, kept for the next).
#[derive(Default)]
struct Scratch {
    radiance: Vec<f32>,
    ids: Vec<SurfaceId>,
    depth: Vec<f32>,
    prefix: Vec<f64>,
    /// The column tables of a level camera.
    level: LevelTables,
    /// The lens and rolling-shutter passes' images (`sensor::expose_effects`).
    effects: [Vec<f32>; 2],
}

impl Renderer {
    /// Prepares the ray table, the faces and the tags' bitmaps (at their true poses).
    pub fn new(
        world: &World,
        tags: &[MappedTag],
        camera: CameraModel,
        sensor: CameraSensor,
        seed: u64,
    ) -> Result<Self, SimError> {
        camera.validate()?;
        let (w, h) = (camera.width as usize, camera.height as usize);
        tagnav_core::image::check_dimensions(w, h, tagnav_core::image::DEFAULT_MAX_PIXELS)?;
        let mut corners_n = Vec::with_capacity((w + 1) * (h + 1));
        for j in 0..=h {
            for i in 0..=w {
                let px = Point2::new(i as f64, j as f64);
                let n = match camera.lens {
                    Lens::Pinhole => camera.pixel_to_normalized(&px),
                    Lens::Equidistant(_) => fisheye_normalized(&camera, &px),
                };
                let n = n.unwrap_or_else(|| {
                    Vector2::new(
                        (px.x - camera.cx) / camera.fx,
                        (px.y - camera.cy) / camera.fy,
                    )
                });
                corners_n.push(n);
            }
        }
        let light = world.light().clone();
        let light_field = LightField::new(sensor.light_variation, seed);
        let mut rtags = tags
            .iter()
            .map(|t| RTag::new(t, &light))
            .collect::<Result<Vec<_>, _>>()?;
        if let Some(f) = &light_field {
            for t in &mut rtags {
                t.irradiance *= f.factor(t.origin.x, t.origin.y);
            }
        }
        let (lo, hi) = world.bounds();
        let mut this = Self {
            undistorted: camera.is_ideal_pinhole(),
            inv_f: Vector2::new(1.0 / camera.fx, 1.0 / camera.fy),
            camera,
            sensor,
            faces: world.faces().to_vec(),
            tags: rtags,
            light,
            texture_seed: (world.texture_seed() as u32) ^ 0x5bd1_e995,
            floor: Texture::bake(1, 1, 1.0, |_, _, _| 0.0),
            floor_origin: lo,
            walls: Vec::new(),
            sky: Texture::bake(1, 1, 1.0, |_, _, _| 0.0),
            noise: sensor::noise_table(seed, w),
            corners_n,
            all_tags: (0..tags.len() as u16).collect(),
            directions: world.faces().iter().map(Face::direction).collect(),
            scratch: Mutex::new(Vec::new()),
            fast_path: true,
            light_field,
            vignette: None,
            defocus: optics::gaussian_taps(sensor.defocus_sigma_px),
        };
        this.vignette = this.vignetting_table();
        this.bake_textures(lo, hi);
        Ok(this)
    }

    /// The camera model.
    pub fn camera(&self) -> &CameraModel {
        &self.camera
    }

    /// A set of frame buffers (`pixels` long) from the pool, or a new one.
    fn take_scratch(&self, pixels: usize) -> Scratch {
        // A poisoned lock only means another frame panicked mid-render; the buffers are
        // refilled before use either way.
        let mut pool = self.scratch.lock().unwrap_or_else(|e| e.into_inner());
        let mut s = pool.pop().unwrap_or_default();
        drop(pool);
        s.radiance.resize(pixels, 0.0);
        s.ids.resize(pixels, SurfaceId::BACKGROUND);
        s.depth.resize(pixels, 0.0);
        s
    }

    /// Returns a frame's buffers to the pool.
    fn put_scratch(&self, s: Scratch) {
        self.scratch
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(s);
    }

    /// Sets the number of render threads (0 = rayon's pool, 1 = this thread only).
    pub fn set_threads(&mut self, threads: usize) {
        self.sensor.threads = threads;
    }

    /// Sets whether one-thread frames take the renderer's x86-64-v3 build where the CPU
    /// has it (the default; `tagnav_core::simd`). The frames are the same bit for bit
    /// either way: off is for comparing the two.
    pub fn set_fast_path(&mut self, on: bool) {
        self.fast_path = on;
    }

    /// Sets whether motion blur is applied.
    pub fn set_blur(&mut self, blur: bool) {
        self.sensor.blur = blur;
    }

    /// Sets the read and shot noise (gray levels).
    pub fn set_noise(&mut self, read: f64, shot: f64) {
        self.sensor.read_noise = read;
        self.sensor.shot_noise = shot;
    }

    /// Renders one frame exposed from `map_from_camera[0]` to `[2]` (middle `[1]`) with
    /// the given gain and exposure time (s); `seed` seeds the sensor noise. Returns the
    /// image and its mean level. With a rolling shutter (`CameraSensor::readout_s > 0`)
    /// the readout's motion is taken as the exposure's at constant velocity
    /// ([`Readout::from_exposure`]); [`Renderer::render_rolling`] takes it from the
    /// trajectory.
    pub fn render(
        &self,
        map_from_camera: &[Se3; 3],
        gain: f64,
        exposure: f64,
        seed: u64,
    ) -> Result<(GrayImage, f64), SimError> {
        let readout = (self.sensor.readout_s > 0.0)
            .then(|| Readout::from_exposure(map_from_camera, exposure, self.sensor.readout_s))
            .flatten();
        self.render_rolling(map_from_camera, readout.as_ref(), gain, exposure, seed)
    }

    /// [`Renderer::render`] with the rolling shutter's readout poses: `readout` holds
    /// `map_from_camera` at the middle of the first and of the last row's exposure
    /// (`CameraSensor::readout_s` apart, `map_from_camera[1]` halfway); `None`, or a
    /// `readout_s` of 0, is a global shutter. `map_from_camera` is the exposure of the
    /// middle row.
    pub fn render_rolling(
        &self,
        map_from_camera: &[Se3; 3],
        readout: Option<&Readout>,
        gain: f64,
        exposure: f64,
        seed: u64,
    ) -> Result<(GrayImage, f64), SimError> {
        let readout = readout.filter(|_| self.sensor.readout_s > 0.0);
        #[cfg(target_arch = "x86_64")]
        if self.fast_path && self.sensor.threads == 1 && tagnav_core::simd::has_x86_64_v3() {
            // SAFETY: `render_v3` needs the x86-64-v3 features, which this CPU has (checked
            // above).
            #[allow(unsafe_code)]
            return unsafe { self.render_v3(map_from_camera, readout, gain, exposure, seed) };
        }
        self.render_with::<true>(map_from_camera, readout, gain, exposure, seed)
    }

    tagnav_core::x86_64_v3! {
        /// [`Renderer::render`] on one thread, compiled for x86-64-v3: the same body
        /// ([`Renderer::render_with`]), so the same frame bit for bit. One-thread only, so
        /// that each pass's closure has one call site and is inlined here, where the
        /// features apply (a closure does not inherit them).
        unsafe fn render_v3(
            &self,
            map_from_camera: &[Se3; 3],
            readout: Option<&Readout>,
            gain: f64,
            exposure: f64,
            seed: u64,
        ) -> Result<(GrayImage, f64), SimError> {
            self.render_with::<false>(map_from_camera, readout, gain, exposure, seed)
        }
    }

    /// The renderer, the passes in order; `POOL` false leaves out the thread-pool paths
    /// (whatever `CameraSensor::threads` says) and inlines the hot helpers (the x86-64-v3
    /// build).
    #[inline(always)]
    fn render_with<const POOL: bool>(
        &self,
        map_from_camera: &[Se3; 3],
        readout: Option<&Readout>,
        gain: f64,
        exposure: f64,
        seed: u64,
    ) -> Result<(GrayImage, f64), SimError> {
        let (w, h) = (self.camera.width as usize, self.camera.height as usize);
        let view = self.prepare_view(&map_from_camera[1]);
        // (Buffers kept in the renderer, refilled each frame.)
        let mut scratch = self.take_scratch(w * h);
        let mut level = std::mem::take(&mut scratch.level);
        let n = self.sensor.edge_supersampling.max(1) as usize;
        self.fill_level_tables::<POOL>(&view, n, &mut level);
        let scale = (exposure * gain / self.sensor.exposure) as f32 * 255.0;
        let one_thread = !POOL || self.sensor.threads == 1;
        // Pass 1: centre samples.
        let mut radiance = std::mem::take(&mut scratch.radiance);
        let mut ids = std::mem::take(&mut scratch.ids);
        let mut depth = std::mem::take(&mut scratch.depth);
        CentrePass::<POOL> {
            r: self,
            view: &view,
            columns: view.level_columns.then(|| Columns::new(&level)),
            scale,
            pure: self.pure_cell_bits(scale),
            half: self.sensor.half_rate_shading && view.level_columns,
            w,
            h,
        }
        .run(&mut radiance, &mut ids, &mut depth, one_thread);
        // Pass 2: supersample pixels where the surface changes; the rows' prefix sums.
        let blur = self.sensor.blur;
        let moving = blur && (map_from_camera[0].log() - map_from_camera[2].log()).norm() > 1e-12;
        // Row prefix sums of the sharp image, `prefix[j (w+1) + i]` = sum of row j's first
        // i pixels (for the exact streak integrals), built row by row once a row is final.
        let mut prefix = std::mem::take(&mut scratch.prefix);
        prefix.resize(h * (w + 1), 0.0);
        self.supersample_pass::<POOL>(
            &view,
            &level.sub_cols,
            &ids,
            n,
            scale,
            moving,
            &mut radiance,
            &mut prefix,
        );
        // Pass 3: motion blur, noise, quantization.
        let mut out = vec![0u8; w * h];
        let motion = Motion::new(map_from_camera, self.camera.fx, self.camera.fy);
        let images = (&radiance[..], &depth[..], &prefix[..]);
        if readout.is_some() || self.vignette.is_some() || self.defocus.len() > 1 {
            // The lens and the rolling shutter: whole-image passes before the noise.
            let rows = readout.map(|r| {
                ReadoutMotion::new(r, &map_from_camera[1], self.camera.fx, self.camera.fy)
            });
            self.expose_effects::<POOL>(
                (&motion, rows.as_ref()),
                moving,
                images,
                gain,
                seed,
                &mut scratch.effects,
                &mut out,
            );
        } else {
            self.expose::<POOL>(&motion, moving, images, gain, seed, &mut out);
        }
        let mean = out.iter().map(|&v| v as u64).sum::<u64>() as f64 / out.len() as f64;
        self.put_scratch(Scratch {
            radiance,
            ids,
            depth,
            prefix,
            level,
            effects: scratch.effects,
        });
        Ok((GrayImage::from_vec(w, h, out)?, mean))
    }
}
