#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Seeded synthetic scenes with exact ground truth, rendered here from
//! `TagFamily::render` bitmaps through an exact pinhole homography, anti-aliased by
//! supersampling: perspective up to 70 degrees, small tags, blur, noise, lighting
//! gradients, partial occlusion, and tag-free textures that must give no detection.
//!
//! Truth convention (the detector's): corners are the border square's outer corners in the
//! tag's own order bottom-left, bottom-right, top-right, top-left; pixel `(i, j)` covers
//! `[i, i+1) x [j, j+1)`.

use nalgebra::{Matrix3, Rotation3, Vector3};
use tagnav_core::{Detection, GrayImage, Rng, TagFamilyKind};
use tagnav_vision::{Detector, DetectorConfig};

/// Supersampling per axis of the test renderer (16 samples per pixel).
const SUPERSAMPLE: usize = 4;
/// Focal length of the test camera (px); a 640x480 camera with a ~56 degree field of view.
const FOCAL_PX: f64 = 600.0;
/// Frame size of the scenes.
const W: usize = 640;
/// Frame size of the scenes.
const H: usize = 480;
/// Printed-card margin around each tag, in tag cells (white paper around the tag).
const CARD_MARGIN_CELLS: f64 = 1.0;

/// Every corner within this of the truth on moderate views (px): issue 2's bound.
const CORNER_MAX_PX: f64 = 1.0;
/// Median corner error bound over a test's tags (px): issue 2's bound.
const CORNER_MEDIAN_PX: f64 = 0.3;
/// Every corner bound at 60-70 degrees of tilt, where the far edge is foreshortened to a
/// few pixels per cell and blur moves the fitted edge (px).
const CORNER_MAX_STEEP_PX: f64 = 1.5;

/// At decimate 2, tags from this size on (border square, px) have every corner within
/// [`CORNER_MAX_PX`].
const DEC2_ACCURATE_FROM_PX: f64 = 24.0;
/// Corner bound for smaller tags at decimate 2 (px): their quads are fitted on 10-11 px
/// squares; libapriltag 3.3.0 gives the very same corners on these frames (checked with
/// `apriltag_ref` on the dumped frames: one corner of a 22 px tag 2.0 px off in both).
const TINY_DEC2_CORNER_MAX_PX: f64 = 2.5;

/// One tag placed in a scene.
struct Placed {
    family: TagFamilyKind,
    id: u32,
    /// Pixel coordinates of tag point `(u, v)` (border square = `[-1, 1]^2`, v up).
    homography: Matrix3<f64>,
}

