//! Conversions between ROS 2 messages and tagnav's types.
//!
//! | ROS | tagnav | notes |
//! | --- | --- | --- |
//! | [`Image`] | [`GrayImage`] | [`image_to_gray`], [`gray_to_image`] (mono8) |
//! | [`CompressedImage`] | [`GrayImage`] | [`compressed_to_gray`] (PNG, JPEG), [`gray_to_compressed_png`] |
//! | [`CameraInfo`] | [`CameraModel`] | [`camera_info_to_model`], [`model_to_camera_info`] (plumb_bob, equidistant) |
//! | [`Pose`], [`Transform`] | [`Se3`] | [`pose_to_se3`], [`se3_to_pose`], [`transform_to_se3`], [`se3_to_transform`] |
//! | [`Pose`] | [`Se2`] | [`se2_to_pose`] (z = 0, yaw only); back through [`Se3::to_se2`] |
//! | [`AprilTagDetection`] | [`Detection`] | [`detection_from_ros`], [`detection_to_ros`] |
//!
//! **Gray.** Colour is converted as [`crate::image`] does (stb_image's luma,
//! `y = (77 r + 150 g + 29 b) >> 8`, alpha ignored); `mono16` keeps the high byte
//! (`v >> 8`, byte order from `is_bigendian`); `yuv422`/`uyvy` (U Y V Y) and
//! `yuyv`/`yuv422_yuy2` (Y U Y V) keep their Y samples. `8UC1`/`16UC1` are read as
//! `mono8`/`mono16`.
//!
//! **Pixel convention.** ROS camera calibration puts pixel `(0,0)` at the centre of the
//! top-left pixel, tagnav at its corner: [`camera_info_to_model`] adds 0.5 to `cx`, `cy`
//! (as [`crate::camera`] does for calibration files) and [`model_to_camera_info`] subtracts
//! it again in `K` and `P`. Detections are **not** shifted: apriltag_ros copies AprilTag
//! 3's `det->p`/`det->c`, whose quad fit already places pixel centres at `+0.5` (corner
//! convention), and tagnav's parity tests (`tagnav-vision/tests/parity.rs`) compare
//! tagnav's corners with AprilTag 3's directly, without an offset.
//!
//! **Families.** `tag36h11` (what apriltag_ros publishes: AprilTag 3's family name) and
//! `36h11` (apriltag_ros's parameter form) are both read; `tag36h11` is written.

use super::msg::{
    AprilTagDetection, AprilTagPoint, CameraInfo, CompressedImage, Header, Image, Point, Pose,
    Quaternion, RegionOfInterest, Transform, Vector3,
};
use super::RosMessage;
use crate::image::STB_WEIGHTS;
use crate::IoError;
use image::{DynamicImage, ImageDecoder, ImageFormat, ImageReader, Limits};
use nalgebra::{Matrix3, Point2, UnitQuaternion, Vector3 as NVector3};
use std::io::Cursor;
use tagnav_core::{
    CameraModel, CoreError, Detection, Distortion, FisheyeDistortion, GrayImage, Lens, Se2, Se3,
    So3, TagFamilyKind,
};

/// Bytes the compressed-image decoder may allocate per allowed pixel (RGBA at 16 bits).
const ALLOC_BYTES_PER_PIXEL: u64 = 8;
/// Fixed slack of that allocation limit (headers, tables, row buffers).
const ALLOC_SLACK_BYTES: u64 = 16 << 20;
/// Quaternions with a norm below this are refused (no rotation can be recovered).
const MIN_QUATERNION_NORM: f64 = 1e-9;

fn content<M: RosMessage>(field: &'static str, message: String) -> IoError {
    IoError::RosContent {
        type_name: M::TYPE_NAME,
        field,
        message,
    }
}

/// How the gray value of one pixel is read from its bytes.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Layout {
    /// One byte.
    Mono8,
    /// Two bytes, high byte kept.
    Mono16 { big_endian: bool },
    /// `bytes` per pixel with red, green, blue at these offsets.
    Colour {
        bytes: usize,
        r: usize,
        g: usize,
        b: usize,
    },
    /// Two bytes per pixel, the Y sample at this offset (0: YUYV, 1: UYVY).
    Yuv422 { y: usize },
}

