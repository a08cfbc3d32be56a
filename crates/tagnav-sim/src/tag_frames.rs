//! Benchmark frames with exact corners: tags placed by a homography on a supersampled
//! canvas, then optical blur, a lighting ramp and sensor noise.
//!
//! Unlike the world renderer (ray-traced views of a world, exact to its box filter), these
//! frames are made for measuring a detector's corners: each tag is a homography
//! `H = K [r1 r2 t] diag(s/2, s/2, 1)` of its border square `[-1, 1]^2` (tag units, y up)
//! for a camera `K` (focal `f`, centre at the frame's middle), a tag of edge `s` at
//! distance `f s / size_px`, tilted about its x and y axes and rolled in its plane. The
//! canvas integrates the printed bitmap over each pixel on an `n x n` grid (the pixel's
//! area), blurs with a Gaussian of sigma `blur_px` (optics and defocus), multiplies by a
//! left-to-right ramp (lighting) and adds Gaussian noise of sigma `noise` grey levels,
//! rounded to 8 bits. Truth corners are `H (+-1, +-1)` in the tag's order bottom-left,
//! bottom-right, top-right, top-left, in the crate's pixel convention ((0, 0) the top-left
//! corner of the top-left pixel).

use crate::SimError;
use nalgebra::{Matrix3, Rotation3, Vector2, Vector3};
use tagnav_core::{GrayImage, Rng, TagFamilyKind};

/// Sub-samples per pixel side: 8 x 8 keeps the area integral within 1/128 of a pixel.
pub const SUPERSAMPLE: usize = 8;
/// White margin of the card around the tag, in cells (the printed tag's own white border
/// plus paper).
pub const CARD_MARGIN_CELLS: f64 = 1.5;

/// One tag of a frame: where it is and where its corners are.
#[derive(Debug, Clone, PartialEq)]
pub struct PlacedTag {
    /// Family of the tag.
    pub family: TagFamilyKind,
    /// Its id.
    pub id: u32,
    /// Pixel coordinates of tag point `(u, v)` (border square `[-1, 1]^2`, v up).
    pub homography: Matrix3<f64>,
    /// Exact corners: bottom-left, bottom-right, top-right, top-left.
    pub corners: [[f64; 2]; 4],
    /// Edge of the border square seen face-on (px).
    pub size_px: f64,
    /// Angle between the tag's normal and the line of sight (rad).
    pub view_angle: f64,
    /// Rotation of `camera_from_tag` (tag frame: x right, y up, z out of the face; camera
    /// optical frame: x right, y down, z forward).
    pub camera_from_tag_rotation: Matrix3<f64>,
    /// Translation of `camera_from_tag` for a tag whose border edge is 1 m (m); a tag of
    /// edge `s` sits at `s` times this.
    pub camera_from_tag_translation_per_m: Vector3<f64>,
}

/// How a frame is made.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameSpec {
    /// Frame width and height (px).
    pub width: usize,
    /// Frame height (px).
    pub height: usize,
    /// Gaussian blur sigma (px); 0 for none beyond the pixel's area.
    pub blur_px: f64,
    /// Noise sigma (grey levels).
    pub noise: f64,
    /// Lighting ramp factors at the left and right edges.
    pub light: (f64, f64),
    /// Motion blur: the length (px) of a straight smear, centred on the frame's instant.
    pub motion_px: f64,
    /// Direction of the smear (rad, image x towards image y).
    pub motion_angle: f64,
}

/// A tag's pose relative to the camera, as the frame generator takes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TagView {
    /// Edge of the border square seen face-on (px).
    pub size_px: f64,
    /// Tilt about the tag's own x axis (rad).
    pub tilt_x: f64,
    /// Tilt about the tag's own y axis (rad).
    pub tilt_y: f64,
    /// In-plane roll (rad).
    pub roll: f64,
    /// Where the tag's centre projects (px).
    pub centre: [f64; 2],
}

/// Focal length (px) of the frames' camera (a 640x480 camera of 60 degrees across).
pub const FOCAL_PX: f64 = 554.0;
/// Tag edge (m) the homography is built for (any: the image depends on `size_px` only).
const TAG_EDGE_M: f64 = 0.1;

/// The homography of a tag seen as `view` by the frames' camera centred in a
/// `width` x `height` frame.
pub fn homography(view: &TagView, width: usize, height: usize) -> Matrix3<f64> {
    let (r, t) = camera_from_tag(view, width, height, TAG_EDGE_M);
    let (cx, cy) = (width as f64 / 2.0, height as f64 / 2.0);
    let k = Matrix3::new(FOCAL_PX, 0.0, cx, 0.0, FOCAL_PX, cy, 0.0, 0.0, 1.0);
    let rt = Matrix3::from_columns(&[r.column(0).into_owned(), r.column(1).into_owned(), t]);
    k * rt * Matrix3::new_nonuniform_scaling(&Vector2::new(TAG_EDGE_M / 2.0, TAG_EDGE_M / 2.0))
}

