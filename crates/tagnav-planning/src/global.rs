//! Global search on a known map: the shortest collision-free path between two points, the
//! reference the experiments measure the local planners against (`optimal_time_s` of
//! `tagnav nav`: no real run can beat it).
//!
//! The walls and obstacles are inflated by a margin (half the robot's width): a point is
//! free when the map says so and it is at least the margin away from every edge. Dijkstra
//! runs on an 8-connected grid of cells (edge costs `cell` and `sqrt(2) cell`) from the free
//! cell nearest the start to the free cell nearest the goal; the cell path is then shortened
//! by pulling the string: from each kept waypoint, jump to the farthest later waypoint it
//! sees, a segment being seen when its samples every half cell are all free.

use crate::PlanningError;
use nalgebra::Point2;
use std::collections::BinaryHeap;
use tagnav_core::plane::{point_segment_distance, Segment};

/// Grid cell of the search (m): fine enough that the path hugs the inflated corners.
pub const DEFAULT_CELL_M: f64 = 0.02;

/// Slack (m) on the inflation margin in the line-of-sight test, so that a waypoint the grid
/// search accepted is not refused by rounding.
const SIGHT_SLACK_M: f64 = 1e-9;

/// Cells around a start or goal point searched for the nearest free one, in cells.
const NEAREST_FREE_CELLS: f64 = 3.0;

/// A map known in advance, as the global search needs it.
pub trait KnownMap {
    /// Lower-left and upper-right corners of the map's extent (m).
    fn bounds(&self) -> (Point2<f64>, Point2<f64>);
    /// Whether a point is in free space (inside the walls, outside every obstacle).
    fn is_free(&self, p: &Point2<f64>) -> bool;
    /// The edges of the walls and obstacles.
    fn edges(&self) -> Vec<Segment>;
}

/// A shortest path: its waypoints (start first, goal last) and its length.
#[derive(Debug, Clone, PartialEq)]
pub struct ShortestPath {
    /// Waypoints in the map frame, from the start to the goal.
    pub waypoints: Vec<Point2<f64>>,
    /// Length of the polyline (m).
    pub length_m: f64,
}

/// The grid the search runs on, with each cell's freedom decided once.
struct SearchGrid {
    lo: Point2<f64>,
    cell: f64,
    nx: usize,
    ny: usize,
    free: Vec<bool>,
}

impl SearchGrid {
    fn new(map: &dyn KnownMap, edges: &[Segment], inflation: f64, cell: f64) -> SearchGrid {
        let (lo, hi) = map.bounds();
        let nx = ((hi.x - lo.x) / cell).ceil() as usize;
        let ny = ((hi.y - lo.y) / cell).ceil() as usize;
        let mut grid = SearchGrid {
            lo,
            cell,
            nx,
            ny,
            free: Vec::new(),
        };
        grid.free = (0..nx * ny)
            .map(|i| {
                let p = grid.center(i);
                map.is_free(&p)
                    && edges
                        .iter()
                        .all(|e| point_segment_distance(&p, &e.a, &e.b).0 >= inflation)
            })
            .collect();
        grid
    }

    fn center(&self, i: usize) -> Point2<f64> {
        Point2::new(
            self.lo.x + ((i % self.nx) as f64 + 0.5) * self.cell,
            self.lo.y + ((i / self.nx) as f64 + 0.5) * self.cell,
        )
    }

    fn cell_of(&self, p: Point2<f64>) -> Option<usize> {
        let ix = ((p.x - self.lo.x) / self.cell).floor();
        let iy = ((p.y - self.lo.y) / self.cell).floor();
        (ix >= 0.0 && iy >= 0.0 && (ix as usize) < self.nx && (iy as usize) < self.ny)
            .then(|| iy as usize * self.nx + ix as usize)
    }

    /// The free cell nearest a point (the exact start or goal may sit on a cell edge).
    fn nearest_free(&self, p: Point2<f64>) -> Option<usize> {
        let c = self.cell_of(p)?;
        (0..self.nx * self.ny)
            .filter(|&i| self.free[i])
            .map(|i| (i, (self.center(i) - p).norm()))
            .filter(|(_, d)| *d < NEAREST_FREE_CELLS * self.cell)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| i)
            .or(self.free[c].then_some(c))
    }

    /// Dijkstra from cell `s` to cell `g`: the cells of the path, or `None`.
    fn dijkstra(&self, s: usize, g: usize) -> Option<Vec<usize>> {
        let (nx, ny) = (self.nx, self.ny);
        let mut dist = vec![f64::INFINITY; nx * ny];
        let mut parent = vec![usize::MAX; nx * ny];
        let mut heap = BinaryHeap::new();
        dist[s] = 0.0;
        heap.push(HeapItem(0.0, s));
        while let Some(HeapItem(d, i)) = heap.pop() {
            if d > dist[i] {
                continue;
            }
            if i == g {
                break;
            }
            let (x, y) = ((i % nx) as i64, (i / nx) as i64);
            for (dx, dy) in NEIGHBOURS {
                let (xx, yy) = (x + dx, y + dy);
                if xx < 0 || yy < 0 || xx >= nx as i64 || yy >= ny as i64 {
                    continue;
                }
                let j = yy as usize * nx + xx as usize;
                if !self.free[j] {
                    continue;
                }
                let nd = d + self.cell * ((dx * dx + dy * dy) as f64).sqrt();
                if nd < dist[j] {
                    dist[j] = nd;
                    parent[j] = i;
                    heap.push(HeapItem(nd, j));
                }
            }
        }
        if !dist[g].is_finite() {
            return None;
        }
        let mut cells = vec![g];
        while let Some(&i) = cells.last() {
            if i == s {
                break;
            }
            cells.push(parent[i]);
        }
        cells.reverse();
        Some(cells)
    }
}

