#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Rendering benchmark (being written).
fn main() {}
