//! Decoding a quad into a tag id (AprilTag 2 section III-D, AprilTag 3's layouts).
//!
//! **Homography.** `H` maps tag coordinates (AprilTag's own: x right, y *down*, the border
//! square spanning `[-1, 1]^2`) to the quad corners: `(-1,-1), (1,-1), (1,1), (-1,1)` to
//! `p0..p3`. A cell `(bx, by)` of the border square (`w_b = width_at_border` cells across)
//! has its centre at `t = 2 ((b + 1/2) / w_b - 1/2)`.
//!
//! **Intensity model.** The expected white and black levels are each fitted as a plane
//! `v = c0 x + c1 y + c2` (least squares, normal equations) to samples along the eight
//! lines just outside and just inside the border square's edge (`w_b` samples each,
//! nearest pixel). The quad's polarity (white outside) must match the family's
//! `reversed_border`. The local threshold is `T(t) = (white(t) + black(t)) / 2`.
//!
//! **Bits.** Each payload cell is sampled bilinearly at `H t` (pixel centres at `+1/2`),
//! giving `d = I - T`; the grid of `d` values (`total_width^2`, cells outside stay 0) is
//! sharpened with the Laplacian, `d' = d + s (4 d - d_left - d_right - d_up - d_down)`
//! (`s = decode_sharpening`); bit `i` (MSB first) is `d'_i > 0`. The decision margin is
//! `min(sum_{white} d' / (n_white + 1), sum_{black} -d' / (n_black + 1))`.
//!
//! Quads whose shortest edge has fewer than [`MIN_PIXELS_PER_CELL`] pixels per cell are
//! not decoded (a tagnav addition; AprilTag 3 decodes them and reports noise).
//!
//! **Rotation and lookup.** A 90 degree turn of the tag permutes the cells
//! (`(ux, uy) -> (-uy, ux)` in the centred odd coordinates `u = 2b + 1 - w_b`); for each
//! of the four turns `k` the observed bits are permuted into the tag's own order and looked
//! up in [`CodeIndex`]; the first turn with a code within `max_hamming` bits wins and the
//! homography becomes `H R_k`, `R_k` the rotation by `k pi / 2`.
//!
//! **Decode table memory.** By the pigeonhole principle a word within `h` bit errors of a
//! code agrees with it exactly on at least one of `h + 1` disjoint chunks of the bits. The
//! index keeps, per chunk, the codes sorted by that chunk's value, i.e.
//! `(h + 1) * ncodes` entries of 16 bytes: tagStandard52h13 (48 714 codes) at `h = 2` needs
//! 2.3 MB (AprilTag 3's table of every word within distance 2 takes about 6 GB), tag36h11
//! 28 KB. A lookup binary-searches each chunk and checks the candidates' full distance
//! with `popcount`.

use tagnav_core::homography::{self, project};

/// Fewest pixels per cell along the shortest edge of the border square for a quad to be
/// decoded (tagnav's addition to AprilTag 3): below one pixel per cell the bit samples
/// cannot resolve the cells, and every such "detection" in the reference's output on the
/// project's photos is a false positive (decision margin < 3), while true tags there have
/// at least 1.23 px per cell.
pub const MIN_PIXELS_PER_CELL: f64 = 1.0;
use nalgebra::Matrix3;
use tagnav_core::family::TagFamily;

/// Lookup of codes within a Hamming distance (see the module docs).
#[derive(Debug)]
pub struct CodeIndex {
    codes: &'static [u64],
    max_hamming: u32,
    /// `(shift, width)` of each chunk.
    chunks: Vec<(u32, u32)>,
    /// Per chunk: `(chunk value, id)` sorted by value.
    tables: Vec<Vec<(u64, u32)>>,
}

impl CodeIndex {
    /// Builds the index of `codes` (`nbits` wide) for distances up to `max_hamming`.
    pub fn new(codes: &'static [u64], nbits: u32, max_hamming: u32) -> Self {
        let nch = (max_hamming + 1).min(nbits.max(1));
        let mut chunks = Vec::new();
        for c in 0..nch {
            let lo = c * nbits / nch;
            let hi = (c + 1) * nbits / nch;
            chunks.push((lo, hi - lo));
        }
        let tables = chunks
            .iter()
            .map(|&(shift, width)| {
                let mask = mask(width);
                let mut t: Vec<(u64, u32)> = codes
                    .iter()
                    .enumerate()
                    .map(|(id, &c)| ((c >> shift) & mask, id as u32))
                    .collect();
                t.sort_unstable();
                t
            })
            .collect();
        Self {
            codes,
            max_hamming,
            chunks,
            tables,
        }
    }

