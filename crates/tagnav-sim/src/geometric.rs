//! The geometric camera (no image): each visible tag's projected corners plus Gaussian
//! pixel noise, as `Detection`s; and the spurious detections of the `false-tags` fault.
//!
//! A tag counts as visible when all four corners are in front of the camera and inside the
//! image, its face turns toward the camera (cosine above [`MIN_FACING_COS`]), its border
//! square spans at least [`MIN_SIDE_PX`] pixels, and no face lies between the camera and
//! the tag's centre.
//!
//! With a rolling shutter ([`detections_rolling`]) each corner is projected at its own
//! row's time: from the poses at mid-exposure and at the first and last rows' exposure
//! centres, `p = p_mid + tau(p_y) (p_last - p_first)` with `tau(y)` its row's offset in
//! readouts, solved for its own row ([`crate::render::rolling_projection`], the
//! renderer's model); visibility is decided at the mid pose.

use crate::geom::ray_segment;
use crate::render::{rolling_projection, Readout};
use crate::World;
use nalgebra::{Matrix3, Point2, Vector2, Vector3};
use tagnav_core::homography;
use tagnav_core::{CameraModel, Detection, MappedTag, Rng, Se3};

/// Smallest border-square side (px) the geometric camera reports (about what the detector
/// decodes on a sharp image).
pub const MIN_SIDE_PX: f64 = 20.0;
/// Tags seen more obliquely than about 75 degrees are not reported.
pub const MIN_FACING_COS: f64 = 0.26;

/// The true (noise-free) corners of `tag` seen from `map_from_camera`, if visible.
pub fn visible_corners(
    world: &World,
    tag: &MappedTag,
    camera: &CameraModel,
    map_from_camera: &Se3,
) -> Option<[Point2<f64>; 4]> {
    let camera_from_map = map_from_camera.inverse();
    let mut px = [Point2::origin(); 4];
    for (k, c) in tag.corners_in_map().iter().enumerate() {
        let pc = camera_from_map.transform_point(c);
        if pc.z < 0.05 {
            return None;
        }
        let p = camera.project(&pc)?;
        if !(p.x >= 1.0
            && p.y >= 1.0
            && p.x <= camera.width as f64 - 1.0
            && p.y <= camera.height as f64 - 1.0)
        {
            return None;
        }
        px[k] = p;
    }
    let centre = tag.map_from_tag.translation;
    let cam = map_from_camera.translation;
    let to_cam = cam - centre;
    let normal = tag.map_from_tag.rotation.rotate(&Vector3::z());
    if normal.dot(&to_cam) < MIN_FACING_COS * to_cam.norm() {
        return None;
    }
    let side = (0..4)
        .map(|k| (px[(k + 1) % 4] - px[k]).norm())
        .fold(f64::INFINITY, f64::min);
    if side < MIN_SIDE_PX {
        return None;
    }
    // Occlusion: anything on the floor-plane line of sight short of the tag's face.
    let o = Point2::new(cam.x, cam.y);
    let d = Vector2::new(centre.x - cam.x, centre.y - cam.y);
    let occluded = world.faces().iter().any(|f| {
        ray_segment(&o, &d, &f.a, &f.b).is_some_and(|t| t < 1.0 - 0.03 / d.norm().max(0.03))
    });
    (!occluded).then_some(px)
}

/// Homography from tag coordinates (`(-1,-1)` bottom-left ... `(1,1)` top-right) to the
/// four corners in detection order ([`tagnav_core::homography::from_unit_square_lu`]); `None`
/// for degenerate corners.
pub fn homography(corners: &[Point2<f64>; 4]) -> Option<Matrix3<f64>> {
    homography::from_unit_square_lu(&corners.map(|p| [p.x, p.y]))
}

fn detection(
    tag: &MappedTag,
    corners: [Point2<f64>; 4],
    margin: f32,
    hamming: u32,
) -> Option<Detection> {
    let h = homography(&corners)?;
    let c = h * Vector3::new(0.0, 0.0, 1.0);
    if c.z.abs() < 1e-12 {
        return None;
    }
    Some(Detection {
        family: tag.family,
        id: tag.id,
        hamming,
        decision_margin: margin,
        corners,
        center: Point2::new(c.x / c.z, c.y / c.z),
        homography: h,
        corner_covariance: None,
        corner_cross_covariance: None,
    })
}

