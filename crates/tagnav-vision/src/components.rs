//! Connected components of the thresholded image (AprilTag 2, section III-B).
//!
//! Black pixels are joined to their 4-neighbours of the same colour, white pixels to their
//! 8-neighbours (so that a black region and the white region around it cannot cross), and
//! unknown pixels (127) belong to no component. Components are found with a union-find
//! forest over horizontal runs rather than pixels: each row is cut into maximal runs of one
//! colour, and run `r` on row `y` is united with run `q` on row `y-1` of the same colour
//! when their column ranges `[x0, x1)` overlap (black: `q.x0 < r.x1 && r.x0 < q.x1`) or
//! touch diagonally (white: `q.x0 <= r.x1 && r.x0 <= q.x1`). Union by size, path halving;
//! the size of a component is its pixel count.

use crate::threshold::UNKNOWN;

/// Sentinel label: unknown pixel or component too small.
pub const NO_LABEL: u32 = u32::MAX;

/// A maximal horizontal run of one colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Run {
    /// First column.
    pub x0: u32,
    /// One past the last column.
    pub x1: u32,
    /// Colour (0 or 255).
    pub value: u8,
}

/// The components of one image; buffers are reused between frames.
#[derive(Debug, Default)]
pub struct Components {
    /// All runs, row by row.
    pub runs: Vec<Run>,
    /// `row_start[y]..row_start[y+1]` are the runs of row `y`.
    pub row_start: Vec<u32>,
    parent: Vec<u32>,
    size: Vec<u32>,
    /// Dense label of each run's component (after [`Components::assign_labels`]).
    run_label: Vec<u32>,
    root_label: Vec<u32>,
    /// Extra row bands for the parallel build.
    bands: Vec<Components>,
}

impl Components {
    /// Finds the components of `t` (`w` x `h`, values 0 / 127 / 255). With a pool, row
    /// bands find their runs and join them in parallel; the bands are then concatenated
    /// and the row pairs across band borders joined (same components as one thread).
    pub fn build(&mut self, t: &[u8], w: usize, h: usize, pool: Option<&rayon::ThreadPool>) {
        let nb = pool.map_or(1, |p| p.current_num_threads().min(h / 64).max(1));
        let Some(pool) = pool.filter(|_| nb > 1) else {
            self.build_rows(t, w, 0, h);
            return;
        };
        let split = |k: usize| h * k / nb;
        let mut bands = std::mem::take(&mut self.bands);
        bands.resize_with(nb - 1, Components::default);
        pool.install(|| {
            use rayon::prelude::*;
            rayon::join(
                || self.build_rows(t, w, 0, split(1)),
                || {
                    bands
                        .par_iter_mut()
                        .enumerate()
                        .for_each(|(k, b)| b.build_rows(t, w, split(k + 1), split(k + 2)))
                },
            )
        });
        for b in &bands {
            let off = self.runs.len() as u32;
            self.runs.extend_from_slice(&b.runs);
            self.row_start.pop();
            self.row_start.extend(b.row_start.iter().map(|&r| r + off));
            self.parent.extend(b.parent.iter().map(|&p| p + off));
            self.size.extend_from_slice(&b.size);
        }
        for k in 1..nb {
            self.union_rows(split(k));
        }
        self.bands = bands;
    }

    /// Runs and components of rows `y0..y1` alone (row indices from 0).
    fn build_rows(&mut self, t: &[u8], w: usize, y0: usize, y1: usize) {
        self.runs.clear();
        self.row_start.clear();
        for y in y0..y1 {
            self.row_start.push(self.runs.len() as u32);
            let row = &t[y * w..(y + 1) * w];
            // Run ends are where a pixel differs from its right neighbour: found eight at a
            // time as the non-zero bytes of `row[x..x+8] ^ row[x+1..x+9]`.
            let mut start = 0usize;
            let mut x = 0usize;
            while x + 9 <= w {
                let diff = crate::clusters::load8(row, x) ^ crate::clusters::load8(row, x + 1);
                if diff != 0 {
                    const LOW7: u64 = 0x7f7f_7f7f_7f7f_7f7f;
                    let mut ends = (diff | ((diff & LOW7) + LOW7)) & !LOW7;
                    while ends != 0 {
                        let k = ends.trailing_zeros() as usize / 8;
                        let end = x + k + 1;
                        self.push_run(row, start, end);
                        start = end;
                        ends &= ends - 1;
                    }
                }
                x += 8;
            }
            while x + 1 < w {
                if row[x] != row[x + 1] {
                    self.push_run(row, start, x + 1);
                    start = x + 1;
                }
                x += 1;
            }
            self.push_run(row, start, w);
        }
        self.row_start.push(self.runs.len() as u32);
        let n = self.runs.len();
        self.parent.clear();
        self.parent.extend(0..n as u32);
        self.size.clear();
        self.size.extend(self.runs.iter().map(|r| r.x1 - r.x0));
        for y in 1..y1 - y0 {
            self.union_rows(y);
        }
    }

