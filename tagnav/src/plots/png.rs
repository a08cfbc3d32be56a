//! [`PngBackend`]: a small plotters backend drawing into an RGB buffer, with the
//! public-domain `font8x8` glyphs for text (no system font needed); [`PngBackend::save`]
//! encodes it as PNG with the `image` crate.

use super::figures::{draw_figure, Figure};
use super::model::RunPlot;
use super::PlotError;
use plotters::prelude::*;
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::FontTransform;
use plotters_backend::{BackendColor, BackendCoord, BackendTextStyle, DrawingErrorKind};
use std::path::Path;
use thiserror::Error;

/// Draws one figure of `run` at `size` and writes it as PNG to `path`.
pub fn write_figure(
    run: &RunPlot,
    which: Figure,
    size: (u32, u32),
    path: &Path,
) -> Result<(), PlotError> {
    let mut backend = PngBackend::new(size.0, size.1);
    {
        let area = (&mut backend).into_drawing_area();
        draw_figure(which, run, &area).map_err(|message| PlotError::Draw {
            file: path.to_path_buf(),
            message,
        })?;
    }
    backend.save(path)
}

/// A plotters backend drawing into an RGB buffer, with the `font8x8` glyphs for text;
/// [`PngBackend::save`] encodes it as PNG.
pub struct PngBackend {
    width: u32,
    height: u32,
    rgb: Vec<u8>,
}

/// Error type of [`PngBackend`] (drawing itself cannot fail).
#[derive(Debug, Error)]
#[error("png backend: {0}")]
pub struct PngBackendError(String);

impl PngBackend {
    /// A white canvas.
    pub fn new(width: u32, height: u32) -> PngBackend {
        PngBackend {
            width,
            height,
            rgb: vec![255; width as usize * height as usize * 3],
        }
    }

