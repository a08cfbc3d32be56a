//! The title and the legend strip every figure shares: the legend sits in a strip of its
//! own under the title, where it hides no data, its entries in columns as wide as the
//! longest, as many as fit the width.

use super::figures::err;
use super::model::{Rgb, TraceStyle};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters_backend::text_anchor::{HPos, VPos};

/// Font sizes: plotters lays text out for `0.455 * size` px per character, which is exactly
/// the 8 px font8x8 glyph at scale 2 (35 px) and 3 (53 px), so PNG and SVG lay out alike.
pub(crate) const TITLE_PX: u32 = 53;
/// See [`TITLE_PX`]: labels, ticks and legend entries.
pub(crate) const LABEL_PX: u32 = 35;

/// The title's font size: large, unless the title would not fit the width.
fn title_px(title: &str, width: u32) -> u32 {
    let chars = title.chars().count() as u32;
    if chars * 24 + 40 <= width {
        TITLE_PX
    } else {
        LABEL_PX
    }
}

/// A legend entry: label, colour, how its trace is drawn.
pub(crate) type LegendEntry<'a> = (&'a str, Rgb, TraceStyle);

/// Where the entries of a legend strip go: columns as wide as the longest entry, as many
/// as fit the width, filled row by row.
struct LegendLayout {
    columns: usize,
    rows: usize,
    column_px: i32,
}

/// Left edge of a legend strip's entries (px): the panels' y-label area and margin.
const LEGEND_LEFT_PX: i32 = 160;
/// Height of one row of a legend strip (px).
const LEGEND_ROW_PX: i32 = 46;
/// Space above a legend strip's first row (px).
const LEGEND_TOP_PX: i32 = 10;
/// Space below a legend strip's last row (px).
const LEGEND_BOTTOM_PX: i32 = 4;
/// Width of an entry's marker and the gap after it (px).
const LEGEND_MARKER_PX: i32 = 40;
/// Gap between a legend strip's columns (px).
const LEGEND_GAP_PX: i32 = 40;

/// Width (px) plotters lays out for `chars` characters of a label (see `LABEL_PX`).
fn label_text_px(chars: usize) -> i32 {
    (0.455 * LABEL_PX as f64 * chars as f64).ceil() as i32
}

impl LegendLayout {
    fn new(entries: &[LegendEntry<'_>], width: u32) -> Self {
        let longest = entries
            .iter()
            .map(|e| e.0.chars().count())
            .max()
            .unwrap_or(0);
        let column_px = LEGEND_MARKER_PX + label_text_px(longest) + LEGEND_GAP_PX;
        let usable = (width as i32 - LEGEND_LEFT_PX - 20).max(column_px);
        let columns = ((usable / column_px) as usize).clamp(1, entries.len().max(1));
        LegendLayout {
            columns,
            rows: entries.len().div_ceil(columns),
            column_px,
        }
    }
    /// Height of the strip (px); none without entries.
    fn height(&self) -> i32 {
        if self.rows == 0 {
            0
        } else {
            LEGEND_TOP_PX + self.rows as i32 * LEGEND_ROW_PX + LEGEND_BOTTOM_PX
        }
    }
    /// Left end of entry `k`'s marker and the centre line of its row (px in the strip).
    fn position(&self, k: usize) -> (i32, i32) {
        let (col, row) = ((k % self.columns) as i32, (k / self.columns) as i32);
        (
            LEGEND_LEFT_PX + col * self.column_px,
            LEGEND_TOP_PX + row * LEGEND_ROW_PX + LEGEND_ROW_PX / 2,
        )
    }
}

/// `area` titled, with a legend of `entries` in a strip of its own under the title (where
/// it hides no data); returns the area left below the strip.
pub(crate) fn titled_with_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    entries: &[LegendEntry<'_>],
) -> Result<DrawingArea<DB, Shift>, String> {
    let width = area.dim_in_pixel().0;
    let area = area
        .titled(title, ("sans-serif", title_px(title, width)))
        .map_err(err)?;
    let layout = LegendLayout::new(entries, width);
    let (strip, rest) = area.split_vertically(layout.height());
    let text = ("sans-serif", LABEL_PX).into_font().color(&BLACK).pos(
        plotters::style::text_anchor::Pos::new(HPos::Left, VPos::Center),
    );
    for (k, &(label, color, style)) in entries.iter().enumerate() {
        let (x, y) = layout.position(k);
        match style {
            TraceStyle::Dots => strip
                .draw(&Circle::new((x + 12, y), 5, color.filled()))
                .map_err(err)?,
            TraceStyle::Line => strip
                .draw(&PathElement::new(
                    vec![(x, y), (x + 26, y)],
                    color.stroke_width(4),
                ))
                .map_err(err)?,
        }
        strip
            .draw(&Text::new(
                label.to_string(),
                (x + LEGEND_MARKER_PX, y),
                text.clone(),
            ))
            .map_err(err)?;
    }
    Ok(rest)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plots::TIME_SIZE;

    #[test]
    fn legend_strip_fits_its_entries_in_the_width() {
        let long = "thesis tag-only (rmse 1.117 cm)";
        let entries: Vec<LegendEntry<'_>> = vec![(long, Rgb(0, 0, 0), TraceStyle::Dots); 5];
        let l = LegendLayout::new(&entries, TIME_SIZE.0);
        assert!(l.columns >= 2, "{} columns", l.columns);
        // Every entry's text ends inside the figure and its row inside the strip, and no
        // two entries share a place.
        let mut seen = Vec::new();
        for k in 0..entries.len() {
            let (x, y) = l.position(k);
            assert!(x + LEGEND_MARKER_PX + label_text_px(long.len()) <= TIME_SIZE.0 as i32);
            assert!(y - LEGEND_ROW_PX / 2 >= 0 && y + LEGEND_ROW_PX / 2 <= l.height());
            assert!(!seen.contains(&(x, y)), "entry {k} overlaps another");
            seen.push((x, y));
        }
        // No entries, no strip; one entry too wide for the figure still gets a row.
        assert_eq!(LegendLayout::new(&[], 800).height(), 0);
        assert_eq!(LegendLayout::new(&entries[..1], 100).rows, 1);
    }
}
