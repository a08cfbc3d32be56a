//! Several families in one frame, and the fast path against the portable code.

use super::checks::*;
use super::scene::*;
use super::*;
use tagnav_core::{Rng, TagFamilyKind};
use tagnav_vision::{Detector, DetectorConfig};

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
