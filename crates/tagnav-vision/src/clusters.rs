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

use crate::components::{Components, LABEL_ROW_PAD, NO_LABEL};
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// Components smaller than this many pixels make no boundary points (AprilTag 3's 25).
pub const MIN_COMPONENT_PIXELS: u32 = 25;

/// Point capacity kept across frames is trimmed once it exceeds this many times the last
/// frame's points ([`Clusters::release_spare_capacity`]): cluster sizes vary a few-fold
/// between frames, so trimming is rare and the buffers are still reused.
pub const SPARE_CAPACITY_FACTOR: usize = 4;
/// ... plus this many points (768 KB), so that small frames never trim.
pub const SPARE_CAPACITY_POINTS: usize = 1 << 17;

/// Largest side of the (decimated) image whose doubled coordinates fit a [`Point`].
pub const MAX_SIDE: usize = (u16::MAX as usize - 1) / 2;

/// A boundary point, in doubled decimated-pixel coordinates (6 bytes: the clusters of a
/// frame are written once and read once, so their size is their cost).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Point {
    /// `2 x + dx`.
    pub x: u16,
    /// `2 y + dy`.
    pub y: u16,
    /// Direction of the gradient, black to white (-1, 0, 1).
    pub gx: i8,
    /// Direction of the gradient, black to white.
    pub gy: i8,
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
    /// Per pixel of the same two rows: 0xff where the label is a large component's, 0
    /// where it is [`NO_LABEL`] (the byte masks of the scan's word-wide test).
    labelled: [Vec<u8>; 2],
    /// Per component label `a`: the smaller label `b` of its last pair `{a, b}` (`a > b`)
    /// and that cluster's index (a one-entry cache in front of the hash map).
    slot_partner: Vec<u32>,
    slot_index: Vec<u32>,
    /// Component-pair key of each cluster.
    keys: Vec<u64>,
    /// The candidate points of one row, written without branches: only the first
    /// `n` of a row are real, in scan order.
    staged: Vec<Staged>,
    /// Extra row bands for the parallel build (merged into `self` afterwards).
    bands: Vec<Clusters>,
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

    /// Appends `p` to the cluster of the component pair `key` (see [`pair`]).
    #[inline(always)]
    fn push(&mut self, key: u64, p: Point) {
        let (a, b) = ((key >> 32) as usize, key as u32);
        let idx = if self.slot_partner[a] == b {
            self.slot_index[a]
        } else {
            let n = self.count as u32;
            let idx = *self.map.entry(key).or_insert(n);
            if idx == n {
                self.new_cluster(key);
            }
            self.slot_partner[a] = b;
            self.slot_index[a] = idx;
            idx
        };
        self.clusters[idx as usize].push(p);
    }

    fn new_cluster(&mut self, key: u64) {
        if self.clusters.len() == self.count {
            self.clusters.push(Vec::new());
        }
        self.keys.push(key);
        self.count += 1;
    }

    fn reset(&mut self, w: usize, nlabels: usize) {
        self.release_spare_capacity();
        self.map.clear();
        for c in &mut self.clusters[..self.count] {
            c.clear();
        }
        self.count = 0;
        self.keys.clear();
        self.slot_partner.clear();
        self.slot_partner.resize(nlabels, NO_LABEL);
        self.slot_index.resize(nlabels, 0);
        for l in &mut self.labels {
            l.resize(w + LABEL_ROW_PAD, NO_LABEL);
        }
    }

    /// Gives back the point buffers' capacity when it is far above what the last frame
    /// used. A buffer slot keeps the largest cluster it ever held, and slots are filled in
    /// a different order each frame, so without this the kept capacity creeps up to "every
    /// slot as large as the largest cluster" over a long run: memory that grows with the
    /// run's length, not with the frame (about 10 MB after 600 s of VGA frames).
    fn release_spare_capacity(&mut self) {
        let used: usize = self.clusters[..self.count].iter().map(Vec::len).sum();
        let kept: usize = self.clusters.iter().map(Vec::capacity).sum();
        if kept > SPARE_CAPACITY_FACTOR * used + SPARE_CAPACITY_POINTS {
            for c in &mut self.clusters {
                c.shrink_to(c.len());
            }
        }
    }

    /// Collects the boundary clusters of the thresholded image `t` (`w` x `h`); with a
    /// pool, horizontal bands are scanned in parallel and merged in band order, which
    /// gives exactly the sequential result (same clusters, same order, same points).
    pub fn build(
        &mut self,
        t: &[u8],
        w: usize,
        h: usize,
        comps: &mut Components,
        pool: Option<&rayon::ThreadPool>,
    ) {
        let nlabels = comps.assign_labels(MIN_COMPONENT_PIXELS);
        self.reset(w, nlabels);
        if w < 3 || h < 3 {
            return;
        }
        let comps: &Components = comps;
        let rows = h - 2;
        let nb = pool.map_or(1, |p| p.current_num_threads().min(rows / 32).max(1));
        let Some(pool) = pool.filter(|_| nb > 1) else {
            self.scan(t, w, 1, h - 1, comps);
            return;
        };
        let mut bands = std::mem::take(&mut self.bands);
        bands.resize_with(nb - 1, Clusters::default);
        let split = |k: usize| 1 + rows * k / nb;
        pool.install(|| {
            use rayon::prelude::*;
            rayon::join(
                || self.scan(t, w, 1, split(1), comps),
                || {
                    bands.par_iter_mut().enumerate().for_each(|(k, b)| {
                        b.reset(w, nlabels);
                        b.scan(t, w, split(k + 1), split(k + 2), comps);
                    })
                },
            )
        });
        for b in &bands {
            for i in 0..b.count {
                let key = b.keys[i];
                let n = self.count as u32;
                let idx = *self.map.entry(key).or_insert(n);
                if idx == n {
                    self.new_cluster(key);
                }
                self.clusters[idx as usize].extend_from_slice(&b.clusters[i]);
            }
        }
        self.bands = bands;
    }

    /// Scans source rows `y0..y1` (each with the row below it).
    fn scan(&mut self, t: &[u8], w: usize, y0: usize, y1: usize, comps: &Components) {
        let [mut cur, mut next] = std::mem::take(&mut self.labels);
        let [mut ok_cur, mut ok_next] = std::mem::take(&mut self.labelled);
        let mut staged = std::mem::take(&mut self.staged);
        // A row stages at most four points per pixel.
        staged.resize(4 * w, Staged::default());
        comps.label_row(y0, &mut cur);
        labelled_mask(&cur[..w], &mut ok_cur);
        for y in y0..y1 {
            comps.label_row(y + 1, &mut next);
            labelled_mask(&next[..w], &mut ok_next);
            let t0 = &t[y * w..(y + 1) * w];
            let t1 = &t[(y + 1) * w..(y + 2) * w];
            let mut row = RowScan {
                t0,
                t1,
                cu: &cur[..w],
                ne: &next[..w],
                py: 2 * y as u16,
                last_dr: NO_PAIR,
                last_x: 0,
                out: &mut staged[..],
                n: 0,
            };
            // Only a labelled pixel whose value differs from a labelled forward neighbour's
            // can make a point (4-neighbours with different labels differ in value, and
            // diagonal ones must): those are found eight at a time as the non-zero bytes
            // of `(v(p) ^ v(p + d)) & labelled(p + d)`, masked by `labelled(p)`.
            let mut x = 1;
            while x + 9 <= w {
                let a = load8(t0, x);
                let diff = (((a ^ load8(t0, x + 1)) & load8(&ok_cur, x + 1))
                    | ((a ^ load8(t1, x - 1)) & load8(&ok_next, x - 1))
                    | ((a ^ load8(t1, x)) & load8(&ok_next, x))
                    | ((a ^ load8(t1, x + 1)) & load8(&ok_next, x + 1)))
                    & load8(&ok_cur, x);
                if diff != 0 {
                    const LOW7: u64 = 0x7f7f_7f7f_7f7f_7f7f;
                    let mut m = (diff | ((diff & LOW7) + LOW7)) & !LOW7;
                    while m != 0 {
                        row.pixel(x + m.trailing_zeros() as usize / 8);
                        m &= m - 1;
                    }
                }
                x += 8;
            }
            while x + 1 < w {
                row.pixel(x);
                x += 1;
            }
            let n = row.n;
            for e in &staged[..n] {
                self.push(e.key, e.p);
            }
            std::mem::swap(&mut cur, &mut next);
            std::mem::swap(&mut ok_cur, &mut ok_next);
        }
        self.labels = [cur, next];
        self.labelled = [ok_cur, ok_next];
        self.staged = staged;
    }
}

