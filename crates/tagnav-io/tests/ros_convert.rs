#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Conversions between ROS 2 messages and tagnav's types (`tagnav_io::ros::convert`); the
//! happy paths on rosbags' messages are in `ros_fixture.rs`, here the rest and the errors.

use image::ImageEncoder;
use nalgebra::{Matrix3, Point2, Vector3};
use tagnav_core::{
    CameraModel, Detection, Distortion, FisheyeDistortion, GrayImage, Lens, Se2, Se3, TagFamilyKind,
};
use tagnav_io::ros::convert::*;
use tagnav_io::ros::msg::*;
use tagnav_io::IoError;

fn header() -> Header {
    Header::new(Time { sec: 5, nanosec: 6 }, "cam")
}

fn raw(encoding: &str, w: u32, h: u32, step: u32, data: Vec<u8>) -> Image {
    Image {
        header: header(),
        height: h,
        width: w,
        encoding: encoding.into(),
        is_bigendian: 0,
        step,
        data,
    }
}

/// The field and message of a `RosContent` error.
fn content(e: IoError) -> (&'static str, String) {
    match e {
        IoError::RosContent { field, message, .. } => (field, message),
        other => panic!("expected RosContent, got {other:?}"),
    }
}

#[test]
fn raw_images_convert_and_bad_ones_name_the_encoding() {
    // 2x1 bgra8: (b, g, r, a) = (50, 100, 200, 9), (255, 255, 0, 0); stb weights
    let g = image_to_gray(&raw(
        "bgra8",
        2,
        1,
        8,
        vec![50, 100, 200, 9, 255, 255, 0, 0],
    ))
    .unwrap();
    assert_eq!(g.data(), &[124, 178]);
    // yuyv: Y at even bytes; uyvy (yuv422): at odd bytes
    let g = image_to_gray(&raw("yuyv", 2, 1, 4, vec![10, 1, 20, 2])).unwrap();
    assert_eq!(g.data(), &[10, 20]);
    let g = image_to_gray(&raw("yuv422", 2, 1, 4, vec![1, 10, 2, 20])).unwrap();
    assert_eq!(g.data(), &[10, 20]);
    // mono16 big-endian keeps the first byte of each sample
    let mut be = raw("mono16", 2, 1, 4, vec![0x12, 0x34, 0xab, 0xcd]);
    be.is_bigendian = 1;
    assert_eq!(image_to_gray(&be).unwrap().data(), &[0x12, 0xab]);
    be.is_bigendian = 0;
    assert_eq!(image_to_gray(&be).unwrap().data(), &[0x34, 0xcd]);

    let (field, msg) = content(image_to_gray(&raw("32FC1", 1, 1, 4, vec![0; 4])).unwrap_err());
    assert_eq!(field, "encoding");
    assert!(msg.contains("32FC1"), "{msg}");
    let (field, msg) = content(image_to_gray(&raw("rgb8", 4, 1, 10, vec![0; 10])).unwrap_err());
    assert_eq!(field, "step");
    assert!(
        msg.contains("10") && msg.contains("12") && msg.contains("rgb8"),
        "{msg}"
    );
    let (field, msg) = content(image_to_gray(&raw("mono8", 4, 2, 4, vec![0; 7])).unwrap_err());
    assert_eq!(field, "data");
    assert!(
        msg.contains("7 bytes") && msg.contains("8 expected"),
        "{msg}"
    );
    let (field, _) = content(image_to_gray(&raw("mono8", 0, 2, 0, vec![])).unwrap_err());
    assert_eq!(field, "width");
    // a step of u32::MAX times a large height cannot overflow into a wrong answer
    let e = image_to_gray(&raw("mono8", 1, u32::MAX, u32::MAX, vec![0; 3])).unwrap_err();
    assert!(matches!(e, IoError::RosContent { .. }), "{e}");
}

