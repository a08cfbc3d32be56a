//! Level columns: the shortcut for a level camera without distortion.
//!
//! For such a camera (its y axis straight down) every pixel of an image column shares the
//! horizontal part `(d_x, d_y)` of its ray, so the 2D cast, the distance along each face met
//! and its grazing angle are computed once per column ([`LevelColumn`]), and only `D_z` (a
//! function of the row, [`LevelRow`]) varies. A pixel's face hit `k` is then the first with
//! `0 <= c_z + t_k D_z <= height_k`, unless the floor (`t = -c_z / D_z`) is nearer.
//!
//! With `dn = |D|`, a footprint `t dn pix / cos` and `cos = max(n_d / dn, 0.05)` (`n_d` the
//! cosine numerator) is `t dn^2 pix / n_d` whenever `n_d^2 >= 0.05^2 dn^2`: no square root
//! per pixel.
//!
//! Per frame, [`LevelTables`] holds each column's [`LevelColumn`] (and those of the edge
//! supersampling's sub-columns) and the tags whose pixel box spans the column's centre.

use super::shade::{Hits, Sample, MAX_HITS};
use super::surface::SurfaceId;
use super::view::View;
use super::Renderer;
use nalgebra::Point3;
use rayon::prelude::*;

/// A column of a level undistorted camera: every ray of the column has the same
/// horizontal part `(dx, dy)`, so the faces it meets, where along each face and at what
/// grazing angle, are the column's; only `D_z` (a function of the row) varies.
#[derive(Clone, Copy)]
pub(super) struct LevelColumn {
    pub(super) hits: Hits,
    /// Per hit: the distance along the face (m) and `-n . (dx, dy)`.
    pub(super) along: [f64; MAX_HITS],
    pub(super) ndot: [f64; MAX_HITS],
    pub(super) dx: f64,
    pub(super) dy: f64,
    /// `dx^2 + dy^2`.
    pub(super) dxy2: f64,
    /// `1 / sqrt(dx^2 + dy^2)`.
    pub(super) inv_dxy: f64,
    /// Azimuth of the column's rays (rad), for the background.
    pub(super) azimuth: f64,
}

/// A row of a level undistorted camera: `D_z`, its square, and the floor's ray parameter.
#[derive(Clone, Copy)]
pub(super) struct LevelRow {
    pub(super) dz: f64,
    pub(super) dz2: f64,
    pub(super) floor_t: f64,
}

/// A frame's column tables of a level undistorted camera (buffers kept between frames).
#[derive(Default)]
pub(super) struct LevelTables {
    /// Per column: its centre's [`LevelColumn`].
    pub(super) cols: Vec<LevelColumn>,
    /// The same at the edge supersampling's `n` sub-columns, `w x n` (empty for `n = 1`).
    pub(super) sub_cols: Vec<LevelColumn>,
    /// Per column, flattened: the tags whose pixel box spans its centre (in index order);
    /// column `i`'s are `cands[starts[i]..starts[i + 1]]`.
    pub(super) cands: Vec<u16>,
    pub(super) starts: Vec<usize>,
}

/// The column tables of one frame, shared by the passes.
#[derive(Clone, Copy)]
pub(super) struct Columns<'a> {
    /// [`LevelTables::cols`], exactly one per image column.
    pub(super) cols: &'a [LevelColumn],
    cands: &'a [u16],
    starts: &'a [usize],
}

impl<'a> Columns<'a> {
    /// The tables of `t` (when its camera is level and undistorted).
    #[inline(always)]
    pub(super) fn new(t: &'a LevelTables) -> Self {
        Self {
            cols: &t.cols,
            cands: &t.cands,
            starts: &t.starts,
        }
    }

    /// The tags whose pixel box spans column `i`'s centre.
    #[inline(always)]
    pub(super) fn cands(&self, i: usize) -> &'a [u16] {
        &self.cands[self.starts[i]..self.starts[i + 1]]
    }

    /// Whether exactly one tag's box spans column `i`.
    #[inline(always)]
    pub(super) fn one_tag(&self, i: usize) -> bool {
        self.starts[i + 1] - self.starts[i] == 1
    }
}

impl Renderer {
    /// Fills the frame's [`LevelTables`] for a level undistorted camera (each column's
    /// centre and `n` sub-columns, the middle sub-column of an odd `n` being the centre
    /// itself; on the pool unless `POOL` is false or the renderer has one thread: each is a
    /// 2D ray cast of its own); leaves them empty for other cameras.
    #[inline(always)]
    pub(super) fn fill_level_tables<const POOL: bool>(
        &self,
        view: &View,
        n: usize,
        t: &mut LevelTables,
    ) {
        let w = self.camera.width as usize;
        let LevelTables {
            cols,
            sub_cols,
            cands,
            starts,
        } = t;
        cols.clear();
        sub_cols.clear();
        cands.clear();
        starts.clear();
        if !view.level_columns {
            return;
        }
        starts.push(0);
        let sub = 1.0 / n as f64;
        let first = self.level_column(view, 0.5);
        cols.resize(w, first);
        if n > 1 {
            sub_cols.resize(w * n, first);
        }
        let column = |(i, (centre, subs)): (usize, (&mut LevelColumn, &mut [LevelColumn]))| {
            *centre = self.level_column(view, i as f64 + 0.5);
            for (a, c) in subs.iter_mut().enumerate() {
                *c = if n % 2 == 1 && 2 * a + 1 == n {
                    *centre
                } else {
                    self.level_column(view, i as f64 + (a as f64 + 0.5) * sub)
                };
            }
        };
        if n == 1 {
            for (i, c) in cols.iter_mut().enumerate() {
                column((i, (c, &mut [])));
            }
        } else if !POOL || self.sensor.threads == 1 {
            cols.iter_mut()
                .zip(sub_cols.chunks_mut(n))
                .enumerate()
                .for_each(column);
        } else {
            cols.par_iter_mut()
                .zip(sub_cols.par_chunks_mut(n))
                .enumerate()
                .with_min_len(32)
                .for_each(column);
        }
        for i in 0..w {
            let u = i as f64 + 0.5;
            for (k, b) in view.tag_boxes.iter().enumerate() {
                if let Some((x0, _, x1, _)) = b {
                    if u >= *x0 && u <= *x1 {
                        cands.push(k as u16);
                    }
                }
            }
            starts.push(cands.len());
        }
    }