/// A boundary point and its component pair, before it joins its cluster.
#[derive(Debug, Clone, Copy)]
struct Staged {
    key: u64,
    p: Point,
}

impl Default for Staged {
    fn default() -> Self {
        Staged {
            key: NO_PAIR,
            p: Point {
                x: 0,
                y: 0,
                gx: 0,
                gy: 0,
            },
        }
    }
}

/// One source row of the cluster scan and the row below it.
struct RowScan<'a> {
    t0: &'a [u8],
    t1: &'a [u8],
    cu: &'a [u32],
    ne: &'a [u32],
    /// `2 y`.
    py: u16,
    /// Pair of the down-right point of pixel `last_x` ([`NO_PAIR`] if it made none).
    last_dr: u64,
    last_x: usize,
    /// Staged points of this row: `out[..n]`.
    out: &'a mut [Staged],
    n: usize,
}

impl RowScan<'_> {
    /// The points of pixel `x` (`1 <= x < w - 1`) with its four forward neighbours,
    /// staged in the order right, down, down-left, down-right. Branch-free: which of them
    /// exist is close to random along a boundary.
    #[inline(always)]
    fn pixel(&mut self, x: usize) {
        let (t0, t1, cu, ne) = (self.t0, self.t1, self.cu, self.ne);
        let l0 = cu[x];
        if l0 == NO_LABEL {
            return;
        }
        let v0 = t0[x];
        let dv: i8 = if v0 == 0 { 1 } else { -1 }; // sign of v1 - v0
        let (px, py) = (2 * x as u16, self.py);
        // 4-neighbours in different large components have opposite colours (same-colour
        // 4-neighbours are always joined); diagonal ones may be two black components and
        // need the colour test.
        let (lr, ld, ldl, ldr) = (cu[x + 1], ne[x], ne[x - 1], ne[x + 1]);
        let (kr, kd, kdl, kdr) = (pair(l0, lr), pair(l0, ld), pair(l0, ldl), pair(l0, ldr));
        let keep_r = (lr != l0) & (lr != NO_LABEL);
        let keep_d = (ld != l0) & (ld != NO_LABEL);
        // The previous pixel's down-right point has the same coordinates as this pixel's
        // down-left one, and is the same point of the same cluster when the pair matches,
        // so it is not stored twice.
        let prev_dr = if self.last_x + 1 == x {
            self.last_dr
        } else {
            NO_PAIR
        };
        let keep_dl = (ldl != l0) & (ldl != NO_LABEL) & (t1[x - 1] != v0) & (kdl != prev_dr);
        let keep_dr = (ldr != l0) & (ldr != NO_LABEL) & (t1[x + 1] != v0);
        self.last_x = x;
        self.last_dr = if keep_dr { kdr } else { NO_PAIR };
        let g = |x: u16, y: u16, gx: i8, gy: i8| Point { x, y, gx, gy };
        // The four candidates go to `out[n..n + 4]`, one bounds test for all of them (the
        // buffer holds four per pixel); each is kept by advancing past it.
        let n = self.n;
        let Some(out) = self.out.get_mut(n..n + 4) else {
            return;
        };
        out[0] = Staged {
            key: kr,
            p: g(px + 1, py, dv, 0),
        };
        let n1 = keep_r as usize;
        out[n1] = Staged {
            key: kd,
            p: g(px, py + 1, 0, dv),
        };
        let n2 = n1 + keep_d as usize;
        out[n2] = Staged {
            key: kdl,
            p: g(px - 1, py + 1, -dv, dv),
        };
        let n3 = n2 + keep_dl as usize;
        out[n3] = Staged {
            key: kdr,
            p: g(px + 1, py + 1, dv, dv),
        };
        self.n = n + n3 + keep_dr as usize;
    }
}

