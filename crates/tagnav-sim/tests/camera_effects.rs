#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! The rendered camera's optical and timing effects against what they do on a real
//! camera: rolling-shutter rows taken at their own poses, lens blur widening an edge by its
//! sigma, vignetting darkening the corners by its fraction, light varying across the arena.

use nalgebra::{Matrix3, Point2, Vector3};
use tagnav_core::{CameraModel, MappedTag, RobotConfig, Se2, Se3};
use tagnav_sim::render::{Readout, Renderer};
use tagnav_sim::{CameraSensor, World};

/// A noise-free, blur-free renderer on one thread with `sensor`'s effects.
fn renderer(world: &World, sensor: CameraSensor, seed: u64) -> Renderer {
    let sensor = CameraSensor {
        threads: 1,
        ..sensor
    };
    let mut r = Renderer::new(
        world,
        world.tags(),
        CameraModel::d435_640x480(),
        sensor,
        seed,
    )
    .unwrap();
    r.set_noise(0.0, 0.0);
    r
}

/// A level camera `distance` m in front of `tag`, looking at its centre.
fn facing(tag: &MappedTag, distance: f64) -> Se3 {
    let normal = tag.map_from_tag.rotation.rotate(&Vector3::z());
    let centre = tag.map_from_tag.translation;
    let z = -Vector3::new(normal.x, normal.y, 0.0).normalize();
    let y = Vector3::new(0.0, 0.0, -1.0);
    let x = y.cross(&z);
    let r = Matrix3::from_columns(&[x, y, z]);
    Se3::from_rt(&r, &(centre - z * distance))
}

fn still(pose: Se3) -> [Se3; 3] {
    [pose; 3]
}

/// A frame of exposure `e` (s) at the nominal 8 ms exposure's level (the gain makes it up).
fn frame(r: &Renderer, poses: &[Se3; 3], e: f64) -> Vec<u8> {
    r.render(poses, 0.008 / e, e, 7).unwrap().0.data().to_vec()
}

fn render(r: &Renderer, poses: &[Se3; 3]) -> Vec<u8> {
    frame(r, poses, 0.008)
}

fn project(pose: &Se3, p: &nalgebra::Point3<f64>) -> Point2<f64> {
    CameraModel::d435_640x480()
        .project(&pose.inverse().transform_point(p))
        .unwrap()
}

#[test]
fn each_row_of_a_rolling_shutter_frame_is_the_global_frame_at_that_rows_pose() {
    let world = World::builtin("small-arena").unwrap();
    let base_from_camera = RobotConfig::turtlebot2().base_from_camera;
    let readout = 0.03;
    // Turning at 2 rad/s (about 18 px of shift at the top and bottom rows) while driving
    // at 0.8 m/s (parallax: the floor's shift grows toward the image's bottom corners).
    let at = |t: f64| Se2::new(1.0 + 0.8 * t, 0.7, 2.0 * t).to_se3() * base_from_camera;
    // A short exposure (0.1 ms, blur well under a pixel): the skew comes from the readout.
    let e = 1e-4;
    let poses = [at(-e / 2.0), at(0.0), at(e / 2.0)];
    let rows = Readout {
        map_from_camera_first: at(-readout / 2.0),
        map_from_camera_last: at(readout / 2.0),
    };
    let global = renderer(&world, CameraSensor::default(), 1);
    let rolling = renderer(
        &world,
        CameraSensor {
            readout_s: readout,
            ..Default::default()
        },
        1,
    );
    let img = rolling
        .render_rolling(&poses, Some(&rows), 0.008 / e, e, 7)
        .unwrap()
        .0;
    // `render` takes the readout from the exposure at constant velocity: the same motion.
    let img2 = rolling.render(&poses, 0.008 / e, e, 7).unwrap().0;
    let same = img
        .data()
        .iter()
        .zip(img2.data())
        .filter(|(a, b)| (**a as i32 - **b as i32).abs() > 1)
        .count();
    assert!(same < 100, "{same} pixels differ between the two readouts");
    let mid = frame(&global, &poses, e);
    let (w, h) = (640usize, 480usize);
    let row_diff = |a: &[u8], b: &[u8], j: usize| {
        a[j * w..(j + 1) * w]
            .iter()
            .zip(&b[j * w..(j + 1) * w])
            .map(|(&x, &y)| (x as f64 - y as f64).abs())
            .sum::<f64>()
            / w as f64
    };
    for j in [20usize, 120, 360, 460] {
        let tau = j as f64 / (h - 1) as f64 - 0.5;
        let t = tau * readout;
        let own = frame(&global, &[at(t - e / 2.0), at(t), at(t + e / 2.0)], e);
        let d_own = row_diff(img.data(), &own, j);
        let d_mid = row_diff(img.data(), &mid, j);
        println!("row {j}: |rolling - own pose| {d_own:.2}, |rolling - mid pose| {d_mid:.2}");
        assert!(
            d_own < 2.5,
            "row {j}: {d_own} gray levels from its own pose's frame"
        );
        assert!(
            d_own < 0.25 * d_mid,
            "row {j}: {d_own} vs {d_mid} from the mid pose's"
        );
    }
    // The middle rows are the mid pose's.
    assert!(row_diff(img.data(), &mid, 240) < 1.0);
    // A zero readout is the global shutter, bit for bit, whatever the poses given.
    let g = global
        .render_rolling(&poses, Some(&rows), 0.008 / e, e, 7)
        .unwrap()
        .0;
    assert!(g.data() == mid.as_slice());
}

