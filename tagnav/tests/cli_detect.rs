#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! `tagnav detect`: the reference tool's JSON lines and option spellings, and bad input
//! (each bad file reported by name, the others processed, non-zero exit at the end).

mod common;
use common::{json_lines, run_ok, scratch, tagnav};
use std::path::Path;

/// Pixels per tag cell of the test image.
const CELL_PX: u32 = 12;
/// Offset of the tag's top-left corner in the test image (px).
const OFFSET_PX: u32 = 40;

/// Writes an upright tag36h11 `id` (from the family tables) on white, `CELL_PX` px per
/// cell, its top-left tag corner at `(OFFSET_PX, OFFSET_PX)`.
fn write_tag_png(path: &Path, id: u32) {
    let bitmap = tagnav_core::TagFamilyKind::Tag36h11
        .family()
        .render(id)
        .unwrap();
    let side = bitmap.size as u32 * CELL_PX + 2 * OFFSET_PX;
    let img = image::GrayImage::from_fn(side, side, |x, y| {
        let inside = |v: u32| v >= OFFSET_PX && v < side - OFFSET_PX;
        if inside(x) && inside(y) {
            let cx = ((x - OFFSET_PX) / CELL_PX) as usize;
            let cy = ((y - OFFSET_PX) / CELL_PX) as usize;
            image::Luma([if bitmap.is_white(cx, cy) { 230 } else { 25 }])
        } else {
            image::Luma([230])
        }
    });
    img.save(path).unwrap();
}

