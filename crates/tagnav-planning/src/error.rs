//! The planning crate's error type.

/// What can go wrong building a planner.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PlanningError {
    /// `planner_by_name` was given a name it does not know.
    #[error("unknown planner '{name}' (known: bug0, bug1, bug2, dwa)")]
    UnknownPlanner {
        /// The name given.
        name: String,
    },
    /// A configuration value is out of range.
    #[error("planner parameter {name} = {value} is invalid: {reason}")]
    InvalidParameter {
        /// Field name.
        name: &'static str,
        /// Value given.
        value: f64,
        /// Why it is refused.
        reason: &'static str,
    },
    /// The global search found no collision-free path to the goal.
    #[error("goal ({x}, {y}) is not reachable: no collision-free path on the map")]
    Unreachable {
        /// Goal x (m).
        x: f64,
        /// Goal y (m).
        y: f64,
    },
}

/// Refuses the first `(name, value)` that is not positive and finite.
pub(crate) fn require_positive(checks: &[(&'static str, f64)]) -> Result<(), PlanningError> {
    match checks
        .iter()
        .find(|(_, value)| !(value.is_finite() && *value > 0.0))
    {
        Some(&(name, value)) => Err(PlanningError::InvalidParameter {
            name,
            value,
            reason: "must be positive and finite",
        }),
        None => Ok(()),
    }
}
