//! Gradient clusters (AprilTag 2, section III-B): the boundary points between every pair
//! of large components, grouped by the pair.
//!
//! For each pixel `p = (x, y)` (not on the image border) of a component `A` with at least
//! [`MIN_COMPONENT_PIXELS`] pixels, and each of its neighbours
//! `p + d`, `d in {(1,0), (0,1), (-1,1), (1,1)}` (each pixel pair is visited once), whose
//! value is the opposite colour and whose component `B` is also large, the point midway
//! between the two pixels is recorded, in doubled coordinates (`2p + d`, so that it stays
//! integer), with the gradient `g = d (v(p+d) - v(p))` pointing from black to white.
//! Points are hashed by the unordered pair `{A, B}` (key `max << 32 | min`): each cluster
//! is then the boundary between one black and one white region, the candidate outline of
//! a tag's border.

use crate::components::{Components, NO_LABEL};
use crate::threshold::UNKNOWN;
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// Components smaller than this many pixels make no boundary points (AprilTag 3's 25).
pub const MIN_COMPONENT_PIXELS: u32 = 25;

/// A boundary point, in doubled decimated-pixel coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    /// `2 x + dx`.
    pub x: i32,
    /// `2 y + dy`.
    pub y: i32,
    /// Gradient, black to white (+-255 per axis or 0).
    pub gx: i16,
    /// Gradient, black to white.
    pub gy: i16,
    /// Sort key (pseudo-angle about the cluster centre), filled by the quad fit.
    pub slope: f32,
}

/// Multiplicative hash for the `u64` component-pair keys.
#[derive(Default)]
pub struct PairHasher(u64);

impl Hasher for PairHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(self.0 ^ b as u64);
        }
    }
    fn write_u64(&mut self, x: u64) {
        let h = (x ^ self.0).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        self.0 = h ^ (h >> 32);
    }
}

/// The clusters of one frame; buffers are reused between frames.
#[derive(Debug, Default)]
pub struct Clusters {
    map: HashMap<u64, u32, BuildHasherDefault<PairHasher>>,
    /// Cluster storage; only the first [`Clusters::len`] entries are this frame's.
    pub clusters: Vec<Vec<Point>>,
    count: usize,
    labels: [Vec<u32>; 2],
}

impl Clusters {
    /// Number of clusters of this frame.
    pub fn len(&self) -> usize {
        self.count
    }

    /// Whether no cluster was found.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// This frame's clusters.
    pub fn as_mut_slice(&mut self) -> &mut [Vec<Point>] {
        &mut self.clusters[..self.count]
    }

    /// Collects the boundary clusters of the thresholded image `t` (`w` x `h`).
    pub fn build(&mut self, t: &[u8], w: usize, h: usize, comps: &mut Components) {
        self.map.clear();
        for c in &mut self.clusters[..self.count] {
            c.clear();
        }
        self.count = 0;
        if w < 3 || h < 3 {
            return;
        }
        let [mut cur, mut next] = std::mem::take(&mut self.labels);
        cur.resize(w, NO_LABEL);
        next.resize(w, NO_LABEL);
        comps.label_row(1, MIN_COMPONENT_PIXELS, &mut cur);
        let mut last_key = u64::MAX;
        let mut last_idx = 0usize;
        for y in 1..h - 1 {
            comps.label_row(y + 1, MIN_COMPONENT_PIXELS, &mut next);
            let t0 = &t[y * w..(y + 1) * w];
            let t1 = &t[(y + 1) * w..(y + 2) * w];
            for x in 1..w - 1 {
                let v0 = t0[x];
                if v0 == UNKNOWN {
                    continue;
                }
                if t0[x + 1] == v0 && t1[x - 1] == v0 && t1[x] == v0 && t1[x + 1] == v0 {
                    continue;
                }
                let l0 = cur[x];
                if l0 == NO_LABEL {
                    continue;
                }
                for (dx, dy) in [(1i32, 0i32), (0, 1), (-1, 1), (1, 1)] {
                    let xx = (x as i32 + dx) as usize;
                    let (v1, l1) = if dy == 0 {
                        (t0[xx], cur[xx])
                    } else {
                        (t1[xx], next[xx])
                    };
                    if v0 ^ v1 != 255 || l1 == NO_LABEL {
                        continue;
                    }
                    let key = if l0 < l1 {
                        ((l1 as u64) << 32) | l0 as u64
                    } else {
                        ((l0 as u64) << 32) | l1 as u64
                    };
                    if key != last_key {
                        let n = self.count;
                        last_idx = *self.map.entry(key).or_insert(n as u32) as usize;
                        if last_idx == n {
                            if self.clusters.len() == n {
                                self.clusters.push(Vec::new());
                            }
                            self.count += 1;
                        }
                        last_key = key;
                    }
                    let dv = v1 as i16 - v0 as i16;
                    self.clusters[last_idx].push(Point {
                        x: 2 * x as i32 + dx,
                        y: 2 * y as i32 + dy,
                        gx: dx as i16 * dv,
                        gy: dy as i16 * dv,
                        slope: 0.0,
                    });
                }
            }
            std::mem::swap(&mut cur, &mut next);
        }
        self.labels = [cur, next];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_black_square_on_white_gives_one_closed_cluster() {
        let (w, h) = (20, 20);
        let t: Vec<u8> = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                if (5..15).contains(&x) && (5..15).contains(&y) {
                    0
                } else {
                    255
                }
            })
            .collect();
        let mut comps = Components::default();
        comps.build(&t, w, h);
        let mut cl = Clusters::default();
        cl.build(&t, w, h, &mut comps);
        assert_eq!(cl.len(), 1);
        let pts = &cl.as_mut_slice()[0];
        // Every point lies on the square's outline x or y = 10 or 30 (doubled 5 and 15).
        for p in pts.iter() {
            let on_x = (p.x == 9 || p.x == 29) && (9..=29).contains(&p.y);
            let on_y = (p.y == 9 || p.y == 29) && (9..=29).contains(&p.x);
            assert!(on_x || on_y, "{p:?}");
            // Gradient points away from the black square (to white).
            let out = (p.x - 19) * p.gx as i32 + (p.y - 19) * p.gy as i32;
            assert!(out >= 0);
        }
        // Rebuilding reuses the storage and gives the same result.
        let n = pts.len();
        cl.build(&t, w, h, &mut comps);
        assert_eq!(cl.as_mut_slice()[0].len(), n);
    }
}
