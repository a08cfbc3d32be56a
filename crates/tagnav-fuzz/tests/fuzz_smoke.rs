#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Every fuzz target for a bounded number of seeded cases (a debug `cargo test` run of a
//! few seconds per target), after its committed corpus unmutated: each `valid-*` seed
//! must be accepted, every other file (`crash-*`, `hang-*`: inputs that once failed) must
//! run without a panic or a broken property: the regression tests of the bugs found.

use tagnav_fuzz::{campaign, load_corpus, run_case, Budget, Target, Verdict, TARGETS};

/// Mutated cases per target in the smoke run.
const SMOKE_CASES: u64 = 2000;
/// The smoke run's seed (the timed runner takes `--seed`).
const SMOKE_SEED: u64 = 0x5EED;

fn smoke(t: &Target, cases: u64) {
    let corpus = load_corpus(t.name).unwrap();
    assert!(
        corpus.iter().any(|(n, _)| n.starts_with("valid-")),
        "{}: no valid-* seed in its corpus",
        t.name
    );
    for (name, bytes) in &corpus {
        match run_case(t, bytes) {
            Ok(v) => assert!(
                v == Verdict::Accepted || !name.starts_with("valid-"),
                "{}: seed {name} refused",
                t.name
            ),
            Err(f) => panic!("{}: corpus file {name}: {f}", t.name),
        }
    }
    let inputs: Vec<Vec<u8>> = corpus.into_iter().map(|(_, b)| b).collect();
    match campaign(t, &inputs, SMOKE_SEED, Budget::Cases(cases), |_| {}) {
        Ok(stats) => assert_eq!(stats.cases, cases),
        Err((_, c)) => panic!(
            "{}: {} on input {:02x?}",
            t.name,
            c.failure,
            &c.input[..c.input.len().min(256)]
        ),
    }
}

fn target(name: &str) -> &'static Target {
    tagnav_fuzz::targets::target(name).unwrap()
}

#[test]
fn bag_reader() {
    smoke(target("bag"), SMOKE_CASES);
}

#[test]
fn cdr_decoders() {
    smoke(target("cdr"), SMOKE_CASES);
}

#[test]
fn image_decoders() {
    smoke(target("image"), SMOKE_CASES);
}

#[test]
fn yaml_readers() {
    for name in ["camera", "camchain", "tag_map", "robot", "world"] {
        smoke(target(name), SMOKE_CASES);
    }
}

#[test]
fn csv_and_tum_readers() {
    for name in ["tum", "odometry_csv", "times_csv", "detections"] {
        smoke(target(name), SMOKE_CASES);
    }
}

#[test]
fn detector() {
    smoke(target("detector"), SMOKE_CASES / 4);
}

#[test]
fn every_target_is_smoke_tested() {
    let tested = [
        "bag",
        "cdr",
        "image",
        "camera",
        "camchain",
        "tag_map",
        "robot",
        "world",
        "tum",
        "odometry_csv",
        "times_csv",
        "detections",
        "detector",
    ];
    for t in TARGETS {
        assert!(tested.contains(&t.name), "{} has no smoke test", t.name);
    }
}

#[test]
fn detector_refuses_zero_width_and_zero_height_images() {
    // 0xN and Nx0 cannot be made (GrayImage refuses them), 1xN and Nx1 are detected on.
    let zero_w = [0u8, 0, 0, 1, 2, 3];
    let (_, img) = tagnav_fuzz::targets::detector_image(&zero_w).unwrap();
    assert!(img.is_err());
    let zero_h = [0u8, 9, 0, 1, 2, 3];
    let (_, img) = tagnav_fuzz::targets::detector_image(&zero_h).unwrap();
    assert!(img.is_err());
    for w in [1u16, 7] {
        let mut b = vec![1u8];
        b.extend_from_slice(&w.to_le_bytes());
        b.extend((0..7).map(|i| i * 30));
        let (_, img) = tagnav_fuzz::targets::detector_image(&b).unwrap();
        let img = img.unwrap();
        assert_eq!(
            (img.width(), img.height()),
            (usize::from(w), 7 / usize::from(w))
        );
        assert_eq!(tagnav_fuzz::targets::detector(&b), Ok(Verdict::Refused));
    }
}
