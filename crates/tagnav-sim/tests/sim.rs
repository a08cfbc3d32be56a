#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Simulator behaviour against independent truth: analytic laser ranges, odometry noise
//! statistics, rendered tag edges where the camera model projects them, collisions, faults,
//! determinism.

use nalgebra::{Point2, Point3};
use tagnav_core::{CameraModel, OdometryReading, RobotConfig, Se2, VelocityCommand};
use tagnav_sim::render::Renderer;
use tagnav_sim::{driver_by_name, CameraKind, CameraSensor, Fault, SimConfig, Simulator, World};

fn quiet_config(seed: u64) -> SimConfig {
    SimConfig {
        seed,
        camera: CameraKind::Geometric,
        laser: false,
        ..SimConfig::default()
    }
}

/// Distance from (x, y) along angle a to the walls of the axis-aligned box [0, w] x [0, h].
fn box_distance(x: f64, y: f64, a: f64, w: f64, h: f64) -> f64 {
    let (c, s) = (a.cos(), a.sin());
    let mut t = f64::INFINITY;
    if c > 1e-12 {
        t = t.min((w - x) / c);
    }
    if c < -1e-12 {
        t = t.min(-x / c);
    }
    if s > 1e-12 {
        t = t.min((h - y) / s);
    }
    if s < -1e-12 {
        t = t.min(-y / s);
    }
    t
}

#[test]
fn laser_ranges_match_analytic_distances_within_the_noise_model() {
    let world = World::builtin("small-arena").unwrap();
    let start = Se2::new(0.8, 1.1, 0.3);
    let mut sim = Simulator::new(
        world,
        SimConfig {
            laser: true,
            start: Some(start),
            ..quiet_config(5)
        },
    )
    .unwrap();
    let cfg = sim.config().laser_config;
    let mut normalized = Vec::new();
    let mut beams = 0;
    let mut missing = 0;
    while normalized.len() < 20 * 360 - 200 || sim.time() < 4.0 {
        let tick = sim.step(VelocityCommand::stop()).unwrap();
        let Some(scan) = tick.scan else { continue };
        assert_eq!(scan.ranges.len(), 360);
        for (i, r) in scan.ranges.iter().enumerate() {
            beams += 1;
            let truth = box_distance(start.x, start.y, start.theta + scan.angle(i), 2.0, 2.0);
            let bound = tagnav_sim::laser::error_bound(&cfg, truth);
            match r {
                Some(r) => {
                    assert!(
                        (r - truth).abs() <= bound + 1e-12,
                        "beam {i}: {r} vs {truth}"
                    );
                    normalized.push((r - truth) / bound);
                }
                None => missing += 1,
            }
        }
        if sim.time() > 10.0 {
            break;
        }
    }
    let n = normalized.len() as f64;
    let mean = normalized.iter().sum::<f64>() / n;
    let std = (normalized.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / n).sqrt();
    // Gaussian of sigma = bound / 2 truncated at 2 sigma: std = 0.5 * 0.8796 of the bound.
    assert!(mean.abs() < 0.03, "mean {mean}");
    assert!((std - 0.4398).abs() < 0.03, "std {std}");
    let drop = missing as f64 / beams as f64;
    assert!(drop < 4.0 * cfg.dropout + 0.002, "dropout {drop}");
}

#[test]
fn laser_sees_into_the_u_trap() {
    // From the obstacle course's start, beam 0 runs along y = 2.5 into the U's mouth
    // (x = 2.2) and hits its inner back face at x = 2.6.
    let world = World::builtin("obstacle-course").unwrap();
    let d = tagnav_sim::laser::cast(&world, &Point2::new(0.6, 2.5), 0.0).unwrap();
    assert!((d - 2.0).abs() < 1e-12, "{d}");
    let d = tagnav_sim::laser::cast(&world, &Point2::new(0.6, 2.5), std::f64::consts::PI).unwrap();
    assert!((d - 0.6).abs() < 1e-12, "{d}");
}

fn wheel_distances(sim: &Simulator, reading: OdometryReading) -> (f64, f64) {
    let cfg = sim.robot().config;
    let k = std::f64::consts::TAU * cfg.wheel_radius / cfg.ticks_per_revolution;
    match reading {
        OdometryReading::Ticks { left, right } => (left as f64 * k, right as f64 * k),
        other => panic!("expected ticks, got {other:?}"),
    }
}

