//! The fuzz targets: one per input reader of tagnav.
//!
//! A target takes arbitrary bytes and returns [`Verdict::Accepted`] or
//! [`Verdict::Refused`] (an `Err` of the reader: fine), or a [`Violation`] when the reader
//! returned something that breaks a cheap property (a parsed config that does not survive
//! its own writer, a decoded image larger than its limit, a CDR message that does not
//! re-encode to the same bytes). A panic is caught by the runner. Text targets see the
//! bytes as lossy UTF-8.

use std::cell::RefCell;
use std::path::{Path, PathBuf};
use tagnav_core::{GrayImage, TagFamilyKind};
use tagnav_io::ros::convert;
use tagnav_io::ros::msg;
use tagnav_io::{from_cdr, to_cdr, RosMessage};
use tagnav_vision::{Detector, DetectorConfig};

/// Pixel limit of the image targets: far above the seeds, low enough that a forged
/// header is refused instead of decoded (1 Mpx).
pub const MAX_PIXELS: usize = 1 << 20;

/// Most messages read from one fuzzed bag (the fixtures hold a few dozen).
const MAX_BAG_MESSAGES: usize = 100_000;

/// What a reader did with a case.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Parsed (for the detector: found a tag; for a bag: read to its end without error).
    Accepted,
    /// Refused with an error (or partial: a bag that stopped early).
    Refused,
}

/// A broken property (not a panic): the message says which.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Violation(pub String);

/// The result of one case.
pub type Outcome = Result<Verdict, Violation>;

/// One fuzz target.
pub struct Target {
    /// The name on the command line and of its corpus folder.
    pub name: &'static str,
    /// Runs one case.
    pub run: fn(&[u8]) -> Outcome,
    /// Tokens of the format, inserted by the mutator.
    pub dictionary: &'static [&'static [u8]],
    /// Longest case (bytes).
    pub max_len: usize,
}

const YAML_TOKENS: &[&[u8]] = &[
    b"\n",
    b": ",
    b"- ",
    b"[",
    b"]",
    b"{",
    b"}",
    b"nan",
    b".inf",
    b"-.inf",
    b"1e308",
    b"-1",
    b"0",
    b"1e-300",
    b"~",
    b"null",
    b"&a ",
    b"*a",
    b"!!str ",
    b"'",
    b"\"",
    b"#",
    b"\xEF\xBB\xBF",
    b"    ",
    b"\t",
    b"<<: *a",
    b"18446744073709551616",
    b"true",
];

const CSV_TOKENS: &[&[u8]] = &[
    b"\n",
    b",",
    b" ",
    b"#",
    b"nan",
    b"inf",
    b"-inf",
    b"1e308",
    b"-1e308",
    b"-0",
    b"0",
    b"1e-320",
    b"\r\n",
    b"\xEF\xBB\xBF",
    b"\"",
    b"99999999999999999999",
    b"1.5",
    b"frame_000000.png",
];

const IMAGE_TOKENS: &[&[u8]] = &[
    b"\x89PNG\r\n\x1a\n",
    b"IHDR",
    b"IDAT",
    b"IEND",
    b"PLTE",
    b"tRNS",
    b"\xFF\xD8",
    b"\xFF\xD9",
    b"\xFF\xDA",
    b"\xFF\xC0",
    b"\xFF\xC4",
    b"\xFF\xDB",
    b"\xFF\xDD",
    b"P5\n",
    b"P2\n",
    b"P6\n",
    b"65535",
    b"255\n",
    b" 0 ",
];

const BAG_TOKENS: &[&[u8]] = &[
    b"\x89MCAP0\r\n",
    b"\x01",
    b"\x02",
    b"\x03",
    b"\x04",
    b"\x05",
    b"\x06",
    b"\x07",
    b"\x08",
    b"\x09",
    b"\x0A",
    b"\x0B",
    b"\x0C",
    b"\x0D",
    b"\x0E",
    b"\x0F",
    b"zstd",
    b"lz4",
    b"cdr",
    b"ros2msg",
];

const CDR_TOKENS: &[&[u8]] = &[
    b"\x00\x01\x00\x00",
    b"\x00\x00\x00\x00",
    b"mono8",
    b"rgb8",
    b"bgr8",
    b"mono16",
    b"png",
    b"jpeg",
    b"plumb_bob",
    b"rational_polynomial",
    b"\xFF\xFF\xFF\x7F",
];

