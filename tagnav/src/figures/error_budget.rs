//! The error budget (`tagnav bench --error-budget`): what each error source of a profile
//! costs, measured by switching it on alone.
//!
//! For each source of the profile (its map survey, intrinsics, distortion residual, mount,
//! vibration, camera clock, wheels, floor), then for the whole profile and for the ideal
//! world, the thesis's two experiments (small-arena circle 60 s, large-arena tour 120 s)
//! run over the seeds, and the cell gives the EKF's mean absolute error as the thesis
//! reports it (the mean of the x and y mean absolute errors), mean (min-max) over the
//! seeds, for the thesis's method and for tagnav on the same frames.

use super::FiguresError;
use crate::scenarios::{demo_specs, run_sim, Metrics};
use tagnav_sim::errors::{CameraErrors, ErrorProfile};
use tagnav_sim::CameraKind;

/// What to measure.
#[derive(Debug, Clone)]
pub struct ErrorBudgetConfig {
    /// The profile and its name.
    pub profile: (String, ErrorProfile),
    /// The camera the runs use.
    pub camera: CameraKind,
    /// Seeds of every row.
    pub seeds: Vec<u64>,
    /// Short runs (10 s and 20 s; not for quoting).
    pub quick: bool,
    /// Only the ideal world and the whole profile (the profile against the thesis's real
    /// robot, e.g. with the rendered camera, without the per-source rows' runs).
    pub whole_only: bool,
}

/// One row: a source, its runs' figures per experiment (thesis, tagnav; one per seed).
#[derive(Debug, Clone)]
pub struct BudgetRow {
    /// The source's name.
    pub source: &'static str,
    /// Per experiment: the thesis method's and tagnav's EKF `mae_xy_mean` per seed (m).
    pub cells: Vec<(Vec<f64>, Vec<f64>)>,
}