/// Per-wheel distance errors after a straight drive, over many seeds.
fn straight_errors(scale_sigma: f64, walk: f64, runs: u64) -> (Vec<f64>, f64) {
    let world = World::builtin("large-arena").unwrap();
    let mut errs = Vec::new();
    let mut length = 0.0;
    for seed in 0..runs {
        let mut cfg = quiet_config(1000 + seed);
        cfg.odometry_noise.scale_sigma = scale_sigma;
        cfg.odometry_noise.walk = walk;
        let mut sim = Simulator::new(world.clone(), cfg).unwrap();
        let mut last = sim.initial_odometry();
        while sim.time() < 10.0 {
            last = sim.step(VelocityCommand::new(0.3, 0.0)).unwrap().odometry;
        }
        let travelled = sim.truth().x - 1.0;
        let (l, r) = wheel_distances(&sim, last.reading);
        errs.push(l - travelled);
        errs.push(r - travelled);
        length = travelled;
    }
    (errs, length)
}

#[test]
fn odometry_drift_matches_the_configured_noise() {
    for (scale, walk) in [(0.005, 0.003), (0.0, 0.004)] {
        let (errs, l) = straight_errors(scale, walk, 150);
        let n = errs.len() as f64;
        let mean = errs.iter().sum::<f64>() / n;
        let var = errs.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / n;
        let expected = scale * scale * l * l + walk * walk * l;
        let ratio = var / expected;
        assert!(
            (0.75..1.3).contains(&ratio),
            "scale {scale} walk {walk}: var {var:e} expected {expected:e}"
        );
        assert!(mean.abs() < 3.0 * (expected / n).sqrt(), "mean {mean}");
    }
}

#[test]
fn robot_respects_its_limits() {
    let world = World::builtin("large-arena").unwrap();
    let mut sim = Simulator::new(world, quiet_config(1)).unwrap();
    let lim = sim.robot().limits;
    let dt = sim.dt();
    let mut prev = sim.truth();
    let mut prev_v = 0.0;
    for _ in 0..300 {
        let t = sim.step(VelocityCommand::new(5.0, 0.0)).unwrap();
        let v = t.truth.distance(&prev) / dt;
        assert!(v <= lim.max_v + 1e-9);
        assert!((v - prev_v) / dt <= lim.max_acc_v + 1e-6);
        prev = t.truth;
        prev_v = v;
    }
    assert!((prev_v - lim.max_v).abs() < 1e-9);
}

#[test]
fn collision_stops_the_robot_at_contact() {
    let world = World::builtin("small-arena").unwrap();
    let mut sim = Simulator::new(
        world,
        SimConfig {
            start: Some(Se2::new(1.0, 1.0, 0.0)),
            ..quiet_config(2)
        },
    )
    .unwrap();
    let r = sim.robot().footprint.circumscribed_radius();
    let mut hit = false;
    for _ in 0..1500 {
        hit |= sim.step(VelocityCommand::new(0.3, 0.0)).unwrap().collided;
    }
    assert!(hit);
    let x = sim.truth().x;
    assert!(x < 2.0 - r && x > 2.0 - r - 0.01, "stopped at {x}");
}

#[test]
fn a_tag_is_in_view_in_every_frame_of_the_small_arena_circle() {
    let world = World::builtin("small-arena").unwrap();
    let mut driver = driver_by_name("circle", &world, 1).unwrap();
    let mut sim = Simulator::new(world, quiet_config(3)).unwrap();
    let mut frames = 0;
    let mut min_seen = usize::MAX;
    while sim.time() < 17.0 {
        let c = driver.command(sim.time(), &sim.truth());
        let t = sim.step(c).unwrap();
        assert!(!t.collided);
        if let Some(f) = t.frame {
            frames += 1;
            let n = f.detections.unwrap().len();
            if n == 0 {
                eprintln!("no tag at {:.2}: {:?}", f.stamp, f.truth);
            }
            min_seen = min_seen.min(n);
        }
    }
    assert!(frames >= 500);
    assert!(min_seen >= 1, "a frame without tags");
}