/// Every target, in the order `all` runs them.
pub const TARGETS: &[Target] = &[
    Target {
        name: "bag",
        run: bag,
        dictionary: BAG_TOKENS,
        max_len: 64 << 10,
    },
    Target {
        name: "cdr",
        run: cdr,
        dictionary: CDR_TOKENS,
        max_len: 8 << 10,
    },
    Target {
        name: "image",
        run: image,
        dictionary: IMAGE_TOKENS,
        max_len: 16 << 10,
    },
    Target {
        name: "camera",
        run: camera,
        dictionary: YAML_TOKENS,
        max_len: 8 << 10,
    },
    Target {
        name: "camchain",
        run: camchain,
        dictionary: YAML_TOKENS,
        max_len: 8 << 10,
    },
    Target {
        name: "detections",
        run: detections,
        dictionary: JSON_TOKENS,
        max_len: 16 << 10,
    },
    Target {
        name: "tag_map",
        run: tag_map,
        dictionary: YAML_TOKENS,
        max_len: 8 << 10,
    },
    Target {
        name: "robot",
        run: robot,
        dictionary: YAML_TOKENS,
        max_len: 8 << 10,
    },
    Target {
        name: "world",
        run: world,
        dictionary: YAML_TOKENS,
        max_len: 16 << 10,
    },
    Target {
        name: "tum",
        run: tum,
        dictionary: CSV_TOKENS,
        max_len: 8 << 10,
    },
    Target {
        name: "odometry_csv",
        run: odometry_csv,
        dictionary: CSV_TOKENS,
        max_len: 8 << 10,
    },
    Target {
        name: "times_csv",
        run: times_csv,
        dictionary: CSV_TOKENS,
        max_len: 8 << 10,
    },
    Target {
        name: "detector",
        run: detector,
        dictionary: &[],
        max_len: 16 << 10,
    },
];

/// The target named `name`.
pub fn target(name: &str) -> Option<&'static Target> {
    TARGETS.iter().find(|t| t.name == name)
}

fn verdict<T, E>(r: &Result<T, E>) -> Verdict {
    if r.is_ok() {
        Verdict::Accepted
    } else {
        Verdict::Refused
    }
}

fn violation(what: impl Into<String>) -> Violation {
    Violation(what.into())
}

// ---- files for the readers that take a path ----

thread_local! {
    static SCRATCH: RefCell<Option<Scratch>> = const { RefCell::new(None) };
}

/// A per-thread scratch file, removed when the thread ends.
struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// Writes `bytes` to this thread's scratch file and runs `f` on its path.
fn with_file<R>(ext: &str, bytes: &[u8], f: impl FnOnce(&Path) -> R) -> Result<R, Violation> {
    SCRATCH.with(|s| {
        let mut s = s.borrow_mut();
        let path = s
            .get_or_insert_with(|| {
                let id = format!("{:?}", std::thread::current().id());
                let id: String = id.chars().filter(char::is_ascii_digit).collect();
                Scratch(
                    std::env::temp_dir().join(format!("tagnav-fuzz-{}-{id}", std::process::id())),
                )
            })
            .0
            .with_extension(ext);
        std::fs::write(&path, bytes).map_err(|e| violation(format!("scratch file: {e}")))?;
        let r = f(&path);
        let _ = std::fs::remove_file(&path);
        Ok(r)
    })
}

// ---- the targets ----

/// `tagnav_io::BagReader` on the bytes as a file: open, read every message, and a scan.
pub fn bag(bytes: &[u8]) -> Outcome {
    with_file("mcap", bytes, |path| {
        let mut accepted = match tagnav_io::BagReader::open(path) {
            Ok(mut reader) => {
                let mut ok = true;
                let mut n = 0;
                while let Some(m) = reader.next_message() {
                    n += 1;
                    ok &= m.is_ok();
                    if n >= MAX_BAG_MESSAGES {
                        return Err(violation(format!("more than {n} messages")));
                    }
                }
                if reader.position() > reader.file_len() {
                    return Err(violation(format!(
                        "position {} past the file's {} bytes",
                        reader.position(),
                        reader.file_len()
                    )));
                }
                ok && reader.stop().is_none()
            }
            Err(_) => false,
        };
        accepted &= tagnav_io::BagReader::scan(path).is_ok();
        Ok(if accepted {
            Verdict::Accepted
        } else {
            Verdict::Refused
        })
    })?
}