#[test]
fn gray_images_round_trip_through_mono8_and_png() {
    let img = GrayImage::from_vec(5, 3, (0..15).map(|i| i * 17).collect()).unwrap();
    let m = gray_to_image(&img, header());
    assert_eq!(
        (m.encoding.as_str(), m.step, m.data.len()),
        ("mono8", 5, 15)
    );
    assert_eq!(image_to_gray(&m).unwrap(), img);
    let c = gray_to_compressed_png(&img, header()).unwrap();
    assert_eq!(c.format, "png");
    assert_eq!(compressed_to_gray(&c, 100).unwrap(), img);
}

#[test]
fn compressed_formats_and_errors() {
    // a colour PNG under image_transport's format string
    let mut png = Vec::new();
    image::codecs::png::PngEncoder::new(&mut png)
        .write_image(
            &[200, 100, 50, 0, 255, 255],
            2,
            1,
            image::ExtendedColorType::Rgb8,
        )
        .unwrap();
    let mut c = CompressedImage {
        header: header(),
        format: "rgb8; png compressed bgr8".into(),
        data: png,
    };
    assert_eq!(compressed_to_gray(&c, 10).unwrap().data(), &[124, 178]);
    // the pixel cap is applied from the header
    let (field, msg) = content(compressed_to_gray(&c, 1).unwrap_err());
    assert_eq!(field, "data");
    assert!(msg.contains("2x1") && msg.contains("limit of 1"), "{msg}");
    // a depth format and an unknown codec are refused by name
    c.format = "16UC1; compressedDepth png".into();
    let (field, msg) = content(compressed_to_gray(&c, 10).unwrap_err());
    assert_eq!(field, "format");
    assert!(msg.contains("compressedDepth"), "{msg}");
    c.format = "tiff".into();
    assert!(content(compressed_to_gray(&c, 10).unwrap_err())
        .1
        .contains("tiff"));
    // a buffer that is not a JPEG
    c.format = "jpeg".into();
    c.data = b"not a jpeg at all".to_vec();
    let e = compressed_to_gray(&c, 10).unwrap_err();
    assert!(matches!(e, IoError::RosImageDecode { .. }), "{e}");
    assert!(e.to_string().contains("jpeg"), "{e}");
}

fn info() -> CameraInfo {
    let cam = CameraModel::new(
        640,
        480,
        600.0,
        601.0,
        321.0,
        241.0,
        Distortion {
            k1: 0.1,
            k2: -0.2,
            p1: 0.001,
            p2: 0.002,
            k3: 0.03,
        },
    )
    .unwrap();
    model_to_camera_info(&cam, header())
}

#[test]
fn camera_info_shifts_the_principal_point_by_half_a_pixel() {
    let i = info();
    assert_eq!(
        (i.k[2], i.k[5], i.p[2], i.p[6]),
        (320.5, 240.5, 320.5, 240.5)
    );
    assert_eq!(i.distortion_model, "plumb_bob");
    let cam = camera_info_to_model(&i).unwrap();
    assert_eq!(
        (cam.cx, cam.cy, cam.fx, cam.fy),
        (321.0, 241.0, 600.0, 601.0)
    );
    assert_eq!(cam.distortion.k3, 0.03);
    // no distortion given
    let mut none = info();
    none.d.clear();
    none.distortion_model.clear();
    assert!(camera_info_to_model(&none).unwrap().distortion.is_zero());
}

