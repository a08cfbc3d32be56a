//! The test renderer: tags placed by exact homographies on a supersampled float canvas.

use super::*;
use nalgebra::{Matrix3, Rotation3, Vector3};
use tagnav_core::{GrayImage, Rng, TagFamilyKind};

/// One tag placed in a scene.
pub(crate) struct Placed {
    pub(crate) family: TagFamilyKind,
    pub(crate) id: u32,
    /// Pixel coordinates of tag point `(u, v)` (border square = `[-1, 1]^2`, v up).
    pub(crate) homography: Matrix3<f64>,
}

impl Placed {
    pub(crate) fn truth_corners(&self) -> [[f64; 2]; 4] {
        [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
            .map(|(u, v)| project(&self.homography, u, v))
    }
}

pub(crate) fn project(h: &Matrix3<f64>, u: f64, v: f64) -> [f64; 2] {
    let p = h * Vector3::new(u, v, 1.0);
    [p.x / p.z, p.y / p.z]
}

/// Homography of a tag whose border square is `size_px` across when seen face-on at the
/// distance chosen, tilted by `tilt_x`, `tilt_y` (about the tag's own x and y axes) and
/// rolled in-plane by `roll`, centred at pixel `(cx, cy)`.
pub(crate) fn pose_homography(
    size_px: f64,
    tilt_x: f64,
    tilt_y: f64,
    roll: f64,
    cx: f64,
    cy: f64,
) -> Matrix3<f64> {
    let size_m = 0.1;
    let dist = FOCAL_PX * size_m / size_px;
    // camera_from_tag: the upright tag faces the camera (tag x -> camera x, tag y (up) ->
    // camera -y, tag z (out of the face) -> camera -z), then tilted and rolled in its frame.
    let facing = Rotation3::from_matrix_unchecked(Matrix3::new(
        1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0,
    ));
    let r = facing
        * Rotation3::from_axis_angle(&Vector3::x_axis(), tilt_x)
        * Rotation3::from_axis_angle(&Vector3::y_axis(), tilt_y)
        * Rotation3::from_axis_angle(&Vector3::z_axis(), roll);
    let t = Vector3::new(
        (cx - W as f64 / 2.0) * dist / FOCAL_PX,
        (cy - H as f64 / 2.0) * dist / FOCAL_PX,
        dist,
    );
    let k = Matrix3::new(
        FOCAL_PX,
        0.0,
        W as f64 / 2.0,
        0.0,
        FOCAL_PX,
        H as f64 / 2.0,
        0.0,
        0.0,
        1.0,
    );
    let m = r.matrix();
    let rt = Matrix3::from_columns(&[m.column(0).into_owned(), m.column(1).into_owned(), t]);
    k * rt * Matrix3::new_nonuniform_scaling(&nalgebra::Vector2::new(size_m / 2.0, size_m / 2.0))
}

/// A float canvas, 0 = black, 255 = white.
pub(crate) struct Canvas {
    pub(crate) w: usize,
    pub(crate) h: usize,
    pub(crate) px: Vec<f64>,
}

impl Canvas {
    pub(crate) fn new(w: usize, h: usize, value: f64) -> Self {
        Self {
            w,
            h,
            px: vec![value; w * h],
        }
    }