impl Layout {
    fn of(encoding: &str, is_bigendian: u8) -> Option<Self> {
        Some(match encoding {
            "mono8" | "8UC1" => Self::Mono8,
            "mono16" | "16UC1" => Self::Mono16 {
                big_endian: is_bigendian != 0,
            },
            "rgb8" => Self::Colour {
                bytes: 3,
                r: 0,
                g: 1,
                b: 2,
            },
            "bgr8" => Self::Colour {
                bytes: 3,
                r: 2,
                g: 1,
                b: 0,
            },
            "rgba8" => Self::Colour {
                bytes: 4,
                r: 0,
                g: 1,
                b: 2,
            },
            "bgra8" => Self::Colour {
                bytes: 4,
                r: 2,
                g: 1,
                b: 0,
            },
            "yuv422" | "uyvy" | "UYVY" => Self::Yuv422 { y: 1 },
            "yuyv" | "yuv422_yuy2" | "YUYV" => Self::Yuv422 { y: 0 },
            _ => return None,
        })
    }

    fn bytes_per_pixel(self) -> usize {
        match self {
            Self::Mono8 => 1,
            Self::Mono16 { .. } | Self::Yuv422 { .. } => 2,
            Self::Colour { bytes, .. } => bytes,
        }
    }

    /// The gray value of the pixel whose bytes are `p` (`p.len() == bytes_per_pixel`).
    fn gray(self, p: &[u8]) -> u8 {
        let at = |i: usize| p.get(i).copied().unwrap_or(0);
        match self {
            Self::Mono8 => at(0),
            Self::Mono16 { big_endian: true } => at(0),
            Self::Mono16 { big_endian: false } => at(1),
            Self::Colour { r, g, b, .. } => stb_luma(at(r), at(g), at(b)),
            Self::Yuv422 { y } => at(y),
        }
    }
}

/// stb_image's luma of 8-bit RGB (the weights of [`crate::image`]).
fn stb_luma(r: u8, g: u8, b: u8) -> u8 {
    ((STB_WEIGHTS[0] * u32::from(r)
        + STB_WEIGHTS[1] * u32::from(g)
        + STB_WEIGHTS[2] * u32::from(b))
        >> 8) as u8
}

/// An uncompressed image as 8-bit gray (encodings and weights in the module docs).
///
/// Errors ([`IoError::RosContent`], naming the encoding): an encoding not listed, zero
/// size, `step` shorter than a row, or `data` not `step * height` bytes long.
pub fn image_to_gray(img: &Image) -> Result<GrayImage, IoError> {
    let bad = |field, message: String| {
        content::<Image>(field, format!("{message} (encoding {:?})", img.encoding))
    };
    let layout = Layout::of(&img.encoding, img.is_bigendian).ok_or_else(|| {
        bad(
            "encoding",
            "not supported (mono8, mono16, rgb8, bgr8, rgba8, bgra8, yuv422/uyvy, yuyv are)"
                .to_string(),
        )
    })?;
    let (w, h, step) = (img.width as usize, img.height as usize, img.step as usize);
    if w == 0 || h == 0 {
        return Err(bad("width", format!("zero size {w}x{h}")));
    }
    let bpp = layout.bytes_per_pixel();
    let row = w
        .checked_mul(bpp)
        .ok_or_else(|| bad("width", format!("width {w} overflows")))?;
    if step < row {
        return Err(bad(
            "step",
            format!("step {step} is shorter than a row of {w} pixels ({row} bytes)"),
        ));
    }
    let expected = step
        .checked_mul(h)
        .ok_or_else(|| bad("step", format!("step {step} x height {h} overflows")))?;
    if img.data.len() != expected {
        return Err(bad(
            "data",
            format!(
                "{} bytes for {h} rows of step {step} ({expected} expected)",
                img.data.len()
            ),
        ));
    }
    let mut out = Vec::with_capacity(w * h);
    for r in img.data.chunks_exact(step) {
        let pixels = r.get(..row).unwrap_or(&[]);
        if layout == Layout::Mono8 {
            // the pixels are the gray values: one copy per row
            out.extend_from_slice(pixels);
        } else {
            out.extend(pixels.chunks_exact(bpp).map(|p| layout.gray(p)));
        }
    }
    GrayImage::from_vec(w, h, out).map_err(|e| bad("data", e.to_string()))
}

