#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Seeded synthetic scenes with exact ground truth, rendered here from
//! `TagFamily::render` bitmaps through an exact pinhole homography, anti-aliased by
//! supersampling: perspective up to 70 degrees, small tags, blur, noise, lighting
//! gradients, partial occlusion, and tag-free textures that must give no detection.
//!
//! Truth convention (the detector's): corners are the border square's outer corners in the
//! tag's own order bottom-left, bottom-right, top-right, top-left; pixel `(i, j)` covers
//! `[i, i+1) x [j, j+1)`.

mod checks;
mod families;
mod occlusion;
mod scene;
mod textures;
mod views;

/// Supersampling per axis of the test renderer (16 samples per pixel).
const SUPERSAMPLE: usize = 4;
/// Focal length of the test camera (px); a 640x480 camera with a ~56 degree field of view.
const FOCAL_PX: f64 = 600.0;
/// Frame size of the scenes.
const W: usize = 640;
/// Frame size of the scenes.
const H: usize = 480;
/// Printed-card margin around each tag, in tag cells (white paper around the tag).
const CARD_MARGIN_CELLS: f64 = 1.0;

/// Every corner within this of the truth on moderate views (px): issue 2's bound.
const CORNER_MAX_PX: f64 = 1.0;
/// Median corner error bound over a test's tags (px): issue 2's bound.
const CORNER_MEDIAN_PX: f64 = 0.3;
/// Every corner bound at 60-70 degrees of tilt, where the far edge is foreshortened to a
/// few pixels per cell and blur moves the fitted edge (px).
const CORNER_MAX_STEEP_PX: f64 = 1.5;

/// At decimate 2, tags from this size on (border square, px) have every corner within
/// [`CORNER_MAX_PX`].
const DEC2_ACCURATE_FROM_PX: f64 = 24.0;
/// Corner bound for smaller tags at decimate 2 (px): their quads are fitted on 10-11 px
/// squares; libapriltag 3.3.0 gives the very same corners on these frames (checked with
/// `apriltag_ref` on the dumped frames: one corner of a 22 px tag 2.0 px off in both).
const TINY_DEC2_CORNER_MAX_PX: f64 = 2.5;