/// `camera_from_tag` (rotation, translation) of a tag of border edge `edge_m` seen as
/// `view` by the frames' camera.
pub fn camera_from_tag(
    view: &TagView,
    width: usize,
    height: usize,
    edge_m: f64,
) -> (Matrix3<f64>, Vector3<f64>) {
    let dist = FOCAL_PX * edge_m / view.size_px;
    // camera_from_tag: the upright tag faces the camera (tag x -> camera x, tag y (up) ->
    // camera -y, tag z (out of its face) -> camera -z), then tilted and rolled in its frame.
    let facing = Rotation3::from_matrix_unchecked(Matrix3::new(
        1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0,
    ));
    let camera_from_tag = facing
        * Rotation3::from_axis_angle(&Vector3::x_axis(), view.tilt_x)
        * Rotation3::from_axis_angle(&Vector3::y_axis(), view.tilt_y)
        * Rotation3::from_axis_angle(&Vector3::z_axis(), view.roll);
    let (cx, cy) = (width as f64 / 2.0, height as f64 / 2.0);
    let t = Vector3::new(
        (view.centre[0] - cx) * dist / FOCAL_PX,
        (view.centre[1] - cy) * dist / FOCAL_PX,
        dist,
    );
    (camera_from_tag.matrix().into_owned(), t)
}

fn project(h: &Matrix3<f64>, u: f64, v: f64) -> [f64; 2] {
    let p = h * Vector3::new(u, v, 1.0);
    [p.x / p.z, p.y / p.z]
}

/// Renders one frame of `tags` (placed by [`homography`]) on a mid-grey background.
pub fn render_frame(
    spec: &FrameSpec,
    tags: &[(TagFamilyKind, u32, TagView)],
    rng: &mut Rng,
) -> Result<(GrayImage, Vec<PlacedTag>), SimError> {
    let (w, h) = (spec.width, spec.height);
    let mut px = vec![110.0f64; w * h];
    let mut placed = Vec::with_capacity(tags.len());
    for &(family, id, view) in tags {
        let hm = homography(&view, w, h);
        let corners =
            [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)].map(|(u, v)| project(&hm, u, v));
        let normal_z = (Rotation3::from_axis_angle(&Vector3::x_axis(), view.tilt_x)
            * Rotation3::from_axis_angle(&Vector3::y_axis(), view.tilt_y))
        .matrix()[(2, 2)];
        draw_tag(&mut px, w, h, family, id, &hm)?;
        let (rotation, t) = camera_from_tag(&view, w, h, 1.0);
        placed.push(PlacedTag {
            camera_from_tag_rotation: rotation,
            camera_from_tag_translation_per_m: t,
            family,
            id,
            homography: hm,
            corners,
            size_px: view.size_px,
            view_angle: normal_z.clamp(-1.0, 1.0).acos(),
        });
    }
    blur(&mut px, w, h, spec.blur_px);
    smear(&mut px, w, h, spec.motion_px, spec.motion_angle);
    for y in 0..h {
        for x in 0..w {
            let g = spec.light.0 + (spec.light.1 - spec.light.0) * x as f64 / (w.max(2) - 1) as f64;
            px[y * w + x] = px[y * w + x] * g + rng.gaussian(0.0, spec.noise);
        }
    }
    let data = px
        .iter()
        .map(|v| v.round().clamp(0.0, 255.0) as u8)
        .collect();
    let image = GrayImage::from_vec(w, h, data)?;
    Ok((image, placed))
}

/// Paints the tag and its white card by supersampling each pixel it may cover.
fn draw_tag(
    px: &mut [f64],
    w: usize,
    h: usize,
    family: TagFamilyKind,
    id: u32,
    hm: &Matrix3<f64>,
) -> Result<(), SimError> {
    const BLACK: f64 = 25.0;
    const WHITE: f64 = 225.0;
    let fam = family.family();
    let bitmap = fam.render(id)?;
    let cell = 2.0 / f64::from(fam.width_at_border);
    let half = f64::from(fam.total_width) * cell / 2.0;
    let card = half + CARD_MARGIN_CELLS * cell;
    let Some(inv) = hm.try_inverse() else {
        return Ok(());
    };
    let outline = [(-card, -card), (card, -card), (card, card), (-card, card)]
        .map(|(u, v)| project(hm, u, v));
    let lo = |k: usize| outline.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min);
    let hi = |k: usize| {
        outline
            .iter()
            .map(|p| p[k])
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let x0 = lo(0).floor().max(0.0) as usize;
    let y0 = lo(1).floor().max(0.0) as usize;
    let x1 = (hi(0).ceil().max(0.0) as usize).min(w);
    let y1 = (hi(1).ceil().max(0.0) as usize).min(h);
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
                        px[y * w + x]
                    } else if u.abs() >= half || v.abs() >= half {
                        WHITE
                    } else {
                        let col = ((u + half) / cell).floor() as usize;
                        let row = ((half - v) / cell).floor() as usize;
                        if bitmap.is_white(col, row) {
                            WHITE
                        } else {
                            BLACK
                        }
                    };
                }
            }
            px[y * w + x] = sum / (n * n);
        }
    }
    Ok(())
}