/// [`image_to_gray`] of an image that is no longer needed: a `mono8` image without row
/// padding gives its buffer to the gray image instead of copying it (a camera's usual
/// frame, so a bag's frames are decoded without a copy).
pub fn image_into_gray(img: Image) -> Result<GrayImage, IoError> {
    let (w, h) = (img.width as usize, img.height as usize);
    let packed_mono8 = Layout::of(&img.encoding, img.is_bigendian) == Some(Layout::Mono8)
        && img.step as usize == w
        && w > 0
        && Some(img.data.len()) == w.checked_mul(h);
    if packed_mono8 {
        let encoding = img.encoding.clone();
        return GrayImage::from_vec(w, h, img.data)
            .map_err(|e| content::<Image>("data", format!("{e} (encoding {encoding:?})")));
    }
    image_to_gray(&img)
}

/// A gray image as a `mono8` [`Image`] with `step == width`.
pub fn gray_to_image(img: &GrayImage, header: Header) -> Image {
    Image {
        header,
        height: img.height() as u32,
        width: img.width() as u32,
        encoding: "mono8".to_string(),
        is_bigendian: 0,
        step: img.width() as u32,
        data: img.data().to_vec(),
    }
}

/// The codec of a `CompressedImage` format string: `jpeg`, `png`, or image_transport's
/// `"<encoding>; <codec> compressed <encoding>"`.
fn codec(format: &str) -> Option<ImageFormat> {
    let f = format.trim().to_ascii_lowercase();
    if f.contains("compresseddepth") {
        return None;
    }
    let tail = f.rsplit(';').next().unwrap_or("").trim();
    match tail.split_whitespace().next().unwrap_or("") {
        "jpeg" | "jpg" => Some(ImageFormat::Jpeg),
        "png" => Some(ImageFormat::Png),
        _ => None,
    }
}

/// A compressed (PNG or JPEG) image as 8-bit gray, refusing images of more than
/// `max_pixels` pixels from the header, before the pixels are decoded.
///
/// Errors: an unknown format string or a too-large or zero-size image
/// ([`IoError::RosContent`]), an undecodable buffer ([`IoError::RosImageDecode`]).
pub fn compressed_to_gray(msg: &CompressedImage, max_pixels: usize) -> Result<GrayImage, IoError> {
    let bad = |field, message: String| {
        content::<CompressedImage>(field, format!("{message} (format {:?})", msg.format))
    };
    let format = codec(&msg.format).ok_or_else(|| {
        bad(
            "format",
            "not a PNG or JPEG format (jpeg, png, \"<enc>; jpeg compressed <enc>\")".to_string(),
        )
    })?;
    let decode_err = |source| IoError::RosImageDecode {
        format: msg.format.clone(),
        source,
    };
    let mut reader = ImageReader::with_format(Cursor::new(&msg.data[..]), format);
    reader.no_limits();
    let mut decoder = reader.into_decoder().map_err(decode_err)?;
    let (w, h) = decoder.dimensions();
    let npix = u64::from(w) * u64::from(h);
    if npix == 0 {
        return Err(bad("data", format!("zero size {w}x{h}")));
    }
    if npix > max_pixels as u64 {
        return Err(bad(
            "data",
            format!("image {w}x{h} exceeds the limit of {max_pixels} pixels"),
        ));
    }
    let mut limits = Limits::default();
    limits.max_alloc = Some(
        (max_pixels as u64)
            .saturating_mul(ALLOC_BYTES_PER_PIXEL)
            .saturating_add(ALLOC_SLACK_BYTES),
    );
    decoder.set_limits(limits).map_err(decode_err)?;
    let decoded = DynamicImage::from_decoder(decoder).map_err(decode_err)?;
    // a cut JPEG decodes as grey rows without an error: refuse it as image.rs does
    if format == ImageFormat::Jpeg {
        if let Some(detail) = crate::image::jpeg_end_problem(&msg.data) {
            return Err(bad("data", format!("truncated JPEG: {detail}")));
        }
    }
    let data = crate::image::to_gray_stb(decoded);
    GrayImage::from_vec(w as usize, h as usize, data).map_err(|e| bad("data", e.to_string()))
}