#[test]
fn faults_do_what_they_say() {
    let world = World::builtin("small-arena").unwrap();
    let run = |faults: Vec<Fault>| {
        let mut sim = Simulator::new(
            world.clone(),
            SimConfig {
                faults,
                ..quiet_config(9)
            },
        )
        .unwrap();
        let mut ticks = Vec::new();
        while sim.time() < 22.0 {
            ticks.push(sim.step(VelocityCommand::new(0.1, 0.2)).unwrap());
        }
        (sim, ticks)
    };
    let p = SimConfig::default().fault_params;
    let (_, plain) = run(vec![]);
    let (_, dropout) = run(vec![Fault::CameraDropout]);
    let frames_in = |ticks: &[tagnav_sim::SimTick], a: f64, b: f64| {
        ticks
            .iter()
            .filter(|t| t.frame.is_some() && t.time >= a && t.time < b)
            .count()
    };
    assert!(frames_in(&plain, p.dropout.0, p.dropout.1) > 100);
    assert_eq!(frames_in(&dropout, p.dropout.0, p.dropout.1), 0);
    assert!(frames_in(&dropout, 0.0, p.dropout.0) > 100);

    let (_, kid) = run(vec![Fault::Kidnap]);
    let k = kid.iter().position(|t| t.kidnapped).unwrap();
    assert!(kid[k].truth.distance(&kid[k - 1].truth) > 0.3);
    // The encoders only see the step's own motion, not the carrying.
    match (kid[k].odometry.reading, kid[k - 1].odometry.reading) {
        (
            OdometryReading::Ticks { left: a, right: b },
            OdometryReading::Ticks { left: c, right: d },
        ) => {
            assert!((a - c).abs() < 20 && (b - d).abs() < 20);
        }
        _ => panic!("ticks expected"),
    }

    let (sim, _) = run(vec![Fault::MovedTag]);
    let map = sim.world().tag_map();
    let moved = &sim.true_tags()[0];
    let surveyed = map.get(moved.family, moved.id).unwrap();
    let shift = (moved.map_from_tag.translation - surveyed.map_from_tag.translation).norm();
    assert!((shift - p.moved_tag_shift).abs() < 1e-9);

    let (_, slip) = run(vec![Fault::WheelSlip]);
    let diff = |t: &tagnav_sim::SimTick| match t.odometry.reading {
        OdometryReading::Ticks { left, right } => left - right,
        _ => 0,
    };
    let last_plain = diff(plain.last().unwrap());
    let last_slip = diff(slip.last().unwrap());
    assert!(last_slip - last_plain > 500, "{last_plain} {last_slip}");

    let mut sim = Simulator::new(
        world.clone(),
        SimConfig {
            faults: vec![Fault::FalseTags],
            camera: CameraKind::Geometric,
            ..quiet_config(4)
        },
    )
    .unwrap();
    let map = sim.world().tag_map();
    let mut spurious = 0;
    while sim.time() < 10.0 {
        let t = sim.step(VelocityCommand::stop()).unwrap();
        if let Some(f) = t.frame {
            for d in f.detections.unwrap() {
                assert!(map.get(d.family, d.id).is_some());
                // Standing still at the start: the genuine detections repeat exactly up to
                // noise; spurious ones are anywhere.
                spurious += usize::from(d.decision_margin < 60.0);
            }
        }
    }
    assert!(spurious > 10, "{spurious}");
}

fn fnv(h: &mut u64, bytes: &[u8]) {
    for b in bytes {
        *h = (*h ^ *b as u64).wrapping_mul(0x100_0000_01b3);
    }
}

fn run_hash(seed: u64) -> u64 {
    let world = World::builtin("small-arena").unwrap();
    let mut driver = driver_by_name("circle", &world, seed).unwrap();
    let cfg = SimConfig {
        seed,
        camera_model: CameraModel::new(160, 120, 153.75, 153.75, 80.0, 60.0, Default::default())
            .unwrap(),
        faults: vec![Fault::FalseTags, Fault::Blur],
        ..SimConfig::default()
    };
    let mut sim = Simulator::new(world, cfg).unwrap();
    let mut h = 0xcbf2_9ce4_8422_2325;
    while sim.time() < 1.0 {
        let c = driver.command(sim.time(), &sim.truth());
        let t = sim.step(c).unwrap();
        for v in [t.time, t.truth.x, t.truth.y, t.truth.theta] {
            fnv(&mut h, &v.to_le_bytes());
        }
        fnv(&mut h, format!("{:?}", t.odometry).as_bytes());
        if let Some(s) = &t.scan {
            fnv(&mut h, format!("{:?}", s.ranges).as_bytes());
        }
        if let Some(f) = &t.frame {
            fnv(&mut h, f.image.as_ref().unwrap().data());
            fnv(&mut h, format!("{:?}", f.detections).as_bytes());
        }
    }
    h
}

