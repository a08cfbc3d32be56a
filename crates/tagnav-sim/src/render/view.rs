//! The view: a frame's camera pose, each pixel's ray, and where the tags project.
//!
//! The ray of pixel `(u, v)` is `D = R (x_n, y_n, 1)` from the camera centre `c`, with
//! `(x_n, y_n)` the undistorted normalized coordinates of `(u, v)`: `K^-1 (u, v, 1)` for
//! an undistorted camera, else a table at pixel corners interpolated bilinearly, so lens
//! distortion is rendered exactly at the table points. The ray parameter `t` of a hit is
//! then its depth along the camera's z axis.
//!
//! Per frame, each tag that faces the camera gets its projected pixel box (the bounding box
//! of its outline clipped at the near plane `z = 0.01` m, widened by 3 px; the whole image
//! for a distorted camera), and for an undistorted camera the homography from pixel to
//! cell coordinates on its plane ([`TagHomography`]).

use super::half_rate::TAG_FILL_MIN_CELL_PX;
use super::Renderer;
use nalgebra::{Matrix3, Point3, Vector2, Vector3};
use tagnav_core::Se3;

/// Per-frame camera state.
pub(super) struct View {
    /// Camera centre (map).
    pub(super) c: Point3<f64>,
    /// The rotation of `map_from_camera`.
    pub(super) r: Matrix3<f64>,
    /// Per-tag: visible this frame and its pixel bbox (x0, y0, x1, y1).
    pub(super) tag_boxes: Vec<Option<(f64, f64, f64, f64)>>,
    /// Per-tag (undistorted cameras, tags with a box): pixel -> cell homography.
    pub(super) tag_h: Vec<Option<TagHomography>>,
    /// Per tag: wholly in front of the camera with every projected edge at least
    /// [`TAG_FILL_MIN_CELL_PX`] pixels per cell (half-rate shading may copy its cells).
    pub(super) tag_fill: Vec<bool>,
    /// A level undistorted camera: the rays of a column share their horizontal part
    /// (see `level`).
    pub(super) level_columns: bool,
}

/// The map from a pixel `(u, v)` of an undistorted camera to where its ray meets a tag's
/// plane. With `G = tag_from_map_R R K^-1`, the ray's direction in the tag frame is
/// `e = G (u, v, 1)` and the camera centre is `q`; the hit is at ray parameter
/// `t = -q_z / e_z` (front side: `e_z < 0`), where the tag-frame point is
/// `(q_x e_z - q_z e_x, q_y e_z - q_z e_y) / e_z`; cell coordinates follow by a scale and
/// an offset, folded into `ax`, `ay`, `b`.
#[derive(Clone, Copy)]
pub(super) struct TagHomography {
    pub(super) g: Vector3<f64>,
    pub(super) ax: Vector3<f64>,
    pub(super) ay: Vector3<f64>,
    /// `half / cell`: the cell coordinate of the tag's centre.
    pub(super) b: f64,
    /// `-q_z`.
    pub(super) neg_qz: f64,
}

impl TagHomography {
    /// The denominator `e_z` at `(u, v, 1)`.
    #[inline]
    pub(super) fn den(&self, p: &Vector3<f64>) -> f64 {
        self.g.dot(p)
    }
    /// Cell coordinates at `(u, v, 1)` with its denominator.
    #[inline]
    pub(super) fn cell(&self, p: &Vector3<f64>, den: f64) -> (f64, f64) {
        let inv = 1.0 / den;
        (self.ax.dot(p) * inv + self.b, self.ay.dot(p) * inv + self.b)
    }
}

impl Renderer {
    /// Normalized coordinates of a continuous pixel position (interpolated table).
    #[inline(always)]
    pub(super) fn normalized(&self, u: f64, v: f64) -> Vector2<f64> {
        let w = self.camera.width as usize;
        if self.undistorted {
            return Vector2::new(
                (u - self.camera.cx) * self.inv_f.x,
                (v - self.camera.cy) * self.inv_f.y,
            );
        }
        let uc = u.clamp(0.0, w as f64 - 1e-9);
        let vc = v.clamp(0.0, self.camera.height as f64 - 1e-9);
        let (i, j) = (uc.floor() as i64 as usize, vc.floor() as i64 as usize);
        let (fx, fy) = (uc - i as f64, vc - j as f64);
        let k = j * (w + 1) + i;
        let a = self.corners_n[k] * (1.0 - fx) + self.corners_n[k + 1] * fx;
        let b = self.corners_n[k + w + 1] * (1.0 - fx) + self.corners_n[k + w + 2] * fx;
        // Outside the table (extrapolation past the border) fall back to the pinhole.
        let n = a * (1.0 - fy) + b * fy;
        n + Vector2::new(u - uc, v - vc)
            .component_div(&Vector2::new(self.camera.fx, self.camera.fy))
    }

