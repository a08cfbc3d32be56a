#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! The pipeline's pose given the filter's heading (`MethodFrame::heading_aided`): the
//! tagnav method has one on the frames where its filter was localized before the frame and
//! the tags gave a fix, the thesis method never; and it is never fed to the filter (the
//! filter's result is the same as without it, which the golden record checks).

use tagnav::pipeline::METHODS;
use tagnav::scenarios::{run_sim, SimSpec};
use tagnav_sim::CameraKind;

#[test]
fn tagnav_frames_get_a_heading_aided_pose_once_the_filter_is_localized() {
    let mut spec = SimSpec::new("small-arena", "circle", 6.0);
    spec.camera = CameraKind::Geometric;
    let tagnav = METHODS.iter().position(|m| *m == "tagnav").unwrap();
    let thesis = METHODS.iter().position(|m| *m == "thesis").unwrap();
    let (mut fixes, mut aided, mut err_sq) = (0usize, 0usize, 0.0);
    let mut localized_before = false;
    run_sim(&spec, |view| {
        if let (Some(frame), Some(result)) = (&view.tick.frame, view.frame) {
            assert!(result.methods[thesis].heading_aided.is_none());
            let m = &result.methods[tagnav];
            if m.measurement.is_some() {
                fixes += 1;
            }
            match &m.heading_aided {
                Some(h) => {
                    assert!(localized_before, "a heading before the filter had one");
                    let z = m.measurement.as_ref().expect("aided without a fix");
                    assert_eq!(h.tags_used, z.tags_used);
                    aided += 1;
                    let t = frame.truth;
                    err_sq += (h.map_from_base.x - t.x).powi(2) + (h.map_from_base.y - t.y).powi(2);
                }
                None => assert!(!(localized_before && m.measurement.is_some())),
            }
        }
        localized_before = view
            .belief(tagnav)
            .is_some_and(|b| b.status != tagnav_core::LocalizationStatus::Unlocalized);
        Ok(())
    })
    .unwrap();
    assert!(aided > 50 && aided <= fixes, "{aided} of {fixes}");
    let rms = (err_sq / aided as f64).sqrt();
    assert!(rms < 0.05, "heading-aided RMS {rms} m");
}