/// The measured budget.
#[derive(Debug, Clone)]
pub struct ErrorBudget {
    /// The profile's name.
    pub profile: String,
    /// The camera's name.
    pub camera: &'static str,
    /// The experiments' labels and the thesis's real-robot figures (m).
    pub experiments: Vec<(&'static str, f64)>,
    /// The rows, ideal first, the whole profile last.
    pub rows: Vec<BudgetRow>,
    /// The seeds.
    pub seeds: Vec<u64>,
}

/// The profile split into its sources, each alone (the rest ideal), then the ideal world
/// and the whole profile.
pub fn sources(p: &ErrorProfile) -> Vec<(&'static str, ErrorProfile)> {
    let ideal = ErrorProfile::ideal();
    let camera = |c: CameraErrors| ErrorProfile { camera: c, ..ideal };
    let none = CameraErrors::default();
    let c = p.camera;
    vec![
        ("ideal", ideal),
        (
            "map survey",
            ErrorProfile {
                map: p.map,
                ..ideal
            },
        ),
        (
            "intrinsics (focal, principal point)",
            camera(CameraErrors {
                focal_sigma: c.focal_sigma,
                principal_sigma_px: c.principal_sigma_px,
                ..none
            }),
        ),
        (
            "distortion residual",
            camera(CameraErrors {
                distortion_sigma: c.distortion_sigma,
                ..none
            }),
        ),
        (
            "camera mount",
            camera(CameraErrors {
                mount_position_sigma_m: c.mount_position_sigma_m,
                mount_yaw_sigma_rad: c.mount_yaw_sigma_rad,
                mount_tilt_sigma_rad: c.mount_tilt_sigma_rad,
                ..none
            }),
        ),
        (
            "vibration",
            camera(CameraErrors {
                vibration_sigma_rad: c.vibration_sigma_rad,
                vibration_hz: c.vibration_hz,
                ..none
            }),
        ),
        (
            "camera clock (offset, jitter, late, dropped)",
            ErrorProfile {
                timing: p.timing,
                ..ideal
            },
        ),
        (
            "wheels (radius, separation, slip)",
            ErrorProfile {
                odometry: p.odometry,
                ..ideal
            },
        ),
        (
            "uneven floor",
            ErrorProfile {
                floor: p.floor,
                ..ideal
            },
        ),
        ("whole profile", *p),
    ]
}

/// The EKF's `mae_xy_mean` of a method in a run (m); NaN when it never got a fix.
fn mae(m: &Metrics, method: &str) -> f64 {
    m.methods
        .get(method)
        .and_then(|x| x.ekf)
        .map_or(f64::NAN, |e| e.mae_xy_mean_m)
}

/// Runs every source over the seeds; `progress` is told each run.
pub fn error_budget(
    config: &ErrorBudgetConfig,
    progress: &mut dyn FnMut(&str),
) -> Result<ErrorBudget, FiguresError> {
    let specs = demo_specs(config.quick);
    let mut rows = Vec::new();
    for (source, profile) in sources(&config.profile.1) {
        if config.whole_only && source != "ideal" && source != "whole profile" {
            continue;
        }
        let mut cells = Vec::new();
        for (spec, label, _) in &specs {
            let (mut thesis, mut tagnav) = (Vec::new(), Vec::new());
            for &seed in &config.seeds {
                progress(&format!("{source}: {label}, seed {seed}"));
                let mut spec = spec.clone();
                spec.seed = seed;
                spec.camera = config.camera;
                spec.errors = (source.to_string(), profile);
                let run = run_sim(&spec, |_| Ok(()))?;
                thesis.push(mae(&run.metrics, "thesis"));
                tagnav.push(mae(&run.metrics, "tagnav"));
            }
            cells.push((thesis, tagnav));
        }
        rows.push(BudgetRow { source, cells });
    }
    Ok(ErrorBudget {
        profile: config.profile.0.clone(),
        camera: config.camera.name(),
        experiments: specs.iter().map(|(_, l, f)| (*l, *f)).collect(),
        rows,
        seeds: config.seeds.clone(),
    })
}

/// `mean (min-max)` in cm of the finite values, with the count of runs that never got a fix.
fn cell(v: &[f64]) -> String {
    let ok: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if ok.is_empty() {
        return "no fix".into();
    }
    let mean = ok.iter().sum::<f64>() / ok.len() as f64;
    let (lo, hi) = ok
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let mut s = format!("{:.2} ({:.2}-{:.2})", 100.0 * mean, 100.0 * lo, 100.0 * hi);
    if ok.len() < v.len() {
        s.push_str(&format!(", {} runs no fix", v.len() - ok.len()));
    }
    s
}

/// Mean of the finite values.
fn mean(v: &[f64]) -> f64 {
    let ok: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    ok.iter().sum::<f64>() / ok.len().max(1) as f64
}

impl ErrorBudget {
    /// The table as Markdown.
    pub fn markdown(&self) -> String {
        let seeds = match (self.seeds.first(), self.seeds.last()) {
            (Some(a), Some(b)) if self.seeds.len() > 1 => format!("seeds {a} to {b}"),
            (Some(a), _) => format!("seed {a}"),
            _ => "no seeds".into(),
        };
        let mut s = format!(
            "Error budget of the `{}` profile: EKF mean absolute error (cm, the mean of x and y, as the thesis reports it), mean (min-max) of {seeds}, {} camera; each source alone, the rest of the world ideal. Ratio: tagnav / thesis method.\n\n",
            self.profile, self.camera
        );
        s.push_str("| source |");
        for (label, _) in &self.experiments {
            s.push_str(&format!(" {label}: thesis method | tagnav | ratio |"));
        }
        s.push_str("\n|---|");
        for _ in &self.experiments {
            s.push_str("---|---|---|");
        }
        s.push('\n');
        for row in &self.rows {
            s.push_str(&format!("| {} |", row.source));
            for (thesis, tagnav) in &row.cells {
                // No ratio where either method never got a fix in any run.
                let ratio = mean(tagnav) / mean(thesis);
                let ratio = if ratio.is_finite() && ratio > 0.0 {
                    format!("{ratio:.2}x")
                } else {
                    "-".into()
                };
                s.push_str(&format!(" {} | {} | {ratio} |", cell(thesis), cell(tagnav)));
            }
            s.push('\n');
        }
        s.push_str("| the thesis's real robot |");
        for (_, figure) in &self.experiments {
            s.push_str(&format!(" {:.2} | - | - |", 100.0 * figure));
        }
        s.push('\n');
        s
    }
}