/// A gray image as a PNG [`CompressedImage`] (format `png`; lossless).
pub fn gray_to_compressed_png(img: &GrayImage, header: Header) -> Result<CompressedImage, IoError> {
    let data = crate::image::gray_png(img, std::path::Path::new(CompressedImage::TYPE_NAME))?;
    Ok(CompressedImage {
        header,
        format: "png".to_string(),
        data,
    })
}

/// A `CameraInfo` as tagnav's camera model (`cx`, `cy` + 0.5, see the module docs).
///
/// Accepted: `plumb_bob` with 5 coefficients (or 4: k3 = 0), `equidistant` (or `fisheye`)
/// with 4 (`k1..k4`, the equidistant lens), or no distortion (an empty `d`, any model); zero skew; `K`'s last row `0 0 1`; no binning; no region of interest.
pub fn camera_info_to_model(info: &CameraInfo) -> Result<CameraModel, IoError> {
    let bad = |field, message: String| content::<CameraInfo>(field, message);
    let model = info.distortion_model.as_str();
    let d = &info.d;
    let mut lens = Lens::Pinhole;
    let distortion = if d.is_empty() {
        Distortion::default()
    } else if model == "plumb_bob" && (d.len() == 4 || d.len() == 5) {
        Distortion {
            k1: d[0],
            k2: d[1],
            p1: d[2],
            p2: d[3],
            k3: d.get(4).copied().unwrap_or(0.0),
        }
    } else if model == "plumb_bob" {
        return Err(bad(
            "d",
            format!("plumb_bob takes 5 coefficients, {} given", d.len()),
        ));
    } else if model == "equidistant" || model == "fisheye" {
        let Ok(k) = <[f64; 4]>::try_from(d.as_slice()) else {
            return Err(bad(
                "d",
                format!("equidistant takes 4 coefficients, {} given", d.len()),
            ));
        };
        lens = Lens::Equidistant(FisheyeDistortion::from_coefficients(k));
        Distortion::default()
    } else {
        return Err(bad(
            "distortion_model",
            format!("distortion model {model:?} is not supported by tagnav's camera model (plumb_bob and equidistant are)"),
        ));
    };
    let k = &info.k;
    if k[1].abs() > 1e-9 * k[0].abs().max(1.0) {
        return Err(bad("k", format!("skew {} is not supported", k[1])));
    }
    if k[3] != 0.0 || k[6] != 0.0 || k[7] != 0.0 || k[8] != 1.0 {
        return Err(bad(
            "k",
            format!("expected [fx 0 cx; 0 fy cy; 0 0 1], got {k:?}"),
        ));
    }
    if info.binning_x > 1 || info.binning_y > 1 {
        return Err(bad(
            "binning_x",
            format!(
                "binning {}x{} is not supported",
                info.binning_x, info.binning_y
            ),
        ));
    }
    let roi = info.roi;
    let full = (roi.width == 0 && roi.height == 0)
        || (roi.x_offset == 0
            && roi.y_offset == 0
            && roi.width == info.width
            && roi.height == info.height);
    if !full {
        return Err(bad(
            "roi",
            format!(
                "a region of interest ({}x{} at {},{}) is not supported",
                roi.width, roi.height, roi.x_offset, roi.y_offset
            ),
        ));
    }
    // ROS: (0,0) at the centre of the top-left pixel; tagnav: at its corner.
    let (w, h, fx, fy, cx, cy) = (info.width, info.height, k[0], k[4], k[2] + 0.5, k[5] + 0.5);
    match lens {
        Lens::Pinhole => CameraModel::new(w, h, fx, fy, cx, cy, distortion),
        Lens::Equidistant(f) => CameraModel::equidistant(w, h, fx, fy, cx, cy, f),
    }
    .map_err(|e| match e {
        CoreError::InvalidParameter {
            name,
            value,
            reason,
        } => bad("k", format!("{name} = {value}: {reason}")),
        other => bad("k", other.to_string()),
    })
}