    /// Paints the tag (and its white card) with supersampling; pixels the card only partly
    /// covers blend with what is already there.
    pub(crate) fn draw_tag(&mut self, tag: &Placed, black: f64, white: f64) {
        let fam = tag.family.family();
        let bitmap = fam.render(tag.id).unwrap();
        let cell = 2.0 / f64::from(fam.width_at_border);
        let half = f64::from(fam.total_width) * cell / 2.0; // the whole tag in tag units
        let card = half + CARD_MARGIN_CELLS * cell;
        let inv = tag.homography.try_inverse().unwrap();
        let outline = [(-card, -card), (card, -card), (card, card), (-card, card)]
            .map(|(u, v)| project(&tag.homography, u, v));
        let x0 = outline
            .iter()
            .map(|p| p[0])
            .fold(f64::INFINITY, f64::min)
            .floor()
            .max(0.0) as usize;
        let x1 = (outline
            .iter()
            .map(|p| p[0])
            .fold(f64::NEG_INFINITY, f64::max)
            .ceil() as usize)
            .min(self.w);
        let y0 = outline
            .iter()
            .map(|p| p[1])
            .fold(f64::INFINITY, f64::min)
            .floor()
            .max(0.0) as usize;
        let y1 = (outline
            .iter()
            .map(|p| p[1])
            .fold(f64::NEG_INFINITY, f64::max)
            .ceil() as usize)
            .min(self.h);
        let n = SUPERSAMPLE as f64;
        for y in y0..y1 {
            for x in x0..x1 {
                let mut sum = 0.0;
                for j in 0..SUPERSAMPLE {
                    for i in 0..SUPERSAMPLE {
                        let sx = x as f64 + (i as f64 + 0.5) / n;
                        let sy = y as f64 + (j as f64 + 0.5) / n;
                        let q = inv * Vector3::new(sx, sy, 1.0);
                        let (u, v) = (q.x / q.z, q.y / q.z);
                        sum += if q.z <= 0.0 || u.abs() > card || v.abs() > card {
                            self.px[y * self.w + x]
                        } else if u.abs() >= half || v.abs() >= half {
                            white
                        } else {
                            let col = ((u + half) / cell).floor() as usize;
                            let row = ((half - v) / cell).floor() as usize;
                            if bitmap.is_white(col, row) {
                                white
                            } else {
                                black
                            }
                        };
                    }
                }
                self.px[y * self.w + x] = sum / (n * n);
            }
        }
    }

    /// Separable Gaussian blur, clamped at the border.
    pub(crate) fn blur(&mut self, sigma: f64) {
        if sigma <= 0.0 {
            return;
        }
        let r = (3.0 * sigma).ceil() as isize;
        let k: Vec<f64> = (-r..=r)
            .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp())
            .collect();
        let ks: f64 = k.iter().sum();
        let (w, h) = (self.w as isize, self.h as isize);
        let mut tmp = vec![0.0; self.px.len()];
        for y in 0..h {
            for x in 0..w {
                let s: f64 = (-r..=r)
                    .map(|i| {
                        k[(i + r) as usize] * self.px[(y * w + (x + i).clamp(0, w - 1)) as usize]
                    })
                    .sum();
                tmp[(y * w + x) as usize] = s / ks;
            }
        }
        for y in 0..h {
            for x in 0..w {
                let s: f64 = (-r..=r)
                    .map(|i| k[(i + r) as usize] * tmp[((y + i).clamp(0, h - 1) * w + x) as usize])
                    .sum();
                self.px[(y * w + x) as usize] = s / ks;
            }
        }
    }

    /// Multiplies by a left-to-right illumination ramp from `left` to `right`.
    pub(crate) fn light_ramp(&mut self, left: f64, right: f64) {
        for y in 0..self.h {
            for x in 0..self.w {
                let g = left + (right - left) * x as f64 / (self.w - 1) as f64;
                self.px[y * self.w + x] *= g;
            }
        }
    }

    pub(crate) fn noise(&mut self, rng: &mut Rng, sigma: f64) {
        for p in &mut self.px {
            *p += rng.gaussian(0.0, sigma);
        }
    }

    /// Fills the image-space polygon `quad` (convex) with `value`.
    pub(crate) fn fill_quad(&mut self, quad: [[f64; 2]; 4], value: f64) {
        let lo = |k: usize| {
            quad.iter()
                .map(|p| p[k])
                .fold(f64::INFINITY, f64::min)
                .floor()
                .max(0.0) as usize
        };
        let hi = |k: usize, n: usize| {
            (quad
                .iter()
                .map(|p| p[k])
                .fold(f64::NEG_INFINITY, f64::max)
                .ceil()
                .max(0.0) as usize)
                .min(n)
        };
        for y in lo(1)..hi(1, self.h) {
            for x in lo(0)..hi(0, self.w) {
                let p = [x as f64 + 0.5, y as f64 + 0.5];
                let mut sign = 0.0f64;
                let mut inside = true;
                for k in 0..4 {
                    let (a, b) = (quad[k], quad[(k + 1) % 4]);
                    let c = (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]);
                    if sign == 0.0 {
                        sign = c.signum();
                    } else if c * sign < 0.0 {
                        inside = false;
                        break;
                    }
                }
                if inside {
                    self.px[y * self.w + x] = value;
                }
            }
        }
    }

    pub(crate) fn to_image(&self) -> GrayImage {
        let data = self
            .px
            .iter()
            .map(|v| v.round().clamp(0.0, 255.0) as u8)
            .collect();
        GrayImage::from_vec(self.w, self.h, data).unwrap()
    }
}
