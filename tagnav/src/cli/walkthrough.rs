//! `tagnav sim --walkthrough handheld|planar --export-walkthrough DIR`: a simulated
//! walk-through written as the inputs of `tagnav map` (`tagnav::walkthrough`).

use super::out::outln;
use super::sim::Args;
use anyhow::Context;
use std::process::ExitCode;
use tagnav::scenarios::SimSpec;
use tagnav::walkthrough::{simulate_walkthrough, WalkKind, WalkSpec};
use tagnav_sim::CameraKind;

/// Runs a walk-through export.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let (Some(kind), Some(dir)) = (&args.walkthrough, &args.export_walkthrough) else {
        anyhow::bail!("--walkthrough needs --export-walkthrough DIR");
    };
    if args.export_bag.is_some() || args.export_recording.is_some() || !args.faults.is_empty() {
        anyhow::bail!(
            "--walkthrough writes only its folder: leave out --export-bag, --export-recording and --fault"
        );
    }
    let (name, params) = kind.split_once(':').unwrap_or((kind.as_str(), ""));
    let kind: WalkKind = name.parse()?;
    let nums = params
        .split(',')
        .filter(|p| !p.trim().is_empty())
        .map(|p| {
            p.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v > 0.0)
                .with_context(|| format!("--walkthrough {name}: `{p}` is not a positive number"))
        })
        .collect::<anyhow::Result<Vec<f64>>>()?;
    let most = if kind == WalkKind::Handheld { 3 } else { 1 };
    if nums.len() > most {
        anyhow::bail!("--walkthrough: handheld[:SPEED,HEIGHT,RATE] or planar[:RATE] (m/s, m, Hz)");
    }
    let world = SimSpec::new(&args.world, "tour", 1.0)
        .load_world()
        .with_context(|| format!("world {}", args.world))?;
    let driver = args.driver.clone().unwrap_or_else(|| "tour".into());
    let mut spec = WalkSpec::new(
        kind,
        &driver,
        args.seed,
        args.duration.unwrap_or(f64::INFINITY),
    );
    match (kind, nums.as_slice()) {
        (WalkKind::Handheld, n) => {
            if let Some(v) = n.first() {
                spec.handheld.speed = *v;
            }
            if let Some(v) = n.get(1) {
                spec.handheld.height = *v;
            }
            if let Some(v) = n.get(2) {
                spec.camera_hz = *v;
            }
        }
        (WalkKind::Planar, n) => {
            if let Some(v) = n.first() {
                spec.camera_hz = *v;
            }
        }
    }
    if let Some(c) = &args.camera {
        spec.camera = c.parse::<CameraKind>()?;
    }
    let _lock = tagnav_io::lock_folder(dir)?;
    let t0 = std::time::Instant::now();
    let mut bar = None;
    let walk = simulate_walkthrough(&world, &spec, |done, total| {
        let b = bar
            .get_or_insert_with(|| super::sim::progress_bar(total as f64 / 10.0, "walk-through"));
        if let Some(b) = b {
            b.set_position(done as u64);
            b.set_message(format!("{done}/{total} frames"));
        }
    })
    .with_context(|| format!("walk-through of {}", world.name()))?;
    if let Some(Some(b)) = bar {
        b.finish_and_clear();
    }
    let files = walk.write(dir)?;
    if walk.detections.is_empty() {
        eprintln!(
            "warning: no tag was seen on this walk-through (no anchor.yaml): the world's tags are too small, low or far for this rig (the hall world is built for walk-throughs)"
        );
    }
    let duration = walk.truth.poses.last().map_or(0.0, |p| p.stamp);
    let seen: std::collections::BTreeSet<_> =
        walk.detections.iter().map(|d| (d.family, d.id)).collect();
    outln!(
        "{} walk-through of {} ({} driver, seed {}, {} camera): {:.1} s, {:.1} m, {} cameras x {} frames, {} detections of {} of the {} tags; {:.1} s wall",
        match kind {
            WalkKind::Handheld => "hand-held",
            WalkKind::Planar => "planar",
        },
        world.name(),
        driver,
        args.seed,
        match spec.camera {
            CameraKind::Geometric => "geometric",
            CameraKind::Rendered => "rendered",
        },
        duration,
        walk.length_m(),
        walk.rig.cameras.len(),
        walk.frames,
        walk.detections.len(),
        seen.len(),
        walk.truth_map.len(),
        t0.elapsed().as_secs_f64()
    )?;
    let d = dir.display();
    outln!("wrote {} files to {d}; map it with:", files.len())?;
    outln!(
        "  tagnav map --detections {d}/detections.jsonl --cameras {d}/camchain.yaml --odom {d}/odom.tum --anchor {d}/anchor.yaml{} --out {d}/map.yaml --report {d}/map_report.json --compare {d}/truth.yaml",
        if kind == WalkKind::Planar { " --planar" } else { "" }
    )?;
    Ok(ExitCode::SUCCESS)
}