    /// The code closest to `word` within `max_hamming` bits: `(id, distance)`, lowest
    /// distance then lowest id.
    pub fn lookup(&self, word: u64) -> Option<(u32, u32)> {
        let mut best: Option<(u32, u32)> = None;
        for (&(shift, width), table) in self.chunks.iter().zip(&self.tables) {
            let key = (word >> shift) & mask(width);
            let start = table.partition_point(|e| e.0 < key);
            for &(v, id) in &table[start..] {
                if v != key {
                    break;
                }
                let d = (self.codes[id as usize] ^ word).count_ones();
                if d <= self.max_hamming && best.is_none_or(|(bi, bd)| (d, id) < (bd, bi)) {
                    best = Some((id, d));
                }
            }
        }
        best
    }

    /// Bytes held by the index tables.
    pub fn memory_bytes(&self) -> usize {
        self.tables
            .iter()
            .map(|t| t.capacity() * std::mem::size_of::<(u64, u32)>())
            .sum()
    }
}

fn mask(width: u32) -> u64 {
    if width >= 64 {
        u64::MAX
    } else {
        (1u64 << width) - 1
    }
}

/// A family prepared for decoding.
#[derive(Debug)]
pub struct FamilyDecoder {
    /// The family.
    pub family: &'static TagFamily,
    /// Tag coordinates of each payload bit's cell centre.
    bit_tag: Vec<[f64; 2]>,
    /// Index of each payload bit in the `total_width^2` value grid.
    bit_grid: Vec<usize>,
    /// `perm[k][i]`: the observed bit that is the tag's bit `i` when the tag is turned by
    /// `k` quarter turns relative to the quad (`None` if the layout is not symmetric).
    perm: [Option<Vec<u8>>; 4],
    index: CodeIndex,
}

/// Reusable buffers of one decoding thread.
#[derive(Debug, Default)]
pub struct DecodeScratch {
    values: Vec<f64>,
    sharp: Vec<f64>,
    bits: Vec<bool>,
}

/// A decoded quad.
#[derive(Debug, Clone, Copy)]
pub struct Decoded {
    /// Tag id.
    pub id: u32,
    /// Corrected bits.
    pub hamming: u32,
    /// Decision margin.
    pub decision_margin: f32,
    /// Homography from AprilTag's tag coordinates (y down), rotated to the tag's own
    /// orientation.
    pub h: Matrix3<f64>,
    /// The rotation `r` in `h = H(quad corners) r`, so that refined corners can give the
    /// homography again.
    pub rotation: Matrix3<f64>,
}

impl FamilyDecoder {
    /// Prepares `family` for lookups up to `max_hamming`.
    pub fn new(family: &'static TagFamily, max_hamming: u32) -> Self {
        let wb = family.width_at_border as f64;
        let tw = family.total_width as i32;
        let min_coord = (family.width_at_border as i32 - tw) / 2;
        let n = family.nbits as usize;
        let mut bit_tag = Vec::with_capacity(n);
        let mut bit_grid = Vec::with_capacity(n);
        let mut u = Vec::with_capacity(n);
        for i in 0..n {
            let (bx, by) = (family.bit_x[i], family.bit_y[i]);
            bit_tag.push([
                2.0 * ((bx as f64 + 0.5) / wb - 0.5),
                2.0 * ((by as f64 + 0.5) / wb - 0.5),
            ]);
            let gx = (bx - min_coord).clamp(0, tw - 1);
            let gy = (by - min_coord).clamp(0, tw - 1);
            bit_grid.push((gy * tw + gx) as usize);
            let wbi = family.width_at_border as i32;
            u.push((2 * bx + 1 - wbi, 2 * by + 1 - wbi));
        }
        let perm = std::array::from_fn(|k| {
            (0..n)
                .map(|i| {
                    let (mut x, mut y) = u[i];
                    for _ in 0..k {
                        (x, y) = (-y, x);
                    }
                    u.iter().position(|&c| c == (x, y)).map(|j| j as u8)
                })
                .collect::<Option<Vec<u8>>>()
        });
        Self {
            family,
            bit_tag,
            bit_grid,
            perm,
            index: CodeIndex::new(family.codes, family.nbits, max_hamming),
        }
    }

    /// Bytes of the decode tables.
    pub fn memory_bytes(&self) -> usize {
        self.index.memory_bytes()
    }

    /// Looks up observed bits (in quad order): `(id, hamming, quarter turns)`.
    pub fn lookup_bits(&self, bits: &[bool]) -> Option<(u32, u32, usize)> {
        let n = self.bit_tag.len();
        let mut best: Option<(u32, u32, usize)> = None;
        for (k, perm) in self.perm.iter().enumerate() {
            let Some(perm) = perm else { continue };
            let mut word = 0u64;
            for &j in perm.iter().take(n) {
                word = (word << 1) | bits[j as usize] as u64;
            }
            if let Some((id, d)) = self.index.lookup(word) {
                if best.is_none_or(|b| d < b.1) {
                    best = Some((id, d, k));
                }
            }
        }
        best
    }

