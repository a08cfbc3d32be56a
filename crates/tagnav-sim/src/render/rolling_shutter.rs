//! Rolling shutter: each row exposed at its own time.
//!
//! Row `j` of `H` is exposed centred at `mid + tau_j readout`, `tau_j = j / (H - 1) - 1/2`
//! (`CameraSensor::readout_s`). The frame is rendered sharp at the mid pose and motion
//! blurred (`motion_blur`); then each output pixel `p` of row `j` takes the blurred image
//! at `p - tau_j m(p)`, bilinearly interpolated, where
//!
//! `m(p) = pi(T_last q) - pi(T_first q)`
//!
//! is the image motion over the readout of the point `q` the mid camera sees at `p` (at
//! its depth, at most 50 m), `T_first` and `T_last` the cameras at the middle of the first
//! and the last row's exposure seen from the mid one ([`Readout`]), `pi` the pinhole (or
//! the lens model of a fisheye). For an undistorted camera `m(p)` is evaluated as the
//! flow field of the body twist from the first to the last row's camera (one division a
//! pixel; the twist is the two poses' central difference, so the two agree to third order
//! in the motion). So the shift is the image velocity times the row's time
//! offset, to first order in the motion, whatever the exposure time: a global-shutter
//! frame taken at row `j`'s pose matches row `j` (a test holds this). The depth is the
//! output pixel's, so at a depth step the shift of the nearer surface applies to both
//! sides for the width of the shift (parallax of a translating camera only; a rotation's
//! shift does not depend on depth).
//!
//! The geometric camera uses the same first-order model: a tag corner seen at `p_mid`,
//! `p_first` and `p_last` from the three poses lands at `p = p_mid + tau(p_y) (p_last -
//! p_first)`, solved exactly for its own row (the relation is linear in `p_y`).

use super::motion_blur::Motion;
use super::Renderer;
use nalgebra::{Point2, Point3, Vector3, Vector6};
use tagnav_core::{Lens, Se3};

/// The camera poses at the middle of the first and of the last row's exposure, for a
/// rolling shutter (`CameraSensor::readout_s` apart, the frame's mid pose halfway).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Readout {
    /// `map_from_camera` at `mid - readout_s / 2` (row 0).
    pub map_from_camera_first: Se3,
    /// `map_from_camera` at `mid + readout_s / 2` (row `H - 1`).
    pub map_from_camera_last: Se3,
}

impl Readout {
    /// The readout poses of a camera moving at constant velocity through the exposure
    /// `map_from_camera` (start, mid, end; `exposure` s long): the motion from start to
    /// end, scaled to `readout_s` about the mid pose. `None` for a non-positive exposure.
    pub fn from_exposure(
        map_from_camera: &[Se3; 3],
        exposure: f64,
        readout_s: f64,
    ) -> Option<Self> {
        if !(exposure > 0.0 && exposure.is_finite() && readout_s.is_finite()) {
            return None;
        }
        // Body twist over the exposure, in the camera frame.
        let xi: Vector6<f64> = (map_from_camera[0].inverse() * map_from_camera[2]).log();
        let half = xi * (0.5 * readout_s / exposure);
        Some(Self {
            map_from_camera_first: map_from_camera[1] * Se3::exp(&-half),
            map_from_camera_last: map_from_camera[1] * Se3::exp(&half),
        })
    }
}

/// The camera's motion over the readout, for the renderer: the first and last rows'
/// cameras seen from the mid one (the image motion through the lens model, for distorted
/// and fisheye cameras), and the body twist `(rho, phi)` from the first to the last (for
/// an undistorted camera's flow field, see [`Renderer::rolling_row`]).
pub(super) struct ReadoutMotion {
    cameras: Motion,
    rho: Vector3<f32>,
    phi: Vector3<f32>,
}

impl ReadoutMotion {
    /// The motion over `readout` about the mid camera `map_from_camera_mid` of focal
    /// lengths `fx`, `fy` (px).
    pub(super) fn new(readout: &Readout, map_from_camera_mid: &Se3, fx: f64, fy: f64) -> Self {
        let poses = [
            readout.map_from_camera_first,
            *map_from_camera_mid,
            readout.map_from_camera_last,
        ];
        let xi = (readout.map_from_camera_first.inverse() * readout.map_from_camera_last).log();
        Self {
            cameras: Motion::new(&poses, fx, fy),
            rho: Vector3::new(xi[0], xi[1], xi[2]).cast::<f32>(),
            phi: Vector3::new(xi[3], xi[4], xi[5]).cast::<f32>(),
        }
    }
}

