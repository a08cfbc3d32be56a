//! An occupancy grid built from the laser as the robot goes (no prior map), and a grid
//! search on it.
//!
//! Cells hold log-odds of being occupied; each scan marks the cells its beams cross as
//! freer and the cells they end in as more occupied (the standard inverse sensor model).
//! Unknown cells count as free, so paths are optimistic and the robot explores. Planning
//! runs A* (8-connected, octile heuristic) over cells whose distance to the nearest occupied
//! cell exceeds a hard radius, with a cost rising toward obstacles inside a soft radius so
//! paths keep clear where there is room.

use nalgebra::Point2;
use std::cmp::Ordering;
use std::collections::BinaryHeap;
use tagnav_core::Se2;

/// Log-odds added to a cell a beam ends in.
const LOG_ODDS_HIT: f32 = 0.9;
/// Log-odds added to a cell a beam crosses. Small against a hit: beams grazing a face
/// cross the cells holding it many times per scan and must not erase it.
const LOG_ODDS_MISS: f32 = -0.12;
/// Log-odds clamp (keeps cells able to change their mind within a few scans).
const LOG_ODDS_CLAMP: f32 = 4.0;
/// Log-odds above which a cell is an obstacle.
const LOG_ODDS_OCCUPIED: f32 = 0.6;

/// A square occupancy grid in the map frame.
#[derive(Debug, Clone)]
pub struct OccupancyGrid {
    resolution: f64,
    origin: Point2<f64>,
    size: usize,
    log_odds: Vec<f32>,
    /// The last laser hit that fell in each cell (map frame), NaN if none.
    hit: Vec<[f32; 2]>,
    /// Distance (cells) to the nearest occupied cell, capped; rebuilt by `update_distances`.
    distance: Vec<f32>,
    distance_cap: f32,
    dirty: bool,
}

/// A cell index `(ix, iy)`.
pub type Cell = (usize, usize);

impl OccupancyGrid {
    /// An all-unknown grid of `size` x `size` cells of `resolution` metres centred on
    /// `center`.
    pub fn new(center: Point2<f64>, size: usize, resolution: f64) -> Self {
        let half = 0.5 * size as f64 * resolution;
        Self {
            resolution,
            origin: Point2::new(center.x - half, center.y - half),
            size,
            log_odds: vec![0.0; size * size],
            hit: vec![[f32::NAN; 2]; size * size],
            distance: vec![f32::INFINITY; size * size],
            distance_cap: 0.0,
            dirty: true,
        }
    }

    /// Cell edge (m).
    pub fn resolution(&self) -> f64 {
        self.resolution
    }

    /// Cells per side.
    pub fn size(&self) -> usize {
        self.size
    }

    /// The cell holding a map point, if inside the grid.
    pub fn cell(&self, p: Point2<f64>) -> Option<Cell> {
        let fx = (p.x - self.origin.x) / self.resolution;
        let fy = (p.y - self.origin.y) / self.resolution;
        if fx.is_finite() && fy.is_finite() && fx >= 0.0 && fy >= 0.0 {
            let (ix, iy) = (fx as usize, fy as usize);
            if ix < self.size && iy < self.size {
                return Some((ix, iy));
            }
        }
        None
    }

    /// The centre of a cell in the map frame.
    pub fn center(&self, c: Cell) -> Point2<f64> {
        Point2::new(
            self.origin.x + (c.0 as f64 + 0.5) * self.resolution,
            self.origin.y + (c.1 as f64 + 0.5) * self.resolution,
        )
    }

    fn index(&self, c: Cell) -> usize {
        c.1 * self.size + c.0
    }

    /// Whether a cell is believed occupied.
    pub fn is_occupied(&self, c: Cell) -> bool {
        self.log_odds[self.index(c)] > LOG_ODDS_OCCUPIED
    }

    /// Centres of the occupied cells within `radius` metres of `p`.
    pub fn occupied_near(&self, p: Point2<f64>, radius: f64) -> Vec<Point2<f64>> {
        let mut out = Vec::new();
        let r = (radius / self.resolution).ceil() as i64 + 1;
        let Some(c) = self.cell(p) else {
            return out;
        };
        for (_, cc) in self.square_around(c, r) {
            if self.is_occupied(cc) {
                let h = self.hit[self.index(cc)];
                let q = if h[0].is_nan() {
                    self.center(cc)
                } else {
                    Point2::new(f64::from(h[0]), f64::from(h[1]))
                };
                if (q - p).norm() <= radius {
                    out.push(q);
                }
            }
        }
        out
    }

