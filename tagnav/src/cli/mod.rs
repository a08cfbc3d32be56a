//! Subcommands, one module each (owner in brackets in ARCHITECTURE.md).
pub mod bench;
pub mod demo;
pub mod detect;
pub mod eval;
pub mod localize;
pub mod locate;
pub mod nav;
pub mod pose;
pub mod setup;
pub mod sim;
pub mod tags;
pub mod world;