/// Decodes `bytes` as `M`; when it decodes, re-encoding and decoding again must give the
/// same bytes.
fn cdr_roundtrip<M: RosMessage>(bytes: &[u8]) -> Result<Option<M>, Violation> {
    let Ok(m) = from_cdr::<M>(bytes) else {
        return Ok(None);
    };
    let once = to_cdr(&m);
    let again = from_cdr::<M>(&once)
        .map_err(|e| violation(format!("{}: re-encoded bytes refused: {e}", M::TYPE_NAME)))?;
    if to_cdr(&again) != once {
        return Err(violation(format!("{}: encoding not stable", M::TYPE_NAME)));
    }
    Ok(Some(m))
}

/// `from_cdr` as every message type tagnav reads, then the conversions to tagnav types.
pub fn cdr(bytes: &[u8]) -> Outcome {
    let mut any = false;
    if let Some(m) = cdr_roundtrip::<msg::Image>(bytes)? {
        any = true;
        if let Ok(g) = convert::image_to_gray(&m) {
            if g.width() as u64 != u64::from(m.width) || g.height() as u64 != u64::from(m.height) {
                return Err(violation("Image: gray size differs from the message's"));
            }
        }
    }
    if let Some(m) = cdr_roundtrip::<msg::CompressedImage>(bytes)? {
        any = true;
        check_gray(convert::compressed_to_gray(&m, MAX_PIXELS))?;
    }
    if let Some(m) = cdr_roundtrip::<msg::CameraInfo>(bytes)? {
        any = true;
        let _ = convert::camera_info_to_model(&m);
    }
    if let Some(m) = cdr_roundtrip::<msg::AprilTagDetectionArray>(bytes)? {
        any = true;
        for d in &m.detections {
            let _ = convert::detection_from_ros(d);
        }
    }
    if let Some(m) = cdr_roundtrip::<msg::Odometry>(bytes)? {
        any = true;
        let _ = convert::pose_to_se3(&m.pose.pose);
        let _ = convert::pose_to_se2(&m.pose.pose);
    }
    if let Some(m) = cdr_roundtrip::<msg::TFMessage>(bytes)? {
        any = true;
        for t in &m.transforms {
            let _ = convert::transform_to_se3(&t.transform);
        }
    }
    any |= cdr_roundtrip::<msg::PoseWithCovarianceStamped>(bytes)?.is_some();
    any |= cdr_roundtrip::<msg::TwistStamped>(bytes)?.is_some();
    any |= cdr_roundtrip::<msg::JointState>(bytes)?.is_some();
    any |= cdr_roundtrip::<msg::LaserScan>(bytes)?.is_some();
    any |= cdr_roundtrip::<msg::Path>(bytes)?.is_some();
    any |= cdr_roundtrip::<msg::MarkerArray>(bytes)?.is_some();
    Ok(if any {
        Verdict::Accepted
    } else {
        Verdict::Refused
    })
}

/// A decoded image must be within the pixel limit and hold its own size of pixels.
fn check_gray<E>(r: Result<GrayImage, E>) -> Outcome {
    match r {
        Ok(g) => {
            if g.width() * g.height() > MAX_PIXELS || g.width() == 0 || g.height() == 0 {
                return Err(violation(format!(
                    "decoded {}x{} past the limit or empty",
                    g.width(),
                    g.height()
                )));
            }
            Ok(Verdict::Accepted)
        }
        Err(_) => Ok(Verdict::Refused),
    }
}