    /// The cells of the grid within `r` cells of `c` along each axis (a square, clipped to
    /// the grid), row by row, each with its squared offset `dx^2 + dy^2` (cells).
    fn square_around(&self, c: Cell, r: i64) -> impl Iterator<Item = (i64, Cell)> + '_ {
        (-r..=r).flat_map(move |dy| {
            (-r..=r).filter_map(move |dx| {
                let (x, y) = (c.0 as i64 + dx, c.1 as i64 + dy);
                let inside = x >= 0 && y >= 0 && x < self.size as i64 && y < self.size as i64;
                inside.then_some((dx * dx + dy * dy, (x as usize, y as usize)))
            })
        })
    }

    /// Marks a map point occupied outright (for tests and for known maps).
    pub fn mark_occupied(&mut self, p: Point2<f64>) {
        if let Some(c) = self.cell(p) {
            let i = self.index(c);
            self.log_odds[i] = LOG_ODDS_CLAMP;
            self.dirty = true;
        }
    }

    /// Folds one scan in. `points_base` are the hit points in the base frame; `no_hit` are
    /// the directions (rad, base frame) of beams that returned nothing, cleared up to
    /// `free_range` metres.
    pub fn integrate(
        &mut self,
        map_from_base: &Se2,
        points_base: &[Point2<f64>],
        no_hit: &[f64],
        free_range: f64,
    ) {
        let o = Point2::new(map_from_base.x, map_from_base.y);
        for p in points_base {
            let q = map_from_base.transform_point(p);
            self.ray(o, q, true);
        }
        for a in no_hit {
            let d = a + map_from_base.theta;
            let q = Point2::new(o.x + free_range * d.cos(), o.y + free_range * d.sin());
            self.ray(o, q, false);
        }
        self.dirty = true;
    }

    /// Walks the cells from `a` to `b` (Amanatides-Woo), lowering each crossed cell's
    /// log-odds and raising the end cell's when `hit`.
    fn ray(&mut self, a: Point2<f64>, b: Point2<f64>, hit: bool) {
        let res = self.resolution;
        let (mut x, mut y) = ((a.x - self.origin.x) / res, (a.y - self.origin.y) / res);
        let (ex, ey) = ((b.x - self.origin.x) / res, (b.y - self.origin.y) / res);
        if !(x.is_finite() && y.is_finite() && ex.is_finite() && ey.is_finite()) {
            return;
        }
        let n = self.size as f64;
        let (dx, dy) = (ex - x, ey - y);
        let len = (dx * dx + dy * dy).sqrt();
        if len < 1e-9 {
            return;
        }
        let end = (ex.floor(), ey.floor());
        let step_x = if dx > 0.0 { 1.0 } else { -1.0 };
        let step_y = if dy > 0.0 { 1.0 } else { -1.0 };
        let mut cx = x.floor();
        let mut cy = y.floor();
        let t_dx = if dx.abs() > 1e-12 {
            (1.0 / dx).abs()
        } else {
            f64::INFINITY
        };
        let t_dy = if dy.abs() > 1e-12 {
            (1.0 / dy).abs()
        } else {
            f64::INFINITY
        };
        let mut t_x = if dx > 0.0 {
            (cx + 1.0 - x) * t_dx
        } else {
            (x - cx) * t_dx
        };
        let mut t_y = if dy > 0.0 {
            (cy + 1.0 - y) * t_dy
        } else {
            (y - cy) * t_dy
        };
        let max_steps = (dx.abs() + dy.abs()) as usize + 2;
        for _ in 0..max_steps {
            if (cx, cy) == end {
                break;
            }
            if cx >= 0.0 && cy >= 0.0 && cx < n && cy < n {
                let i = cy as usize * self.size + cx as usize;
                self.log_odds[i] = (self.log_odds[i] + LOG_ODDS_MISS).max(-LOG_ODDS_CLAMP);
            }
            if t_x < t_y {
                cx += step_x;
                t_x += t_dx;
            } else {
                cy += step_y;
                t_y += t_dy;
            }
        }
        x = end.0;
        y = end.1;
        if x >= 0.0 && y >= 0.0 && x < n && y < n {
            let i = y as usize * self.size + x as usize;
            let delta = if hit { LOG_ODDS_HIT } else { LOG_ODDS_MISS };
            self.log_odds[i] = (self.log_odds[i] + delta).clamp(-LOG_ODDS_CLAMP, LOG_ODDS_CLAMP);
            if hit {
                self.hit[i] = [b.x as f32, b.y as f32];
            }
        }
    }

    /// Rebuilds the distance field (cells to the nearest occupied cell, up to `cap_m`
    /// metres) if the grid changed. A two-pass chamfer transform (weights 1 and sqrt 2).
    pub fn update_distances(&mut self, cap_m: f64) {
        let cap = (cap_m / self.resolution) as f32 + 1.0;
        if !self.dirty && (cap - self.distance_cap).abs() < 1e-6 {
            return;
        }
        let n = self.size;
        for i in 0..n * n {
            self.distance[i] = if self.log_odds[i] > LOG_ODDS_OCCUPIED {
                0.0
            } else {
                cap
            };
        }
        let d2 = std::f32::consts::SQRT_2;
        for y in 0..n {
            for x in 0..n {
                let i = y * n + x;
                let mut d = self.distance[i];
                if d == 0.0 {
                    continue;
                }
                if x > 0 {
                    d = d.min(self.distance[i - 1] + 1.0);
                }
                if y > 0 {
                    d = d.min(self.distance[i - n] + 1.0);
                    if x > 0 {
                        d = d.min(self.distance[i - n - 1] + d2);
                    }
                    if x + 1 < n {
                        d = d.min(self.distance[i - n + 1] + d2);
                    }
                }
                self.distance[i] = d;
            }
        }
        for y in (0..n).rev() {
            for x in (0..n).rev() {
                let i = y * n + x;
                let mut d = self.distance[i];
                if d == 0.0 {
                    continue;
                }
                if x + 1 < n {
                    d = d.min(self.distance[i + 1] + 1.0);
                }
                if y + 1 < n {
                    d = d.min(self.distance[i + n] + 1.0);
                    if x + 1 < n {
                        d = d.min(self.distance[i + n + 1] + d2);
                    }
                    if x > 0 {
                        d = d.min(self.distance[i + n - 1] + d2);
                    }
                }
                self.distance[i] = d.min(cap);
            }
        }
        self.distance_cap = cap;
        self.dirty = false;
    }

    /// Distance (m) from a cell's centre to the nearest occupied cell (capped; call
    /// `update_distances` first).
    pub fn clearance(&self, c: Cell) -> f64 {
        f64::from(self.distance[self.index(c)]) * self.resolution
    }

    /// Whether the straight segment between two map points keeps at least `hard_m` from
    /// occupied cells (sampled every half cell).
    pub fn segment_clear(&self, a: Point2<f64>, b: Point2<f64>, hard_m: f64) -> bool {
        self.segment_clear_from(a, b, hard_m, 0.0)
    }

    /// As [`Self::segment_clear`], ignoring the first `skip_m` metres from `a` (the robot's
    /// own neighbourhood, which the local planner checks itself).
    pub fn segment_clear_from(
        &self,
        a: Point2<f64>,
        b: Point2<f64>,
        hard_m: f64,
        skip_m: f64,
    ) -> bool {
        let len = (b - a).norm();
        let steps = (len / (0.5 * self.resolution)).ceil().max(1.0) as usize;
        for k in 0..=steps {
            if len * (k as f64 / steps as f64) < skip_m {
                continue;
            }
            let p = a + (b - a) * (k as f64 / steps as f64);
            match self.cell(p) {
                Some(c) if self.clearance(c) >= hard_m => {}
                Some(_) => return false,
                None => {}
            }
        }
        true
    }

    /// A* from `start` to `goal` (map points). Cells closer than `hard_m` to an obstacle
    /// are forbidden (the start's and goal's are relaxed to their nearest allowed cell);
    /// inside `soft_m` the step cost grows by up to `soft_weight` times. Returns the path
    /// as cell centres from start to goal and its length (m), or `None` when the goal is
    /// cut off.
    pub fn plan(
        &mut self,
        start: Point2<f64>,
        goal: Point2<f64>,
        hard_m: f64,
        soft_m: f64,
        soft_weight: f64,
    ) -> Option<(Vec<Point2<f64>>, f64)> {
        self.update_distances(soft_m.max(hard_m) + self.resolution);
        let hard = hard_m / self.resolution;
        let s = self.nearest_allowed(self.cell(start)?, hard)?;
        let g = self.nearest_allowed(self.cell(goal)?, hard)?;
        let n = self.size;
        let mut cost = vec![f64::INFINITY; n * n];
        let mut parent = vec![usize::MAX; n * n];
        let mut closed = vec![false; n * n];
        let h = |c: Cell| -> f64 {
            let dx = (c.0 as f64 - g.0 as f64).abs();
            let dy = (c.1 as f64 - g.1 as f64).abs();
            dx.max(dy) + (std::f64::consts::SQRT_2 - 1.0) * dx.min(dy)
        };
        let si = self.index(s);
        let gi = self.index(g);
        cost[si] = 0.0;
        let mut open = BinaryHeap::new();
        open.push(Node { f: h(s), i: si });
        let soft = soft_m / self.resolution;
        while let Some(Node { i, .. }) = open.pop() {
            if closed[i] {
                continue;
            }
            closed[i] = true;
            if i == gi {
                break;
            }
            let (x, y) = ((i % n) as i64, (i / n) as i64);
            for (ddx, ddy, step) in NEIGHBOURS {
                let (nx, ny) = (x + ddx, y + ddy);
                if nx < 0 || ny < 0 || nx >= n as i64 || ny >= n as i64 {
                    continue;
                }
                let j = ny as usize * n + nx as usize;
                if closed[j] {
                    continue;
                }
                let d = f64::from(self.distance[j]);
                if d < hard && j != gi {
                    continue;
                }
                let penalty = if d < soft && soft > hard {
                    let t = ((soft - d) / (soft - hard)).clamp(0.0, 1.0);
                    soft_weight * t * t
                } else {
                    0.0
                };
                let c = cost[i] + step * (1.0 + penalty);
                if c < cost[j] {
                    cost[j] = c;
                    parent[j] = i;
                    open.push(Node {
                        f: c + h(((j % n), (j / n))),
                        i: j,
                    });
                }
            }
        }
        if !cost[gi].is_finite() {
            return None;
        }
        let mut cells = vec![gi];
        let mut i = gi;
        while i != si {
            i = parent[i];
            if i == usize::MAX {
                return None;
            }
            cells.push(i);
        }
        cells.reverse();
        let mut path: Vec<Point2<f64>> =
            cells.iter().map(|&i| self.center((i % n, i / n))).collect();
        if let Some(first) = path.first_mut() {
            *first = start;
        }
        if let Some(last) = path.last_mut() {
            if (goal - *last).norm() < 2.0 * self.resolution {
                *last = goal;
            }
        }
        let len = path.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
        Some((path, len))
    }

    /// The cell nearest `c` (breadth-first, up to 1 m away) whose clearance is at least
    /// `hard` cells.
    fn nearest_allowed(&self, c: Cell, hard: f64) -> Option<Cell> {
        if f64::from(self.distance[self.index(c)]) >= hard {
            return Some(c);
        }
        let reach = (1.0 / self.resolution) as i64;
        let mut best: Option<(i64, Cell)> = None;
        for (d2, cc) in self.square_around(c, reach) {
            if f64::from(self.distance[self.index(cc)]) >= hard && best.is_none_or(|(b, _)| d2 < b)
            {
                best = Some((d2, cc));
            }
        }
        best.map(|(_, c)| c)
    }
}

