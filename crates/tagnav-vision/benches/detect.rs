//! Detector benchmark (being written).
fn main() {}