impl Placed {
    fn truth_corners(&self) -> [[f64; 2]; 4] {
        [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
            .map(|(u, v)| project(&self.homography, u, v))
    }
}

fn project(h: &Matrix3<f64>, u: f64, v: f64) -> [f64; 2] {
    let p = h * Vector3::new(u, v, 1.0);
    [p.x / p.z, p.y / p.z]
}

/// Homography of a tag whose border square is `size_px` across when seen face-on at the
/// distance chosen, tilted by `tilt_x`, `tilt_y` (about the tag's own x and y axes) and
/// rolled in-plane by `roll`, centred at pixel `(cx, cy)`.
fn pose_homography(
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
struct Canvas {
    w: usize,
    h: usize,
    px: Vec<f64>,
}

impl Canvas {
    fn new(w: usize, h: usize, value: f64) -> Self {
        Self {
            w,
            h,
            px: vec![value; w * h],
        }
    }

    /// Paints the tag (and its white card) with supersampling; pixels the card only partly
    /// covers blend with what is already there.
    fn draw_tag(&mut self, tag: &Placed, black: f64, white: f64) {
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
    fn blur(&mut self, sigma: f64) {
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
    fn light_ramp(&mut self, left: f64, right: f64) {
        for y in 0..self.h {
            for x in 0..self.w {
                let g = left + (right - left) * x as f64 / (self.w - 1) as f64;
                self.px[y * self.w + x] *= g;
            }
        }
    }

    fn noise(&mut self, rng: &mut Rng, sigma: f64) {
        for p in &mut self.px {
            *p += rng.gaussian(0.0, sigma);
        }
    }

    /// Fills the image-space polygon `quad` (convex) with `value`.
    fn fill_quad(&mut self, quad: [[f64; 2]; 4], value: f64) {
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

    fn to_image(&self) -> GrayImage {
        let data = self
            .px
            .iter()
            .map(|v| v.round().clamp(0.0, 255.0) as u8)
            .collect();
        GrayImage::from_vec(self.w, self.h, data).unwrap()
    }
}

fn detector(families: &[TagFamilyKind], decimate: f32) -> Detector {
    Detector::new(DetectorConfig {
        families: families.to_vec(),
        decimate,
        ..DetectorConfig::default()
    })
    .unwrap()
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// The detection of `tag` (same family and id, centre near the truth), if any, with its
/// four corner errors.
fn match_tag(dets: &[Detection], tag: &Placed) -> Option<[f64; 4]> {
    let truth = tag.truth_corners();
    let c = project(&tag.homography, 0.0, 0.0);
    dets.iter()
        .filter(|d| {
            d.family == tag.family && d.id == tag.id && dist([d.center.x, d.center.y], c) < 5.0
        })
        .map(|d| [0, 1, 2, 3].map(|k| dist([d.corners[k].x, d.corners[k].y], truth[k])))
        .min_by(|a, b| a.iter().sum::<f64>().total_cmp(&b.iter().sum::<f64>()))
}

/// Asserts every detection has the family and id of the one placed tag (wherever it is: an
/// occluded corner may move the fitted quad).
fn assert_only_id(dets: &[Detection], tag: &Placed, what: &str) {
    for d in dets {
        assert!(
            d.family == tag.family && d.id == tag.id,
            "{what}: wrong {} {} (tag is {} {}) margin {:.1} hamming {}",
            d.family,
            d.id,
            tag.family,
            tag.id,
            d.decision_margin,
            d.hamming
        );
    }
}

/// Asserts every detection is one of the placed tags (right family and id at its place).
fn assert_no_wrong_ids(dets: &[Detection], tags: &[Placed], what: &str) {
    for d in dets {
        let ok = tags.iter().any(|t| {
            let c = project(&t.homography, 0.0, 0.0);
            t.family == d.family && t.id == d.id && dist([d.center.x, d.center.y], c) < 5.0
        });
        assert!(
            ok,
            "{what}: unexpected {} {} at ({:.1},{:.1}) margin {:.1}",
            d.family, d.id, d.center.x, d.center.y, d.decision_margin
        );
    }
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn perspective_up_to_70_degrees() {
    let mut rng = Rng::new(7);
    let mut det = detector(&[TagFamilyKind::Tag36h11], 2.0);
    let mut moderate = Vec::new();
    let mut all = Vec::new();
    for (k, deg) in [0.0f64, 20.0, 40.0, 50.0, 60.0, 70.0]
        .into_iter()
        .enumerate()
    {
        for axis in 0..3 {
            let t = deg.to_radians();
            let (tx, ty) = match axis {
                0 => (t, 0.0),
                1 => (0.0, t),
                _ => (
                    t * std::f64::consts::FRAC_1_SQRT_2,
                    t * std::f64::consts::FRAC_1_SQRT_2,
                ), // about a diagonal: the tag normal is ~deg off axis
            };
            let roll = rng.range(-3.1, 3.1);
            let id = (k * 3 + axis) as u32;
            let tag = Placed {
                family: TagFamilyKind::Tag36h11,
                id,
                homography: pose_homography(
                    110.0,
                    tx,
                    ty,
                    roll,
                    320.0 + rng.range(-40.0, 40.0),
                    240.0 + rng.range(-30.0, 30.0),
                ),
            };
            let mut c = Canvas::new(W, H, 140.0);
            c.draw_tag(&tag, 20.0, 235.0);
            c.blur(0.6);
            c.noise(&mut rng, 2.0);
            let dets = det.detect(&c.to_image()).unwrap();
            assert_no_wrong_ids(&dets, std::slice::from_ref(&tag), "perspective");
            let errs = match_tag(&dets, &tag)
                .unwrap_or_else(|| panic!("not detected at {deg} deg axis {axis}"));
            let worst = errs.iter().copied().fold(0.0, f64::max);
            println!("tilt {deg:>4} deg axis {axis}: corner errors {errs:.3?}");
            let bound = if deg >= 60.0 {
                CORNER_MAX_STEEP_PX
            } else {
                CORNER_MAX_PX
            };
            assert!(
                worst < bound,
                "tilt {deg} axis {axis}: corner error {worst:.3} px"
            );
            if deg < 60.0 {
                moderate.extend(errs);
            }
            all.extend(errs);
        }
    }
    let m = median(&mut moderate);
    println!(
        "median corner error up to 50 deg {m:.3} px, all {:.3} px",
        median(&mut all)
    );
    assert!(m < CORNER_MEDIAN_PX);
    assert!(median(&mut all) < CORNER_MEDIAN_PX);
}

#[test]
fn small_tags_down_to_12_px() {
    // Border square 12..32 px across (1.5..4 px per cell for tag36h11; 2..5.3 for tag16h5).
    let mut rng = Rng::new(12);
    for (family, decimate, sizes) in [
        (
            TagFamilyKind::Tag36h11,
            1.0f32,
            [12.0, 14.0, 16.0, 20.0, 24.0, 32.0],
        ),
        (
            TagFamilyKind::Tag16h5,
            1.0,
            [12.0, 14.0, 16.0, 20.0, 24.0, 32.0],
        ),
        (
            TagFamilyKind::Tag36h11,
            2.0,
            [20.0, 22.0, 24.0, 28.0, 32.0, 40.0],
        ),
    ] {
        // tag16h5 at max hamming 2 decodes noise between small tags (so does AprilTag 3):
        // at most 1 corrected bit for it.
        let mut det = Detector::new(DetectorConfig {
            families: vec![family],
            decimate,
            max_hamming: if family == TagFamilyKind::Tag16h5 {
                1
            } else {
                2
            },
            ..DetectorConfig::default()
        })
        .unwrap();
        let mut errs_all = Vec::new();
        let mut found = Vec::new();
        for (i, size) in sizes.into_iter().enumerate() {
            let mut c = Canvas::new(W, H, 150.0);
            let mut tags = Vec::new();
            // four copies at mild random poses
            for q in 0..4 {
                let tag = Placed {
                    family,
                    id: (i * 4 + q) as u32 % family.family().ncodes() as u32,
                    homography: pose_homography(
                        size,
                        rng.range(-0.3, 0.3),
                        rng.range(-0.3, 0.3),
                        rng.range(-3.1, 3.1),
                        100.0 + 140.0 * q as f64,
                        240.0,
                    ),
                };
                c.draw_tag(&tag, 25.0, 230.0);
                tags.push(tag);
            }
            c.blur(0.5);
            c.noise(&mut rng, 1.5);
            let img = c.to_image();
            if let Some(dir) = std::env::var_os("TAGNAV_DUMP") {
                let p = std::path::Path::new(&dir)
                    .join(format!("small_{family}_{decimate}_{size}.pgm"));
                let mut b = format!("P5\n{W} {H}\n255\n").into_bytes();
                b.extend_from_slice(img.data());
                std::fs::write(p, b).unwrap();
            }
            let dets = det.detect(&img).unwrap();
            assert_no_wrong_ids(&dets, &tags, "small tags");
            let n = tags
                .iter()
                .filter_map(|t| match_tag(&dets, t))
                .inspect(|e| {
                    println!("  {size} px: corner errors {e:.3?}");
                    let worst = e.iter().copied().fold(0.0, f64::max);
                    let bound = if decimate > 1.0 && size < DEC2_ACCURATE_FROM_PX {
                        TINY_DEC2_CORNER_MAX_PX
                    } else {
                        CORNER_MAX_PX
                    };
                    assert!(
                        worst < bound,
                        "{family} dec {decimate} {size} px: corner error {worst:.3}"
                    );
                    errs_all.extend(e)
                })
                .count();
            found.push((size, n));
        }
        println!("{family} decimate {decimate}: found of 4 per size {found:?}");
        // The smallest size must be found at least once; from the third size on, all of them.
        assert!(
            found[0].1 >= 1,
            "{family} dec {decimate}: no tag of {} px",
            found[0].0
        );
        for &(size, n) in &found[2..] {
            assert_eq!(n, 4, "{family} dec {decimate}: {n}/4 tags of {size} px");
        }
        let worst = errs_all.iter().copied().fold(0.0, f64::max);
        let m = median(&mut errs_all);
        println!("  median corner error {m:.3} px, max {worst:.3}");
        assert!(
            m < CORNER_MEDIAN_PX,
            "{family} dec {decimate}: median {m:.3}"
        );
    }
}

#[test]
fn blur_noise_and_lighting_gradients() {
    let mut rng = Rng::new(3);
    let mut det = detector(
        &[TagFamilyKind::Tag36h11, TagFamilyKind::TagStandard41h12],
        2.0,
    );
    let mut errs_all = Vec::new();
    for (blur, noise, left, right) in [
        (0.0, 0.0, 1.0, 1.0),
        (1.0, 4.0, 1.0, 1.0),
        (1.5, 2.0, 1.0, 1.0),
        (0.8, 8.0, 1.0, 1.0),
        (0.8, 3.0, 0.25, 1.0), // 4:1 illumination ramp across the frame
        (0.8, 3.0, 1.1, 0.35),
        (2.0, 6.0, 0.4, 1.0),
    ] {
        let mut c = Canvas::new(W, H, 128.0);
        let tags = [
            Placed {
                family: TagFamilyKind::Tag36h11,
                id: 42,
                homography: pose_homography(90.0, 0.4, -0.2, 0.3, 170.0, 240.0),
            },
            Placed {
                family: TagFamilyKind::TagStandard41h12,
                id: 1234,
                homography: pose_homography(90.0, -0.3, 0.5, -2.0, 470.0, 240.0),
            },
        ];
        for t in &tags {
            c.draw_tag(t, 20.0, 235.0);
        }
        c.blur(blur);
        c.light_ramp(left, right);
        c.noise(&mut rng, noise);
        let dets = det.detect(&c.to_image()).unwrap();
        assert_no_wrong_ids(&dets, &tags, "blur/noise/light");
        for t in &tags {
            let e = match_tag(&dets, t).unwrap_or_else(|| {
                panic!(
                    "{} {} missed: blur {blur} noise {noise} light {left}..{right}",
                    t.family, t.id
                )
            });
            println!(
                "blur {blur} noise {noise} light {left}..{right}: {} {} corner errors {e:.3?}",
                t.family, t.id
            );
            let worst = e.iter().copied().fold(0.0, f64::max);
            assert!(worst < CORNER_MAX_PX, "corner error {worst:.3}");
            errs_all.extend(e);
        }
    }
    let m = median(&mut errs_all);
    println!("median corner error {m:.3} px");
    assert!(m < CORNER_MEDIAN_PX);
}

/// Image-space quad of the tag cells `[c0, c1) x [r0, r1)` (cell column/row counted from
/// the tag's top-left cell), slightly enlarged by `grow` cells.
fn cell_quad(tag: &Placed, c0: f64, r0: f64, c1: f64, r1: f64, grow: f64) -> [[f64; 2]; 4] {
    let fam = tag.family.family();
    let cell = 2.0 / f64::from(fam.width_at_border);
    let half = f64::from(fam.total_width) * cell / 2.0;
    let u = |c: f64| -half + c * cell;
    let v = |r: f64| half - r * cell;
    [
        (u(c0 - grow), v(r1 + grow)),
        (u(c1 + grow), v(r1 + grow)),
        (u(c1 + grow), v(r0 - grow)),
        (u(c0 - grow), v(r0 - grow)),
    ]
    .map(|(a, b)| project(&tag.homography, a, b))
}

#[test]
fn partial_occlusion_never_gives_a_wrong_id() {
    let mut rng = Rng::new(99);
    let mut det = detector(&[TagFamilyKind::Tag36h11], 2.0);
    let fam = TagFamilyKind::Tag36h11.family();
    let mut corner_found = 0;
    let trials = 12;
    for trial in 0..trials {
        let id = rng.below(fam.ncodes() as u64) as u32;
        let tag = Placed {
            family: TagFamilyKind::Tag36h11,
            id,
            homography: pose_homography(
                120.0,
                rng.range(-0.5, 0.5),
                rng.range(-0.5, 0.5),
                rng.range(-3.1, 3.1),
                320.0,
                240.0,
            ),
        };
        let code = fam.code(id).unwrap();

        // (a) one data bit covered by a patch of the opposite colour: corrected, right id.
        let bit = rng.below(u64::from(fam.nbits)) as usize;
        let (cx, cy) = fam.bit_cell(bit).unwrap();
        let white = (code >> (fam.nbits as usize - 1 - bit)) & 1 == 1;
        let mut c = Canvas::new(W, H, 140.0);
        c.draw_tag(&tag, 20.0, 235.0);
        c.fill_quad(
            cell_quad(
                &tag,
                cx as f64,
                cy as f64,
                cx as f64 + 1.0,
                cy as f64 + 1.0,
                0.05,
            ),
            if white { 20.0 } else { 235.0 },
        );
        c.blur(0.6);
        c.noise(&mut rng, 2.0);
        let dets = det.detect(&c.to_image()).unwrap();
        assert_no_wrong_ids(&dets, std::slice::from_ref(&tag), "one covered bit");
        let d = dets
            .iter()
            .find(|d| d.id == id)
            .unwrap_or_else(|| panic!("trial {trial}: one flipped bit not corrected"));
        assert!(
            d.hamming >= 1,
            "trial {trial}: a flipped bit must show in the hamming distance"
        );

        // (b) a 2x2-cell grey patch over the data: right id or nothing.
        let (px, py) = (2.0 + rng.below(5) as f64, 2.0 + rng.below(5) as f64);
        let mut c = Canvas::new(W, H, 140.0);
        c.draw_tag(&tag, 20.0, 235.0);
        c.fill_quad(cell_quad(&tag, px, py, px + 2.0, py + 2.0, 0.0), 128.0);
        c.noise(&mut rng, 2.0);
        let dets = det.detect(&c.to_image()).unwrap();
        assert_only_id(&dets, &tag, "grey patch");

        // (c) one corner of the tag covered by a dark blob (a thumb): may be missed, never
        // a wrong id.
        let corner = rng.below(4) as usize;
        let (c0, r0) = [(0.0, 7.0), (7.0, 7.0), (7.0, 0.0), (0.0, 0.0)][corner];
        let mut c = Canvas::new(W, H, 140.0);
        c.draw_tag(&tag, 20.0, 235.0);
        c.fill_quad(
            cell_quad(&tag, c0 - 0.5, r0 - 0.5, c0 + 3.0, r0 + 3.0, 0.0),
            60.0,
        );
        c.noise(&mut rng, 2.0);
        let dets = det.detect(&c.to_image()).unwrap();
        assert_only_id(&dets, &tag, "covered corner");
        corner_found += usize::from(dets.iter().any(|d| d.id == id));
    }
    println!("covered corner: found {corner_found}/{trials} (allowed to fail; no wrong ids)");
}

/// Tag-free textures: no detection in any family except tag16h5 (whose 16-bit codes
/// AprilTag 3 itself matches on natural texture at max hamming 2; checked at max hamming 0).
#[test]
fn tag_free_textures_give_zero_detections() {
    let mut rng = Rng::new(2024);
    let strict: Vec<TagFamilyKind> = TagFamilyKind::ALL
        .into_iter()
        .filter(|f| *f != TagFamilyKind::Tag16h5)
        .collect();
    let mut dets_strict = [detector(&strict, 2.0), detector(&strict, 1.0)];
    let mut det_16h5 = Detector::new(DetectorConfig {
        families: vec![TagFamilyKind::Tag16h5],
        max_hamming: 0,
        ..DetectorConfig::default()
    })
    .unwrap();
    let mut textures: Vec<(String, Canvas)> = Vec::new();
    // uniform noise and blurred noise
    for blur in [0.0, 1.0, 3.0] {
        let mut c = Canvas::new(W, H, 0.0);
        for p in &mut c.px {
            *p = rng.range(0.0, 255.0);
        }
        c.blur(blur);
        textures.push((format!("noise blur {blur}"), c));
    }
    // checkerboards, axis-aligned and rotated, various square sizes
    for (sq, angle) in [
        (4.0, 0.0),
        (8.0, 0.3),
        (16.0, 0.0),
        (24.0, 0.7),
        (40.0, 0.2),
        (60.0, 0.0),
    ] {
        let mut c = Canvas::new(W, H, 0.0);
        let (s, co) = (f64::sin(angle), f64::cos(angle));
        for y in 0..H {
            for x in 0..W {
                let (u, v) = (co * x as f64 + s * y as f64, -s * x as f64 + co * y as f64);
                let k = ((u / sq).floor() as i64 + (v / sq).floor() as i64).rem_euclid(2);
                c.px[y * W + x] = if k == 0 { 30.0 } else { 225.0 };
            }
        }
        c.blur(0.7);
        c.noise(&mut rng, 2.0);
        textures.push((format!("checkerboard {sq} px at {angle} rad"), c));
    }
    // stripes and a grid of lines
    for (period, angle) in [(6.0, 0.0), (20.0, 1.0), (33.0, 0.4)] {
        let mut c = Canvas::new(W, H, 0.0);
        for y in 0..H {
            for x in 0..W {
                let u = f64::cos(angle) * x as f64 + f64::sin(angle) * y as f64;
                c.px[y * W + x] = if (u / period).floor() as i64 % 2 == 0 {
                    40.0
                } else {
                    220.0
                };
            }
        }
        c.noise(&mut rng, 2.0);
        textures.push((format!("stripes {period} px at {angle} rad"), c));
    }
    {
        let mut c = Canvas::new(W, H, 220.0);
        for y in 0..H {
            for x in 0..W {
                if x % 32 < 3 || y % 32 < 3 {
                    c.px[y * W + x] = 30.0;
                }
            }
        }
        textures.push(("grid of lines".to_string(), c));
    }
    // text-like blobs: rows of random glyphs made of 3x5 strokes
    for glyph_px in [3.0, 5.0] {
        let mut c = Canvas::new(W, H, 230.0);
        let mut y = 10.0;
        while y + 6.0 * glyph_px < H as f64 {
            let mut x = 10.0;
            while x + 4.0 * glyph_px < W as f64 {
                for gy in 0..5 {
                    for gx in 0..3 {
                        if rng.chance(0.55) {
                            let (x0, y0) = (x + gx as f64 * glyph_px, y + gy as f64 * glyph_px);
                            c.fill_quad(
                                [
                                    [x0, y0],
                                    [x0 + glyph_px, y0],
                                    [x0 + glyph_px, y0 + glyph_px],
                                    [x0, y0 + glyph_px],
                                ],
                                25.0,
                            );
                        }
                    }
                }
                x += 4.0 * glyph_px;
            }
            y += 7.0 * glyph_px;
        }
        c.blur(0.6);
        textures.push((format!("text-like glyphs {glyph_px} px strokes"), c));
    }
    // random black and white rectangles (clutter)
    {
        let mut c = Canvas::new(W, H, 128.0);
        for _ in 0..150 {
            let (x0, y0) = (rng.range(0.0, W as f64), rng.range(0.0, H as f64));
            let (w, h) = (rng.range(5.0, 80.0), rng.range(5.0, 80.0));
            let v = if rng.chance(0.5) { 20.0 } else { 235.0 };
            c.fill_quad([[x0, y0], [x0 + w, y0], [x0 + w, y0 + h], [x0, y0 + h]], v);
        }
        c.blur(0.8);
        c.noise(&mut rng, 2.0);
        textures.push(("random rectangles".to_string(), c));
    }
    let mut false_dets = Vec::new();
    for (name, c) in &textures {
        let img = c.to_image();
        for (k, det) in dets_strict.iter_mut().enumerate() {
            for d in det.detect(&img).unwrap() {
                false_dets.push(format!(
                    "{name} (decimate {}): {} {} hamming {} margin {:.1}",
                    2 - k,
                    d.family,
                    d.id,
                    d.hamming,
                    d.decision_margin
                ));
            }
        }
        for d in det_16h5.detect(&img).unwrap() {
            false_dets.push(format!(
                "{name} (tag16h5, max hamming 0): id {} margin {:.1}",
                d.id, d.decision_margin
            ));
        }
    }
    for f in &false_dets {
        println!("FALSE: {f}");
    }
    assert!(
        false_dets.is_empty(),
        "{} false detections on {} textures",
        false_dets.len(),
        textures.len()
    );
}

#[test]
fn several_families_at_once() {
    let mut rng = Rng::new(5);
    let families = [
        TagFamilyKind::Tag16h5,
        TagFamilyKind::Tag25h9,
        TagFamilyKind::Tag36h10,
        TagFamilyKind::Tag36h11,
        TagFamilyKind::TagCircle21h7,
        TagFamilyKind::TagStandard41h12,
        TagFamilyKind::TagStandard52h13,
    ];
    let mut c = Canvas::new(W, H, 150.0);
    let mut tags = Vec::new();
    for (k, f) in families.into_iter().enumerate() {
        let id = rng.below(f.family().ncodes() as u64) as u32;
        let (cx, cy) = (
            80.0 + 160.0 * (k % 4) as f64,
            120.0 + 240.0 * (k / 4) as f64,
        );
        // 55 px border squares, cards at most ~155 px across diagonally: no overlap.
        let tag = Placed {
            family: f,
            id,
            homography: pose_homography(
                55.0,
                rng.range(-0.4, 0.4),
                rng.range(-0.4, 0.4),
                rng.range(-0.5, 0.5),
                cx,
                cy,
            ),
        };
        c.draw_tag(&tag, 20.0, 235.0);
        tags.push(tag);
    }
    c.blur(0.6);
    c.noise(&mut rng, 2.0);
    // tag16h5 decodes rarely but falsely on others' data cells: its own detector.
    let others: Vec<_> = families[1..].to_vec();
    let mut det = Detector::new(DetectorConfig {
        families: others,
        max_hamming: 1,
        ..DetectorConfig::default()
    })
    .unwrap();
    let img = c.to_image();
    let dets = det.detect(&img).unwrap();
    assert_no_wrong_ids(&dets, &tags, "families");
    for t in &tags[1..] {
        let e = match_tag(&dets, t).unwrap_or_else(|| panic!("{} {} missed", t.family, t.id));
        assert!(
            e.iter().all(|&x| x < CORNER_MAX_PX),
            "{} {}: {e:?}",
            t.family,
            t.id
        );
    }
    let mut det16 = Detector::new(DetectorConfig {
        families: vec![TagFamilyKind::Tag16h5],
        max_hamming: 0,
        ..DetectorConfig::default()
    })
    .unwrap();
    let d16 = det16.detect(&img).unwrap();
    assert!(match_tag(&d16, &tags[0]).is_some(), "tag16h5 missed");
}

/// On a CPU with the x86-64-v3 features the quad fit and the edge refinement run their
/// second build (`tagnav_core::simd`): the detections must be the portable code's, bit for
/// bit (every float of every corner, centre, homography and margin), on one thread and on
/// a pool. Elsewhere both runs take the portable code and the test still holds.
#[test]
fn fast_path_gives_the_portable_detections_bit_for_bit() {
    let mut rng = Rng::new(11);
    let families = [TagFamilyKind::Tag36h11, TagFamilyKind::TagStandard41h12];
    let mut frames = Vec::new();
    for (k, (blur, noise)) in [(0.0, 0.0), (1.0, 4.0), (2.0, 6.0)].into_iter().enumerate() {
        let mut c = Canvas::new(W, H, 128.0);
        let tags = [
            Placed {
                family: TagFamilyKind::Tag36h11,
                id: 7 + k as u32,
                homography: pose_homography(70.0 + 20.0 * k as f64, 0.5, -0.3, 0.2, 180.0, 220.0),
            },
            Placed {
                family: TagFamilyKind::TagStandard41h12,
                id: 300 + k as u32,
                homography: pose_homography(60.0, -0.6, 0.4, -1.0, 450.0, 260.0),
            },
        ];
        for t in &tags {
            c.draw_tag(t, 20.0, 235.0);
        }
        c.blur(blur);
        c.noise(&mut rng, noise);
        frames.push(c.to_image());
    }
    for threads in [1, 2] {
        let config = DetectorConfig {
            families: families.to_vec(),
            threads,
            ..DetectorConfig::default()
        };
        let mut fast = Detector::new(config.clone()).unwrap();
        let mut portable = Detector::new(config).unwrap();
        portable.set_fast_path(false);
        let mut found = 0;
        for f in &frames {
            let (a, b) = (fast.detect(f).unwrap(), portable.detect(f).unwrap());
            // `Debug` prints every float in its shortest round-trip form: equal strings
            // are equal bits.
            assert_eq!(format!("{a:?}"), format!("{b:?}"), "threads {threads}");
            found += a.len();
        }
        assert_eq!(
            found,
            2 * frames.len(),
            "threads {threads}: every tag found"
        );
    }
}
