//! The table of current figures (`tagnav bench`): speed of each stage and, optionally,
//! accuracy, each row with the command that reproduces it, measured in one run on one
//! machine so that the README's table is refreshed by running the command, not by editing
//! prose.
//!
//! Rows (`tagnav` column; `reference` is measured in the same run where there is one):
//! - detector ms per rendered small-arena frame (640x480, decimate 2, one thread, tag36h11),
//!   against AprilTag 3 (`apriltag_ref`, see [`reference`]) on the same frames saved as
//!   PNGs, and the ratio of the two;
//! - rendering one 640x480 frame with motion blur, on one and on two threads;
//! - the one-thread render+detect loop of a small-arena circle, as a real-time factor
//!   (simulated seconds / wall seconds);
//! - a `tagnav sim` run's wall time (60 s small-arena circle, rendered camera);
//! - robot pose from one 9-tag frame (tagnav's localizer; reference: the thesis's), one
//!   tag's pose, one EKF predict+update, one DWA step (see [`fixtures`]);
//! - with `accuracy`, EKF position RMSE of tagnav and of the thesis method on the same
//!   frames: small-arena circle 60 s and large-arena tour 120 s, mean over seeds 1-5.
//!
//! Timings are repeated; a cell reads `median unit (min-max)` over the repeats
//! ([`timing::Summary`]). For the detectors, each frame is timed `repeat` times and the
//! cell gives the mean over frames of the per-frame median (minimum, maximum), the same
//! statistic for both tools.

pub mod corners;
pub mod error_budget;
mod fixtures;
mod machine;
mod measure;
pub mod range;
pub mod reference;
pub mod tag_pose;
pub mod timing;

pub use fixtures::{cluttered_scan, tag_frame, CircleFeed, ODOMETRY_DT_S, TAG_SIZE_M};
pub use machine::{build_name, Machine};
pub use measure::{render_and_detect_one_thread, OneThreadRun};

use std::path::PathBuf;
use thiserror::Error;

/// What can go wrong while measuring.
#[derive(Debug, Error)]
pub enum FiguresError {
    /// The simulator or renderer failed.
    #[error(transparent)]
    Sim(#[from] tagnav_sim::SimError),
    /// The detector failed.
    #[error(transparent)]
    Vision(#[from] tagnav_vision::VisionError),
    /// A localizer or filter failed.
    #[error(transparent)]
    Estimation(#[from] tagnav_estimation::EstimationError),
    /// The planner failed.
    #[error(transparent)]
    Planning(#[from] tagnav_planning::PlanningError),
    /// A simulated run failed.
    #[error(transparent)]
    Scenario(#[from] crate::scenarios::ScenarioError),
    /// A frame could not be saved for the reference tool.
    #[error(transparent)]
    Format(#[from] tagnav_io::IoError),
    /// The two-thread pool could not be built.
    #[error("thread pool: {0}")]
    Pool(#[from] rayon::ThreadPoolBuildError),
    /// A file or process could not be used.
    #[error("{path}: {source}")]
    Io {
        /// The file, folder or program.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The reference tool named by the option or environment variable does not exist.
    #[error(
        "AprilTag 3 reference tool not found at {path} (build it: apt-get install -y \
         libapriltag-dev libstb-dev; sh shared/tools/apriltag-ref/build.sh)"
    )]
    ReferenceMissing {
        /// The path given.
        path: PathBuf,
    },
    /// The reference tool failed or printed something unexpected.
    #[error("{tool}: {message}")]
    Reference {
        /// The tool.
        tool: PathBuf,
        /// What was wrong.
        message: String,
    },
    /// A measurement produced nothing to report.
    #[error("no figure for {what}: {why}")]
    NoFigure {
        /// The row.
        what: &'static str,
        /// Why.
        why: &'static str,
    },
}

/// What to measure.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FiguresConfig {
    /// Short versions of every measurement (few frames, repeats and seconds): for tests,
    /// not for quoting.
    pub quick: bool,
    /// Also the accuracy rows (several minutes of simulation without `quick`).
    pub accuracy: bool,
    /// Only the accuracy rows of this world (`small-arena` or `large-arena`), without the
    /// timings; `None`: the whole table.
    pub accuracy_world: Option<String>,
    /// The AprilTag 3 reference tool; `None`: look for it ([`reference::locate`]).
    pub apriltag_ref: Option<PathBuf>,
}

/// One row of the table.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// What is measured.
    pub what: String,
    /// tagnav's figure.
    pub tagnav: String,
    /// The reference's figure, measured in the same run, or `-`.
    pub reference: String,
    /// The command that reproduces the row (Markdown).
    pub command: String,
}

/// The table: a header line, rows and notes under it.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// Machine, date, build.
    pub header: String,
    /// The rows, in order.
    pub rows: Vec<Row>,
    /// Lines printed under the table (e.g. why a reference column is empty).
    pub notes: Vec<String>,
}

/// The column titles.
pub const COLUMNS: [&str; 4] = ["what", "tagnav", "reference (same run)", "command"];

impl Table {
    /// The table as Markdown: the header line, a blank line, the table, the notes.
    pub fn markdown(&self) -> String {
        let mut s = format!("{}\n\n", self.header);
        s.push_str(&format!("| {} |\n", COLUMNS.join(" | ")));
        s.push_str(&format!("|{}\n", "---|".repeat(COLUMNS.len())));
        for r in &self.rows {
            s.push_str(&format!(
                "| {} | {} | {} | {} |\n",
                r.what, r.tagnav, r.reference, r.command
            ));
        }
        if !self.notes.is_empty() {
            s.push('\n');
            for n in &self.notes {
                s.push_str(&format!("{n}\n"));
            }
        }
        s
    }
}

/// Measures the table; `progress` hears what is being measured.
pub fn measure(
    config: &FiguresConfig,
    progress: &mut dyn FnMut(&str),
) -> Result<Table, FiguresError> {
    let machine = Machine::current();
    let mut header = machine.header();
    if config.quick {
        header.push_str(" Quick run (`--quick`): short measurements, not for quoting.");
    }
    let mut table = Table {
        header,
        rows: Vec::new(),
        notes: Vec::new(),
    };
    measure::all(config, &mut table, progress)?;
    table.notes.push(
        "Cells: median (min-max) over repeated runs; every row is re-measured by \
         `cargo run --release -- bench`."
            .to_string(),
    );
    Ok(table)
}
