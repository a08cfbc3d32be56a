#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! `tagnav tags`: the SVG sheet parsed back: page size in mm, one group per requested id,
//! the black cells of each tag equal to `TagFamily::render`, the border square exactly
//! `--size` across, labels naming family and id.

use std::path::PathBuf;
use std::process::Command;
use tagnav_core::TagFamilyKind;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tagnav-cli-tags-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The value of attribute `name` in one XML tag's text.
fn attr<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let key = format!(" {name}=\"");
    let start = tag.find(&key)? + key.len();
    let end = tag[start..].find('"')? + start;
    Some(&tag[start..end])
}

fn num(tag: &str, name: &str) -> f64 {
    attr(tag, name)
        .unwrap()
        .trim_end_matches("mm")
        .parse()
        .unwrap()
}

/// Splits the SVG into its XML start tags (`<rect ...>`, `<g ...>`, ...) and text.
fn elements(svg: &str) -> Vec<&str> {
    svg.split('<')
        .skip(1)
        .map(|s| s.split('>').next().unwrap())
        .collect()
}

struct Tag {
    id: u32,
    bg: (f64, f64, f64),              // x, y, side (mm)
    cells: Vec<(f64, f64, f64, f64)>, // black rects x, y, w, h
    label: String,
}

fn parse_tags(svg: &str) -> Vec<Tag> {
    let mut tags = Vec::new();
    let mut current: Option<Tag> = None;
    for part in svg.split('<').skip(1) {
        let (tag, text) = part.split_once('>').unwrap();
        if tag.starts_with("g ") && attr(tag, "class") == Some("tag") {
            current = Some(Tag {
                id: attr(tag, "data-id").unwrap().parse().unwrap(),
                bg: (0.0, 0.0, 0.0),
                cells: Vec::new(),
                label: String::new(),
            });
        } else if tag.starts_with("rect ") {
            if let Some(t) = current.as_mut() {
                match attr(tag, "class") {
                    Some("tag-bg") => {
                        assert_eq!(num(tag, "width"), num(tag, "height"));
                        t.bg = (num(tag, "x"), num(tag, "y"), num(tag, "width"));
                    }
                    Some("cell") => {
                        assert_eq!(attr(tag, "fill"), Some("black"));
                        t.cells.push((
                            num(tag, "x"),
                            num(tag, "y"),
                            num(tag, "width"),
                            num(tag, "height"),
                        ));
                    }
                    other => panic!("unexpected rect class {other:?}"),
                }
            }
        } else if tag.starts_with("text ") {
            if let Some(t) = current.as_mut() {
                t.label = text.to_string();
            }
        } else if tag == "/g" {
            tags.push(current.take().unwrap());
        }
    }
    tags
}

fn run_tags(
    family: &str,
    ids: &str,
    size: &str,
    extra: &[&str],
    out: &std::path::Path,
) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_tagnav"))
        .args(["tags", "--family", family, "--ids", ids, "--size", size])
        .args(extra)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