#[test]
fn same_seed_same_bytes() {
    assert_eq!(run_hash(7), run_hash(7));
    assert_ne!(run_hash(7), run_hash(8));
}

/// Position of a box-filtered step edge along row `row` between pixel columns `a` (inside
/// the `from` level) and `b` (inside the `to` level): each pixel's value is the mean over its
/// unit interval, so the fraction of `from` summed over `a..b` is the edge's distance from
/// `a` (exact for an ideal box-filtered step, whatever its sub-pixel phase).
fn edge_position(
    img: &tagnav_core::GrayImage,
    row: usize,
    a: usize,
    b: usize,
    from: f64,
    to: f64,
) -> f64 {
    let r = img.row(row);
    a as f64
        + (a..b)
            .map(|i| (r[i] as f64 - to) / (from - to))
            .sum::<f64>()
}

#[test]
fn rendered_tag_edges_sit_where_the_camera_model_projects_them() {
    let world = World::builtin("small-arena").unwrap();
    let tag = *world.tags().iter().find(|t| t.id == 6).unwrap(); // on the y = 0 wall at x = 0.859, facing +y
    let camera = CameraModel::d435_640x480();
    let mut renderer = Renderer::new(&world, world.tags(), camera, Default::default(), 1).unwrap();
    renderer.set_blur(false);
    renderer.set_noise(0.0, 0.0);
    let base_from_camera = RobotConfig::forward_camera(0.0, 0.0, 0.25);
    // Frontal at 0.8 m, then oblique (about 30 degrees) and off-centre.
    for (bx, by, yaw) in [
        (0.859, 0.8, -std::f64::consts::FRAC_PI_2),
        (1.25, 0.75, -2.0),
        (0.7, 0.6, -1.3),
    ] {
        let map_from_camera = Se2::new(bx, by, yaw).to_se3() * base_from_camera;
        let (img, _) = renderer
            .render(&[map_from_camera; 3], 1.0, 0.008, 1)
            .unwrap();
        let camera_from_map = map_from_camera.inverse();
        let px: Vec<Point2<f64>> = tag
            .corners_in_map()
            .iter()
            .map(|p| camera.project(&camera_from_map.transform_point(p)).unwrap())
            .collect();
        // Vertical border edges (level camera, upright tag): left = corners 0/3, right = 1/2.
        let left = 0.5 * (px[0].x + px[3].x);
        let right = 0.5 * (px[1].x + px[2].x);
        assert!((px[0].x - px[3].x).abs() < 1e-9);
        // Scan rows through the middle of the tag's height; black border levels and white
        // margin levels from the image itself.
        let y_top = px[3].y.max(px[2].y);
        let y_bot = px[0].y.min(px[1].y);
        let mut worst: f64 = 0.0;
        let mut checked = 0;
        for row in (y_top.ceil() as usize + 3)..(y_bot.floor() as usize - 3) {
            let r = img.row(row);
            let cell = (right - left) / 8.0;
            // Levels from the plateaus: white margin outside, black border inside.
            let white = r[(left - 0.5 * cell) as usize] as f64;
            let black = r[(left + 0.5 * cell) as usize] as f64;
            let e = edge_position(
                &img,
                row,
                (left - 0.5 * cell) as usize,
                (left + 0.5 * cell) as usize,
                white,
                black,
            );
            worst = worst.max((e - left).abs());
            let white = r[(right + 0.5 * cell) as usize] as f64;
            let black = r[(right - 0.5 * cell) as usize] as f64;
            let e = edge_position(
                &img,
                row,
                (right - 0.5 * cell) as usize,
                (right + 0.5 * cell) as usize,
                black,
                white,
            );
            worst = worst.max((e - right).abs());
            checked += 1;
        }
        assert!(checked > 20);
        println!("view ({bx}, {by}, {yaw}): {checked} rows, worst edge error {worst:.4} px");
        assert!(
            worst < 0.1,
            "view ({bx}, {by}, {yaw}): worst edge error {worst} px"
        );
        // The projected centre is dark-or-light consistently with the bitmap: sanity check
        // that the tag is drawn upright (top-left border cell is black).
        let tl = Point3::new(-0.07 + 0.005, 0.07 - 0.005, 0.0);
        let p = camera
            .project(&camera_from_map.transform_point(&tag.map_from_tag.transform_point(&tl)))
            .unwrap();
        assert!(img.get(p.x as usize, p.y as usize).unwrap() < 60);
    }
}