#[test]
fn equidistant_camera_infos_round_trip_with_the_half_pixel_shift() {
    let f = FisheyeDistortion::from_coefficients([-0.013, 0.021, -0.012, 0.0025]);
    let cam = CameraModel::equidistant(640, 480, 285.0, 286.0, 321.0, 241.0, f).unwrap();
    let i = model_to_camera_info(&cam, header());
    assert_eq!(i.distortion_model, "equidistant");
    assert_eq!(i.d, vec![-0.013, 0.021, -0.012, 0.0025]);
    assert_eq!(
        (i.k[2], i.k[5], i.p[2], i.p[6]),
        (320.5, 240.5, 320.5, 240.5)
    );
    assert_eq!(camera_info_to_model(&i).unwrap(), cam);
    // "fisheye" is the same model
    let mut j = i.clone();
    j.distortion_model = "fisheye".into();
    assert_eq!(camera_info_to_model(&j).unwrap().lens, Lens::Equidistant(f));
    // NaN coefficients are refused
    j.d[2] = f64::NAN;
    assert!(content(camera_info_to_model(&j).unwrap_err())
        .1
        .contains("k3"));
}

#[test]
fn unsupported_camera_infos_say_why() {
    for model in ["rational_polynomial", "kannala_brandt"] {
        let mut i = info();
        i.distortion_model = model.into();
        let (field, msg) = content(camera_info_to_model(&i).unwrap_err());
        assert_eq!(field, "distortion_model");
        assert!(
            msg.contains(model) && msg.contains("not supported by tagnav's camera model"),
            "{msg}"
        );
    }
    // equidistant takes exactly 4 coefficients (info() has 5)
    let mut i = info();
    i.distortion_model = "equidistant".into();
    let (field, msg) = content(camera_info_to_model(&i).unwrap_err());
    assert_eq!(field, "d");
    assert!(msg.contains("4 coefficients, 5 given"), "{msg}");
    let mut i = info();
    i.d.truncate(3);
    assert_eq!(content(camera_info_to_model(&i).unwrap_err()).0, "d");
    let mut i = info();
    i.k[1] = 2.0;
    assert!(content(camera_info_to_model(&i).unwrap_err())
        .1
        .contains("skew"));
    let mut i = info();
    i.k[0] = -1.0;
    assert!(content(camera_info_to_model(&i).unwrap_err())
        .1
        .contains("fx"));
    let mut i = info();
    i.binning_x = 2;
    assert!(content(camera_info_to_model(&i).unwrap_err())
        .1
        .contains("binning"));
    let mut i = info();
    i.roi.width = 100;
    i.roi.height = 50;
    assert_eq!(content(camera_info_to_model(&i).unwrap_err()).0, "roi");
}

#[test]
fn poses_and_transforms_map_to_se3_and_se2() {
    let t = Se3::from_xyz_rpy(1.0, -2.0, 0.5, 0.1, -0.2, 2.5);
    let back = pose_to_se3(&se3_to_pose(&t)).unwrap();
    assert!((back.log() - t.log()).norm() < 1e-12);
    let back = transform_to_se3(&se3_to_transform(&t)).unwrap();
    assert!((back.translation - Vector3::new(1.0, -2.0, 0.5)).norm() < 1e-15);
    // a non-normalised quaternion is normalised
    let mut p = se3_to_pose(&t);
    p.orientation.x *= 3.0;
    p.orientation.y *= 3.0;
    p.orientation.z *= 3.0;
    p.orientation.w *= 3.0;
    assert!((pose_to_se3(&p).unwrap().log() - t.log()).norm() < 1e-12);
    // a zero quaternion and NaN positions are refused
    p.orientation = Quaternion {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 0.0,
    };
    assert_eq!(content(pose_to_se3(&p).unwrap_err()).0, "orientation");
    let mut p = se3_to_pose(&t);
    p.position.y = f64::NAN;
    assert_eq!(content(pose_to_se3(&p).unwrap_err()).0, "position");
    // planar
    let s = Se2::new(3.0, -1.0, -2.0);
    let p = se2_to_pose(&s);
    assert_eq!(p.position.z, 0.0);
    let back = pose_to_se2(&p).unwrap();
    assert!((back.x - 3.0).abs() < 1e-12 && (back.y + 1.0).abs() < 1e-12);
    assert!((back.theta + 2.0).abs() < 1e-12);
}

