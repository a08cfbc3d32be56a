//! Robot description files: the camera's mount and the wheels; reader and writer.
//!
//! ```yaml
//! base_from_camera: {x: 0.1, y: 0.0, z: 0.25, roll: -1.5708, pitch: 0, yaw: -1.5708}
//! wheel_radius: 0.035
//! wheel_separation: 0.230
//! ticks_per_revolution: 2578.33   # optional (default: the Kobuki's)
//! ```
//! `base_from_camera` is the pose of the camera's **optical** frame (z forward, x right,
//! y down) in the base frame; the example is a level camera looking along the base's x.

use crate::yaml::{get, line_of, read, Ctx, Node};
use crate::IoError;
use std::path::Path;
use tagnav_core::robot::DEFAULT_TICKS_PER_REVOLUTION;
use tagnav_core::RobotConfig;

/// Loads a robot description YAML file.
pub fn load_robot(path: &Path) -> Result<RobotConfig, IoError> {
    let (text, file) = read(path)?;
    parse_robot(&text, &file)
}

/// Parses a robot description from YAML text; `file` names it in errors.
pub fn parse_robot(text: &str, file: &str) -> Result<RobotConfig, IoError> {
    Ctx::read(file, text, robot_from_tree)
}

fn robot_from_tree(cx: &mut Ctx, root: &Node) -> Option<RobotConfig> {
    let m = cx.map(root, "(root)")?;
    cx.check_keys(
        m,
        &[
            "base_from_camera",
            "wheel_radius",
            "wheel_separation",
            "ticks_per_revolution",
        ],
        "",
    );
    let mount = match get(m, "base_from_camera") {
        Some(n) => cx.xyz_rpy(n, "base_from_camera"),
        None => {
            cx.push(line_of(root), "base_from_camera", "missing");
            None
        }
    };
    let r = cx.req_positive(m, root, "wheel_radius", "");
    let s = cx.req_positive(m, root, "wheel_separation", "");
    let ticks = match get(m, "ticks_per_revolution") {
        Some(_) => cx.req_positive(m, root, "ticks_per_revolution", ""),
        None => Some(DEFAULT_TICKS_PER_REVOLUTION),
    };
    match RobotConfig::new(mount?, r?, s?, ticks?) {
        Ok(r) => Some(r),
        Err(e) => {
            cx.push(line_of(root), "(robot)", e.to_string());
            None
        }
    }
}

/// A robot as YAML.
pub fn robot_yaml(r: &RobotConfig) -> String {
    let t = r.base_from_camera.translation;
    let (roll, pitch, yaw) = r.base_from_camera.rotation.to_rpy();
    format!(
        "# written by tagnav: pose of the camera's optical frame in the base frame (m, rad)\n\
         base_from_camera: {{x: {:?}, y: {:?}, z: {:?}, roll: {roll:?}, pitch: {pitch:?}, yaw: {yaw:?}}}\n\
         wheel_radius: {:?}\nwheel_separation: {:?}\nticks_per_revolution: {:?}\n",
        t.x, t.y, t.z, r.wheel_radius, r.wheel_separation, r.ticks_per_revolution
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn robot_file() {
        let text = "base_from_camera: {x: 0.1, y: 0.0, z: 0.25, roll: -1.5707963267948966, pitch: 0, yaw: -1.5707963267948966}
wheel_radius: 0.035
wheel_separation: 0.230
";
        let r = parse_robot(text, "robot.yaml").unwrap();
        let expect = RobotConfig::forward_camera(0.1, 0.0, 0.25);
        assert!((r.base_from_camera.translation - expect.translation).norm() < 1e-12);
        assert!((r.base_from_camera.rotation.inverse() * expect.rotation).angle() < 1e-12);
        assert_eq!(r.ticks_per_revolution, DEFAULT_TICKS_PER_REVOLUTION);
        let bad = text
            .replace("0.035", "-1")
            .replace("wheel_separation", "wheel_sep");
        let mut errs = parse_robot(&bad, "robot.yaml").unwrap_err().field_errors();
        errs.sort();
        assert_eq!(
            errs,
            vec![
                (Some(1), "wheel_separation".to_string()),
                (Some(2), "wheel_radius".to_string()),
                (Some(3), "wheel_sep".to_string())
            ]
        );
    }

    #[test]
    fn missing_file_is_named() {
        let e = load_robot(Path::new("/nonexistent/robot.yaml")).unwrap_err();
        assert!(e.to_string().starts_with("/nonexistent/robot.yaml"));
    }

    #[test]
    fn the_writer_round_trips_through_the_reader() {
        let robot = RobotConfig::turtlebot2();
        let back = parse_robot(&robot_yaml(&robot), "robot.yaml").unwrap();
        assert!(
            (back.base_from_camera.translation - robot.base_from_camera.translation).norm() < 1e-12
        );
        assert!(
            (back.base_from_camera.rotation.inverse() * robot.base_from_camera.rotation).angle()
                < 1e-12
        );
        assert_eq!(back.wheel_radius, robot.wheel_radius);
        assert_eq!(back.ticks_per_revolution, robot.ticks_per_revolution);
    }

    #[test]
    fn the_example_file_loads() {
        let r = load_robot(&crate::example_config("robot.yaml")).unwrap();
        let t = RobotConfig::turtlebot2();
        assert!(
            (r.base_from_camera.rotation.inverse() * t.base_from_camera.rotation).angle() < 1e-6
        );
        assert_eq!(r.wheel_radius, t.wheel_radius);
    }
}
