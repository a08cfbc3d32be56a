//! `tagnav sim --ros`: the simulator as a robot on the wire. It steps in real time and
//! publishes its sensors as a robot's drivers would, on the topics `tagnav ros` reads by
//! default, and drives by `cmd_vel` once one comes, so the whole loop (simulated robot,
//! `tagnav ros`, RViz or Nav2) runs on one machine.
//!
//! | topic (relative: under the namespace) | type | when |
//! | --- | --- | --- |
//! | `camera/image_raw` | `sensor_msgs/msg/Image` (mono8, sensor-data QoS) | each frame, stamped at the exposure's middle |
//! | `camera/camera_info` | `sensor_msgs/msg/CameraInfo` | with each image |
//! | `odom` | `nav_msgs/msg/Odometry` (`odom` -> `base_link`: the encoders dead-reckoned) | each physics step |
//! | `joint_states` | `sensor_msgs/msg/JointState` (wheel angles, rad) | each physics step |
//! | `tf` | `odom` -> `base_link` | each physics step |
//! | `tf_static` | `base_link` -> the camera's optical frame (transient local) | at the start |
//! | `ground_truth` | `geometry_msgs/msg/PoseStamped` (`map` frame: the true pose) | each physics step |
//! | `/clock` | `rosgraph_msgs/msg/Clock` (for nodes with `use_sim_time`) | each physics step |
//! | `cmd_vel` (read) | `geometry_msgs/msg/Twist` (`linear.x` m/s, `angular.z` rad/s) | |
//!
//! Stamps are the simulated time (0 at the start). **Driving**: the scripted driver
//! (`--driver`) drives until the first `cmd_vel` comes; from then on the latest `cmd_vel`
//! does, for at most [`CMD_VEL_TIMEOUT_S`] of wall time after it came (then the robot
//! stops and waits for the next one: a teleop or a controller that stops publishing
//! stops the robot, as a base controller's watchdog does).

use crate::bags::channels::header;
use crate::bags::results::planar_covariance;
use crate::bags::sensors::WHEEL_JOINTS;
use crate::bags::{BASE_FRAME, CAMERA_FRAME, MAP_FRAME, ODOM_FRAME};
use crate::scenarios::{ScenarioError, SimSpec};
use serde::Serialize;
use std::time::{Duration, Instant};
use tagnav_core::{OdometryReading, Se2, VelocityCommand};
use tagnav_io::ros::convert::{gray_to_image, model_to_camera_info, se2_to_pose, se3_to_transform};
use tagnav_io::ros::msg::{
    CameraInfo, Image, JointState, Odometry, PoseStamped, PoseWithCovariance, TFMessage,
    TransformStamped, Twist, TwistWithCovariance,
};
use tagnav_ros::clock::Clock;
use tagnav_ros::{Node, NodeConfig, Publication, QosProfile, Subscription};
use tagnav_sim::{driver_by_name, CameraKind, SimConfig, Simulator};

/// How long one `cmd_vel` drives the robot (s of wall time) before it stops: a few
/// periods of a 10-20 Hz teleop or controller.
pub const CMD_VEL_TIMEOUT_S: f64 = 0.5;

/// Where and how the simulated robot lives on the wire.
#[derive(Debug, Clone)]
pub struct SimRosConfig {
    /// Domain, namespace, interfaces.
    pub node: NodeConfig,
    /// The velocity commands' topic.
    pub cmd_vel: String,
    /// Simulated seconds per wall second (1: real time).
    pub speed: f64,
    /// The ROS 2 distribution `ros_discovery_info` is laid out for (the node is
    /// `tagnav_sim` in `ros2 node list`).
    pub distro: tagnav_ros::discovery::GidSize,
}

/// What a `sim --ros` run did.
#[derive(Debug, Clone, Serialize)]
pub struct SimRosSummary {
    /// Simulated seconds.
    pub simulated_s: f64,
    /// Physics steps published (odometry, tf, truth).
    pub steps: usize,
    /// Camera frames published.
    pub frames: usize,
    /// `cmd_vel` messages received.
    pub cmd_vel_received: usize,
    /// Steps driven by `cmd_vel` (the others by the driver, or standing after a timeout).
    pub cmd_vel_steps: usize,
    /// The true pose at the end: `[x, y, yaw]`.
    pub final_truth: [f64; 3],
}