/// Separable Gaussian blur of sigma `sigma` px, clamped at the border.
fn blur(px: &mut [f64], w: usize, h: usize, sigma: f64) {
    if sigma.is_nan() || sigma <= 0.0 || w == 0 || h == 0 {
        return;
    }
    let r = (3.0 * sigma).ceil() as isize;
    let k: Vec<f64> = (-r..=r)
        .map(|i| (-((i * i) as f64) / (2.0 * sigma * sigma)).exp())
        .collect();
    let ks: f64 = k.iter().sum();
    let (wi, hi) = (w as isize, h as isize);
    let mut tmp = vec![0.0; px.len()];
    for y in 0..hi {
        for x in 0..wi {
            let s: f64 = (-r..=r)
                .map(|i| k[(i + r) as usize] * px[(y * wi + (x + i).clamp(0, wi - 1)) as usize])
                .sum();
            tmp[(y * wi + x) as usize] = s / ks;
        }
    }
    for y in 0..hi {
        for x in 0..wi {
            let s: f64 = (-r..=r)
                .map(|i| k[(i + r) as usize] * tmp[((y + i).clamp(0, hi - 1) * wi + x) as usize])
                .sum();
            px[(y * wi + x) as usize] = s / ks;
        }
    }
}

/// Straight motion blur: each pixel the mean of the image along a segment of `length` px
/// through it in direction `angle` (bilinear samples a quarter pixel apart).
fn smear(px: &mut [f64], w: usize, h: usize, length: f64, angle: f64) {
    if length.is_nan() || length <= 0.0 || w < 2 || h < 2 {
        return;
    }
    let n = (4.0 * length).ceil() as usize + 1;
    let (dx, dy) = (angle.cos(), angle.sin());
    let src = px.to_vec();
    let sample = |x: f64, y: f64| {
        let x = x.clamp(0.0, (w - 1) as f64);
        let y = y.clamp(0.0, (h - 1) as f64);
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
        let (fx, fy) = (x - x0 as f64, y - y0 as f64);
        let top = src[y0 * w + x0] * (1.0 - fx) + src[y0 * w + x1] * fx;
        let bottom = src[y1 * w + x0] * (1.0 - fx) + src[y1 * w + x1] * fx;
        top * (1.0 - fy) + bottom * fy
    };
    for y in 0..h {
        for x in 0..w {
            let mut sum = 0.0;
            for k in 0..n {
                let s = (k as f64 / (n - 1) as f64 - 0.5) * length;
                sum += sample(x as f64 + s * dx, y as f64 + s * dy);
            }
            px[y * w + x] = sum / n as f64;
        }
    }
}

/// The benchmark's set: `frames` frames of `per_frame` tag36h11 tags each, sizes drawn
/// log-uniformly from `sizes_px`, tilts up to `max_tilt` (rad) in a random direction, any
/// roll, blur sigma from `blurs_px` and noise from `noises` in turn; seeded.
pub struct FrameSet {
    /// Frames to make.
    pub frames: usize,
    /// Tags per frame (placed on a grid, one per cell).
    pub per_frame: usize,
    /// Smallest and largest tag size (px).
    pub sizes_px: (f64, f64),
    /// Largest angle between the tag's normal and the line of sight (rad).
    pub max_tilt: f64,
    /// Blur sigmas (px), used in turn.
    pub blurs_px: Vec<f64>,
    /// Noise sigmas (grey levels), used in turn.
    pub noises: Vec<f64>,
    /// Seed of every random draw.
    pub seed: u64,
}

