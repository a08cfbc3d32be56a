//! `tagnav bench`: the table's shape, and every figure parses and is positive.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
use common::{scratch, tagnav};

/// The numbers of a cell: `2.31 ms (2.20-2.50)`, `3.10x`, `1x`; `None` for `-`.
fn numbers(cell: &str) -> Option<Vec<f64>> {
    if cell == "-" {
        return None;
    }
    let mut parts = cell.split_whitespace();
    let first = parts.next().unwrap_or_else(|| panic!("empty cell"));
    let median: f64 = first
        .trim_end_matches('x')
        .parse()
        .unwrap_or_else(|e| panic!("{cell:?}: {e}"));
    let mut v = vec![median];
    if let Some(range) = cell.split_once('(').map(|(_, r)| r.trim_end_matches(')')) {
        let (lo, hi) = range
            .split_once('-')
            .unwrap_or_else(|| panic!("{cell:?}: no range"));
        let lo: f64 = lo.parse().unwrap_or_else(|e| panic!("{cell:?}: {e}"));
        let hi: f64 = hi.parse().unwrap_or_else(|e| panic!("{cell:?}: {e}"));
        assert!(
            lo <= median && median <= hi,
            "{cell:?}: median outside its range"
        );
        v.extend([lo, hi]);
    }
    Some(v)
}

#[test]
fn quick_table_has_every_row_with_positive_figures() {
    let dir = scratch("bench", "quick");
    let out = dir.join("figures.md");
    let run = tagnav()
        .args(["bench", "--quick", "--accuracy", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    assert!(run.stdout.is_empty(), "the table went to --out, not stdout");
    assert!(
        stderr.contains("timing the detector"),
        "progress on stderr: {stderr}"
    );
    let text = std::fs::read_to_string(&out).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let header = lines[0];
    assert!(
        header.starts_with("Measured ")
            && header.contains(" UTC on ")
            && header.contains(" cores)"),
        "{header}"
    );
    assert_eq!(lines[1], "");
    assert_eq!(
        lines[2],
        "| what | tagnav | reference (same run) | command |"
    );
    assert_eq!(lines[3], "|---|---|---|---|");
    let rows: Vec<Vec<&str>> = lines[4..]
        .iter()
        .take_while(|l| l.starts_with('|'))
        .map(|l| {
            l.trim_start_matches("| ")
                .trim_end_matches(" |")
                .split(" | ")
                .collect()
        })
        .collect();
    for want in [
        "detector, ms per rendered",
        "render one 640x480 small-arena frame with motion blur, 1 thread",
        "render one 640x480 small-arena frame with motion blur, 2 threads",
        "render+detect on one thread",
        "`tagnav sim` small-arena circle",
        "robot pose from one 9-tag frame",
        "one tag's 6-DOF pose",
        "EKF: one odometry predict",
        "one DWA step",
        "EKF position RMSE, small-arena circle",
        "EKF position RMSE, large-arena tour",
        "useful range",
        "useful range given the filter's heading",
    ] {
        assert!(
            rows.iter().any(|r| r[0].starts_with(want)),
            "no row {want:?} in\n{text}"
        );
    }
    // A reach in metres, or none: `2.5 m (median fix: 3.0 m)`, `none (median fix: 2.5 m)`.
    let reach = |cell: &str| {
        let (strict, median) = cell
            .strip_suffix(')')
            .and_then(|c| c.split_once(" (median fix: "))
            .unwrap_or_else(|| panic!("{cell:?}: not a useful range"));
        for v in [strict, median] {
            if v != "none" {
                let m: f64 = v
                    .strip_suffix(" m")
                    .and_then(|x| x.parse().ok())
                    .unwrap_or_else(|| panic!("{cell:?}: {v:?} is not a distance"));
                assert!(m > 0.0 && m.is_finite(), "{cell:?}");
            }
        }
    };
    for r in &rows {
        assert_eq!(r.len(), 4, "{r:?}");
        if r[0].starts_with("useful range") {
            reach(r[1]);
            reach(r[2]);
            assert!(r[3].starts_with('`'), "a command: {r:?}");
            continue;
        }
        let ours = numbers(r[1]).unwrap_or_else(|| panic!("no tagnav figure: {r:?}"));
        assert!(ours.iter().all(|&x| x > 0.0 && x.is_finite()), "{r:?}");
        if let Some(theirs) = numbers(r[2]) {
            assert!(theirs.iter().all(|&x| x > 0.0 && x.is_finite()), "{r:?}");
        }
        assert!(r[3].starts_with('`'), "a command: {r:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn missing_reference_tool_is_a_clear_error() {
    let run = tagnav()
        .args([
            "bench",
            "--quick",
            "--apriltag-ref",
            "/nonexistent/apriltag_ref",
        ])
        .output()
        .unwrap();
    assert!(!run.status.success());
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        stderr.contains("/nonexistent/apriltag_ref") && stderr.contains("build.sh"),
        "{stderr}"
    );
}

#[test]
fn accuracy_world_prints_only_that_worlds_accuracy_rows() {
    let run = tagnav()
        .args(["bench", "--quick", "--accuracy-world", "small-arena"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    assert!(!stderr.contains("timing the detector"), "{stderr}");
    let text = String::from_utf8_lossy(&run.stdout);
    let rows: Vec<&str> = text.lines().filter(|l| l.starts_with("| ")).collect();
    let what: Vec<&str> = rows
        .iter()
        .filter(|l| l.contains("small-arena circle") && !l.starts_with("| what"))
        .copied()
        .collect();
    // EKF, tag-only position and yaw, useful range, and the range given the heading
    assert_eq!(what.len(), 5, "{text}");
    assert!(!text.contains("large-arena"), "{text}");
    assert!(!text.contains("detector, ms per"), "{text}");
    assert!(
        text.contains("Position error by range of tagnav's pose given the filter's heading"),
        "{text}"
    );
}

#[test]
fn help_has_an_example() {
    let run = tagnav().args(["bench", "--help"]).output().unwrap();
    assert!(run.status.success());
    let text = String::from_utf8_lossy(&run.stdout);
    assert!(text.contains("cargo run --release -- bench"), "{text}");
    assert!(text.contains("--quick") && text.contains("--out"), "{text}");
}
