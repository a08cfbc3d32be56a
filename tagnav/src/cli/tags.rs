//! `tagnav tags`: a printable sheet of tags as SVG, at exact physical size.
//!
//! The SVG's `width`/`height` are in millimetres and its user unit is one millimetre, so a
//! printer at 100 % scale reproduces every length. A tag's `--size` is the edge of its
//! border square (`width_at_border` cells, what the detector's corners outline); the whole
//! printed tag is `size * total_width / width_at_border` across. Each tag is one
//! `<g class="tag">` holding a white `<rect class="tag-bg">` over the whole tag, one black
//! `<rect class="cell">` per horizontal run of black cells (from `TagFamily::render`), and a
//! `<text>` under the tag naming family, id and size. The file is written atomically.

use anyhow::{bail, Context};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use tagnav_core::TagFamilyKind;

/// Millimetres per metre.
const MM_PER_M: f64 = 1000.0;
/// Default page margin (m): 10 mm, inside the unprintable border of common printers.
const DEFAULT_MARGIN_M: f64 = 0.010;
/// Page width (mm) the default column count is chosen to fit: A4 portrait.
const DEFAULT_PAGE_WIDTH_MM: f64 = 210.0;
/// Height of the label line under each tag (mm).
const LABEL_HEIGHT_MM: f64 = 7.0;
/// Font size of the label (mm, about 10 pt).
const LABEL_FONT_MM: f64 = 3.5;
/// Most tags on one sheet (a guard against `--ids 0-48713` by accident).
const MAX_TAGS: usize = 5000;

/// Smallest tag (m): 1 mm, cells of 1/8 mm for tag36h11, about three dots of a
/// 600-dpi printer; smaller cannot be printed.
const MIN_TAG_SIZE_M: f64 = 1e-3;
/// Largest tag (m): 10 m, past any sheet or wall.
const MAX_TAG_SIZE_M: f64 = 10.0;

/// Arguments of `tagnav tags`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Tag family (tag36h11, tagStandard41h12, ...).
    #[arg(short = 'f', long, default_value = "tag36h11")]
    pub family: String,
    /// Ids: ranges and lists, e.g. `0-8` or `1,3,5-7`.
    #[arg(long)]
    pub ids: String,
    /// Edge of the tag's black border square in metres (what the detector's corners outline).
    #[arg(long, allow_negative_numbers = true,
          value_parser = super::values::f64_in(MIN_TAG_SIZE_M, MAX_TAG_SIZE_M, " m"))]
    pub size: f64,
    /// Tags per row (default: as many as fit across an A4 page, at most the number of tags).
    #[arg(long, allow_negative_numbers = true,
          value_parser = super::values::count_in(1, MAX_TAGS, ""))]
    pub columns: Option<usize>,
    /// Page margin and gap between tags, metres.
    #[arg(long, default_value_t = DEFAULT_MARGIN_M, allow_negative_numbers = true,
          value_parser = super::values::f64_in(0.0, 1.0, " m"))]
    pub margin: f64,
    /// Output SVG file.
    #[arg(long)]
    pub out: PathBuf,
}

/// Parses `0-8`, `1,3,5-7`: ranges inclusive, in the given order.
fn parse_ids(spec: &str) -> anyhow::Result<Vec<u32>> {
    let mut ids = Vec::new();
    for part in spec.split(',').map(str::trim) {
        if part.is_empty() {
            bail!("--ids '{spec}': empty item");
        }
        let (a, b) = match part.split_once('-') {
            Some((a, b)) => (a.trim(), b.trim()),
            None => (part, part),
        };
        let lo: u32 = a
            .parse()
            .with_context(|| format!("--ids '{spec}': '{a}' is not a tag id"))?;
        let hi: u32 = b
            .parse()
            .with_context(|| format!("--ids '{spec}': '{b}' is not a tag id"))?;
        if hi < lo {
            bail!("--ids '{spec}': range {lo}-{hi} runs backwards");
        }
        if ids.len() + (hi - lo) as usize + 1 > MAX_TAGS {
            bail!("--ids '{spec}': more than {MAX_TAGS} tags on one sheet");
        }
        ids.extend(lo..=hi);
    }
    Ok(ids)
}