/// Seed offset of the first drive of `--map-from-walkthrough` (the second drive, localized
/// on the built map, uses `--seed` itself, so their noise differs).
pub const FIRST_DRIVE_SEED_OFFSET: u64 = 1000;

/// `sim --map-from-walkthrough KIND`: a first drive (a walk-through of `kind` along
/// `--driver`'s route, else the world's tour, with seed `--seed + 1000`, geometric camera) mapped by `tagnav map`'s mapper, anchored on the tag seen
/// most, at its true pose (so the built map is in the world's frame); the walk-through's
/// files in `OUT/walkthrough/`, the built map in `OUT/built_map.yaml` with its plot.
/// Returns the built map.
pub fn map_from_walkthrough(args: &Args, kind: &str) -> anyhow::Result<tagnav_core::TagMap> {
    let kind: WalkKind = kind.parse()?;
    // the first drive follows the run's route (--driver, else the world's tour)
    let driver = args.driver.as_deref().unwrap_or("tour");
    let world = SimSpec::new(&args.world, driver, 1.0)
        .load_world()
        .with_context(|| format!("world {}", args.world))?;
    let seed = args.seed.wrapping_add(FIRST_DRIVE_SEED_OFFSET);
    let spec = WalkSpec::new(kind, driver, seed, f64::INFINITY);
    let walk = simulate_walkthrough(&world, &spec, |_, _| {})
        .with_context(|| format!("first drive: walk-through of {}", world.name()))?;
    walk.write(&args.out.join("walkthrough"))?;
    let anchor = walk
        .anchor_tag()
        .context("first drive: no tag seen, nothing to map")?;
    let rig: Vec<tagnav_mapping::MapCamera> = walk
        .rig
        .cameras
        .iter()
        .map(|c| tagnav_mapping::MapCamera {
            name: c.name.clone(),
            model: c.model,
            body_from_camera: c.body_from_camera,
        })
        .collect();
    let observations: Vec<tagnav_mapping::TagObservation> = walk
        .detections
        .iter()
        .map(|d| tagnav_mapping::TagObservation {
            stamp: d.stamp,
            camera: d.camera,
            family: d.family,
            id: d.id,
            corners: d.corners,
            size: d.size,
        })
        .collect();
    let config = tagnav_mapping::MapperConfig {
        planar: kind == WalkKind::Planar,
        pixel_sigma: spec.pixel_sigma,
        ..tagnav_mapping::MapperConfig::default()
    };
    let result =
        tagnav_mapping::build_map(&rig, &observations, &walk.odometry, Some(&anchor), &config)
            .context("first drive: mapping")?;
    let stats = |t: &tagnav_core::MappedTag| {
        let s = result
            .report
            .tags
            .iter()
            .find(|s| s.family == t.family && s.id == t.id)?;
        let mut covariance = [0.0; 36];
        for (k, v) in covariance.iter_mut().enumerate() {
            *v = s.covariance[(k / 6, k % 6)];
        }
        Some(tagnav_io::TagMapStats {
            views: s.views,
            covariance,
        })
    };
    let path = args.out.join("built_map.yaml");
    tagnav_io::write_atomic(
        &path,
        tagnav_io::built_tag_map_yaml(&result.map, stats).as_bytes(),
    )?;
    let plot = tagnav::plots::map_plot::MapPlot::from_result(
        format!(
            "built from the first drive ({} walk-through)",
            name_of(kind)
        ),
        &result,
        Some(&walk.truth_map),
    );
    tagnav::plots::map_plot::write_map_plot(&plot, &args.out.join("built_map"))?;
    let c = tagnav_mapping::compare_maps(&result.map, &walk.truth_map);
    outln!(
        "first drive ({} walk-through, seed {seed}, {:.0} s): {} of {} tags mapped, {}; {}",
        name_of(kind),
        walk.truth.poses.last().map_or(0.0, |p| p.stamp),
        result.map.len(),
        walk.truth_map.len(),
        c.map_or("no tag in common with the world".to_string(), |c| format!(
            "position error median {:.2} mm, max {:.2} mm, yaw max {:.3} deg",
            1e3 * c.median_m,
            1e3 * c.max_m,
            c.max_yaw_deg
        )),
        path.display()
    )?;
    for t in &result.report.rejected {
        eprintln!(
            "warning: first drive: tag {} {} not mapped: {}",
            t.family, t.id, t.reason
        );
    }
    Ok(result.map)
}

fn name_of(kind: WalkKind) -> &'static str {
    match kind {
        WalkKind::Handheld => "hand-held",
        WalkKind::Planar => "planar",
    }
}
