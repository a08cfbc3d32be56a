//! Stamped values: a value with the time it holds at, and a trajectory of stamped poses.
//!
//! Local to this crate until the core's `Stamped<T>` / `Trajectory` arrive; the field names
//! (`stamp`, `value`) and the alias are chosen so that swapping to the core's types is a
//! change of `use` lines.

use tagnav_core::Se2;

/// A value and the time it holds at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stamped<T> {
    /// Time (s).
    pub stamp: f64,
    /// The value at that time.
    pub value: T,
}

impl<T> Stamped<T> {
    /// `value` at `stamp`.
    pub fn new(stamp: f64, value: T) -> Stamped<T> {
        Stamped { stamp, value }
    }
}

/// Poses in time order.
pub type Trajectory = Vec<Stamped<Se2>>;

/// A trajectory as the `(stamp, pose)` pairs the TUM writer and the evaluation take.
pub fn as_pairs(trajectory: &[Stamped<Se2>]) -> Vec<(f64, Se2)> {
    trajectory.iter().map(|s| (s.stamp, s.value)).collect()
}