/// The image `img` (rows of `w`) at `(x, y)` (pixel-centre coordinates: pixel `k`'s centre
/// at `k`), bilinear, the position clamped to `[0, bounds.0] x [0, bounds.1]` (just inside
/// the last centres, so that the pixel right of and below the sample's exist).
#[inline(always)]
fn bilinear(img: &[f32], w: usize, bounds: (f32, f32), (x, y): (f32, f32)) -> f32 {
    let (x, y) = (x.clamp(0.0, bounds.0), y.clamp(0.0, bounds.1));
    let (x0, y0) = (x as usize, y as usize);
    let (fx, fy) = (x - x0 as f32, y - y0 as f32);
    let k = y0 * w + x0;
    match (img.get(k..k + 2), img.get(k + w..k + w + 2)) {
        (Some(r0), Some(r1)) => {
            let a = r0[0] + (r0[1] - r0[0]) * fx;
            let b = r1[0] + (r1[1] - r1[0]) * fx;
            a + (b - a) * fy
        }
        _ => 0.0,
    }
}

/// Row `j`'s time offset from the mid-exposure, in readouts: `j / (H - 1) - 1/2`.
#[inline]
pub(super) fn row_offset(j: usize, h: usize) -> f32 {
    if h < 2 {
        return 0.0;
    }
    j as f32 / (h - 1) as f32 - 0.5
}

/// The pixel a map point lands on under a rolling shutter: `camera_from_map` at mid, first
/// and last row; `None` where the lens model has no image of it or the relation has no
/// solution (a vertical image motion over the readout of a whole image height).
pub fn rolling_projection(
    camera: &tagnav_core::CameraModel,
    p_map: &Point3<f64>,
    camera_from_map: &[Se3; 3],
) -> Option<Point2<f64>> {
    let [mid, first, last] = camera_from_map.map(|c| camera.project(&c.transform_point(p_map)));
    let (mid, first, last) = (mid?, first?, last?);
    let m = last - first;
    let h = camera.height as f64;
    if h < 2.0 {
        return Some(mid);
    }
    // Row of `y` (pixel centres at j + 1/2): tau(y) = (y - 1/2) k - 1/2, k = 1 / (H - 1);
    // y = y_mid + tau m_y  =>  tau = ((y_mid - 1/2) k - 1/2) / (1 - m_y k).
    let k = 1.0 / (h - 1.0);
    let den = 1.0 - m.y * k;
    if den <= 0.05 {
        return None;
    }
    let tau = ((mid.y - 0.5) * k - 0.5) / den;
    Some(mid + m * tau)
}

impl Renderer {
    /// The image motion over the readout `m(p)` (px) of pixel `(i, j)` whose hit lies at
    /// `depth` (see the module docs); zero where it has no image in both cameras.
    #[inline(always)]
    fn readout_motion(&self, rs: &ReadoutMotion, (i, j): (usize, usize), depth: f32) -> (f32, f32) {
        let rs = &rs.cameras;
        let n = self.normalized(i as f64 + 0.5, j as f64 + 0.5);
        let t = if depth.is_finite() {
            depth.min(50.0)
        } else {
            50.0
        };
        let q = Vector3::new(n.x as f32 * t, n.y as f32 * t, t);
        let (a, b) = rs.start_end(&q);
        if let Lens::Equidistant(_) = self.camera.lens {
            let p = |q: &Vector3<f32>| {
                self.camera
                    .project(&Point3::new(q.x as f64, q.y as f64, q.z as f64))
            };
            return match (p(&a), p(&b)) {
                (Some(pa), Some(pb)) => ((pb.x - pa.x) as f32, (pb.y - pa.y) as f32),
                _ => (0.0, 0.0),
            };
        }
        if a.z > 1e-3 && b.z > 1e-3 {
            let (fx, fy) = rs.focal();
            (fx * (b.x / b.z - a.x / a.z), fy * (b.y / b.z - a.y / a.z))
        } else {
            (0.0, 0.0)
        }
    }

