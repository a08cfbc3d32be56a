//! Values with a time stamp, and trajectories: time-ordered stamped poses.
//!
//! A [`Trajectory`] is what a TUM file holds, what the simulator records as ground truth and
//! what each localizer outputs: `poses[i].value` is `map_from_base` (or `odom_from_base`) at
//! `poses[i].stamp` seconds. Planar trajectories are `Trajectory<Se2>` (the default), 3D
//! ones `Trajectory<Se3>`.

use crate::geometry::{Se2, Se3};

/// A value at a time: `value` as it was at `stamp` seconds (see the crate docs on time).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stamped<T> {
    /// Time (s).
    pub stamp: f64,
    /// The value at that time.
    pub value: T,
}

impl<T> Stamped<T> {
    /// `value` at `stamp`.
    pub fn new(stamp: f64, value: T) -> Self {
        Self { stamp, value }
    }
}

/// Stamped poses in time order (as recorded; readers keep a file's order).
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory<P = Se2> {
    /// The poses, oldest first.
    pub poses: Vec<Stamped<P>>,
}

impl<P> Default for Trajectory<P> {
    fn default() -> Self {
        Self { poses: Vec::new() }
    }
}

impl<P: Copy> Trajectory<P> {
    /// A trajectory of `poses`.
    pub fn new(poses: Vec<Stamped<P>>) -> Self {
        Self { poses }
    }

    /// A trajectory from `(stamp, pose)` pairs.
    pub fn from_pairs(pairs: &[(f64, P)]) -> Self {
        Self {
            poses: pairs.iter().map(|&(t, p)| Stamped::new(t, p)).collect(),
        }
    }

    /// The poses as `(stamp, pose)` pairs, for code that still takes pairs.
    pub fn to_pairs(&self) -> Vec<(f64, P)> {
        self.poses.iter().map(|s| (s.stamp, s.value)).collect()
    }

    /// Number of poses.
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    /// Whether there is no pose.
    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    /// The stamps, in order.
    pub fn stamps(&self) -> impl Iterator<Item = f64> + '_ {
        self.poses.iter().map(|s| s.stamp)
    }

    /// Whether the stamps never decrease.
    pub fn is_time_ordered(&self) -> bool {
        self.poses.windows(2).all(|w| w[0].stamp <= w[1].stamp)
    }

    /// The trajectory with every pose mapped by `f`, stamps kept.
    pub fn map<Q>(&self, f: impl Fn(&P) -> Q) -> Trajectory<Q> {
        Trajectory {
            poses: self
                .poses
                .iter()
                .map(|s| Stamped::new(s.stamp, f(&s.value)))
                .collect(),
        }
    }
}

impl Trajectory<Se3> {
    /// The planar trajectory (each pose's x, y and heading; see [`Se3::to_se2`]).
    pub fn to_se2(&self) -> Trajectory<Se2> {
        self.map(Se3::to_se2)
    }
}

impl Trajectory<Se2> {
    /// The trajectory in 3D (`z = 0`, heading about z; see [`Se2::to_se3`]).
    pub fn to_se3(&self) -> Trajectory<Se3> {
        self.map(Se2::to_se3)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairs_round_trip_and_order_is_checked() {
        let pairs = vec![(0.0, Se2::new(1.0, 2.0, 0.5)), (0.1, Se2::identity())];
        let t = Trajectory::from_pairs(&pairs);
        assert_eq!(t.len(), 2);
        assert_eq!(t.to_pairs(), pairs);
        assert!(t.is_time_ordered());
        let back = Trajectory::from_pairs(&[(1.0, Se2::identity()), (0.5, Se2::identity())]);
        assert!(!back.is_time_ordered());
        assert_eq!(t.stamps().collect::<Vec<_>>(), vec![0.0, 0.1]);
    }
}
