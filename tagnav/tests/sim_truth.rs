#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! The ground truth of a simulated run has one row per stamp: the geometric camera's frames
//! are stamped at their step's time, and their truth is that step's (it was written twice,
//! an identical row at every frame stamp); the rendered camera's frames (stamped mid
//! exposure) add the truth at their own stamps.

use tagnav::scenarios::{run_sim, write_sim_outputs, SimSpec};
use tagnav_sim::CameraKind;

fn stamps_of_truth(camera: CameraKind) -> (Vec<f64>, usize) {
    let spec = SimSpec {
        camera,
        ..SimSpec::new("small-arena", "circle", 2.0)
    };
    let mut steps = 0;
    let run = run_sim(&spec, |_| {
        steps += 1;
        Ok(())
    })
    .unwrap();
    let dir = std::env::temp_dir().join(format!(
        "tagnav-truth-{}-{}",
        camera.name(),
        std::process::id()
    ));
    write_sim_outputs(&run, &dir).unwrap();
    let text = std::fs::read_to_string(dir.join("ground_truth.tum")).unwrap();
    let stamps: Vec<f64> = text
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| l.split(' ').next().unwrap().parse().unwrap())
        .collect();
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(run.metrics.frames > 0);
    (stamps, steps + run.metrics.frames)
}

#[test]
fn one_truth_row_per_stamp() {
    let (geometric, _) = stamps_of_truth(CameraKind::Geometric);
    assert!(
        geometric.windows(2).all(|w| w[0] < w[1]),
        "repeated or unordered stamps"
    );
    let (rendered, steps_and_frames) = stamps_of_truth(CameraKind::Rendered);
    assert!(rendered.windows(2).all(|w| w[0] < w[1]));
    // rendered frames are stamped between steps: their truth is a row of its own
    // (and the start pose, logged before the first step)
    assert_eq!(rendered.len(), steps_and_frames + 1);
}