/// The 8-connected neighbourhood, in the order the search expands it.
const NEIGHBOURS: [(i64, i64); 8] = [
    (1, 0),
    (-1, 0),
    (0, 1),
    (0, -1),
    (1, 1),
    (1, -1),
    (-1, 1),
    (-1, -1),
];

/// The shortest collision-free path from `start` to `goal` on `map` with the walls and
/// obstacles inflated by `inflation` metres, searched on cells of `cell` metres (see the
/// module docs). [`PlanningError::Unreachable`] when the start or the goal has no free
/// cell near it or no path joins them.
pub fn shortest_path(
    map: &dyn KnownMap,
    start: Point2<f64>,
    goal: Point2<f64>,
    inflation: f64,
    cell: f64,
) -> Result<ShortestPath, PlanningError> {
    let edges = map.edges();
    let grid = SearchGrid::new(map, &edges, inflation, cell);
    let unreachable = || PlanningError::Unreachable {
        x: goal.x,
        y: goal.y,
    };
    let s = grid.nearest_free(start).ok_or_else(unreachable)?;
    let g = grid.nearest_free(goal).ok_or_else(unreachable)?;
    let cells = grid.dijkstra(s, g).ok_or_else(unreachable)?;
    let mut pts: Vec<Point2<f64>> = cells.iter().map(|&i| grid.center(i)).collect();
    pts[0] = start;
    if let Some(last) = pts.last_mut() {
        *last = goal;
    }
    let waypoints = pull_string(&pts, |a, b| {
        let n = ((b - a).norm() / (0.5 * cell)).ceil().max(1.0) as usize;
        (0..=n).all(|k| {
            let p = a + (b - a) * (k as f64 / n as f64);
            map.is_free(&p)
                && edges
                    .iter()
                    .all(|e| point_segment_distance(&p, &e.a, &e.b).0 >= inflation - SIGHT_SLACK_M)
        })
    });
    let length_m = waypoints.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
    Ok(ShortestPath {
        waypoints,
        length_m,
    })
}

/// Shortens a polyline: from each kept point, the farthest later point `visible` from it.
fn pull_string(
    pts: &[Point2<f64>],
    visible: impl Fn(Point2<f64>, Point2<f64>) -> bool,
) -> Vec<Point2<f64>> {
    let mut pulled = vec![pts[0]];
    let mut i = 0;
    while i + 1 < pts.len() {
        let mut j = pts.len() - 1;
        while j > i + 1 && !visible(pts[i], pts[j]) {
            j -= 1;
        }
        pulled.push(pts[j]);
        i = j;
    }
    pulled
}

/// A queue entry of the search: the distance so far and the cell; the smallest distance
/// comes out first.
#[derive(PartialEq)]
struct HeapItem(f64, usize);
impl Eq for HeapItem {}
impl Ord for HeapItem {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        o.0.total_cmp(&self.0)
    }
}
impl PartialOrd for HeapItem {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 2 m square room with a 0.4 m square pillar in the middle.
    struct Room;
    impl KnownMap for Room {
        fn bounds(&self) -> (Point2<f64>, Point2<f64>) {
            (Point2::new(0.0, 0.0), Point2::new(2.0, 2.0))
        }
        fn is_free(&self, p: &Point2<f64>) -> bool {
            let inside = p.x > 0.0 && p.x < 2.0 && p.y > 0.0 && p.y < 2.0;
            let pillar = (p.x - 1.0).abs() < 0.2 && (p.y - 1.0).abs() < 0.2;
            inside && !pillar
        }
        fn edges(&self) -> Vec<Segment> {
            let ring = |c: [(f64, f64); 4]| {
                (0..4).map(move |i| Segment {
                    a: Point2::new(c[i].0, c[i].1),
                    b: Point2::new(c[(i + 1) % 4].0, c[(i + 1) % 4].1),
                })
            };
            ring([(0.0, 0.0), (2.0, 0.0), (2.0, 2.0), (0.0, 2.0)])
                .chain(ring([(0.8, 0.8), (1.2, 0.8), (1.2, 1.2), (0.8, 1.2)]))
                .collect()
        }
    }

    #[test]
    fn straight_when_in_sight_and_around_the_pillar_otherwise() {
        let (a, b) = (Point2::new(0.3, 0.3), Point2::new(1.7, 0.3));
        let p = shortest_path(&Room, a, b, 0.1, DEFAULT_CELL_M).unwrap();
        assert_eq!(p.waypoints, vec![a, b]);
        assert!((p.length_m - 1.4).abs() < 1e-12);
        let (a, b) = (Point2::new(0.3, 1.0), Point2::new(1.7, 1.0));
        let p = shortest_path(&Room, a, b, 0.1, DEFAULT_CELL_M).unwrap();
        assert!(p.waypoints.len() > 2);
        assert!(p.length_m > 1.4 + 0.05, "{}", p.length_m);
    }

    #[test]
    fn a_goal_inside_the_pillar_is_unreachable() {
        let r = shortest_path(
            &Room,
            Point2::new(0.3, 0.3),
            Point2::new(1.0, 1.0),
            0.1,
            DEFAULT_CELL_M,
        );
        assert!(matches!(r, Err(PlanningError::Unreachable { .. })));
    }
}