/// The spread (variance, px^2) of the gradient across the left edge of `tag`'s black
/// border, over the middle third of its rows, seen from `pose`.
fn edge_spread(img: &[u8], tag: &MappedTag, pose: &Se3) -> f64 {
    let c = tag.corners_in_map().map(|p| project(pose, &p));
    // Corners: bottom-left, bottom-right, top-right, top-left (tag frame, y up).
    let (xl, y0, y1) = (
        0.5 * (c[0].x + c[3].x),
        c[3].y.min(c[2].y),
        c[0].y.max(c[1].y),
    );
    let (mut var, mut n) = (0.0, 0);
    let w = 640;
    for j in (y0 + (y1 - y0) / 3.0) as usize..(y1 - (y1 - y0) / 3.0) as usize {
        let lo = xl as usize - 7;
        let prof: Vec<f64> = (lo..lo + 15).map(|i| img[j * w + i] as f64).collect();
        let d: Vec<f64> = prof.windows(2).map(|p| (p[0] - p[1]).max(0.0)).collect();
        let total: f64 = d.iter().sum();
        let mean = d.iter().enumerate().map(|(k, v)| k as f64 * v).sum::<f64>() / total;
        var += d
            .iter()
            .enumerate()
            .map(|(k, v)| (k as f64 - mean).powi(2) * v)
            .sum::<f64>()
            / total;
        n += 1;
    }
    var / n as f64
}

#[test]
fn lens_blur_adds_its_variance_to_an_edge_and_vignetting_darkens_the_corners() {
    let world = World::builtin("small-arena").unwrap();
    let tag = &world.tags()[0];
    let pose = facing(tag, 0.6);
    let sharp = renderer(&world, CameraSensor::default(), 1);
    let img = render(&sharp, &still(pose));
    let base = edge_spread(&img, tag, &pose);
    for sigma in [0.7, 1.2] {
        let soft = renderer(
            &world,
            CameraSensor {
                defocus_sigma_px: sigma,
                ..Default::default()
            },
            1,
        );
        let spread = edge_spread(&render(&soft, &still(pose)), tag, &pose);
        println!("sigma {sigma}: edge spread {base:.3} -> {spread:.3} px^2");
        // A convolution adds its variance (quantization to 8 bits blurs the sums a little).
        assert!(
            (spread - base - sigma * sigma).abs() < 0.12 + 0.1 * sigma * sigma,
            "sigma {sigma}: edge spread {base} -> {spread} px^2"
        );
    }
    // Vignetting: the corners keep 1 - V of their light, the centre all of it.
    let v = 0.3;
    let dark = renderer(
        &world,
        CameraSensor {
            vignetting: v,
            ..Default::default()
        },
        1,
    );
    let vig = render(&dark, &still(pose));
    let block = |img: &[u8], i0: usize, j0: usize| {
        (j0..j0 + 4)
            .flat_map(|j| (i0..i0 + 4).map(move |i| img[j * 640 + i] as f64))
            .sum::<f64>()
    };
    for (i0, j0) in [(0, 0), (636, 0), (0, 476), (636, 476)] {
        let (on, off) = (block(&vig, i0, j0), block(&img, i0, j0));
        assert!(
            off > 16.0 * 40.0,
            "corner ({i0}, {j0}) too dark to measure: {off}"
        );
        let ratio = on / off;
        // The 4 x 4 block's centre lies 1.5 px in from the corner pixel's.
        assert!(
            (ratio - (1.0 - v)).abs() < 0.02,
            "corner ({i0}, {j0}): {ratio}"
        );
    }
    let ratio = block(&vig, 318, 238) / block(&img, 318, 238);
    assert!((ratio - 1.0).abs() < 0.01, "centre: {ratio}");
}