/// The renderer's rows are split across rayon's workers (with per-worker scratch rows);
/// the image must not depend on how: one thread and the pool give the same bytes.
#[test]
fn rendering_on_one_thread_and_on_the_pool_gives_the_same_bytes() {
    let world = World::builtin("small-arena").unwrap();
    let camera = CameraModel::d435_640x480();
    let base_from_camera = RobotConfig::turtlebot2().base_from_camera;
    let mut renderers = [1usize, 0].map(|threads| {
        let sensor = CameraSensor {
            threads,
            ..Default::default()
        };
        Renderer::new(&world, world.tags(), camera, sensor, 1).unwrap()
    });
    for (x, y, yaw) in [(1.0, 0.7, 0.0), (0.3, 0.3, 0.8)] {
        let poses = [-0.008, 0.0, 0.008]
            .map(|dt| Se2::new(x + 0.2 * dt, y, yaw + 0.67 * dt).to_se3() * base_from_camera);
        let [one, pool] = renderers
            .each_mut()
            .map(|r| r.render(&poses, 1.0, 0.016, 7).unwrap().0);
        assert!(
            one.data() == pool.data(),
            "view ({x}, {y}, {yaw}): the pool's image differs"
        );
    }
}

/// One renderer shared by two threads rendering different views at once (each frame takes
/// its own buffers from the renderer's pool) gives each view the bytes it gets alone.
#[test]
fn concurrent_renders_of_one_renderer_equal_sequential_ones() {
    let world = World::builtin("small-arena").unwrap();
    let camera = CameraModel::d435_640x480();
    let base_from_camera = RobotConfig::turtlebot2().base_from_camera;
    let sensor = CameraSensor {
        threads: 1,
        ..Default::default()
    };
    let r = Renderer::new(&world, world.tags(), camera, sensor, 1).unwrap();
    let poses = |x: f64, y: f64, yaw: f64| {
        [-0.008, 0.0, 0.008]
            .map(|dt| Se2::new(x + 0.2 * dt, y, yaw + 0.67 * dt).to_se3() * base_from_camera)
    };
    let (pa, pb) = (poses(1.0, 0.7, 0.0), poses(0.6, 1.2, 2.0));
    let alone_a = r.render(&pa, 1.0, 0.016, 7).unwrap().0;
    let alone_b = r.render(&pb, 1.2, 0.012, 8).unwrap().0;
    assert!(alone_a.data() != alone_b.data());
    for _ in 0..3 {
        let (a, b) = rayon::join(
            || r.render(&pa, 1.0, 0.016, 7).unwrap().0,
            || r.render(&pb, 1.2, 0.012, 8).unwrap().0,
        );
        assert!(
            a.data() == alone_a.data(),
            "view a differs when rendered beside b"
        );
        assert!(
            b.data() == alone_b.data(),
            "view b differs when rendered beside a"
        );
    }
}