/// Runs `tagnav tags`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let kind: TagFamilyKind = args
        .family
        .parse()
        .with_context(|| format!("--family {}", args.family))?;
    let family = kind.family();
    if !(args.size.is_finite() && args.size > 0.0 && args.size <= 10.0) {
        bail!(
            "--size {}: must be a length in metres in (0, 10]",
            args.size
        );
    }
    if !(args.margin.is_finite() && (0.0..=1.0).contains(&args.margin)) {
        bail!("--margin {}: must be in [0, 1] metres", args.margin);
    }
    let ids = parse_ids(&args.ids)?;
    let mut bitmaps = Vec::with_capacity(ids.len());
    for &id in &ids {
        bitmaps.push((
            id,
            family
                .render(id)
                .with_context(|| format!("--ids {}", args.ids))?,
        ));
    }

    let cell = args.size * MM_PER_M / f64::from(family.width_at_border);
    let tag_mm = cell * f64::from(family.total_width);
    let margin = args.margin * MM_PER_M;
    let columns = match args.columns {
        Some(0) => bail!("--columns must be at least 1"),
        Some(c) => c,
        None => (((DEFAULT_PAGE_WIDTH_MM - margin) / (tag_mm + margin)).floor() as usize).max(1),
    }
    .min(ids.len());
    let rows = ids.len().div_ceil(columns);
    let pitch_x = tag_mm + margin;
    let pitch_y = tag_mm + LABEL_HEIGHT_MM + margin;
    let page_w = margin + columns as f64 * pitch_x;
    let page_h = margin + rows as f64 * pitch_y;

    let mut svg = String::new();
    let _ = writeln!(svg, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{page_w:.4}mm" height="{page_h:.4}mm" viewBox="0 0 {page_w:.4} {page_h:.4}" shape-rendering="crispEdges">"#
    );
    let _ = writeln!(
        svg,
        "<!-- tagnav tags: {} ids {}, border square {:.1} mm ({} cells of {:.4} mm), printed tag {:.4} mm; print at 100 % scale. AprilTag codes (C) The Regents of The University of Michigan, BSD-2-Clause. -->",
        kind.name(),
        args.ids,
        args.size * MM_PER_M,
        family.width_at_border,
        cell,
        tag_mm
    );
    let _ = writeln!(
        svg,
        r#"<rect class="page" x="0" y="0" width="{page_w:.4}" height="{page_h:.4}" fill="white"/>"#
    );
    for (k, (id, bitmap)) in bitmaps.iter().enumerate() {
        let x0 = margin + (k % columns) as f64 * pitch_x;
        let y0 = margin + (k / columns) as f64 * pitch_y;
        let _ = writeln!(
            svg,
            r#"<g class="tag" data-family="{}" data-id="{id}">"#,
            kind.name()
        );
        let _ = writeln!(
            svg,
            r#"<rect class="tag-bg" x="{x0:.4}" y="{y0:.4}" width="{tag_mm:.4}" height="{tag_mm:.4}" fill="white"/>"#
        );
        for y in 0..bitmap.size {
            let mut x = 0;
            while x < bitmap.size {
                if bitmap.is_white(x, y) {
                    x += 1;
                    continue;
                }
                let start = x;
                while x < bitmap.size && !bitmap.is_white(x, y) {
                    x += 1;
                }
                let _ = writeln!(
                    svg,
                    r#"<rect class="cell" x="{:.4}" y="{:.4}" width="{:.4}" height="{cell:.4}" fill="black"/>"#,
                    x0 + start as f64 * cell,
                    y0 + y as f64 * cell,
                    (x - start) as f64 * cell
                );
            }
        }
        let _ = writeln!(
            svg,
            r#"<text x="{:.4}" y="{:.4}" font-family="sans-serif" font-size="{LABEL_FONT_MM}" text-anchor="middle">{} id {id} ({:.1} mm)</text>"#,
            x0 + tag_mm / 2.0,
            y0 + tag_mm + LABEL_HEIGHT_MM * 0.7,
            kind.name(),
            args.size * MM_PER_M
        );
        let _ = writeln!(svg, "</g>");
    }
    let _ = writeln!(svg, "</svg>");
    tagnav_io::write_atomic(&args.out, svg.as_bytes())?;
    eprintln!(
        "wrote {} tags ({} mm border, {} x {} mm page) to {}",
        ids.len(),
        args.size * MM_PER_M,
        page_w.round(),
        page_h.round(),
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn id_specs() {
        assert_eq!(parse_ids("0-8").unwrap(), (0..=8).collect::<Vec<_>>());
        assert_eq!(parse_ids("1,3,5-7").unwrap(), vec![1, 3, 5, 6, 7]);
        assert!(parse_ids("5-3").is_err());
        assert!(parse_ids("a").is_err());
        assert!(parse_ids("1,,2").is_err());
        assert!(parse_ids("0-99999").is_err());
    }
}