#[test]
fn light_varies_smoothly_across_the_arena_within_its_amplitude() {
    let world = World::builtin("large-arena").unwrap();
    let a = 0.25;
    let uniform = renderer(&world, CameraSensor::default(), 1);
    let varied = |seed| {
        renderer(
            &world,
            CameraSensor {
                light_variation: a,
                ..Default::default()
            },
            seed,
        )
    };
    let ratios = |r: &Renderer| -> Vec<f64> {
        world
            .tags()
            .iter()
            .map(|tag| {
                let pose = facing(tag, 0.8);
                let c = project(&pose, &nalgebra::Point3::from(tag.map_from_tag.translation));
                // The tag's white cells (the black ones sit a few levels above zero).
                let pixels: Vec<usize> = (c.y as usize - 25..c.y as usize + 25)
                    .flat_map(|j| (c.x as usize - 25..c.x as usize + 25).map(move |i| j * 640 + i))
                    .collect();
                // At half the level: no white clipped at 255 under the brighter light.
                let dim = |r: &Renderer| r.render(&still(pose), 0.5, 0.008, 7).unwrap().0;
                let (on, off) = (dim(r), dim(&uniform));
                let white: Vec<usize> =
                    pixels.into_iter().filter(|&p| off.data()[p] > 50).collect();
                assert!(
                    white.len() > 200,
                    "tag {}: {} white pixels",
                    tag.id,
                    white.len()
                );
                let sum = |img: &tagnav_core::GrayImage| {
                    white.iter().map(|&p| img.data()[p] as f64).sum::<f64>()
                };
                sum(&on) / sum(&off)
            })
            .collect()
    };
    let one = ratios(&varied(1));
    let other = ratios(&varied(2));
    println!("tag light ratios, seed 1: {one:.3?}; seed 2: {other:.3?}");
    for &q in one.iter().chain(&other) {
        assert!(q > 1.0 - a - 0.02 && q < 1.0 + a + 0.02, "ratio {q}");
    }
    let spread = |v: &[f64]| {
        v.iter().copied().fold(f64::MIN, f64::max) - v.iter().copied().fold(f64::MAX, f64::min)
    };
    assert!(spread(&one) > 0.1, "seed 1: tags lit alike {one:?}");
    assert!(
        one.iter().zip(&other).any(|(x, y)| (x - y).abs() > 0.05),
        "the seed does not change the light"
    );
}