fn detection() -> Detection {
    Detection {
        family: TagFamilyKind::Tag25h9,
        id: 17,
        hamming: 2,
        decision_margin: 44.5,
        corners: [
            Point2::new(10.0, 30.0),
            Point2::new(30.0, 30.5),
            Point2::new(29.5, 10.0),
            Point2::new(10.5, 9.5),
        ],
        center: Point2::new(20.0, 20.0),
        homography: Matrix3::new(10.0, 0.1, 20.0, -0.2, -10.0, 20.0, 0.001, 0.002, 1.0),
        corner_covariance: None,
        corner_cross_covariance: None,
    }
}

#[test]
fn detections_round_trip_with_row_major_homography_and_both_family_forms() {
    let d = detection();
    let r = detection_to_ros(&d);
    assert_eq!(r.family, "tag25h9");
    assert_eq!(r.homography[1], 0.1); // row-major: (0, 1)
    assert_eq!(r.homography[3], -0.2); // (1, 0)
    assert_eq!((r.corners[0].x, r.corners[0].y), (10.0, 30.0)); // no pixel shift
    assert_eq!(detection_from_ros(&r).unwrap(), d);
    let mut short = r.clone();
    short.family = "25h9".into();
    assert_eq!(detection_from_ros(&short).unwrap(), d);
    let mut bad = r.clone();
    bad.family = "36h99".into();
    let (field, msg) = content(detection_from_ros(&bad).unwrap_err());
    assert_eq!(field, "family");
    assert!(msg.contains("36h99"), "{msg}");
    let mut bad = r.clone();
    bad.id = -1;
    assert_eq!(content(detection_from_ros(&bad).unwrap_err()).0, "id");
    let mut bad = r;
    bad.corners[2].x = f64::INFINITY;
    assert_eq!(content(detection_from_ros(&bad).unwrap_err()).0, "corners");
}

#[test]
fn an_owned_mono8_image_gives_the_same_gray() {
    use tagnav_io::ros::convert::{image_into_gray, image_to_gray};
    use tagnav_io::ros::msg::Image;
    let packed = Image {
        height: 2,
        width: 3,
        encoding: "mono8".into(),
        step: 3,
        data: vec![1, 2, 3, 4, 5, 6],
        ..Image::default()
    };
    let padded = Image {
        step: 4,
        data: vec![1, 2, 3, 0, 4, 5, 6, 0],
        ..packed.clone()
    };
    for img in [packed, padded] {
        let a = image_to_gray(&img).unwrap();
        let b = image_into_gray(img).unwrap();
        assert_eq!(a.data(), b.data());
        assert_eq!(a.data(), &[1, 2, 3, 4, 5, 6]);
    }
    let short = Image {
        height: 2,
        width: 3,
        encoding: "mono8".into(),
        step: 3,
        data: vec![1, 2, 3],
        ..Image::default()
    };
    assert!(image_into_gray(short).is_err());
}

#[test]
fn a_cut_jpeg_in_a_compressed_image_is_refused() {
    use tagnav_io::ros::convert::compressed_to_gray;
    use tagnav_io::ros::msg::CompressedImage;
    let img = image::GrayImage::from_fn(32, 24, |x, y| image::Luma([(x * 7 + y * 3) as u8]));
    let mut jpeg = Vec::new();
    image::codecs::jpeg::JpegEncoder::new(&mut jpeg)
        .write_image(img.as_raw(), 32, 24, image::ExtendedColorType::L8)
        .unwrap();
    let whole = CompressedImage {
        format: "jpeg".into(),
        data: jpeg.clone(),
        ..CompressedImage::default()
    };
    assert_eq!(compressed_to_gray(&whole, 1 << 20).unwrap().width(), 32);
    let cut = CompressedImage {
        data: jpeg[..jpeg.len() * 9 / 10].to_vec(),
        ..whole
    };
    let e = compressed_to_gray(&cut, 1 << 20).unwrap_err().to_string();
    assert!(e.contains("truncated JPEG"), "{e}");
}
