//! 8-bit grayscale images, row-major, no padding.

use crate::{CoreError, Result};

/// Default limit on the number of pixels of an image (about 100 megapixels), checked before
/// any allocation so that an absurd header cannot exhaust memory.
pub const DEFAULT_MAX_PIXELS: usize = 100_000_000;

/// An 8-bit grayscale image. Pixel `(x, y)` is `data[y * width + x]`; see the crate docs for
/// the pixel coordinate convention.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GrayImage {
    width: usize,
    height: usize,
    data: Vec<u8>,
}

impl GrayImage {
    /// A black image. Errors on zero size or more than [`DEFAULT_MAX_PIXELS`] pixels.
    pub fn new(width: usize, height: usize) -> Result<Self> {
        Self::filled(width, height, 0)
    }
    /// An image filled with `value`.
    pub fn filled(width: usize, height: usize, value: u8) -> Result<Self> {
        check_dimensions(width, height, DEFAULT_MAX_PIXELS)?;
        Ok(Self {
            width,
            height,
            data: vec![value; width * height],
        })
    }
    /// Wraps a row-major buffer of `width * height` bytes.
    pub fn from_vec(width: usize, height: usize, data: Vec<u8>) -> Result<Self> {
        check_dimensions(width, height, DEFAULT_MAX_PIXELS)?;
        let expected = width * height;
        if data.len() != expected {
            return Err(CoreError::ImageBufferSize {
                width,
                height,
                len: data.len(),
                expected,
            });
        }
        Ok(Self {
            width,
            height,
            data,
        })
    }
    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }
    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }
    /// The pixels, row-major.
    pub fn data(&self) -> &[u8] {
        &self.data
    }
    /// The pixels, mutable.
    pub fn data_mut(&mut self) -> &mut [u8] {
        &mut self.data
    }
    /// Consumes the image, returning its buffer.
    pub fn into_vec(self) -> Vec<u8> {
        self.data
    }
    /// Pixel at `(x, y)`, `None` outside.
    pub fn get(&self, x: usize, y: usize) -> Option<u8> {
        if x < self.width && y < self.height {
            Some(self.data[y * self.width + x])
        } else {
            None
        }
    }
    /// Sets pixel `(x, y)`; ignored outside the image.
    pub fn set(&mut self, x: usize, y: usize, v: u8) {
        if x < self.width && y < self.height {
            self.data[y * self.width + x] = v;
        }
    }
    /// Row `y` (empty slice outside).
    pub fn row(&self, y: usize) -> &[u8] {
        if y < self.height {
            &self.data[y * self.width..(y + 1) * self.width]
        } else {
            &[]
        }
    }
    /// Bilinear sample at continuous coordinates (pixel centres at `+0.5`), clamped at the
    /// border.
    pub fn sample_bilinear(&self, x: f64, y: f64) -> f64 {
        let fx = (x - 0.5).clamp(0.0, (self.width - 1) as f64);
        let fy = (y - 0.5).clamp(0.0, (self.height - 1) as f64);
        let x0 = fx.floor() as usize;
        let y0 = fy.floor() as usize;
        let x1 = (x0 + 1).min(self.width - 1);
        let y1 = (y0 + 1).min(self.height - 1);
        let ax = fx - x0 as f64;
        let ay = fy - y0 as f64;
        let p = |x: usize, y: usize| self.data[y * self.width + x] as f64;
        (p(x0, y0) * (1.0 - ax) + p(x1, y0) * ax) * (1.0 - ay)
            + (p(x0, y1) * (1.0 - ax) + p(x1, y1) * ax) * ay
    }
}

/// Refuses zero-size images and images of more than `max_pixels` pixels, without allocating.
pub fn check_dimensions(width: usize, height: usize, max_pixels: usize) -> Result<()> {
    if width == 0 || height == 0 {
        return Err(CoreError::ZeroSizeImage { width, height });
    }
    match width.checked_mul(height) {
        Some(n) if n <= max_pixels => Ok(()),
        _ => Err(CoreError::ImageTooLarge {
            width,
            height,
            max_pixels,
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_bad_dimensions() {
        assert!(matches!(
            GrayImage::new(0, 5),
            Err(CoreError::ZeroSizeImage { .. })
        ));
        assert!(matches!(
            GrayImage::new(usize::MAX, 2),
            Err(CoreError::ImageTooLarge { .. })
        ));
        assert!(matches!(
            GrayImage::from_vec(2, 2, vec![0; 3]),
            Err(CoreError::ImageBufferSize { expected: 4, .. })
        ));
    }

    #[test]
    fn bilinear_hits_pixel_centres() -> Result<()> {
        let img = GrayImage::from_vec(2, 1, vec![0, 100])?;
        assert_eq!(img.sample_bilinear(0.5, 0.5), 0.0);
        assert_eq!(img.sample_bilinear(1.5, 0.5), 100.0);
        assert_eq!(img.sample_bilinear(1.0, 0.5), 50.0);
        Ok(())
    }
}