struct Writers {
    image: Publication<Image>,
    camera_info: Publication<CameraInfo>,
    odom: Publication<Odometry>,
    joints: Publication<JointState>,
    tf: Publication<TFMessage>,
    truth: Publication<PoseStamped>,
    clock: Publication<Clock>,
}

fn ros_err(e: tagnav_ros::RosError) -> ScenarioError {
    ScenarioError::Invalid(e.to_string())
}

/// Runs the simulator of `spec` on the wire (module docs) for `spec.duration_s` simulated
/// seconds; `on_start` is told the map's world, camera and robot first (to write their files).
pub fn run(
    spec: &SimSpec,
    config: &SimRosConfig,
    on_start: impl FnOnce(&crate::scenarios::SimSetup<'_>) -> Result<(), ScenarioError>,
) -> Result<SimRosSummary, ScenarioError> {
    if spec.camera != CameraKind::Rendered {
        return Err(ScenarioError::Invalid(
            "sim --ros publishes images: it needs the rendered camera".into(),
        ));
    }
    let world = spec.load_world()?;
    let mut driver = driver_by_name(&spec.driver, &world, spec.seed)?;
    let mut sim = Simulator::new(
        world.clone(),
        SimConfig {
            seed: spec.seed,
            camera: spec.camera,
            faults: spec.faults.clone(),
            ..SimConfig::default()
        },
    )?;
    let camera = *sim.camera_model();
    let robot = sim.robot().config;
    on_start(&crate::scenarios::SimSetup {
        world: &world,
        camera: &camera,
        robot: &robot,
    })?;
    let mut node = Node::new(config.node.clone()).map_err(ros_err)?;
    let reliable = QosProfile::Default;
    let w = Writers {
        image: node
            .publish("camera/image_raw", QosProfile::SensorData)
            .map_err(ros_err)?,
        camera_info: node
            .publish("camera/camera_info", QosProfile::SensorData)
            .map_err(ros_err)?,
        odom: node.publish("odom", reliable).map_err(ros_err)?,
        joints: node.publish("joint_states", reliable).map_err(ros_err)?,
        tf: node
            .publish("tf", QosProfile::Reliable { depth: 100 })
            .map_err(ros_err)?,
        truth: node.publish("ground_truth", reliable).map_err(ros_err)?,
        clock: node
            .publish("/clock", QosProfile::Default)
            .map_err(ros_err)?,
    };
    let tf_static: Publication<TFMessage> = node
        .publish("tf_static", QosProfile::Latched)
        .map_err(ros_err)?;
    tf_static
        .send(&TFMessage {
            transforms: vec![TransformStamped {
                header: header(0.0, BASE_FRAME),
                child_frame_id: CAMERA_FRAME.into(),
                transform: se3_to_transform(&robot.base_from_camera),
            }],
        })
        .map_err(ros_err)?;
    let mut cmd_vel: Subscription<Twist> = node
        .subscribe(&config.cmd_vel, QosProfile::Default)
        .map_err(ros_err)?;
    node.announce("tagnav_sim", config.distro)
        .map_err(ros_err)?;
    eprintln!(
        "tagnav sim --ros: domain {}, {} / {}: publishing {}, {}, {}, {}, {}, {} and /clock; driven by {} once it speaks",
        config.node.domain,
        spec.world,
        spec.driver,
        w.image.topic(),
        w.camera_info.topic(),
        w.odom.topic(),
        w.tf.topic(),
        tf_static.topic(),
        w.truth.topic(),
        cmd_vel.topic()
    );

    let per_tick = 2.0 * std::f64::consts::PI / robot.ticks_per_revolution;
    let mut odom_from_base = Se2::identity();
    let mut last_angles: Option<(f64, f64)> = None;
    let mut latest_cmd: Option<(VelocityCommand, Instant)> = None;
    let mut summary = SimRosSummary {
        simulated_s: 0.0,
        steps: 0,
        frames: 0,
        cmd_vel_received: 0,
        cmd_vel_steps: 0,
        final_truth: [0.0; 3],
    };
    let mut command = VelocityCommand::stop();
    let started = Instant::now();
    let speed = config.speed.max(1e-3);
    let send = |r: Result<(), tagnav_ros::RosError>| {
        if let Err(e) = r {
            eprintln!("warning: {e}");
        }
    };
    while sim.time() < spec.duration_s {
        let tick = sim.step(command)?;
        let t = tick.time;
        // pace: simulated time runs with the wall clock (times `speed`)
        let due = started + Duration::from_secs_f64(t / speed);
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        if let Some(frame) = &tick.frame {
            if let Some(img) = &frame.image {
                let h = header(frame.stamp, CAMERA_FRAME);
                send(
                    w.camera_info
                        .send(&model_to_camera_info(&camera, h.clone())),
                );
                send(w.image.send(&gray_to_image(img, h)));
                summary.frames += 1;
            }
        }
        if let OdometryReading::Ticks { left, right } = tick.odometry.reading {
            let (al, ar) = (left as f64 * per_tick, right as f64 * per_tick);
            if let Some((l0, r0)) = last_angles {
                let (dl, dr) = (
                    (al - l0) * robot.wheel_radius,
                    (ar - r0) * robot.wheel_radius,
                );
                let xi = nalgebra::Vector3::new(
                    0.5 * (dl + dr),
                    0.0,
                    (dr - dl) / robot.wheel_separation,
                );
                odom_from_base = odom_from_base * Se2::exp(&xi);
            }
            last_angles = Some((al, ar));
            send(w.joints.send(&JointState {
                header: header(t, BASE_FRAME),
                name: WHEEL_JOINTS.iter().map(|s| s.to_string()).collect(),
                position: vec![al, ar],
                velocity: Vec::new(),
                effort: Vec::new(),
            }));
        }
        send(w.odom.send(&Odometry {
            header: header(t, ODOM_FRAME),
            child_frame_id: BASE_FRAME.into(),
            pose: PoseWithCovariance {
                pose: se2_to_pose(&odom_from_base),
                covariance: planar_covariance(&nalgebra::Matrix3::zeros()),
            },
            twist: TwistWithCovariance::default(),
        }));
        send(w.tf.send(&TFMessage {
            transforms: vec![TransformStamped {
                header: header(t, ODOM_FRAME),
                child_frame_id: BASE_FRAME.into(),
                transform: se3_to_transform(&odom_from_base.to_se3()),
            }],
        }));
        send(w.truth.send(&PoseStamped {
            header: header(t, MAP_FRAME),
            pose: se2_to_pose(&tick.truth),
        }));
        send(w.clock.send(&Clock {
            clock: tagnav_io::ros::msg::Time::from_seconds(t).unwrap_or_default(),
        }));
        summary.steps += 1;
        summary.simulated_s = t;
        summary.final_truth = [tick.truth.x, tick.truth.y, tick.truth.theta];
        // the next command: cmd_vel once one came, else the driver
        while let Some(m) = cmd_vel.take() {
            match m {
                Ok(r) => {
                    summary.cmd_vel_received += 1;
                    let twist = r.message;
                    let c = VelocityCommand {
                        v: twist.linear.x,
                        w: twist.angular.z,
                    };
                    if c.v.is_finite() && c.w.is_finite() {
                        latest_cmd = Some((c, r.taken));
                    } else {
                        eprintln!(
                            "warning: {}: a command that is not finite: ignored",
                            cmd_vel.topic()
                        );
                    }
                }
                Err(e) => eprintln!("warning: {e}"),
            }
        }
        command = match latest_cmd {
            Some((c, at)) => {
                if at.elapsed().as_secs_f64() <= CMD_VEL_TIMEOUT_S {
                    summary.cmd_vel_steps += 1;
                    c
                } else {
                    VelocityCommand::stop()
                }
            }
            None => driver.command(t, &tick.truth),
        };
    }
    Ok(summary)
}