    /// Decodes the quad with corners `p` (full-resolution image `img`, `w` x `h`).
    pub fn decode(
        &self,
        p: &[[f64; 2]; 4],
        img: &[u8],
        w: usize,
        h: usize,
        sharpening: f64,
        s: &mut DecodeScratch,
    ) -> Option<Decoded> {
        let fam = self.family;
        let shortest = (0..4)
            .map(|i| {
                let (a, b) = (p[i], p[(i + 1) % 4]);
                ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
            })
            .fold(f64::INFINITY, f64::min);
        if shortest.is_nan() || shortest < MIN_PIXELS_PER_CELL * fam.width_at_border as f64 {
            return None;
        }
        let hq = homography::from_unit_square(p)?;
        let wb = fam.width_at_border as usize;
        let wbf = wb as f64;
        // Sample lines: (x0, y0, dx, dy, white?) in cell units of the border square.
        let e = wbf;
        let patterns = [
            (-0.5, 0.5, 0.0, 1.0, true),
            (0.5, 0.5, 0.0, 1.0, false),
            (e + 0.5, 0.5, 0.0, 1.0, true),
            (e - 0.5, 0.5, 0.0, 1.0, false),
            (0.5, -0.5, 1.0, 0.0, true),
            (0.5, 0.5, 1.0, 0.0, false),
            (0.5, e + 0.5, 1.0, 0.0, true),
            (0.5, e - 0.5, 1.0, 0.0, false),
        ];
        let mut white = GrayModel::default();
        let mut black = GrayModel::default();
        for &(x0, y0, dx, dy, is_white) in &patterns {
            for i in 0..wb {
                let tx = 2.0 * ((x0 + i as f64 * dx) / wbf - 0.5);
                let ty = 2.0 * ((y0 + i as f64 * dy) / wbf - 0.5);
                let [px, py] = project(&hq, tx, ty);
                if !(px >= 0.0 && py >= 0.0) {
                    continue;
                }
                let (ix, iy) = (px as usize, py as usize);
                if ix >= w || iy >= h {
                    continue;
                }
                let v = img[iy * w + ix] as f64;
                if is_white {
                    white.add(tx, ty, v);
                } else {
                    black.add(tx, ty, v);
                }
            }
        }
        let wc = white.solve();
        let bc = black.solve();
        if ((eval(&wc, 0.0, 0.0) - eval(&bc, 0.0, 0.0)) < 0.0) != fam.reversed_border {
            return None;
        }
        let tw = fam.total_width as usize;
        s.values.clear();
        s.values.resize(tw * tw, 0.0);
        for (t, &g) in self.bit_tag.iter().zip(&self.bit_grid) {
            let [px, py] = project(&hq, t[0], t[1]);
            if let Some(v) = bilinear(img, w, h, px, py) {
                let thresh = 0.5 * (eval(&bc, t[0], t[1]) + eval(&wc, t[0], t[1]));
                s.values[g] = v - thresh;
            }
        }
        sharpen(&mut s.values, &mut s.sharp, tw, sharpening);
        let (mut ws, mut wn, mut bs, mut bn) = (0.0f64, 1.0f64, 0.0f64, 1.0f64);
        s.bits.clear();
        for &g in &self.bit_grid {
            let v = s.values[g];
            if v > 0.0 {
                ws += v;
                wn += 1.0;
                s.bits.push(true);
            } else {
                bs -= v;
                bn += 1.0;
                s.bits.push(false);
            }
        }
        let (id, hamming, k) = self.lookup_bits(&s.bits)?;
        let margin = (ws / wn).min(bs / bn) as f32;
        if margin < 0.0 {
            return None;
        }
        let (c, sn) = match k {
            0 => (1.0, 0.0),
            1 => (0.0, 1.0),
            2 => (-1.0, 0.0),
            _ => (0.0, -1.0),
        };
        let r = Matrix3::new(c, -sn, 0.0, sn, c, 0.0, 0.0, 0.0, 1.0);
        Some(Decoded {
            id,
            hamming,
            decision_margin: margin,
            h: hq * r,
            rotation: r,
        })
    }
}

/// Least-squares plane `v = c0 x + c1 y + c2` (normal equations).
#[derive(Debug, Default)]
struct GrayModel {
    a: [[f64; 3]; 3],
    b: [f64; 3],
    n: usize,
}

impl GrayModel {
    fn add(&mut self, x: f64, y: f64, v: f64) {
        let r = [x, y, 1.0];
        for i in 0..3 {
            for j in 0..3 {
                self.a[i][j] += r[i] * r[j];
            }
            self.b[i] += r[i] * v;
        }
        self.n += 1;
    }