fn check_sheet(
    kind: TagFamilyKind,
    ids_spec: &str,
    ids: &[u32],
    size_m: f64,
    columns: usize,
    margin_m: f64,
) {
    let d = scratch(kind.name());
    let out = d.join("sheet.svg");
    let cols = columns.to_string();
    let margin = margin_m.to_string();
    let res = run_tags(
        kind.name(),
        ids_spec,
        &size_m.to_string(),
        &["--columns", &cols, "--margin", &margin],
        &out,
    );
    assert!(
        res.status.success(),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );
    let svg = std::fs::read_to_string(&out).unwrap();
    let family = kind.family();
    let cell_mm = size_m * 1000.0 / family.width_at_border as f64;
    let tag_mm = cell_mm * family.total_width as f64;

    // Page: mm units, viewBox in mm, large enough for the grid.
    let root = elements(&svg)
        .into_iter()
        .find(|e| e.starts_with("svg "))
        .unwrap();
    assert!(attr(root, "width").unwrap().ends_with("mm"));
    let (w, h) = (num(root, "width"), num(root, "height"));
    let vb: Vec<f64> = attr(root, "viewBox")
        .unwrap()
        .split(' ')
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(vb, vec![0.0, 0.0, w, h]);
    let columns = columns.min(ids.len()); // never more columns than tags
    let rows = ids.len().div_ceil(columns);
    assert!(w >= columns as f64 * tag_mm + 2.0 * margin_m * 1000.0 - 1e-3);
    assert!(h >= rows as f64 * tag_mm + 2.0 * margin_m * 1000.0 - 1e-3);

    let tags = parse_tags(&svg);
    assert_eq!(tags.iter().map(|t| t.id).collect::<Vec<_>>(), ids);
    for t in &tags {
        let (x0, y0, side) = t.bg;
        assert!(
            (side - tag_mm).abs() < 1e-3,
            "tag {} is {side} mm, want {tag_mm}",
            t.id
        );
        assert!(x0 >= 0.0 && y0 >= 0.0 && x0 + side <= w + 1e-3 && y0 + side <= h + 1e-3);
        // Rasterize the black rects back onto the cell grid.
        let n = family.total_width as usize;
        let mut black = vec![false; n * n];
        for &(x, y, rw, rh) in &t.cells {
            let cx = (x - x0) / cell_mm;
            let cy = (y - y0) / cell_mm;
            let cw = rw / cell_mm;
            assert!((rh - cell_mm).abs() < 1e-3);
            for v in [cx, cy, cw] {
                assert!((v - v.round()).abs() < 1e-3, "rect off the cell grid: {v}");
            }
            for k in 0..cw.round() as usize {
                let idx = cy.round() as usize * n + cx.round() as usize + k;
                assert!(!black[idx], "overlapping rects");
                black[idx] = true;
            }
        }
        let bitmap = family.render(t.id).unwrap();
        for y in 0..n {
            for x in 0..n {
                assert_eq!(
                    black[y * n + x],
                    !bitmap.is_white(x, y),
                    "tag {} cell ({x},{y})",
                    t.id
                );
            }
        }
        // The border square (black ring for classic layouts) is exactly `size` across.
        if !family.reversed_border {
            let o = family.border_offset() as usize;
            let wab = family.width_at_border as usize;
            let row: Vec<_> = t
                .cells
                .iter()
                .filter(|c| ((c.1 - y0) / cell_mm - o as f64).abs() < 1e-3)
                .collect();
            let full = row
                .iter()
                .find(|c| (c.2 - wab as f64 * cell_mm).abs() < 1e-3);
            let full = full.expect("border row is one black run");
            assert!((full.2 - size_m * 1000.0).abs() < 1e-3);
        }
        assert!(
            t.label.contains(kind.name()) && t.label.contains(&format!("id {}", t.id)),
            "{}",
            t.label
        );
    }
    // no temporary file left next to the output
    assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn tag36h11_sheet_round_trips() {
    check_sheet(
        TagFamilyKind::Tag36h11,
        "0-8",
        &(0..=8).collect::<Vec<_>>(),
        0.14,
        3,
        0.01,
    );
}

#[test]
fn other_layouts_and_id_lists() {
    check_sheet(
        TagFamilyKind::TagStandard41h12,
        "1,3,5-7",
        &[1, 3, 5, 6, 7],
        0.05,
        2,
        0.005,
    );
    check_sheet(TagFamilyKind::Tag16h5, "29", &[29], 0.02, 4, 0.0);
}

#[test]
fn bad_requests_fail_without_writing() {
    let d = scratch("bad");
    let out = d.join("x.svg");
    for (family, ids, size) in [
        ("tag36h11", "586-587", "0.1"), // 587 is past the end of tag36h11
        ("tag36h11", "5-3", "0.1"),
        ("tag36h11", "0", "-1"),
        ("tag99h9", "0", "0.1"),
    ] {
        let res = run_tags(family, ids, size, &[], &out);
        assert!(!res.status.success(), "{family} {ids} {size} accepted");
        assert!(!String::from_utf8_lossy(&res.stderr).contains("panicked"));
        assert!(!out.exists());
    }
    std::fs::remove_dir_all(&d).unwrap();
}