    /// Joins the touching same-colour runs of rows `y - 1` and `y`.
    fn union_rows(&mut self, y: usize) {
        let runs = &self.runs[..];
        let rs = &self.row_start[..];
        let (parent, size) = (&mut self.parent[..], &mut self.size[..]);
        let (a0, a1) = (rs[y - 1] as usize, rs[y] as usize);
        let (b0, b1) = (a1, rs[y + 1] as usize);
        let above = &runs[a0..a1];
        let mut i = 0;
        for (j, r) in runs[b0..b1].iter().enumerate() {
            // Runs above ending left of r cannot touch r or any later run of this row.
            while i < above.len() && above[i].x1 < r.x0 {
                i += 1;
            }
            // Black runs must overlap, white ones may also touch diagonally: q touches r
            // when `q.x0 < r.x1 + white && r.x0 < q.x1 + white`.
            let white = (r.value != 0) as u32;
            let (lo, hi) = (r.x0, r.x1 + white);
            // Root of r's component, found when first needed and kept up to date.
            let mut root = NO_LABEL;
            for (k, q) in above[i..].iter().enumerate() {
                if q.x0 >= hi {
                    break;
                }
                if q.value == r.value && lo < q.x1 + white {
                    if root == NO_LABEL {
                        root = find(parent, (b0 + j) as u32);
                    }
                    let rq = find(parent, (a0 + i + k) as u32);
                    root = link(parent, size, rq, root);
                }
            }
        }
    }

    #[inline]
    fn push_run(&mut self, row: &[u8], x0: usize, x1: usize) {
        let Some(&v) = row.get(x0) else { return };
        if v != UNKNOWN && x0 < x1 {
            self.runs.push(Run {
                x0: x0 as u32,
                x1: x1 as u32,
                value: v,
            });
        }
    }

    /// The representative of run `r`'s component.
    #[inline]
    pub fn find(&mut self, r: u32) -> u32 {
        find(&mut self.parent, r)
    }

    /// Pixel count of the component with representative `root`.
    #[inline]
    pub fn size_of_root(&self, root: u32) -> u32 {
        self.size[root as usize]
    }

    /// Numbers the components of at least `min_size` pixels densely (0, 1, ...) in order
    /// of first appearance; smaller ones get [`NO_LABEL`]. Returns the number of labels.
    pub fn assign_labels(&mut self, min_size: u32) -> usize {
        let n = self.runs.len();
        self.root_label.clear();
        self.root_label.resize(n, NO_LABEL);
        self.run_label.clear();
        let mut next = 0u32;
        for r in 0..n as u32 {
            let root = self.find(r);
            let label = if self.size[root as usize] >= min_size {
                let l = &mut self.root_label[root as usize];
                if *l == NO_LABEL {
                    *l = next;
                    next += 1;
                }
                *l
            } else {
                NO_LABEL
            };
            self.run_label.push(label);
        }
        next as usize
    }

    /// Writes the dense label (see [`Components::assign_labels`]) of every pixel of row
    /// `y` into `labels` (`w` entries or more; any past `w` are set to [`NO_LABEL`]),
    /// [`NO_LABEL`] for unknown pixels and small components. Runs and gaps are written
    /// eight labels at a time where the slice allows (short runs are the common case), so
    /// [`LABEL_ROW_PAD`] spare entries make the row end fast too.
    pub fn label_row(&self, y: usize, labels: &mut [u32]) {
        let (r0, r1) = (self.row_start[y] as usize, self.row_start[y + 1] as usize);
        let runs = &self.runs[r0..r1];
        let run_label = &self.run_label[r0..r1];
        let mut x = 0usize;
        for (run, &l) in runs.iter().zip(run_label) {
            let (a, b) = (run.x0 as usize, run.x1 as usize);
            fill_wide(labels, x, a, NO_LABEL);
            fill_wide(labels, a, b, l);
            x = b;
        }
        let n = labels.len();
        fill_wide(labels, x, n, NO_LABEL);
    }
}

/// Spare entries after the `w` labels of a row that let [`Components::label_row`] write
/// eight at a time.
pub const LABEL_ROW_PAD: usize = 8;

