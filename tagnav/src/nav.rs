//! Obstacle-avoidance experiments: planners driving the simulated Burger through the
//! obstacle course (thesis chapter 2, tables 2.1-2.3). Being written.