    /// Row `j` of the rolling-shutter image into `out` (`w` long): the blurred image
    /// `blurred` (`w x h`) at `p - tau_j m(p)`, bilinear, extended at the borders; `dep` the
    /// sharp image's depths, `rs` the readout's motion.
    #[inline(always)]
    pub(super) fn rolling_row(
        &self,
        rs: &ReadoutMotion,
        blurred: &[f32],
        dep: &[f32],
        j: usize,
        out: &mut [f32],
    ) {
        let (w, h) = (self.camera.width as usize, self.camera.height as usize);
        let tau = row_offset(j, h);
        let (wm, hm) = ((w - 1) as f32, (h - 1) as f32);
        let (Some(out), Some(dep)) = (out.get_mut(..w), dep.get(j * w..(j + 1) * w)) else {
            return;
        };
        // Clamped just inside the last pixel centre, so that `x0 + 1` and `y0 + 1` are
        // pixels of the image (the weight of the one beyond is then under 1e-3).
        let bounds = (wm - 1e-3, hm - 1e-3);
        let jc = j as f32;
        if !self.undistorted {
            for (i, (o, &d)) in out.iter_mut().zip(dep).enumerate() {
                let (mx, my) = self.readout_motion(rs, (i, j), d);
                *o = bilinear(blurred, w, bounds, (i as f32 - tau * mx, jc - tau * my));
            }
            return;
        }
        // An undistorted camera: the image motion is the flow field of the body twist
        // `(rho, phi)` over the readout. A static point `q = t (x, y, 1)` moves in the
        // camera as `dq = -(phi x q + rho)`, so (Longuet-Higgins and Prazdny)
        //   dx = -(phi_y - phi_z y) + x c - (rho_x - x rho_z) / t,
        //   dy = -(phi_z x - phi_x) + y c - (rho_y - y rho_z) / t,  c = phi_x y - phi_y x,
        // times the focal lengths. The twist from the first to the last row is their
        // central difference, so this equals the projections' difference to third order
        // in the motion.
        let (fx, fy) = (self.camera.fx as f32, self.camera.fy as f32);
        let (rho, phi) = (rs.rho, rs.phi);
        let y = ((j as f64 + 0.5 - self.camera.cy) * self.inv_f.y) as f32;
        let x0 = ((0.5 - self.camera.cx) * self.inv_f.x) as f32;
        let dx = self.inv_f.x as f32;
        let (ax, ay) = (-(phi.y - phi.z * y), phi.x);
        // In chunks: the source positions first (a loop the compiler vectorizes), then
        // the bilinear samples (gathers).
        const CHUNK: usize = 64;
        let (kx, ky) = (tau * fx, tau * fy);
        let (mut sx, mut sy) = ([0.0f32; CHUNK], [0.0f32; CHUNK]);
        for (c, (oc, dc)) in out.chunks_mut(CHUNK).zip(dep.chunks(CHUNK)).enumerate() {
            let i0 = c * CHUNK;
            for (q, ((px, py), &d)) in sx.iter_mut().zip(sy.iter_mut()).zip(dc).enumerate() {
                let i = (i0 + q) as f32;
                let x = x0 + i * dx;
                // (`min` also takes the background's infinite depth, and a NaN, to 50 m.)
                let inv_t = 1.0 / d.min(50.0);
                let c = phi.x * y - phi.y * x;
                let mx = ax + x * c - (rho.x - x * rho.z) * inv_t;
                let my = ay - phi.z * x + y * c - (rho.y - y * rho.z) * inv_t;
                *px = i - kx * mx;
                *py = jc - ky * my;
            }
            for ((o, &px), &py) in oc.iter_mut().zip(&sx).zip(&sy) {
                *o = bilinear(blurred, w, bounds, (px, py));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tagnav_core::CameraModel;

    #[test]
    fn constant_velocity_readout_spans_the_readout_about_the_mid_pose() {
        // A constant twist (0.5 m/s forward, 1 rad/s of yaw and some pitch) from a pose;
        // 8 ms exposure, 25 ms readout.
        let start = Se3::from_xyz_rpy(1.0, 2.0, 0.3, 0.1, 0.0, 0.5);
        let xi = Vector6::new(0.0, 0.0, 0.5, 0.2, 1.0, 0.0);
        let at = |t: f64| start * Se3::exp(&(xi * t));
        let e = 0.008;
        let poses = [at(-e / 2.0), at(0.0), at(e / 2.0)];
        let r = Readout::from_exposure(&poses, e, 0.025).unwrap();
        let d0 = (at(-0.0125).inverse() * r.map_from_camera_first)
            .log()
            .norm();
        let d1 = (at(0.0125).inverse() * r.map_from_camera_last).log().norm();
        assert!(d0 < 1e-9 && d1 < 1e-9, "{d0} {d1}");
        assert!(Readout::from_exposure(&poses, 0.0, 0.025).is_none());
    }

    #[test]
    fn a_rolling_corner_lands_where_its_own_rows_camera_sees_it() {
        let camera = CameraModel::d435_640x480();
        // Camera looking along +z (camera frame = map frame at rest), panning about its y
        // axis at 1.5 rad/s and sliding down; readout 30 ms.
        let at = |t: f64| {
            let rot = tagnav_core::So3::exp(&Vector3::new(0.0, 1.5 * t, 0.0));
            Se3::new(rot, Vector3::new(0.0, 0.8 * t, 0.0))
        };
        let r = 0.03;
        for p in [
            Point3::new(0.3, -0.4, 2.0),
            Point3::new(-0.5, 0.3, 1.5),
            Point3::new(0.0, 0.0, 3.0),
        ] {
            let cams = [at(0.0), at(-r / 2.0), at(r / 2.0)].map(|m| m.inverse());
            let px = rolling_projection(&camera, &p, &cams).unwrap();
            // The row's own time, from where it landed, and the projection then.
            let tau = (px.y - 0.5) / (camera.height as f64 - 1.0) - 0.5;
            let own = camera
                .project(&at(tau * r).inverse().transform_point(&p))
                .unwrap();
            assert!((px - own).norm() < 0.05, "{px} vs {own}");
            // And the rolling shutter moved it by pixels (not a no-op).
            let mid = camera.project(&p).unwrap();
            if (mid.y - 240.0).abs() > 100.0 {
                assert!((px - mid).norm() > 3.0, "{px} vs {mid}");
            }
        }
    }
}
