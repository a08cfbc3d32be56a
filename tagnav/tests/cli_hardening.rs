#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Hostile input and output, command by command (issue 24's probes): special files as
//! inputs and outputs, endless files, truncated JPEGs, closed or full stdout, absurd
//! numbers, two runs into one folder, a killed recording export. Each gets a clear error
//! naming the file, field or range, a non-zero status, no panic, no hang, no leftover.

mod common;

use common::{scratch, tagnav};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Longest any probe may take (a hang is a failure, not a stuck test).
const TIMEOUT: Duration = Duration::from_secs(60);

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn example(name: &str) -> PathBuf {
    repo().join("examples/recording").join(name)
}

fn evo(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/evo")
        .join(name)
}

/// Runs `cmd` with stdin closed; kills it and fails the test after [`TIMEOUT`].
fn run(cmd: &mut Command) -> Output {
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return child.wait_with_output().unwrap();
        }
        if start.elapsed() > TIMEOUT {
            let _ = child.kill();
            panic!("{cmd:?} still running after {TIMEOUT:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The run failed (not a panic), and its stderr holds every one of `needles`.
fn assert_fails_with(o: &Output, needles: &[&str]) {
    let err = stderr(o);
    assert!(!o.status.success(), "succeeded: {err}");
    assert_ne!(o.status.code(), Some(101), "panicked: {err}");
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "{n:?} not in: {err}");
    }
}

fn mkfifo(path: &Path) -> bool {
    Command::new("mkfifo")
        .arg(path)
        .status()
        .map(|s| s.success())
        .unwrap_or(false)
}

#[test]
fn fifos_devices_and_folders_are_refused_as_inputs_without_blocking() {
    let d = scratch("hardening", "special-inputs");
    let fifo = d.join("pipe");
    let have_fifo = mkfifo(&fifo);
    let cam = example("camera.yaml");
    let map = example("map.yaml");
    let est = evo("est.tum");
    let frame = example("images/frame_000000.png");
    let mut cases: Vec<(PathBuf, &str)> = vec![
        (
            PathBuf::from("/dev/zero"),
            "is a character device, not a regular file",
        ),
        (d.clone(), "is a directory, not a regular file"),
    ];
    if have_fifo {
        cases.push((fifo.clone(), "is a named pipe (FIFO), not a regular file"));
    }
    for (bad, message) in &cases {
        let b = bad.as_os_str();
        let probes: Vec<Vec<&std::ffi::OsStr>> = vec![
            vec!["detect".as_ref(), b],
            vec![
                "pose".as_ref(),
                "--camera".as_ref(),
                b,
                "--size".as_ref(),
                "0.1".as_ref(),
                frame.as_os_str(),
            ],
            vec![
                "pose".as_ref(),
                "--camera".as_ref(),
                cam.as_os_str(),
                "--size".as_ref(),
                "0.1".as_ref(),
                b,
            ],
            vec![
                "locate".as_ref(),
                "--map".as_ref(),
                map.as_os_str(),
                "--camera".as_ref(),
                cam.as_os_str(),
                "--robot".as_ref(),
                b,
                frame.as_os_str(),
            ],
            vec!["eval".as_ref(), b, est.as_os_str()],
            vec!["world".as_ref(), "check".as_ref(), b],
            vec!["world".as_ref(), "show".as_ref(), b],
        ];
        for args in probes {
            let o = run(tagnav().args(&args));
            let err = stderr(&o);
            assert_fails_with(&o, &[message]);
            assert!(!err.contains("os error"), "{args:?}: {err}");
            assert!(!err.contains("does not exist"), "{args:?}: {err}");
        }
    }
    // A symlink loop: the system's reason, once, not "does not exist".
    std::os::unix::fs::symlink(d.join("b"), d.join("a")).unwrap();
    std::os::unix::fs::symlink(d.join("a"), d.join("b")).unwrap();
    let o = run(tagnav().arg("eval").arg(d.join("a")).arg(evo("est.tum")));
    assert_fails_with(&o, &["Too many levels of symbolic links"]);
    assert_eq!(
        stderr(&o).matches("symbolic links").count(),
        1,
        "{}",
        stderr(&o)
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn special_outputs_are_never_replaced_and_symlinks_are_written_through() {
    let d = scratch("hardening", "special-outputs");
    let tags = |out: &Path| {
        run(tagnav()
            .args(["tags", "--ids", "0-1", "--size", "0.05", "--out"])
            .arg(out))
    };
    if mkfifo(&d.join("pipe")) {
        let o = tags(&d.join("pipe"));
        assert_fails_with(
            &o,
            &["is a named pipe (FIFO); outputs are written only as regular files"],
        );
        use std::os::unix::fs::FileTypeExt;
        assert!(std::fs::metadata(d.join("pipe"))
            .unwrap()
            .file_type()
            .is_fifo());
    }
    std::fs::create_dir(d.join("folder.svg")).unwrap();
    assert_fails_with(&tags(&d.join("folder.svg")), &["is a directory"]);
    assert!(d.join("folder.svg").is_dir());
    // a symlink: its target is written, the link stays a link
    std::fs::write(d.join("real.svg"), "old").unwrap();
    std::os::unix::fs::symlink("real.svg", d.join("link.svg")).unwrap();
    let o = tags(&d.join("link.svg"));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::symlink_metadata(d.join("link.svg"))
        .unwrap()
        .file_type()
        .is_symlink());
    assert!(std::fs::read_to_string(d.join("real.svg"))
        .unwrap()
        .starts_with("<?xml"));
    let mut names: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    names.retain(|n| n != "pipe");
    assert_eq!(
        names,
        ["folder.svg", "link.svg", "real.svg"],
        "no temporary left"
    );
    std::fs::remove_dir_all(&d).unwrap();
}

/// A gray JPEG of the example camera's size, from an example frame.
fn example_jpeg(quality: u8) -> Vec<u8> {
    let img = image::open(example("images/frame_000000.png"))
        .unwrap()
        .to_luma8();
    let mut bytes = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, quality)
        .encode_image(&img)
        .unwrap();
    bytes
}