const NEIGHBOURS: [(i64, i64, f64); 8] = [
    (1, 0, 1.0),
    (-1, 0, 1.0),
    (0, 1, 1.0),
    (0, -1, 1.0),
    (1, 1, std::f64::consts::SQRT_2),
    (1, -1, std::f64::consts::SQRT_2),
    (-1, 1, std::f64::consts::SQRT_2),
    (-1, -1, std::f64::consts::SQRT_2),
];

#[derive(PartialEq)]
struct Node {
    f: f64,
    i: usize,
}
impl Eq for Node {}
impl Ord for Node {
    fn cmp(&self, other: &Self) -> Ordering {
        other.f.partial_cmp(&self.f).unwrap_or(Ordering::Equal)
    }
}
impl PartialOrd for Node {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn astar_goes_around_a_wall() {
        let mut g = OccupancyGrid::new(Point2::new(0.0, 0.0), 100, 0.05);
        // wall x = 0.5, y from -1 to 1
        for k in 0..=40 {
            g.mark_occupied(Point2::new(0.5, -1.0 + 0.05 * k as f64));
        }
        let (path, len) = g
            .plan(Point2::new(0.0, 0.0), Point2::new(1.0, 0.0), 0.1, 0.1, 0.0)
            .unwrap();
        // around the end of the wall: at least the two legs to (0.5, 1.1)
        let around = 2.0 * (0.5f64.powi(2) + 1.1f64.powi(2)).sqrt();
        assert!(
            len > around - 0.1 && len < around + 0.3,
            "len {len}, bound {around}"
        );
        for p in &path {
            let c = g.cell(*p).unwrap();
            assert!(g.clearance(c) >= 0.1 - 1e-9);
        }
    }

    #[test]
    fn rays_clear_and_mark() {
        let mut g = OccupancyGrid::new(Point2::new(0.0, 0.0), 100, 0.05);
        let pose = Se2::new(0.0, 0.0, 0.0);
        for _ in 0..3 {
            g.integrate(&pose, &[Point2::new(1.0, 0.0)], &[], 3.0);
        }
        assert!(g.is_occupied(g.cell(Point2::new(1.01, 0.01)).unwrap()));
        assert!(!g.is_occupied(g.cell(Point2::new(0.5, 0.01)).unwrap()));
    }
}
