//! The AprilTag 3 reference tool (`shared/tools/apriltag-ref/apriltag_ref`, built by its
//! `build.sh` against the system libapriltag): where it is, and its timings of a set of
//! image files.
//!
//! The tool is looked for, in order, at `--apriltag-ref PATH`, at the path in
//! `TAGNAV_APRILTAG_REF`, and at `shared/tools/apriltag-ref/apriltag_ref` in an ancestor of
//! the working directory or of the `tagnav` executable (so a checkout beside `shared/`
//! finds it with no option).

use super::FiguresError;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Environment variable naming the reference tool's binary.
pub const APRILTAG_REF_ENV: &str = "TAGNAV_APRILTAG_REF";
/// Where the tool sits relative to the folder that holds the repository and `shared/`.
pub const APRILTAG_REF_RELATIVE: &str = "shared/tools/apriltag-ref/apriltag_ref";

/// The reference tool: an explicit path (which must exist), else the environment
/// variable's (which must exist too), else the first found beside an ancestor of the
/// working directory or the executable; `None` when there is none.
pub fn locate(explicit: Option<&Path>) -> Result<Option<PathBuf>, FiguresError> {
    let named = explicit
        .map(Path::to_path_buf)
        .or_else(|| std::env::var_os(APRILTAG_REF_ENV).map(PathBuf::from));
    if let Some(p) = named {
        if p.is_file() {
            return Ok(Some(p));
        }
        return Err(FiguresError::ReferenceMissing { path: p });
    }
    let starts = [std::env::current_dir().ok(), std::env::current_exe().ok()];
    Ok(starts
        .iter()
        .flatten()
        .flat_map(|s| s.ancestors())
        .map(|a| a.join(APRILTAG_REF_RELATIVE))
        .find(|p| p.is_file()))
}

/// Per-image times (ms) of one detector over a set of frames: each frame's median,
/// smallest and largest over the repeats.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FrameTimes {
    /// Median per frame.
    pub median_ms: Vec<f64>,
    /// Smallest per frame.
    pub min_ms: Vec<f64>,
    /// Largest per frame.
    pub max_ms: Vec<f64>,
}

impl FrameTimes {
    /// Adds one frame's repeated times (ms).
    pub fn push(&mut self, times_ms: &mut [f64]) {
        if times_ms.is_empty() {
            return;
        }
        times_ms.sort_by(f64::total_cmp);
        self.median_ms.push(times_ms[times_ms.len() / 2]);
        self.min_ms.push(times_ms[0]);
        self.max_ms.push(times_ms[times_ms.len() - 1]);
    }

    /// The mean over frames of the medians, of the minima and of the maxima (ms per
    /// frame); `None` without frames.
    pub fn per_frame(&self) -> Option<super::timing::Summary> {
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        (!self.median_ms.is_empty()).then(|| super::timing::Summary {
            median: mean(&self.median_ms),
            min: mean(&self.min_ms),
            max: mean(&self.max_ms),
            n: self.median_ms.len(),
        })
    }
}

/// Runs the reference tool with `args` and returns what it printed; a tool that cannot start
/// or exits with an error is an error naming it (and its stderr).
pub fn run<I, S>(tool: &Path, args: I) -> Result<String, FiguresError>
where
    I: IntoIterator<Item = S>,
    S: AsRef<std::ffi::OsStr>,
{
    let out = Command::new(tool)
        .args(args)
        .output()
        .map_err(|source| FiguresError::Io {
            path: tool.to_path_buf(),
            source,
        })?;
    if !out.status.success() {
        return Err(bad_output(
            tool,
            format!(
                "exited with {}: {}",
                out.status,
                String::from_utf8_lossy(&out.stderr).trim()
            ),
        ));
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// The error for unexpected output of the reference tool.
pub fn bad_output(tool: &Path, message: String) -> FiguresError {
    FiguresError::Reference {
        tool: tool.to_path_buf(),
        message,
    }
}

/// Times the reference tool on `files` (one thread, decimate 2, tag36h11: its defaults),
/// `repeat` timed runs per image after one untimed one, from its per-image JSON lines.
pub fn time_files(
    tool: &Path,
    files: &[PathBuf],
    repeat: usize,
) -> Result<FrameTimes, FiguresError> {
    let mut args: Vec<std::ffi::OsString> = [
        "-t",
        "1",
        "-x",
        "2",
        "--warmup",
        "1",
        "--no-detections",
        "-r",
    ]
    .iter()
    .map(Into::into)
    .collect();
    args.push(repeat.max(1).to_string().into());
    args.extend(files.iter().map(|f| f.as_os_str().to_owned()));
    let stdout = run(tool, args)?;
    let bad = |message: String| bad_output(tool, message);
    let mut times = FrameTimes::default();
    for line in stdout.lines() {
        let v: serde_json::Value = serde_json::from_str(line)
            .map_err(|e| bad(format!("not a JSON line ({e}): {line}")))?;
        if v["type"] != "image" {
            continue;
        }
        let field = |k: &str| {
            v[k].as_f64()
                .ok_or_else(|| bad(format!("no number {k:?} in {line}")))
        };
        times.median_ms.push(field("median_ms")?);
        times.min_ms.push(field("min_ms")?);
        times.max_ms.push(field("max_ms")?);
    }
    if times.median_ms.len() != files.len() {
        return Err(bad(format!(
            "timed {} of {} images",
            times.median_ms.len(),
            files.len()
        )));
    }
    Ok(times)
}