    /// Encodes the canvas as PNG to `path` (temporary file + rename).
    pub fn save(&self, path: &Path) -> Result<(), PlotError> {
        let mut bytes = Vec::new();
        let enc = image::codecs::png::PngEncoder::new(&mut bytes);
        image::ImageEncoder::write_image(
            enc,
            &self.rgb,
            self.width,
            self.height,
            image::ExtendedColorType::Rgb8,
        )
        .map_err(|e| PlotError::Draw {
            file: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Ok(tagnav_io::write_atomic(path, &bytes)?)
    }

    fn glyph(c: char) -> [u8; 8] {
        let code = c as u32;
        if code < 128 {
            font8x8::legacy::BASIC_LEGACY[code as usize]
        } else if (0xA0..0x100).contains(&code) {
            font8x8::legacy::LATIN_LEGACY[(code - 0xA0) as usize]
        } else {
            font8x8::legacy::BASIC_LEGACY[b'?' as usize]
        }
    }

    /// Blends `color` over the pixel at byte offset `i` (opaque colours are copied).
    #[inline]
    fn blend(&mut self, i: usize, color: BackendColor) {
        let (r, g, b) = color.rgb;
        let px = &mut self.rgb[i..i + 3];
        if color.alpha >= 1.0 {
            px.copy_from_slice(&[r, g, b]);
            return;
        }
        let a = color.alpha.clamp(0.0, 1.0);
        for (old, c) in px.iter_mut().zip([r, g, b]) {
            // Rounds the non-negative blend to nearest (no libm call).
            *old = (*old as f64 * (1.0 - a) + c as f64 * a + 0.5) as u8;
        }
    }

    /// Integer glyph scale for a font size in pixels.
    fn scale(size: f64) -> i32 {
        ((size * 0.455 / 8.0).round() as i32).max(1)
    }
}

impl DrawingBackend for &mut PngBackend {
    type ErrorType = PngBackendError;

    fn get_size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<PngBackendError>> {
        Ok(())
    }

    fn present(&mut self) -> Result<(), DrawingErrorKind<PngBackendError>> {
        Ok(())
    }

    fn draw_pixel(
        &mut self,
        point: BackendCoord,
        color: BackendColor,
    ) -> Result<(), DrawingErrorKind<PngBackendError>> {
        let (x, y) = point;
        if x < 0 || y < 0 || x >= self.width as i32 || y >= self.height as i32 || color.alpha <= 0.0
        {
            return Ok(());
        }
        let i = (y as usize * self.width as usize + x as usize) * 3;
        self.blend(i, color);
        Ok(())
    }

    /// Filled rectangles (backgrounds, panels) a row slice at a time; outlines as lines.
    fn draw_rect<S: plotters_backend::BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<PngBackendError>> {
        if !fill || style.stroke_width() > 1 {
            return plotters_backend::rasterizer::draw_rect(
                self,
                upper_left,
                bottom_right,
                style,
                fill,
            );
        }
        let color = style.color();
        if color.alpha <= 0.0 {
            return Ok(());
        }
        let (w, h) = (self.width as i32, self.height as i32);
        let (x0, x1) = (
            upper_left.0.min(bottom_right.0).max(0),
            upper_left.0.max(bottom_right.0).min(w - 1),
        );
        let (y0, y1) = (
            upper_left.1.min(bottom_right.1).max(0),
            upper_left.1.max(bottom_right.1).min(h - 1),
        );
        for y in y0..=y1 {
            for x in x0..=x1 {
                self.blend((y as usize * w as usize + x as usize) * 3, color);
            }
        }
        Ok(())
    }

    /// Polylines as separate segments: plotters' default joins thick segments with miters,
    /// which spike at the sharp turns of noisy estimates.
    fn draw_path<S: plotters_backend::BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<PngBackendError>> {
        let mut last: Option<BackendCoord> = None;
        for p in path {
            if let Some(q) = last {
                self.draw_line(q, p, style)?;
            }
            last = Some(p);
        }
        Ok(())
    }

    fn estimate_text_size<TStyle: BackendTextStyle>(
        &self,
        text: &str,
        style: &TStyle,
    ) -> Result<(u32, u32), DrawingErrorKind<PngBackendError>> {
        let s = PngBackend::scale(style.size()) as u32;
        Ok((text.chars().count() as u32 * 8 * s, 8 * s))
    }

    fn draw_text<TStyle: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &TStyle,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<PngBackendError>> {
        let color = style.color();
        let s = PngBackend::scale(style.size());
        let width = text.chars().count() as i32 * 8 * s;
        let height = 8 * s;
        let anchor = style.anchor();
        let dx = match anchor.h_pos {
            HPos::Left => 0,
            HPos::Right => -width,
            HPos::Center => -width / 2,
        };
        let dy = match anchor.v_pos {
            VPos::Top => 0,
            VPos::Center => -height / 2,
            VPos::Bottom => -height,
        };
        let trans: FontTransform = style.transform();
        for (ci, c) in text.chars().enumerate() {
            let g = PngBackend::glyph(c);
            for (row, bits) in g.iter().enumerate() {
                for col in 0..8 {
                    if bits & (1 << col) == 0 {
                        continue;
                    }
                    for sy in 0..s {
                        for sx in 0..s {
                            let x = ci as i32 * 8 * s + col * s + sx + dx;
                            let y = row as i32 * s + sy + dy;
                            let (x, y) = trans.transform(x, y);
                            self.draw_pixel((pos.0 + x, pos.1 + y), color)?;
                        }
                    }
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_backend_draws_text_pixels() {
        let mut b = PngBackend::new(100, 40);
        {
            let area = (&mut b).into_drawing_area();
            area.draw(&Text::new(
                "Hi",
                (5, 5),
                ("sans-serif", 35).into_font().color(&BLACK),
            ))
            .unwrap();
        }
        let dark = b.rgb.chunks(3).filter(|p| p[0] < 128).count();
        // 'H' and 'i' of font8x8 at scale 2: some dozens of set cells, 4 px each.
        assert!(dark > 100, "{dark}");
        // All inside the 2 x 16 px x 16 px text box at (5,5).
        for (i, p) in b.rgb.chunks(3).enumerate() {
            if p[0] < 128 {
                let (x, y) = (i % 100, i / 100);
                assert!((5..37).contains(&x) && (5..21).contains(&y), "({x},{y})");
            }
        }
    }

    #[test]
    fn png_backend_fills_rectangles_as_its_pixels_blend() {
        // A translucent and an opaque filled rectangle, partly off the canvas, against
        // the same blends pixel by pixel.
        let (w, h) = (40u32, 30u32);
        let mut fast = PngBackend::new(w, h);
        let mut slow = PngBackend::new(w, h);
        let rects = [
            ((-5, 3), (20, 25), RGBColor(200, 30, 60).mix(0.4).filled()),
            ((10, -2), (45, 12), RGBColor(10, 90, 250).filled()),
        ];
        for (a, b, style) in rects {
            (&mut fast).draw_rect(a, b, &style, true).unwrap();
            for y in a.1..=b.1 {
                for x in a.0..=b.0 {
                    (&mut slow)
                        .draw_pixel((x, y), plotters_backend::BackendStyle::color(&style))
                        .unwrap();
                }
            }
        }
        assert!(fast.rgb == slow.rgb);
        assert!(fast.rgb.iter().any(|&v| v != 255));
        // An outline leaves the inside white.
        let mut outline = PngBackend::new(w, h);
        (&mut outline)
            .draw_rect((5, 5), (30, 20), &BLACK, false)
            .unwrap();
        let px = |b: &PngBackend, x: usize, y: usize| b.rgb[(y * w as usize + x) * 3];
        assert_eq!(px(&outline, 5, 10), 0);
        assert_eq!(px(&outline, 15, 10), 255);
    }
}