/// No component pair.
const NO_PAIR: u64 = u64::MAX;

/// `out[x]` = 0xff where `labels[x]` is a label, 0 where it is [`NO_LABEL`] (a loop the
/// compiler vectorizes).
fn labelled_mask(labels: &[u32], out: &mut Vec<u8>) {
    out.clear();
    out.extend(labels.iter().map(|&l| if l == NO_LABEL { 0 } else { 0xff }));
}

/// The unordered pair `{a, b}` as one key (`max << 32 | min`).
#[inline(always)]
fn pair(a: u32, b: u32) -> u64 {
    ((a.max(b) as u64) << 32) | a.min(b) as u64
}

/// Eight bytes of `s` from `i` as one word (for run comparisons).
#[inline(always)]
pub(crate) fn load8(s: &[u8], i: usize) -> u64 {
    let mut b = [0u8; 8];
    b.copy_from_slice(&s[i..i + 8]);
    u64::from_le_bytes(b)
}

/// A thresholded `w` x `h` image, white but for the black rectangle `xs` x `ys`, with its
/// components and clusters (a fixture of the stage tests).
#[cfg(test)]
pub(crate) fn black_rectangle(
    w: usize,
    h: usize,
    xs: std::ops::Range<usize>,
    ys: std::ops::Range<usize>,
) -> (Vec<u8>, Components, Clusters) {
    let t: Vec<u8> = (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            if xs.contains(&x) && ys.contains(&y) {
                0
            } else {
                255
            }
        })
        .collect();
    let mut comps = Components::default();
    comps.build(&t, w, h, None);
    let mut cl = Clusters::default();
    cl.build(&t, w, h, &mut comps, None);
    (t, comps, cl)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_black_square_on_white_gives_one_closed_cluster() {
        let (w, h) = (20, 20);
        let (t, mut comps, mut cl) = black_rectangle(w, h, 5..15, 5..15);
        assert_eq!(cl.len(), 1);
        let pts = &cl.as_mut_slice()[0];
        // Every point lies on the square's outline x or y = 10 or 30 (doubled 5 and 15).
        for p in pts.iter() {
            let on_x = (p.x == 9 || p.x == 29) && (9..=29).contains(&p.y);
            let on_y = (p.y == 9 || p.y == 29) && (9..=29).contains(&p.x);
            assert!(on_x || on_y, "{p:?}");
            // Gradient points away from the black square (to white).
            let out = (p.x as i32 - 19) * p.gx as i32 + (p.y as i32 - 19) * p.gy as i32;
            assert!(out >= 0);
        }
        // Rebuilding reuses the storage and gives the same result.
        let n = pts.len();
        cl.build(&t, w, h, &mut comps, None);
        assert_eq!(cl.as_mut_slice()[0].len(), n);
    }

    #[test]
    fn capacity_left_by_a_large_frame_is_given_back() {
        let (w, h) = (20, 20);
        let (t, mut comps, mut cl) = black_rectangle(w, h, 5..15, 5..15);
        let n = cl.as_mut_slice()[0].len();
        // As if earlier frames had filled two slots with a million points each.
        cl.clusters[0].reserve(1 << 20);
        cl.clusters.push(Vec::with_capacity(1 << 20));
        cl.build(&t, w, h, &mut comps, None);
        let kept: usize = cl.clusters.iter().map(Vec::capacity).sum();
        assert!(
            kept <= SPARE_CAPACITY_FACTOR * n + SPARE_CAPACITY_POINTS,
            "{kept} points of capacity kept for a frame of {n}"
        );
        assert_eq!(cl.len(), 1);
        assert_eq!(cl.as_mut_slice()[0].len(), n);
        // A frame like the last keeps its buffers (no trimming, no reallocation).
        let before = cl.clusters[0].as_ptr();
        cl.build(&t, w, h, &mut comps, None);
        assert_eq!(cl.clusters[0].as_ptr(), before);
    }
}