    /// [`Renderer::shade`] of a whole-pixel sample of a level undistorted camera where no
    /// tag can be hit: the same surfaces and texture footprints, from the column's shared
    /// quantities and the row's `D_z`.
    ///
    /// With `dn = |D|`, a footprint `t dn pix / cos` and `cos = max(n_d / dn, 0.05)` (`n_d`
    /// the cosine numerator) is `t dn^2 pix / n_d` whenever `n_d^2 >= 0.05^2 dn^2`: no
    /// square root per pixel.
    #[inline(always)]
    pub(super) fn shade_level(
        &self,
        c: &Point3<f64>,
        col: &LevelColumn,
        row: &LevelRow,
        scale: f64,
    ) -> Sample {
        let hits = &col.hits;
        let dz = row.dz;
        let dn2 = col.dxy2 + row.dz2;
        let pix = scale * self.inv_f.x;
        let foot = |t: f64, num: f64| {
            if num * num >= 0.0025 * dn2 {
                t * dn2 * pix / num
            } else {
                t * dn2.sqrt() * pix / 0.05
            }
        };
        for k in 0..hits.n {
            let t = hits.t[k];
            let z = c.z + t * dz;
            let face = hits.face[k] as usize;
            if z >= 0.0 && z <= self.faces[face].height {
                if t >= row.floor_t {
                    break;
                }
                return Sample {
                    id: SurfaceId::face(face),
                    radiance: self.walls[face].sample(col.along[k], z, foot(t, col.ndot[k])),
                    t,
                };
            }
        }
        if row.floor_t.is_finite() {
            let t = row.floor_t;
            let (x, y) = (c.x + t * col.dx, c.y + t * col.dy);
            return Sample {
                id: SurfaceId::FLOOR,
                radiance: self.floor.sample(
                    x - self.floor_origin.x,
                    y - self.floor_origin.y,
                    foot(t, -dz),
                ),
                t,
            };
        }
        Sample {
            id: SurfaceId::BACKGROUND,
            radiance: self.background_at(col.azimuth, dz * col.inv_dxy),
            t: f64::INFINITY,
        }
    }

    /// The surface id [`Renderer::shade_level`] finds for a column and row, unshaded.
    #[inline]
    pub(super) fn surface_level(
        &self,
        c: &Point3<f64>,
        col: &LevelColumn,
        row: &LevelRow,
    ) -> SurfaceId {
        let hits = &col.hits;
        for k in 0..hits.n {
            let t = hits.t[k];
            let z = c.z + t * row.dz;
            let face = hits.face[k] as usize;
            if z >= 0.0 && z <= self.faces[face].height {
                if t >= row.floor_t {
                    break;
                }
                return SurfaceId::face(face);
            }
        }
        if row.floor_t.is_finite() {
            SurfaceId::FLOOR
        } else {
            SurfaceId::BACKGROUND
        }
    }

    /// The [`LevelColumn`] of the rays at image column `u` of a level undistorted camera.
    pub(super) fn level_column(&self, view: &View, u: f64) -> LevelColumn {
        let d = self.ray(view, u, self.camera.cy);
        let hits = self.cast_faces(&view.c, &d);
        let mut along = [0.0; MAX_HITS];
        let mut ndot = [0.0; MAX_HITS];
        for k in 0..hits.n {
            let face = hits.face[k] as usize;
            let f = &self.faces[face];
            let dir = self.directions[face];
            let (px, py) = (view.c.x + hits.t[k] * d.x, view.c.y + hits.t[k] * d.y);
            along[k] = (px - f.a.x) * dir.x + (py - f.a.y) * dir.y;
            ndot[k] = -(f.normal.x * d.x + f.normal.y * d.y);
        }
        LevelColumn {
            hits,
            along,
            ndot,
            dx: d.x,
            dy: d.y,
            dxy2: d.x * d.x + d.y * d.y,
            inv_dxy: 1.0 / (d.x * d.x + d.y * d.y).sqrt().max(1e-9),
            azimuth: d.y.atan2(d.x),
        }
    }

    /// The [`LevelRow`] of image row `v` of a level undistorted camera.
    pub(super) fn level_row(&self, view: &View, v: f64) -> LevelRow {
        let dz = self.ray(view, self.camera.cx, v).z;
        LevelRow {
            dz,
            dz2: dz * dz,
            floor_t: if dz < 0.0 {
                -view.c.z / dz
            } else {
                f64::INFINITY
            },
        }
    }
}