    fn solve(&self) -> [f64; 3] {
        if self.n == 0 {
            return [0.0; 3];
        }
        let mut m = [[0.0; 4]; 3];
        for i in 0..3 {
            m[i][..3].copy_from_slice(&self.a[i]);
            m[i][3] = self.b[i];
        }
        for col in 0..3 {
            let piv = (col..3)
                .max_by(|&r, &s| m[r][col].abs().total_cmp(&m[s][col].abs()))
                .unwrap_or(col);
            if m[piv][col].abs() < 1e-9 {
                // Degenerate sample layout: fall back to the mean level.
                return [0.0, 0.0, self.b[2] / self.n as f64];
            }
            m.swap(col, piv);
            for r in 0..3 {
                if r != col {
                    let f = m[r][col] / m[col][col];
                    for c in col..4 {
                        m[r][c] -= f * m[col][c];
                    }
                }
            }
        }
        [m[0][3] / m[0][0], m[1][3] / m[1][1], m[2][3] / m[2][2]]
    }
}

#[inline]
fn eval(c: &[f64; 3], x: f64, y: f64) -> f64 {
    c[0] * x + c[1] * y + c[2]
}

/// Bilinear sample with pixel centres at `+0.5`; `None` when a tap is outside.
#[inline]
pub(crate) fn bilinear(img: &[u8], w: usize, h: usize, px: f64, py: f64) -> Option<f64> {
    let fx = px - 0.5;
    let fy = py - 0.5;
    if !(fx >= 0.0 && fy >= 0.0) {
        return None;
    }
    let (x1, y1) = (fx.floor() as usize, fy.floor() as usize);
    let (x2, y2) = (fx.ceil() as usize, fy.ceil() as usize);
    if x2 >= w || y2 >= h {
        return None;
    }
    let (ax, ay) = (fx - x1 as f64, fy - y1 as f64);
    let p = |x: usize, y: usize| img[y * w + x] as f64;
    Some(
        p(x1, y1) * (1.0 - ax) * (1.0 - ay)
            + p(x2, y1) * ax * (1.0 - ay)
            + p(x1, y2) * (1.0 - ax) * ay
            + p(x2, y2) * ax * ay,
    )
}

fn sharpen(values: &mut [f64], tmp: &mut Vec<f64>, n: usize, s: f64) {
    tmp.clear();
    tmp.resize(n * n, 0.0);
    for y in 0..n {
        for x in 0..n {
            let mut acc = 4.0 * values[y * n + x];
            if x > 0 {
                acc -= values[y * n + x - 1];
            }
            if x + 1 < n {
                acc -= values[y * n + x + 1];
            }
            if y > 0 {
                acc -= values[(y - 1) * n + x];
            }
            if y + 1 < n {
                acc -= values[(y + 1) * n + x];
            }
            tmp[y * n + x] = acc;
        }
    }
    for (v, t) in values.iter_mut().zip(tmp.iter()) {
        *v += s * t;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tagnav_core::TagFamilyKind;

    #[test]
    fn index_finds_codes_within_the_distance_and_no_further() {
        for kind in TagFamilyKind::ALL {
            let fam = kind.family();
            let idx = CodeIndex::new(fam.codes, fam.nbits, 2);
            for (id, &c) in fam.codes.iter().enumerate().step_by(97) {
                assert_eq!(idx.lookup(c), Some((id as u32, 0)));
                let flip2 = c ^ 1 ^ (1 << (fam.nbits - 1));
                assert_eq!(idx.lookup(flip2), Some((id as u32, 2)), "{kind}");
                if fam.min_hamming > 6 {
                    assert_eq!(idx.lookup(flip2 ^ 0b100), None);
                }
            }
        }
        let big = TagFamilyKind::TagStandard52h13.family();
        let idx = CodeIndex::new(big.codes, big.nbits, 2);
        assert!(idx.memory_bytes() < 4_000_000, "{}", idx.memory_bytes());
    }

    #[test]
    fn rotations_permute_back_to_the_code() {
        for kind in TagFamilyKind::ALL {
            let fam = kind.family();
            let dec = FamilyDecoder::new(fam, 0);
            let code = fam.codes[3];
            let n = fam.nbits as usize;
            let bits: Vec<bool> = (0..n).map(|i| (code >> (n - 1 - i)) & 1 == 1).collect();
            for k in 0..4 {
                let Some(perm) = &dec.perm[k] else {
                    panic!("{kind} layout not rotation symmetric")
                };
                // Observed bits of a tag turned by k: observed[perm[i]] = bits[i].
                let mut obs = vec![false; n];
                for i in 0..n {
                    obs[perm[i] as usize] = bits[i];
                }
                assert_eq!(dec.lookup_bits(&obs), Some((3, 0, k)), "{kind} k={k}");
            }
        }
    }
}