/// The renderer's x86-64-v3 build (picked at run time on one thread, `tagnav_core::simd`)
/// draws exactly the portable code's frames, blur, noise and tags included. On a CPU
/// without those features both calls run the portable code and the test says so.
#[test]
fn fast_path_renders_the_portable_frames_bit_for_bit() {
    println!(
        "x86-64-v3 path {}",
        if tagnav_core::simd::fast_path_active() {
            "active: comparing it with the portable code"
        } else {
            "not available on this CPU: both calls run the portable code"
        }
    );
    let camera = CameraModel::d435_640x480();
    for (world, x, y, yaw) in [
        ("small-arena", 1.0, 0.7, 0.0),
        ("small-arena", 0.6, 1.2, 2.0),
        ("small-arena", 1.4, 1.4, -2.5),
        ("large-arena", 2.0, 2.5, 1.0),
        ("obstacle-course", 1.0, 1.0, 0.7),
    ] {
        let world = World::builtin(world).unwrap();
        let base_from_camera = RobotConfig::turtlebot2().base_from_camera;
        // One thread: the x86-64-v3 build is the one-thread renderer's.
        let sensor = CameraSensor {
            threads: 1,
            ..Default::default()
        };
        let mut r = Renderer::new(&world, world.tags(), camera, sensor, 1).unwrap();
        let poses = [-0.008, 0.0, 0.008]
            .map(|dt| Se2::new(x + 0.2 * dt, y, yaw + 0.67 * dt).to_se3() * base_from_camera);
        let (fast, fast_mean) = r.render(&poses, 1.0, 0.016, 7).unwrap();
        r.set_fast_path(false);
        let (base, base_mean) = r.render(&poses, 1.0, 0.016, 7).unwrap();
        assert!(
            fast.data() == base.data(),
            "frames differ at ({x}, {y}, {yaw})"
        );
        assert_eq!(fast_mean.to_bits(), base_mean.to_bits());
        // Not a flat frame: the comparison is of textured views.
        let (lo, hi) = (
            fast.data().iter().min().unwrap(),
            fast.data().iter().max().unwrap(),
        );
        assert!(hi - lo > 100, "flat frame ({lo}..{hi})");
    }
}

/// Half-rate shading (the default) against every pixel shaded, on the same views, noise and
/// blur: tags and edges are always shaded, so only smooth texture is interpolated, and no
/// pixel may move by more than half of `HALF_RATE_MAX_STEP` (6 gray levels) plus rounding.
#[test]
fn half_rate_shading_stays_within_a_few_gray_levels_of_full_shading() {
    let world = World::builtin("small-arena").unwrap();
    let camera = CameraModel::d435_640x480();
    let base_from_camera = RobotConfig::turtlebot2().base_from_camera;
    let mut renderers = [true, false].map(|half_rate_shading| {
        let sensor = CameraSensor {
            half_rate_shading,
            ..Default::default()
        };
        Renderer::new(&world, world.tags(), camera, sensor, 1).unwrap()
    });
    let (mut sum, mut max, mut n, mut changed) = (0.0, 0, 0usize, 0usize);
    for (x, y, yaw) in [
        (1.0, 0.7, 0.0),
        (0.6, 1.2, 2.0),
        (1.4, 1.4, -2.5),
        (0.3, 0.3, 0.8),
    ] {
        let poses = [-0.008, 0.0, 0.008]
            .map(|dt| Se2::new(x + 0.2 * dt, y, yaw + 0.67 * dt).to_se3() * base_from_camera);
        let [half, full] = renderers
            .each_mut()
            .map(|r| r.render(&poses, 1.0, 0.016, 7).unwrap().0);
        for (&a, &b) in half.data().iter().zip(full.data()) {
            let d = (a as i32 - b as i32).abs();
            sum += d as f64;
            max = max.max(d);
            changed += (d != 0) as usize;
            n += 1;
        }
    }
    let mean = sum / n as f64;
    println!(
        "half-rate vs full shading: mean |diff| {mean:.3}, max {max} gray levels, {:.1} % of pixels differ",
        100.0 * changed as f64 / n as f64
    );
    assert!(changed > 0, "half-rate shading interpolated nothing");
    assert!(mean < 0.1, "mean |diff| {mean}");
    assert!(max <= 4, "max |diff| {max}");
}

#[test]
fn large_arena_tour_sees_tags_only_now_and_then() {
    let world = World::builtin("large-arena").unwrap();
    let mut driver = driver_by_name("tour", &world, 1).unwrap();
    let mut sim = Simulator::new(world, quiet_config(6)).unwrap();
    let (mut frames, mut with_tags) = (0, 0);
    while !driver.done() && sim.time() < 300.0 {
        let c = driver.command(sim.time(), &sim.truth());
        let t = sim.step(c).unwrap();
        assert!(!t.collided, "collided at {:?}", t.truth);
        if let Some(f) = t.frame {
            frames += 1;
            with_tags += usize::from(!f.detections.unwrap().is_empty());
        }
    }
    assert!(driver.done(), "tour not finished after {} s", sim.time());
    let share = with_tags as f64 / frames as f64;
    println!(
        "tour {:.1} s, tags in {:.0} % of frames",
        sim.time(),
        100.0 * share
    );
    assert!((0.05..0.8).contains(&share), "{share}");
}