impl FrameSet {
    /// Makes frame `index` of the set (same seed and index, same frame).
    pub fn frame(&self, index: usize) -> Result<(GrayImage, Vec<PlacedTag>, FrameSpec), SimError> {
        let mut rng = Rng::new(self.seed ^ (index as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15));
        let (w, h) = (640usize, 480usize);
        let spec = FrameSpec {
            width: w,
            height: h,
            blur_px: pick(&self.blurs_px, index),
            noise: pick(&self.noises, index / self.blurs_px.len().max(1)),
            light: (rng.range(0.8, 1.0), rng.range(0.9, 1.15)),
            motion_px: 0.0,
            motion_angle: 0.0,
        };
        let n = self.per_frame.max(1);
        let cols = (n as f64).sqrt().ceil() as usize;
        let rows = n.div_ceil(cols);
        let (cw, ch) = (w as f64 / cols as f64, h as f64 / rows as f64);
        let mut tags = Vec::with_capacity(n);
        for k in 0..n {
            let (c, r) = (k % cols, k / cols);
            let max_size = (0.55 * cw.min(ch)).min(self.sizes_px.1);
            let lo = self.sizes_px.0.min(max_size);
            let size_px = (lo.ln() + rng.uniform() * (max_size.ln() - lo.ln())).exp();
            let tilt = rng.uniform() * self.max_tilt;
            let dir = rng.range(0.0, std::f64::consts::TAU);
            let view = TagView {
                size_px,
                tilt_x: tilt * dir.cos(),
                tilt_y: tilt * dir.sin(),
                roll: rng.range(0.0, std::f64::consts::TAU),
                centre: [
                    (c as f64 + 0.5) * cw + rng.range(-0.1, 0.1) * cw,
                    (r as f64 + 0.5) * ch + rng.range(-0.1, 0.1) * ch,
                ],
            };
            let id = ((index * n + k) % 500) as u32;
            tags.push((TagFamilyKind::Tag36h11, id, view));
        }
        let (image, placed) = render_frame(&spec, &tags, &mut rng)?;
        Ok((image, placed, spec))
    }
}

fn pick(v: &[f64], i: usize) -> f64 {
    if v.is_empty() {
        0.0
    } else {
        v[i % v.len()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set() -> FrameSet {
        FrameSet {
            frames: 2,
            per_frame: 4,
            sizes_px: (15.0, 60.0),
            max_tilt: 1.0,
            blurs_px: vec![0.8],
            noises: vec![2.0],
            seed: 7,
        }
    }

    #[test]
    fn same_seed_same_frame_and_corners_inside_it() {
        let s = set();
        let (a, ta, _) = s.frame(1).unwrap();
        let (b, tb, _) = s.frame(1).unwrap();
        assert_eq!(a.data(), b.data());
        assert_eq!(ta, tb);
        assert_eq!(ta.len(), 4);
        for t in &ta {
            for c in &t.corners {
                assert!(c[0] > 0.0 && c[0] < 640.0 && c[1] > 0.0 && c[1] < 480.0);
            }
            assert!((15.0..=60.0).contains(&t.size_px));
        }
        let (c, _, _) = s.frame(0).unwrap();
        assert_ne!(a.data(), c.data());
    }

    #[test]
    fn the_border_is_dark_just_inside_each_edge_and_light_just_outside() {
        let spec = FrameSpec {
            width: 200,
            height: 200,
            blur_px: 0.0,
            noise: 0.0,
            light: (1.0, 1.0),
            motion_px: 0.0,
            motion_angle: 0.0,
        };
        let view = TagView {
            size_px: 80.0,
            tilt_x: 0.0,
            tilt_y: 0.0,
            roll: 0.0,
            centre: [100.0, 100.0],
        };
        let (img, tags) = render_frame(
            &spec,
            &[(TagFamilyKind::Tag36h11, 3, view)],
            &mut Rng::new(1),
        )
        .unwrap();
        let c = tags[0].corners;
        // Face-on, upright: bottom-left at (60, 140), top-right at (140, 60).
        assert!((c[0][0] - 60.0).abs() < 1e-9 && (c[0][1] - 140.0).abs() < 1e-9);
        assert!((c[2][0] - 140.0).abs() < 1e-9 && (c[2][1] - 60.0).abs() < 1e-9);
        let at = |x: usize, y: usize| img.data()[y * 200 + x];
        // Left edge x = 60: pixel 60 (centre 60.5) inside is black, pixel 59 outside white.
        assert!(
            at(60, 100) < 40 && at(59, 100) > 200,
            "{} {}",
            at(60, 100),
            at(59, 100)
        );
        assert!(at(139, 100) < 40 && at(140, 100) > 200);
    }

    #[test]
    fn the_pose_projects_onto_the_corners() {
        let s = set();
        let (_, tags, _) = s.frame(0).unwrap();
        for t in &tags {
            let edge = 0.14;
            let tvec = t.camera_from_tag_translation_per_m * edge;
            for (c, (u, v)) in
                t.corners
                    .iter()
                    .zip([(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)])
            {
                let p = t.camera_from_tag_rotation
                    * Vector3::new(u * edge / 2.0, v * edge / 2.0, 0.0)
                    + tvec;
                let px = [FOCAL_PX * p.x / p.z + 320.0, FOCAL_PX * p.y / p.z + 240.0];
                assert!(
                    (px[0] - c[0]).abs() < 1e-9 && (px[1] - c[1]).abs() < 1e-9,
                    "{px:?} vs {c:?}"
                );
            }
        }
    }
}