/// The geometric camera's detections from `map_from_camera`.
pub fn detections(
    world: &World,
    tags: &[MappedTag],
    camera: &CameraModel,
    map_from_camera: &Se3,
    pixel_sigma: f64,
    rng: &mut Rng,
) -> Vec<Detection> {
    detections_rolling(world, tags, camera, map_from_camera, None, pixel_sigma, rng)
}

/// The true corners of a visible tag (seen from `map_from_camera`, the mid-exposure) under
/// a rolling shutter with the readout poses `readout`: each corner where its own row's
/// camera sees it (see the module docs); the mid-pose corners without a readout.
pub fn rolling_corners(
    world: &World,
    tag: &MappedTag,
    camera: &CameraModel,
    map_from_camera: &Se3,
    readout: Option<&Readout>,
) -> Option<[Point2<f64>; 4]> {
    let mid = visible_corners(world, tag, camera, map_from_camera)?;
    let Some(r) = readout else {
        return Some(mid);
    };
    let cams = [
        map_from_camera.inverse(),
        r.map_from_camera_first.inverse(),
        r.map_from_camera_last.inverse(),
    ];
    let corners = tag.corners_in_map();
    let mut px = mid;
    let (w, h) = (camera.width as f64, camera.height as f64);
    for (p, c) in px.iter_mut().zip(corners.iter()) {
        *p = rolling_projection(camera, c, &cams)?;
        // In the image, as `visible_corners` asks of the mid-pose corners.
        if !(p.x >= 1.0 && p.y >= 1.0 && p.x <= w - 1.0 && p.y <= h - 1.0) {
            return None;
        }
    }
    Some(px)
}

/// [`detections`] under a rolling shutter: `readout` holds `map_from_camera` at the middle
/// of the first and of the last row's exposure (`None`: a global shutter, the same
/// detections and random draws as [`detections`]).
pub fn detections_rolling(
    world: &World,
    tags: &[MappedTag],
    camera: &CameraModel,
    map_from_camera: &Se3,
    readout: Option<&Readout>,
    pixel_sigma: f64,
    rng: &mut Rng,
) -> Vec<Detection> {
    tags.iter()
        .filter_map(|t| {
            let c = rolling_corners(world, t, camera, map_from_camera, readout)?;
            let noisy = c.map(|p| {
                Point2::new(
                    p.x + rng.gaussian(0.0, pixel_sigma),
                    p.y + rng.gaussian(0.0, pixel_sigma),
                )
            });
            detection(t, noisy, 80.0, 0)
        })
        .collect()
}

/// A spurious detection: a mapped id on a plausible quadrilateral somewhere in the image.
pub fn false_detection(
    tags: &[MappedTag],
    camera: &CameraModel,
    rng: &mut Rng,
) -> Option<Detection> {
    if tags.is_empty() {
        return None;
    }
    let tag = &tags[rng.below(tags.len() as u64) as usize];
    let side = rng.range(20.0, 90.0);
    let (w, h) = (camera.width as f64, camera.height as f64);
    let c = Point2::new(rng.range(side, w - side), rng.range(side, h - side));
    let rot = rng.range(-0.5, 0.5);
    let (s, co) = rot.sin_cos();
    let src = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)];
    let corners = src.map(|(x, y)| {
        // Tag y is up, image y is down; a mild random keystone.
        let (x, y) = (
            x * (1.0 + 0.1 * rng.range(-1.0, 1.0)),
            y * (1.0 + 0.1 * rng.range(-1.0, 1.0)),
        );
        let (u, v) = (
            0.5 * side * (co * x - s * y),
            -0.5 * side * (s * x + co * y),
        );
        Point2::new(c.x + u, c.y + v)
    });
    detection(
        tag,
        corners,
        rng.range(15.0, 50.0) as f32,
        rng.below(3) as u32,
    )
}