/// With every effect on, a frame is the same bytes on one thread, on rayon's pool and on
/// the portable build (the x86-64-v3 build is the one-thread default where the CPU has it).
#[test]
fn effect_frames_do_not_depend_on_threads_or_the_build() {
    let world = World::builtin("small-arena").unwrap();
    let base_from_camera = RobotConfig::turtlebot2().base_from_camera;
    let sensor = CameraSensor {
        readout_s: 0.025,
        defocus_sigma_px: 0.7,
        vignetting: 0.3,
        light_variation: 0.25,
        ..Default::default()
    };
    let poses = [-0.008, 0.0, 0.008]
        .map(|dt| Se2::new(1.0 + 0.2 * dt, 0.7, 0.67 * dt).to_se3() * base_from_camera);
    let frame = |threads: usize, fast: bool| {
        let mut r = Renderer::new(
            &world,
            world.tags(),
            CameraModel::d435_640x480(),
            CameraSensor { threads, ..sensor },
            1,
        )
        .unwrap();
        r.set_fast_path(fast);
        r.render(&poses, 1.0, 0.016, 7).unwrap().0
    };
    let one = frame(1, true);
    assert!(
        one.data() == frame(0, true).data(),
        "the pool's frame differs"
    );
    assert!(
        one.data() == frame(1, false).data(),
        "the portable build's frame differs"
    );
    // And the effects changed it.
    let plain = Renderer::new(
        &world,
        world.tags(),
        CameraModel::d435_640x480(),
        CameraSensor::default(),
        1,
    )
    .unwrap()
    .render(&poses, 1.0, 0.016, 7)
    .unwrap()
    .0;
    assert!(one.data() != plain.data());
}

/// The geometric camera's rolling-shutter corners and the rendered rolling-shutter frame
/// agree: the tag's left border edge in the rendered rows lies on the line through the
/// geometric camera's left corners (and not on the mid pose's).
#[test]
fn geometric_rolling_corners_match_the_rendered_rolling_frame() {
    let world = World::builtin("small-arena").unwrap();
    let tag = &world.tags()[0];
    let camera = CameraModel::d435_640x480();
    let centre = facing(tag, 0.6);
    // Panning at 3 rad/s about the camera's vertical (its y) axis: 0.12 px per row.
    let at = |t: f64| {
        centre
            * Se3::new(
                tagnav_core::So3::exp(&Vector3::new(0.0, 3.0 * t, 0.0)),
                Vector3::zeros(),
            )
    };
    let (readout, e) = (0.03, 1e-4);
    let rows = Readout {
        map_from_camera_first: at(-readout / 2.0),
        map_from_camera_last: at(readout / 2.0),
    };
    let r = renderer(
        &world,
        CameraSensor {
            readout_s: readout,
            ..Default::default()
        },
        1,
    );
    let poses = [at(-e / 2.0), at(0.0), at(e / 2.0)];
    let img = r
        .render_rolling(&poses, Some(&rows), 0.008 / e, e, 7)
        .unwrap()
        .0;
    let rolled =
        tagnav_sim::geometric::rolling_corners(&world, tag, &camera, &centre, Some(&rows)).unwrap();
    let mid = tagnav_sim::geometric::rolling_corners(&world, tag, &camera, &centre, None).unwrap();
    // Left edge: bottom-left corner 0, top-left corner 3.
    let x_on = |c: &[Point2<f64>; 4], y: f64| {
        let (a, b) = (c[3], c[0]);
        a.x + (b.x - a.x) * (y - a.y) / (b.y - a.y)
    };
    let mut worst: f64 = 0.0;
    let mut mid_off: f64 = 0.0;
    for f in [0.2, 0.35, 0.65, 0.8] {
        let y = rolled[3].y + f * (rolled[0].y - rolled[3].y);
        let j = y as usize;
        let yc = j as f64 + 0.5;
        let x_exp = x_on(&rolled, yc);
        // The 50 % crossing (white margin to black border) along row j.
        let lo = x_exp as usize - 10;
        let prof: Vec<f64> = (lo..lo + 21)
            .map(|i| img.data()[j * 640 + i] as f64)
            .collect();
        let (white, black) = (prof[0], prof[20]);
        let half = 0.5 * (white + black);
        let k = prof.iter().position(|&v| v < half).unwrap();
        let x = lo as f64 + (k - 1) as f64 + 0.5 + (prof[k - 1] - half) / (prof[k - 1] - prof[k]);
        let err = (x - x_exp).abs();
        println!(
            "row {j}: edge at {x:.2}, geometric {x_exp:.2}, mid pose {:.2}",
            x_on(&mid, yc)
        );
        worst = worst.max(err);
        mid_off = mid_off.max((x - x_on(&mid, yc)).abs());
    }
    assert!(
        worst < 0.5,
        "rendered edge {worst} px from the geometric camera's"
    );
    assert!(
        mid_off > 3.0,
        "the rolling shutter moved the edge by only {mid_off} px"
    );
}
