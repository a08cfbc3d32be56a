#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! evo parity: `tagnav::eval::ape` against the numbers evo itself printed.
//!
//! The sample files and the expected figures are in `tests/data/evo/` (README there):
//! `gt.tum` and `est.tum` were written by `make_samples.py`; the expected values below are
//! the output of evo 1.38.1 (`pip install evo`), stored in `evo_ape.txt`
//! (`evo_ape tum gt.tum est.tum`) and `evo_ape_align.txt` (`... -a`). evo prints 6 decimals,
//! hence the 1e-6 tolerance.

use std::path::PathBuf;
use std::process::Command;
use tagnav::eval::{ape, ApeOptions, Stats};
use tagnav_io::read_tum;

const TOL: f64 = 1e-6;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/evo")
        .join(name)
}

/// (max, mean, median, min, rmse, sse, std), in evo's printing order.
fn check(s: &Stats, expected: [f64; 7]) {
    let got = [s.max, s.mean, s.median, s.min, s.rmse, s.sse, s.std];
    for (name, (g, e)) in ["max", "mean", "median", "min", "rmse", "sse", "std"]
        .iter()
        .zip(got.iter().zip(expected))
    {
        assert!((g - e).abs() <= TOL, "{name}: tagnav {g:.9}, evo {e:.6}");
    }
}

/// The numbers evo printed, read from its output so the test and the file cannot disagree.
fn evo_printed(file: &str) -> [f64; 7] {
    let text = std::fs::read_to_string(data(file)).unwrap();
    let mut out = [f64::NAN; 7];
    for (i, key) in ["max", "mean", "median", "min", "rmse", "sse", "std"]
        .iter()
        .enumerate()
    {
        let line = text
            .lines()
            .find(|l| l.split_whitespace().next() == Some(key))
            .unwrap_or_else(|| panic!("{file}: no {key} line"));
        out[i] = line.split_whitespace().nth(1).unwrap().parse().unwrap();
    }
    out
}

#[test]
fn evo_printed_values_are_the_ones_in_this_test() {
    // Guard against the data files being regenerated without updating the README/test.
    assert_eq!(
        evo_printed("evo_ape.txt"),
        [0.602144, 0.352257, 0.332300, 0.148625, 0.374918, 56.366063, 0.128369]
    );
    assert_eq!(
        evo_printed("evo_ape_align.txt"),
        [0.096907, 0.032582, 0.030633, 0.003681, 0.036348, 0.529791, 0.016111]
    );
}

#[test]
fn ape_matches_evo_unaligned() {
    let gt = read_tum(&data("gt.tum")).unwrap().to_pairs();
    let est = read_tum(&data("est.tum")).unwrap().to_pairs();
    let r = ape(&gt, &est, ApeOptions::default()).unwrap();
    assert_eq!(r.stats.n, 401, "evo associates 401 of 407 poses");
    check(&r.stats, evo_printed("evo_ape.txt"));
    assert!(r.alignment.is_none());
}

#[test]
fn ape_matches_evo_aligned() {
    let gt = read_tum(&data("gt.tum")).unwrap().to_pairs();
    let est = read_tum(&data("est.tum")).unwrap().to_pairs();
    let options = ApeOptions {
        align: true,
        ..ApeOptions::default()
    };
    let r = ape(&gt, &est, options).unwrap();
    assert_eq!(r.stats.n, 401);
    check(&r.stats, evo_printed("evo_ape_align.txt"));
    // make_samples.py displaced the estimate by (0.3, -0.2) m and 10 degrees (+ noise):
    // the alignment undoes roughly that.
    let a = r.alignment.unwrap().to_se2();
    assert!((a.theta.to_degrees() + 10.0).abs() < 1.0, "{a:?}");
}

#[test]
fn cli_eval_prints_evo_numbers() {
    let out = Command::new(env!("CARGO_BIN_EXE_tagnav"))
        .args(["eval", "--json", "-a"])
        .arg(data("gt.tum"))
        .arg(data("est.tum"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rmse = v["ape_translation_m"]["rmse"].as_f64().unwrap();
    assert!((rmse - evo_printed("evo_ape_align.txt")[4]).abs() <= TOL);
    assert_eq!(v["pairs"].as_u64(), Some(401));
}