/// Sets `labels[a..b]` to `l`; may also write `labels[b..a + 8]` (which the next run or
/// gap of the row then overwrites).
#[inline(always)]
fn fill_wide(labels: &mut [u32], a: usize, b: usize, l: u32) {
    if a >= b {
        return;
    }
    match labels.get_mut(a..a + 8) {
        Some(head) => {
            head.copy_from_slice(&[l; 8]);
            if b > a + 8 {
                labels[a + 8..b].fill(l);
            }
        }
        None => labels[a..b].fill(l),
    }
}

#[inline]
fn find(parent: &mut [u32], mut r: u32) -> u32 {
    while parent[r as usize] != r {
        let g = parent[parent[r as usize] as usize];
        parent[r as usize] = g;
        r = g;
    }
    r
}

/// Joins the components with roots `ra` and `rb` (union by size); returns the new root.
#[inline]
fn link(parent: &mut [u32], size: &mut [u32], ra: u32, rb: u32) -> u32 {
    if ra == rb {
        return ra;
    }
    let (big, small) = if size[ra as usize] >= size[rb as usize] {
        (ra, rb)
    } else {
        (rb, ra)
    };
    parent[small as usize] = big;
    size[big as usize] += size[small as usize];
    big
}

#[cfg(test)]
mod tests {
    use super::*;

    fn label_image(t: &[u8], w: usize, h: usize) -> Vec<u32> {
        let mut c = Components::default();
        c.build(t, w, h, None);
        c.assign_labels(1);
        let mut out = vec![0; w * h];
        for y in 0..h {
            c.label_row(y, &mut out[y * w..(y + 1) * w]);
        }
        out
    }

    #[test]
    fn parallel_bands_give_the_same_components() {
        let mut rng = tagnav_core::Rng::new(11);
        let (w, h) = (97, 301);
        // Blobs: coarse random cells with some unknown pixels.
        let cells: Vec<u8> = (0..400)
            .map(|_| [0u8, 255, 255, 0, 127][(rng.next_u64() % 5) as usize])
            .collect();
        let t: Vec<u8> = (0..w * h)
            .map(|i| cells[((i % w) / 5) % 20 + 20 * (((i / w) / 7) % 20)])
            .collect();
        let one = label_image(&t, w, h);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        let mut c = Components::default();
        c.build(&t, w, h, Some(&pool));
        c.assign_labels(1);
        let mut par = vec![0; w * h];
        for y in 0..h {
            c.label_row(y, &mut par[y * w..(y + 1) * w]);
        }
        // Dense labels are numbered by first appearance, so equal partitions mean equal labels.
        assert_eq!(one, par);
    }

    #[test]
    fn black_is_4_connected_white_is_8_connected() {
        // A diagonal checkerboard pair: black touches only diagonally, white too.
        #[rustfmt::skip]
        let t = [
            0, 255,
            255, 0,
        ];
        let l = label_image(&t, 2, 2);
        assert_ne!(l[0], l[3], "black diagonal must not connect");
        assert_eq!(l[1], l[2], "white diagonal must connect");
    }

    #[test]
    fn matches_a_pixel_flood_fill_on_random_images() {
        let mut rng = tagnav_core::Rng::new(7);
        for _ in 0..50 {
            let (w, h) = (
                1 + (rng.next_u64() % 12) as usize,
                1 + (rng.next_u64() % 12) as usize,
            );
            let t: Vec<u8> = (0..w * h)
                .map(|_| [0u8, 127, 255][(rng.next_u64() % 3) as usize])
                .collect();
            let l = label_image(&t, w, h);
            // Reference: pixel flood fill.
            let mut comp = vec![usize::MAX; w * h];
            let mut n = 0;
            for s in 0..w * h {
                if t[s] == 127 || comp[s] != usize::MAX {
                    continue;
                }
                let mut stack = vec![s];
                comp[s] = n;
                while let Some(p) = stack.pop() {
                    let (x, y) = ((p % w) as i64, (p / w) as i64);
                    for dy in -1i64..=1 {
                        for dx in -1i64..=1 {
                            if (dx, dy) == (0, 0) || (t[p] == 0 && dx != 0 && dy != 0) {
                                continue;
                            }
                            let (nx, ny) = (x + dx, y + dy);
                            if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                                continue;
                            }
                            let q = ny as usize * w + nx as usize;
                            if t[q] == t[p] && comp[q] == usize::MAX {
                                comp[q] = n;
                                stack.push(q);
                            }
                        }
                    }
                }
                n += 1;
            }
            for a in 0..w * h {
                for b in 0..w * h {
                    if t[a] != 127 && t[b] != 127 {
                        assert_eq!(comp[a] == comp[b], l[a] == l[b], "{w}x{h} {t:?}");
                    }
                }
            }
        }
    }
}