/// `tagnav_io::load_gray` on the bytes as a file, and the in-memory decoder of
/// `CompressedImage` as PNG and as JPEG.
pub fn image(bytes: &[u8]) -> Outcome {
    let file = with_file("img", bytes, |p| tagnav_io::load_gray(p, MAX_PIXELS))?;
    let v = check_gray(file)?;
    for format in ["png", "jpeg"] {
        let m = msg::CompressedImage {
            header: msg::Header::default(),
            format: format.to_string(),
            data: bytes.to_vec(),
        };
        check_gray(convert::compressed_to_gray(&m, MAX_PIXELS))?;
    }
    Ok(v)
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// `parse_camera`; a parsed camera must parse again from its own YAML.
pub fn camera(bytes: &[u8]) -> Outcome {
    let r = tagnav_io::parse_camera(&text(bytes), "fuzz.yaml");
    if let Ok(c) = &r {
        tagnav_io::parse_camera(&tagnav_io::camera_yaml(c), "again.yaml")
            .map_err(|e| violation(format!("camera_yaml of a parsed camera refused: {e}")))?;
    }
    Ok(verdict(&r))
}

/// `parse_camchain`; every camera of a parsed rig must validate, with a finite mount and a
/// unique name.
pub fn camchain(bytes: &[u8]) -> Outcome {
    let r = tagnav_io::parse_camchain(&text(bytes), "fuzz.yaml");
    if let Ok(rig) = &r {
        for (i, c) in rig.cameras.iter().enumerate() {
            c.model.validate().map_err(|e| {
                violation(format!("camera {} of a parsed rig invalid: {e}", c.name))
            })?;
            let m = c.body_from_camera.matrix();
            if m.iter().any(|v| !v.is_finite()) {
                return Err(violation(format!(
                    "camera {} has a non-finite mount",
                    c.name
                )));
            }
            if rig.cameras[..i].iter().any(|o| o.name == c.name) {
                return Err(violation(format!("camera name {} twice", c.name)));
            }
        }
    }
    Ok(verdict(&r))
}

/// Tokens of the detections JSON lines.
const JSON_TOKENS: &[&[u8]] = &[
    b"{",
    b"}",
    b"[",
    b"]",
    b",",
    b":",
    b"\"t\"",
    b"\"camera\"",
    b"\"cam0\"",
    b"\"cam1\"",
    b"\"family\"",
    b"\"tag36h11\"",
    b"\"id\"",
    b"\"corners\"",
    b"\"size\"",
    b"NaN",
    b"1e308",
    b"-0",
    b"null",
    b"\n",
];

/// `parse_detections_jsonl` (cameras `cam0`, `cam1`); a parsed file must have finite
/// corners and sizes, stamps in order, and parse again from its own text to as many records.
pub fn detections(bytes: &[u8]) -> Outcome {
    let cameras = ["cam0", "cam1"];
    let path = std::path::Path::new("fuzz.jsonl");
    let r = tagnav_io::parse_detections_jsonl(&text(bytes), path, &cameras);
    if let Ok(records) = &r {
        for (i, d) in records.iter().enumerate() {
            let finite = d.stamp.is_finite()
                && d.corners.iter().all(|c| c.x.is_finite() && c.y.is_finite())
                && d.size.is_none_or(|s| s.is_finite() && s > 0.0);
            if !finite {
                return Err(violation(format!(
                    "record {i} parsed with a non-finite value"
                )));
            }
            if i > 0 && records[i - 1].stamp > d.stamp {
                return Err(violation(format!("record {i} parsed out of time order")));
            }
        }
        let again = tagnav_io::parse_detections_jsonl(
            &tagnav_io::detections_jsonl(records, &cameras),
            path,
            &cameras,
        )
        .map_err(|e| violation(format!("detections_jsonl of parsed records refused: {e}")))?;
        if again.len() != records.len() {
            return Err(violation(format!(
                "{} records parsed again as {}",
                records.len(),
                again.len()
            )));
        }
    }
    Ok(verdict(&r))
}

/// `parse_tag_map`; a parsed map must parse again from its own YAML, with as many tags.
pub fn tag_map(bytes: &[u8]) -> Outcome {
    let r = tagnav_io::parse_tag_map(&text(bytes), "fuzz.yaml");
    if let Ok(m) = &r {
        let again = tagnav_io::parse_tag_map(&tagnav_io::tag_map_yaml(m), "again.yaml")
            .map_err(|e| violation(format!("tag_map_yaml of a parsed map refused: {e}")))?;
        if again.len() != m.len() {
            return Err(violation("tag map lost tags through its YAML"));
        }
    }
    Ok(verdict(&r))
}

/// `parse_robot`; a parsed robot must parse again from its own YAML.
pub fn robot(bytes: &[u8]) -> Outcome {
    let r = tagnav_io::parse_robot(&text(bytes), "fuzz.yaml");
    if let Ok(c) = &r {
        tagnav_io::parse_robot(&tagnav_io::robot_yaml(c), "again.yaml")
            .map_err(|e| violation(format!("robot_yaml of a parsed robot refused: {e}")))?;
    }
    Ok(verdict(&r))
}

/// `tagnav_sim::World::from_yaml`; a parsed world must parse again from its own YAML.
pub fn world(bytes: &[u8]) -> Outcome {
    let r = tagnav_sim::World::from_yaml(&text(bytes), "fuzz.yaml");
    if let Ok(w) = &r {
        tagnav_sim::World::from_yaml(&w.to_yaml(), "again.yaml")
            .map_err(|e| violation(format!("to_yaml of a parsed world refused: {e}")))?;
    }
    Ok(verdict(&r))
}

/// `parse_tum`: at most one pose per line.
pub fn tum(bytes: &[u8]) -> Outcome {
    let t = text(bytes);
    let r = tagnav_io::parse_tum(&t, Path::new("fuzz.tum"));
    if let Ok(traj) = &r {
        if traj.len() > t.lines().count() {
            return Err(violation("more poses than lines"));
        }
    }
    Ok(verdict(&r))
}

/// `parse_odometry_csv`: at most one reading per line, stamps finite.
pub fn odometry_csv(bytes: &[u8]) -> Outcome {
    let t = text(bytes);
    let r = tagnav_io::parse_odometry_csv(&t, Path::new("fuzz.csv"));
    if let Ok((_, readings)) = &r {
        if readings.len() > t.lines().count() {
            return Err(violation("more readings than lines"));
        }
        if readings.iter().any(|o| !o.stamp.is_finite()) {
            return Err(violation("a reading with a non-finite stamp"));
        }
    }
    Ok(verdict(&r))
}

/// `times.csv` (`parse_times_csv`, of the example recording's images folder, whose
/// files exist): at most one frame per line, times finite.
pub fn times_csv(bytes: &[u8]) -> Outcome {
    let t = text(bytes);
    let r = tagnav_io::recording::times_csv::parse_times_csv(
        &t,
        Path::new("times.csv"),
        &crate::seeds::repo_root().join(crate::seeds::FRAMES_DIR),
    );
    if let Ok(frames) = &r {
        if frames.len() > t.lines().count() {
            return Err(violation("more frames than lines"));
        }
        if frames
            .iter()
            .any(|f| !(f.arrival.is_finite() && f.stamp.is_finite()))
        {
            return Err(violation("a frame with a non-finite time"));
        }
    }
    Ok(verdict(&r))
}

/// Detector settings the detector target picks from (the case's first byte).
fn detector_configs() -> Vec<DetectorConfig> {
    let base = DetectorConfig::default();
    vec![
        DetectorConfig {
            decimate: 1.0,
            ..base.clone()
        },
        base.clone(),
        DetectorConfig {
            decimate: 1.5,
            sigma: 0.8,
            families: vec![TagFamilyKind::Tag36h11, TagFamilyKind::Tag16h5],
            ..base.clone()
        },
        DetectorConfig {
            decimate: 3.0,
            refine_edges: false,
            ..base
        },
    ]
}

thread_local! {
    static DETECTORS: RefCell<Vec<Detector>> = const { RefCell::new(Vec::new()) };
}

/// The detector target's image from bytes: byte 0 picks the settings, bytes 1..3 the
/// width (little-endian u16), the rest are pixels; the height is what fits. Width 0 or
/// height 0 must be refused by `GrayImage`.
pub fn detector_image(bytes: &[u8]) -> Option<(usize, Result<GrayImage, tagnav_core::CoreError>)> {
    let (&cfg, rest) = bytes.split_first()?;
    let (w, pixels) = match rest {
        [a, b, pixels @ ..] => (usize::from(u16::from_le_bytes([*a, *b])), pixels),
        _ => (0, rest),
    };
    let h = pixels.len().checked_div(w).unwrap_or(0);
    let data = pixels.get(..w * h).unwrap_or_default().to_vec();
    Some((usize::from(cfg), GrayImage::from_vec(w, h, data)))
}

/// `Detector::detect` on a gray image of any size (see [`detector_image`]); every
/// detection must carry finite corners and a known id.
pub fn detector(bytes: &[u8]) -> Outcome {
    let Some((cfg, img)) = detector_image(bytes) else {
        return Ok(Verdict::Refused);
    };
    let img = match img {
        Ok(img) => img,
        Err(_) => return Ok(Verdict::Refused),
    };
    DETECTORS.with(|d| {
        let mut d = d.borrow_mut();
        if d.is_empty() {
            for c in detector_configs() {
                d.push(Detector::new(c).map_err(|e| violation(format!("detector config: {e}")))?);
            }
        }
        let n = d.len();
        let det = &mut d[cfg % n];
        let found = match det.detect(&img) {
            Ok(found) => found,
            Err(_) => return Ok(Verdict::Refused),
        };
        for f in &found {
            if f.corners
                .iter()
                .any(|c| !(c.x.is_finite() && c.y.is_finite()))
            {
                return Err(violation(format!("tag {} with a non-finite corner", f.id)));
            }
            if f.family.family().render(f.id).is_err() {
                return Err(violation(format!("unknown id {} of {:?}", f.id, f.family)));
            }
        }
        Ok(if found.is_empty() {
            Verdict::Refused
        } else {
            Verdict::Accepted
        })
    })
}
