//! # tagnav-planning
//!
//! Planner trait; Bug-0/1/2 and the Dynamic Window Approach.