#[test]
fn truncated_jpegs_are_errors_naming_the_file() {
    let d = scratch("hardening", "jpeg");
    let whole = example_jpeg(90);
    std::fs::write(d.join("whole.jpg"), &whole).unwrap();
    let o = run(tagnav().arg("detect").arg(d.join("whole.jpg")));
    assert!(o.status.success(), "{}", stderr(&o));
    let cam = example("camera.yaml");
    for pct in [10, 50, 90] {
        let name = format!("cut{pct}.jpg");
        let p = d.join(&name);
        std::fs::write(&p, &whole[..whole.len() * pct / 100]).unwrap();
        let o = run(tagnav().arg("detect").arg(&p));
        assert_fails_with(&o, &[&name, "truncated"]);
        let o = run(tagnav()
            .args(["pose", "--size", "0.1", "--camera"])
            .arg(&cam)
            .arg(&p));
        assert_fails_with(&o, &[&name, "truncated"]);
        let o = run(tagnav()
            .arg("locate")
            .arg("--map")
            .arg(example("map.yaml"))
            .arg("--camera")
            .arg(&cam)
            .arg("--robot")
            .arg(example("robot.yaml"))
            .arg(&p));
        assert_fails_with(&o, &[&name, "truncated"]);
    }
    // localize: a recording whose second frame is cut is reported by name.
    let images = d.join("images");
    std::fs::create_dir(&images).unwrap();
    let times = std::fs::read_to_string(example("images/times.csv")).unwrap();
    std::fs::write(images.join("times.csv"), times.replace(".png", ".jpg")).unwrap();
    for (i, cut) in [(0, false), (1, true), (2, false)] {
        let img = image::open(example(&format!("images/frame_{i:06}.png")))
            .unwrap()
            .to_luma8();
        let mut bytes = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, 90)
            .encode_image(&img)
            .unwrap();
        if cut {
            bytes.truncate(bytes.len() / 2);
        }
        std::fs::write(images.join(format!("frame_{i:06}.jpg")), bytes).unwrap();
    }
    let o = run(tagnav()
        .arg("localize")
        .arg("--map")
        .arg(example("map.yaml"))
        .arg("--camera")
        .arg(&cam)
        .arg("--robot")
        .arg(example("robot.yaml"))
        .arg("--images")
        .arg(&images)
        .arg("--odom")
        .arg(example("odom_ticks.csv"))
        .arg("--out")
        .arg(d.join("out")));
    let err = stderr(&o);
    assert!(
        err.contains("frame_000001.jpg") && err.contains("truncated"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    std::fs::remove_dir_all(&d).unwrap();
}

/// Runs `args` with stdout a pipe whose reader is gone before the program starts (so
/// that its first write fails, whatever the timing).
fn with_closed_stdout(args: &[&str]) -> Output {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let mut child = tagnav()
        .args(args)
        .stdin(Stdio::null())
        .stdout(writer)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        assert!(start.elapsed() < TIMEOUT, "{args:?} hangs");
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

#[test]
fn a_closed_or_full_stdout_ends_quietly_with_a_non_zero_status() {
    let gt = evo("gt.tum").display().to_string();
    let est = evo("est.tum").display().to_string();
    let world = repo().join("worlds/small-arena.yaml").display().to_string();
    let probes: Vec<Vec<&str>> = vec![
        vec!["eval", &gt, &est],
        vec!["eval", "--json", &gt, &est],
        vec!["world", "list"],
        vec!["world", "show", "small-arena"],
        vec!["world", "check", &world],
        vec!["detect", "../examples/recording/images/frame_000000.png"],
    ];
    for args in &probes {
        let o = with_closed_stdout(args);
        assert_eq!(o.status.code(), Some(141), "{args:?}: {}", stderr(&o));
        assert_eq!(stderr(&o), "", "{args:?}: quiet");
        // a full disk: a message, status 1
        let full = std::fs::OpenOptions::new().write(true).open("/dev/full");
        if let Ok(full) = full {
            let o = tagnav().args(args).stdout(full).output().unwrap();
            assert_eq!(o.status.code(), Some(1), "{args:?}: {}", stderr(&o));
            assert!(
                stderr(&o).contains("cannot write to stdout: No space left on device"),
                "{args:?}: {}",
                stderr(&o)
            );
        }
    }
}

#[test]
fn numbers_are_checked_where_they_are_parsed() {
    let gt = evo("gt.tum").display().to_string();
    let est = evo("est.tum").display().to_string();
    let img = example("images/frame_000000.png").display().to_string();
    let probes: Vec<(Vec<&str>, Vec<&str>)> = vec![
        (
            vec!["eval", "--t-max-diff", "-1", &gt, &est],
            vec!["-1 is not in 0..=86400 s"],
        ),
        (
            vec!["eval", "--t-max-diff", "NaN", &gt, &est],
            vec!["NaN is not in 0..=86400 s"],
        ),
        (
            vec!["detect", "--refine-edges", "maybe", &img],
            vec!["\"maybe\" is not a boolean"],
        ),
        (
            vec!["detect", "--repeat", "0", &img],
            vec!["0 is not in 1..=1000000"],
        ),
        (
            vec!["tags", "--ids", "0", "--size", "1e-300", "--out", "x.svg"],
            vec!["1e-300 is not in 0.001..=10 m"],
        ),
        (
            vec!["sim", "--duration", "-1"],
            vec!["-1 is not in 0.1..=3600 s", "TAGNAV_MAX_SIM_SECONDS"],
        ),
        (
            vec!["sim", "--duration", "1e9"],
            vec!["1e9 is not in 0.1..=3600 s"],
        ),
        (
            vec!["nav", "--runs", "100000000"],
            vec!["100000000 is not in 1..=10000", "TAGNAV_MAX_NAV_RUNS"],
        ),
        (
            vec!["sim", "--camera", "bogus", "--duration", "0.5"],
            vec!["unknown camera 'bogus' (known: rendered, geometric)"],
        ),
        (
            vec!["sim", "--driver", "circle:1,2,3,4", "--duration", "0.5"],
            vec!["circle takes at most 2 parameters"],
        ),
    ];
    let d = scratch("hardening", "numbers");
    for (args, needles) in probes {
        let o = run(tagnav()
            .current_dir(&d)
            .args(&args)
            .env_remove("TAGNAV_MAX_SIM_SECONDS")
            .env_remove("TAGNAV_MAX_NAV_RUNS"));
        assert_fails_with(&o, &needles);
        assert!(
            !stderr(&o).contains("NaN") || args.contains(&"NaN"),
            "{}",
            stderr(&o)
        );
    }
    assert!(!d.join("x.svg").exists());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn huge_numbers_in_trajectories_are_refused_with_file_and_line() {
    let d = scratch("hardening", "huge");
    let est = std::fs::read_to_string(evo("est.tum")).unwrap();
    // the 5th line of the file: replace its x by 1e308
    let mut lines: Vec<String> = est.lines().map(String::from).collect();
    let mut f: Vec<String> = lines[4].split_whitespace().map(String::from).collect();
    f[1] = "1e308".into();
    lines[4] = f.join(" ");
    std::fs::write(d.join("est.tum"), lines.join("\n") + "\n").unwrap();
    for align in [true, false] {
        let mut cmd = tagnav();
        cmd.arg("eval").arg(evo("gt.tum")).arg(d.join("est.tum"));
        if align {
            cmd.arg("-a");
        }
        let o = run(&mut cmd);
        assert_fails_with(&o, &["est.tum:5:", "field 2", "1e308", "-1e6..=1e6"]);
    }
    // a byte-order mark at the start is fine, and the JSON has no null
    std::fs::write(d.join("bom.tum"), format!("\u{feff}{est}")).unwrap();
    let o = run(tagnav()
        .args(["eval", "--json"])
        .arg(evo("gt.tum"))
        .arg(d.join("bom.tum")));
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8(o.stdout).unwrap();
    assert!(!text.contains("null") && !text.contains("NaN"), "{text}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_second_run_into_a_locked_folder_fails_at_once_naming_the_first() {
    let d = scratch("hardening", "lock");
    let out = d.join("out");
    let mut first = tagnav()
        .args(["sim", "--duration", "30", "--camera", "geometric", "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let lock = out.join(".tagnav.lock");
    let start = Instant::now();
    while std::fs::read_to_string(&lock).map_or(true, |s| s.trim().is_empty()) {
        assert!(start.elapsed() < TIMEOUT, "no lock file");
        std::thread::sleep(Duration::from_millis(10));
    }
    let o = run(tagnav()
        .args(["sim", "--duration", "0.5", "--out"])
        .arg(&out));
    let pid = first.id().to_string();
    let _ = first.kill();
    let _ = first.wait();
    assert_fails_with(&o, &["another tagnav run", &pid, "out"]);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_killed_recording_export_leaves_no_folder_without_times_csv() {
    let d = scratch("hardening", "export");
    let rec = d.join("rec");
    let mut child = tagnav()
        .args(["sim", "--duration", "60", "--out"])
        .arg(d.join("out"))
        .arg("--export-recording")
        .arg(&rec)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let partial = d.join(format!("rec.partial-{}", child.id()));
    let start = Instant::now();
    while !partial.join("images/frame_000002.png").exists() {
        assert!(start.elapsed() < TIMEOUT, "no frames written");
        std::thread::sleep(Duration::from_millis(10));
    }
    child.kill().unwrap(); // SIGKILL
    let _ = child.wait();
    assert!(!rec.exists(), "a half recording in the target folder");
    assert!(partial.exists());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_tour_shorter_than_the_duration_says_so() {
    let d = scratch("hardening", "tour");
    let o = run(tagnav()
        .args([
            "sim",
            "--world",
            "large-arena",
            "--driver",
            "tour",
            "--camera",
            "geometric",
            "--duration",
            "300",
            "--json",
            "--out",
        ])
        .arg(d.join("out")));
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("warning: the tour driver finished after") && err.contains("of the 300 s"),
        "{err}"
    );
    let m: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(m["duration_s"].as_f64().unwrap() < 300.0);
    std::fs::remove_dir_all(&d).unwrap();
}

/// `sim --errors-file`: a bad profile names the file and the field, an unknown profile
/// name is refused by the parser; a good one runs and reports the true calibration it drew.
#[test]
fn error_profiles_are_checked_and_reported() {
    let d = scratch("hardening", "errors");
    std::fs::create_dir_all(&d).unwrap();
    let sim = |extra: &[&str]| {
        let mut c = tagnav();
        c.args([
            "sim",
            "--camera",
            "geometric",
            "--duration",
            "2",
            "--json",
            "--out",
        ])
        .arg(d.join("out"))
        .args(extra);
        run(&mut c)
    };
    for (text, needles) in [
        (
            "timing:\n  drop_rate: 1.5\n",
            vec!["bad.yaml", "timing.drop_rate"],
        ),
        ("camera:\n  focal: 0.01\n", vec!["bad.yaml", "focal"]),
        ("map: [1, 2\n", vec!["bad.yaml"]),
        (
            "odometry:\n  turn_slip: .nan\n",
            vec!["bad.yaml", "odometry.turn_slip"],
        ),
    ] {
        let f = d.join("bad.yaml");
        std::fs::write(&f, text).unwrap();
        assert_fails_with(&sim(&["--errors-file", f.to_str().unwrap()]), &needles);
    }
    assert_fails_with(&sim(&["--errors", "lab"]), &["lab"]);
    assert_fails_with(
        &sim(&["--errors-file", d.join("missing.yaml").to_str().unwrap()]),
        &["missing.yaml"],
    );
    let good = repo().join("examples/errors/thesis-lab.yaml");
    let o = sim(&["--errors-file", good.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let m: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let e = &m["errors"];
    assert!(
        e["profile"].as_str().unwrap().ends_with("thesis-lab.yaml"),
        "{e}"
    );
    assert!(e["camera_time_offset_s"].as_f64().unwrap() > 0.0, "{e}");
    // The ideal world reports no errors section.
    let o = sim(&[]);
    let m: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(m.get("errors").is_none(), "{m}");
    std::fs::remove_dir_all(&d).unwrap();
}