    /// The ray direction `D` of pixel position `(u, v)` (map frame, unit z in the camera).
    #[inline]
    pub(super) fn ray(&self, view: &View, u: f64, v: f64) -> Vector3<f64> {
        let n = self.normalized(u, v);
        view.r * Vector3::new(n.x, n.y, 1.0)
    }

    /// The view from `map_from_camera`: the tags' pixel boxes, homographies and fill flags.
    pub(super) fn prepare_view(&self, map_from_camera: &Se3) -> View {
        let r = map_from_camera.rotation.matrix();
        let c = Point3::from(map_from_camera.translation);
        let camera_from_map = map_from_camera.inverse();
        let (w, h) = (self.camera.width as f64, self.camera.height as f64);
        let tag_boxes: Vec<Option<(f64, f64, f64, f64)>> = self
            .tags
            .iter()
            .map(|t| {
                // Back-facing tags are invisible.
                if t.normal.dot(&(c - t.origin)) <= 0.0 {
                    return None;
                }
                let pts = t
                    .printed_corners
                    .map(|p| camera_from_map.transform_point(&p));
                if pts.iter().all(|p| p.z <= 0.0) {
                    return None;
                }
                if !self.undistorted {
                    // Distorted: test every pixel.
                    return Some((-1.0, -1.0, w + 1.0, h + 1.0));
                }
                // The bounding box of the part of the tag in front of the plane z = NEAR (a
                // convex polygon clipped by one plane), projected.
                const NEAR: f64 = 0.01;
                let (mut x0, mut y0) = (f64::INFINITY, f64::INFINITY);
                let (mut x1, mut y1) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
                let mut add = |p: Point3<f64>| {
                    let x = self.camera.fx * p.x / p.z + self.camera.cx;
                    let y = self.camera.fy * p.y / p.z + self.camera.cy;
                    (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
                };
                for k in 0..4 {
                    let (a, b) = (pts[k], pts[(k + 1) % 4]);
                    if a.z > NEAR {
                        add(a);
                    }
                    if (a.z > NEAR) != (b.z > NEAR) {
                        let s = (NEAR - a.z) / (b.z - a.z);
                        add(a + (b - a) * s);
                    }
                }
                if !x0.is_finite() {
                    return None;
                }
                let (x0, x1, y0, y1) = (x0 - 3.0, x1 + 3.0, y0 - 3.0, y1 + 3.0);
                (x1 >= 0.0 && y1 >= 0.0 && x0 <= w && y0 <= h).then_some((x0, y0, x1, y1))
            })
            .collect();
        let k_inv = Matrix3::new(
            1.0 / self.camera.fx,
            0.0,
            -self.camera.cx / self.camera.fx,
            0.0,
            1.0 / self.camera.fy,
            -self.camera.cy / self.camera.fy,
            0.0,
            0.0,
            1.0,
        );
        let tag_h = self
            .tags
            .iter()
            .zip(&tag_boxes)
            .map(|(t, b)| {
                (self.undistorted && b.is_some()).then(|| {
                    let g = t.tag_from_map_r * r * k_inv;
                    let q = t.tag_from_map_r * c.coords + t.tag_from_map_t;
                    let (g0, g1, g2) = (
                        g.row(0).transpose(),
                        g.row(1).transpose(),
                        g.row(2).transpose(),
                    );
                    TagHomography {
                        g: g2,
                        ax: (g2 * q.x - g0 * q.z) / t.cell,
                        ay: -(g2 * q.y - g1 * q.z) / t.cell,
                        b: t.half / t.cell,
                        neg_qz: -q.z,
                    }
                })
            })
            .collect();
        let tag_fill = self
            .tags
            .iter()
            .zip(&tag_boxes)
            .map(|(t, b)| {
                let pts = t
                    .printed_corners
                    .map(|p| camera_from_map.transform_point(&p));
                self.undistorted
                    && b.is_some()
                    && pts.iter().all(|p| p.z > 0.01)
                    && (0..4).all(|k| {
                        let (a, b) = (pts[k], pts[(k + 1) % 4]);
                        let dx = self.camera.fx * (a.x / a.z - b.x / b.z);
                        let dy = self.camera.fy * (a.y / a.z - b.y / b.z);
                        (dx * dx + dy * dy).sqrt() >= TAG_FILL_MIN_CELL_PX * t.n as f64
                    })
            })
            .collect();
        // Level: the camera's y axis points straight down.
        let level = (r.column(1) - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-9;
        View {
            c,
            r,
            tag_boxes,
            tag_h,
            tag_fill,
            level_columns: level && self.undistorted,
        }
    }
}