/// Tagnav's camera model as a `plumb_bob` (or, fisheye, `equidistant`) `CameraInfo` (`cx`, `cy` − 0.5 in `K` and `P`;
/// `R` identity; no binning, no ROI).
pub fn model_to_camera_info(cam: &CameraModel, header: Header) -> CameraInfo {
    let (fx, fy, cx, cy) = (cam.fx, cam.fy, cam.cx - 0.5, cam.cy - 0.5);
    let d = cam.distortion;
    let (distortion_model, d) = match cam.lens {
        Lens::Pinhole => ("plumb_bob", vec![d.k1, d.k2, d.p1, d.p2, d.k3]),
        Lens::Equidistant(f) => ("equidistant", f.coefficients().to_vec()),
    };
    CameraInfo {
        header,
        height: cam.height,
        width: cam.width,
        distortion_model: distortion_model.to_string(),
        d,
        k: [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
        binning_x: 0,
        binning_y: 0,
        roi: RegionOfInterest::default(),
    }
}

/// A ROS quaternion as a rotation, normalised; `M` and `field` name the message in errors.
fn rotation<M: RosMessage>(q: &Quaternion, field: &'static str) -> Result<So3, IoError> {
    let v = [q.x, q.y, q.z, q.w];
    let norm = v.iter().map(|c| c * c).sum::<f64>().sqrt();
    if !norm.is_finite() || norm < MIN_QUATERNION_NORM {
        return Err(content::<M>(
            field,
            format!(
                "quaternion ({}, {}, {}, {}) is not a rotation",
                q.x, q.y, q.z, q.w
            ),
        ));
    }
    let nq = nalgebra::Quaternion::new(q.w, q.x, q.y, q.z);
    Ok(So3::from_quaternion(UnitQuaternion::from_quaternion(nq)))
}

fn ros_quaternion(r: &So3) -> Quaternion {
    let q = r.quaternion.quaternion();
    Quaternion {
        x: q.i,
        y: q.j,
        z: q.k,
        w: q.w,
    }
}

fn finite<M: RosMessage>(v: [f64; 3], field: &'static str) -> Result<NVector3<f64>, IoError> {
    if v.iter().all(|c| c.is_finite()) {
        Ok(NVector3::new(v[0], v[1], v[2]))
    } else {
        Err(content::<M>(field, format!("{v:?} is not finite")))
    }
}

/// A pose (of a frame `b` in its parent `a`) as `a_from_b`; errors for non-finite values
/// and a zero quaternion.
pub fn pose_to_se3(p: &Pose) -> Result<Se3, IoError> {
    let t = finite::<Pose>([p.position.x, p.position.y, p.position.z], "position")?;
    Ok(Se3::new(
        rotation::<Pose>(&p.orientation, "orientation")?,
        t,
    ))
}

/// `a_from_b` as the pose of `b` in `a`.
pub fn se3_to_pose(t: &Se3) -> Pose {
    Pose {
        position: Point {
            x: t.translation.x,
            y: t.translation.y,
            z: t.translation.z,
        },
        orientation: ros_quaternion(&t.rotation),
    }
}

/// A transform (`parent_from_child`) as an [`Se3`]; errors as [`pose_to_se3`].
pub fn transform_to_se3(t: &Transform) -> Result<Se3, IoError> {
    let v = &t.translation;
    let tr = finite::<Transform>([v.x, v.y, v.z], "translation")?;
    Ok(Se3::new(
        rotation::<Transform>(&t.rotation, "rotation")?,
        tr,
    ))
}

/// An [`Se3`] as a transform.
pub fn se3_to_transform(t: &Se3) -> Transform {
    Transform {
        translation: Vector3 {
            x: t.translation.x,
            y: t.translation.y,
            z: t.translation.z,
        },
        rotation: ros_quaternion(&t.rotation),
    }
}

/// A planar pose as a pose at z = 0 rotated by `theta` about z.
pub fn se2_to_pose(p: &Se2) -> Pose {
    let (s, c) = (0.5 * p.theta).sin_cos();
    Pose {
        position: Point {
            x: p.x,
            y: p.y,
            z: 0.0,
        },
        orientation: Quaternion {
            x: 0.0,
            y: 0.0,
            z: s,
            w: c,
        },
    }
}

/// A planar pose from a 3D one (z, roll and pitch dropped; see [`Se3::to_se2`]).
pub fn pose_to_se2(p: &Pose) -> Result<Se2, IoError> {
    pose_to_se3(p).map(|t| t.to_se2())
}

/// An apriltag_ros detection as tagnav's (no pixel shift, see the module docs).
///
/// Errors ([`IoError::RosContent`]): an unknown family, a negative id or hamming, a
/// non-finite corner, centre or homography.
pub fn detection_from_ros(d: &AprilTagDetection) -> Result<Detection, IoError> {
    let bad = |field, message: String| content::<AprilTagDetection>(field, message);
    let name = if d.family.starts_with("tag") {
        d.family.clone()
    } else {
        format!("tag{}", d.family)
    };
    let family: TagFamilyKind = name
        .parse()
        .map_err(|_| bad("family", format!("unknown tag family {:?}", d.family)))?;
    let id = u32::try_from(d.id).map_err(|_| bad("id", format!("negative id {}", d.id)))?;
    let hamming = u32::try_from(d.hamming)
        .map_err(|_| bad("hamming", format!("negative hamming {}", d.hamming)))?;
    let point = |p: &AprilTagPoint, field| {
        if p.x.is_finite() && p.y.is_finite() {
            Ok(Point2::new(p.x, p.y))
        } else {
            Err(bad(field, format!("({}, {}) is not finite", p.x, p.y)))
        }
    };
    let [c0, c1, c2, c3] = &d.corners;
    let corners = [
        point(c0, "corners")?,
        point(c1, "corners")?,
        point(c2, "corners")?,
        point(c3, "corners")?,
    ];
    if !d.homography.iter().all(|v| v.is_finite()) {
        return Err(bad(
            "homography",
            format!("{:?} is not finite", d.homography),
        ));
    }
    Ok(Detection {
        family,
        id,
        hamming,
        decision_margin: d.decision_margin,
        corners,
        center: point(&d.centre, "centre")?,
        homography: Matrix3::from_row_slice(&d.homography),
        corner_covariance: None,
        corner_cross_covariance: None,
    })
}

/// Tagnav's detection in apriltag_ros's form (family `tag36h11`, goodness 0, homography
/// row-major).
pub fn detection_to_ros(d: &Detection) -> AprilTagDetection {
    let p = |q: &Point2<f64>| AprilTagPoint { x: q.x, y: q.y };
    let h = &d.homography;
    AprilTagDetection {
        family: d.family.name().to_string(),
        id: i32::try_from(d.id).unwrap_or(i32::MAX),
        hamming: i32::try_from(d.hamming).unwrap_or(i32::MAX),
        goodness: 0.0,
        decision_margin: d.decision_margin,
        centre: p(&d.center),
        corners: d.corners.each_ref().map(p),
        homography: [
            h[(0, 0)],
            h[(0, 1)],
            h[(0, 2)],
            h[(1, 0)],
            h[(1, 1)],
            h[(1, 2)],
            h[(2, 0)],
            h[(2, 1)],
            h[(2, 2)],
        ],
    }
}