#[test]
fn image_line_has_the_reference_fields_and_echoes_the_options() {
    let d = scratch("cli-detect", "fields");
    let png = d.join("tag.png");
    write_tag_png(&png, 3);
    let lines = run_ok(
        tagnav()
            .args(["detect", "-f", "tag36h11,tag16h5", "--family", "tag41h12"])
            .args([
                "-x", "1.5", "-b", "-0.5", "-t", "2", "-e", "0", "-s", "0.5", "-m", "1",
            ])
            .args(["-r", "3", "--warmup", "1", "--sort"])
            .arg(&png),
    );
    let image = lines.last().unwrap();
    assert_eq!(image["type"], "image");
    assert_eq!(image["file"], png.to_str().unwrap());
    let side = 10 * CELL_PX + 2 * OFFSET_PX;
    assert_eq!(image["width"], side);
    assert_eq!(image["height"], side);
    assert_eq!(image["families"], "tag36h11,tag16h5,tag41h12");
    assert_eq!(image["decimate"].as_f64(), Some(1.5));
    assert_eq!(image["sigma"].as_f64(), Some(-0.5));
    assert_eq!(image["threads"], 2);
    assert_eq!(image["refine_edges"], 0);
    assert_eq!(image["max_hamming"], 1);
    assert_eq!(image["repeat"], 3);
    assert!(image["decoder"].is_string());
    let (min, med, max) = (
        image["min_ms"].as_f64().unwrap(),
        image["median_ms"].as_f64().unwrap(),
        image["max_ms"].as_f64().unwrap(),
    );
    assert!(0.0 <= min && min <= med && med <= max, "{min} {med} {max}");
    let n = image["n_detections"].as_u64().unwrap() as usize;
    assert_eq!(n, lines.len() - 1);
    for det in &lines[..n] {
        assert_eq!(det["type"], "detection");
        assert_eq!(det["file"], png.to_str().unwrap());
        for key in [
            "family",
            "id",
            "hamming",
            "decision_margin",
            "center",
            "corners",
        ] {
            assert!(!det[key].is_null(), "missing {key}");
        }
        assert_eq!(det["corners"].as_array().unwrap().len(), 4);
    }
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn bad_files_are_named_and_skipped_and_the_exit_is_nonzero() {
    let d = scratch("cli-detect", "bad");
    let good = d.join("good.png");
    write_tag_png(&good, 0);
    let missing = d.join("missing.png");
    let text = d.join("text.png");
    std::fs::write(&text, "not an image at all").unwrap();
    let truncated = d.join("truncated.png");
    let bytes = std::fs::read(&good).unwrap();
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let zero = d.join("zero.pgm");
    std::fs::write(&zero, b"P5\n0 0\n255\n").unwrap();
    let huge = d.join("huge.pgm");
    std::fs::write(&huge, b"P5\n60000 60000\n255\n").unwrap();
    let bad = [&missing, &text, &truncated, &zero, &huge];

    let mut cmd = tagnav();
    cmd.arg("detect").arg("--max-pixels").arg("1000000");
    for p in bad {
        cmd.arg(p);
    }
    cmd.arg(&good);
    let out = cmd.output().unwrap();
    assert!(!out.status.success(), "bad files must give a non-zero exit");
    let stderr = String::from_utf8_lossy(&out.stderr);
    for p in bad {
        let name = p.file_name().unwrap().to_str().unwrap();
        assert!(
            stderr.contains(name),
            "stderr does not name {name}:\n{stderr}"
        );
    }
    assert!(!stderr.contains("panicked"), "{stderr}");
    let lines = json_lines(&out.stdout);
    let errors: Vec<_> = lines.iter().filter(|l| l["type"] == "error").collect();
    assert_eq!(errors.len(), bad.len());
    // the good file after the bad ones was processed
    let images: Vec<_> = lines.iter().filter(|l| l["type"] == "image").collect();
    assert_eq!(images.len(), 1);
    assert_eq!(images[0]["file"], good.to_str().unwrap());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn bad_options_fail_cleanly() {
    let d = scratch("cli-detect", "opts");
    let good = d.join("good.png");
    write_tag_png(&good, 0);
    for args in [
        vec!["--family", "tag99h9"],
        vec!["--decimate", "0"],
        vec!["--max-hamming", "7"],
        vec!["--threads", "0"],
    ] {
        let out = tagnav()
            .arg("detect")
            .args(&args)
            .arg(&good)
            .output()
            .unwrap();
        assert!(!out.status.success(), "{args:?} accepted");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert!(!stderr.is_empty());
    }
    std::fs::remove_dir_all(&d).unwrap();
}

/// Corner accuracy goals of the issue (px): every corner within 1 px, median under 0.3 px.
/// (libapriltag 3.3.0 is 0.18 px off on every corner of this image.)
const CORNER_MAX_PX: f64 = 1.0;
/// See [`CORNER_MAX_PX`].
const CORNER_MEDIAN_PX: f64 = 0.3;

#[test]
fn detects_the_drawn_tag_at_its_exact_corners() {
    let d = scratch("cli-detect", "exact");
    let png = d.join("tag7.png");
    write_tag_png(&png, 7);
    let out = tagnav().arg("detect").arg(&png).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines = json_lines(&out.stdout);
    let dets: Vec<_> = lines.iter().filter(|l| l["type"] == "detection").collect();
    assert_eq!(dets.len(), 1, "{lines:?}");
    let det = dets[0];
    assert_eq!(det["family"], "tag36h11");
    assert_eq!(det["id"], 7);
    assert_eq!(det["hamming"], 0);
    // Border square: one cell in from the tag's edge, 8 cells across; pixel-edge
    // convention; order bottom-left, bottom-right, top-right, top-left.
    let lo = f64::from(OFFSET_PX + CELL_PX);
    let hi = lo + f64::from(8 * CELL_PX);
    let truth = [[lo, hi], [hi, hi], [hi, lo], [lo, lo]];
    let corners = det["corners"].as_array().unwrap();
    let mut errs: Vec<f64> = corners
        .iter()
        .zip(truth)
        .map(|(c, t)| (c[0].as_f64().unwrap() - t[0]).hypot(c[1].as_f64().unwrap() - t[1]))
        .collect();
    errs.sort_by(f64::total_cmp);
    println!("corner errors (px): {errs:?}");
    assert!(errs[3] < CORNER_MAX_PX, "{errs:?}");
    assert!((errs[1] + errs[2]) / 2.0 < CORNER_MEDIAN_PX, "{errs:?}");
    let mid = (lo + hi) / 2.0;
    let center = det["center"].as_array().unwrap();
    let center_err = (center[0].as_f64().unwrap() - mid).hypot(center[1].as_f64().unwrap() - mid);
    assert!(
        center_err < CORNER_MEDIAN_PX,
        "centre off by {center_err} px"
    );
    assert!(det["decision_margin"].as_f64().unwrap() > 50.0);
    std::fs::remove_dir_all(&d).unwrap();
}
