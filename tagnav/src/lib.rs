//! # tagnav
//!
//! The crate on top: one pipeline tick wiring simulator, vision, estimation and planning
//! (`pipeline`), built-in scenarios, evaluation against ground truth, file formats and plots.
//! The `tagnav` binary (`src/main.rs`) is the command line over this library.

pub use tagnav_core as core;
pub use tagnav_estimation as estimation;
pub use tagnav_planning as planning;
pub use tagnav_sim as sim;
pub use tagnav_vision as vision;
pub mod eval;
pub mod figures;
pub mod formats;
pub mod image_io;
pub mod nav;
pub mod pipeline;
pub mod plots;
pub mod recording;
pub mod scenarios;
pub mod stamped;
pub mod tum;
