//! # tagnav
//!
//! The crate on top: one pipeline tick wiring simulator, vision, estimation and planning
//! (`pipeline`), replaying a recording through it (`replay`), built-in scenarios,
//! evaluation against ground truth and plots. File formats are in `tagnav-io`.
//! The `tagnav` binary (`src/main.rs`) is the command line over this library.

#![warn(missing_docs)]

pub use tagnav_core as core;
pub use tagnav_estimation as estimation;
pub use tagnav_io as io;
pub use tagnav_planning as planning;
pub use tagnav_sim as sim;
pub use tagnav_vision as vision;
pub mod bags;
pub mod calibration;
pub mod eval;
pub mod figures;
pub mod metrics_json;
pub mod nav;
pub mod pipeline;
pub mod plots;
pub mod replay;
#[cfg(feature = "ros")]
pub mod ros;
pub mod scenarios;
pub mod walkthrough;
