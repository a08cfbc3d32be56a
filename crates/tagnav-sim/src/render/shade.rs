//! Shading one ray of any camera: the nearest surface it meets, its textured radiance, and
//! the tags in front of it.
//!
//! Surfaces: the floor `z = 0` (at `t = -c_z / D_z` for `D_z < 0`), the vertical faces of
//! walls and obstacles (a 2D ray cast of the ray's horizontal part, then `z = c_z + t D_z`
//! must lie within the face's height), and the tags (see `tag`). The texture is sampled
//! over the footprint `t |D| pix / cos` (m), `pix` the sample's angular size (rad), `cos`
//! the grazing cosine (at least 0.05).
//!
//! This is the general path (distorted or tilted cameras, and the supersampling of such
//! cameras); a level undistorted camera shades whole pixels through `level` instead.

use super::surface::SurfaceId;
use super::view::View;
use super::Renderer;
use crate::geom::ray_segment;
use nalgebra::{Point2, Point3, Vector2, Vector3};

/// Most faces one ray keeps hits of.
pub(super) const MAX_HITS: usize = 8;

/// What a sample hit.
#[derive(Clone, Copy)]
pub(super) struct Sample {
    /// The surface hit.
    pub(super) id: SurfaceId,
    /// Radiance (before the exposure scale).
    pub(super) radiance: f64,
    /// Ray parameter (camera z depth for a ray with `D = R (x, y, 1)`), `INFINITY` for the
    /// background.
    pub(super) t: f64,
}

/// The faces one ray meets (front sides only), nearest first, at most [`MAX_HITS`].
#[derive(Clone, Copy)]
pub(super) struct Hits {
    /// Hits kept.
    pub(super) n: usize,
    /// Per hit: the ray parameter and the face index.
    pub(super) t: [f64; MAX_HITS],
    pub(super) face: [u16; MAX_HITS],
}

impl Hits {
    /// No hits.
    pub(super) fn new() -> Self {
        Self {
            n: 0,
            t: [0.0; MAX_HITS],
            face: [0; MAX_HITS],
        }
    }
    /// Keeps the hit of `face` at `t` in order (the farthest drops out when full).
    pub(super) fn insert(&mut self, t: f64, face: u16) {
        let mut k = self.n.min(MAX_HITS - 1);
        if self.n == MAX_HITS && t >= self.t[MAX_HITS - 1] {
            return;
        }
        while k > 0 && self.t[k - 1] > t {
            self.t[k] = self.t[k - 1];
            self.face[k] = self.face[k - 1];
            k -= 1;
        }
        self.t[k] = t;
        self.face[k] = face;
        self.n = (self.n + 1).min(MAX_HITS);
    }
}

/// Writes sample `s` into a pixel's radiance (times `scale`), id and depth.
#[inline(always)]
pub(super) fn store(s: Sample, scale: f32, (r, id, d): (&mut f32, &mut SurfaceId, &mut f32)) {
    *r = s.radiance as f32 * scale;
    *id = s.id;
    *d = s.t as f32;
}

impl Renderer {
    /// The faces the ray `c + t d` meets (its horizontal part's 2D cast).
    pub(super) fn cast_faces(&self, c: &Point3<f64>, d: &Vector3<f64>) -> Hits {
        let o = Point2::new(c.x, c.y);
        let d2 = Vector2::new(d.x, d.y);
        let mut hits = Hits::new();
        if d2.norm_squared() < 1e-18 {
            return hits;
        }
        for (k, f) in self.faces.iter().enumerate() {
            // Front side only: the ray must run against the free-side normal.
            if d2.dot(&f.normal) >= 0.0 {
                continue;
            }
            if let Some(t) = ray_segment(&o, &d2, &f.a, &f.b) {
                hits.insert(t, k as u16);
            }
        }
        hits
    }

    /// Shades one ray. `scale` is the sample's footprint in pixels (1 for a whole pixel).
    /// `column`: the column's shared face hits and the tags whose pixel box spans the
    /// column (level undistorted cameras), `None` to cast and test every tag.
    pub(super) fn shade(
        &self,
        view: &View,
        u: f64,
        v: f64,
        scale: f64,
        column: Option<(&Hits, &[u16])>,
    ) -> Sample {
        let c = view.c;
        let d = self.ray(view, u, v);
        let own;
        let (hits, cands) = match column {
            Some((h, c)) => (Some(h), Some(c)),
            None => (None, None),
        };
        let hits = match hits {
            Some(h) => h,
            None => {
                own = self.cast_faces(&c, &d);
                &own
            }
        };
        // Nearest surface among faces and floor.
        let mut best = Sample {
            id: SurfaceId::BACKGROUND,
            radiance: 0.0,
            t: f64::INFINITY,
        };
        let mut face_hit = None;
        for k in 0..hits.n {
            let t = hits.t[k];
            let z = c.z + t * d.z;
            if z >= 0.0 && z <= self.faces[hits.face[k] as usize].height {
                face_hit = Some((t, hits.face[k] as usize));
                break;
            }
        }
        let floor_t = if d.z < 0.0 { -c.z / d.z } else { f64::INFINITY };
        let dn = d.norm();
        let pix = scale * self.inv_f.x;
        if let Some((t, k)) = face_hit {
            if t < floor_t {
                best = Sample {
                    id: SurfaceId::face(k),
                    radiance: 0.0,
                    t,
                };
            }
        }
        if best.id == SurfaceId::BACKGROUND && floor_t.is_finite() {
            best = Sample {
                id: SurfaceId::FLOOR,
                radiance: 0.0,
                t: floor_t,
            };
        }
        // Base radiance of the surface.
        let s = &best;
        best.radiance = match s.id {
            SurfaceId::BACKGROUND => self.background(&d),
            SurfaceId::FLOOR => {
                let p = c + d * s.t;
                let cos = (-d.z / dn).max(0.05);
                let foot = s.t * dn * pix / cos;
                self.floor
                    .sample(p.x - self.floor_origin.x, p.y - self.floor_origin.y, foot)
            }
            _ => {
                let f = &self.faces[s.id.face_index()];
                let p = c + d * s.t;
                let cos = (-(f.normal.x * d.x + f.normal.y * d.y) / dn).max(0.05);
                let foot = s.t * dn * pix / cos;
                let dir = self.directions[s.id.face_index()];
                let along = (p.x - f.a.x) * dir.x + (p.y - f.a.y) * dir.y;
                self.walls[s.id.face_index()].sample(along, p.z, foot)
            }
        };
        // Tags in front of (or on) the surface.
        self.tag_over(view, u, v, scale, dn, cands.unwrap_or(&self.all_tags), best)
    }
}
