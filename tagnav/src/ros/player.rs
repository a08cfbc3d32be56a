//! Plays a bag's sensor topics onto DDS as a robot's drivers would publish them: images,
//! calibration, odometry and `/tf_static`, in log order, paced by the log times. The
//! latency bench and the fault tests drive `tagnav ros` with it; any change to a message
//! (a fault) can be made between [`load`] and [`BagPlayer::send`].

use crate::scenarios::ScenarioError;
use std::path::Path;
use std::time::{Duration, Instant};
use tagnav_io::bag::BagReader;
use tagnav_io::ros::from_cdr;
use tagnav_io::ros::msg::{CameraInfo, Image, Odometry, TFMessage};
use tagnav_ros::{Node, NodeConfig, Publication, QosProfile};

/// One message to play.
#[derive(Debug, Clone)]
pub enum Played {
    /// On `/camera/image_raw`.
    Image(Image),
    /// On `/camera/camera_info`.
    CameraInfo(Box<CameraInfo>),
    /// On `/odom`.
    Odometry(Box<Odometry>),
    /// On `/tf_static`.
    TfStatic(TFMessage),
}

/// The sensor messages of a bag (`/camera/image_raw`, `/camera/camera_info`, `/odom`,
/// `/tf_static`, as `tagnav sim --export-bag` writes them) with their log times (s).
pub fn load(bag: &Path) -> Result<Vec<(f64, Played)>, ScenarioError> {
    let mut r = BagReader::open(bag)?;
    let mut out = Vec::new();
    while let Some(m) = r.next_message() {
        let m = m?;
        let t = m.log_time_ns as f64 / 1e9;
        let played = match &*m.topic {
            "/camera/image_raw" => Played::Image(from_cdr(&m.data)?),
            "/camera/camera_info" => Played::CameraInfo(Box::new(from_cdr(&m.data)?)),
            "/odom" => Played::Odometry(Box::new(from_cdr(&m.data)?)),
            "/tf_static" => Played::TfStatic(from_cdr(&m.data)?),
            _ => continue,
        };
        out.push((t, played));
    }
    Ok(out)
}

/// The player's writers (reliable, so that a test sees every message arrive).
pub struct BagPlayer {
    _node: Node,
    image: Publication<Image>,
    camera_info: Publication<CameraInfo>,
    odometry: Publication<Odometry>,
    tf_static: Publication<TFMessage>,
}

fn ros_err(e: tagnav_ros::RosError) -> ScenarioError {
    ScenarioError::Invalid(e.to_string())
}

impl BagPlayer {
    /// A player on `config`'s domain.
    pub fn new(config: NodeConfig) -> Result<BagPlayer, ScenarioError> {
        let node = Node::new(config).map_err(ros_err)?;
        let q = QosProfile::Reliable { depth: 50 };
        Ok(BagPlayer {
            image: node.publish("camera/image_raw", q).map_err(ros_err)?,
            camera_info: node.publish("camera/camera_info", q).map_err(ros_err)?,
            odometry: node.publish("odom", q).map_err(ros_err)?,
            tf_static: node
                .publish("tf_static", QosProfile::Latched)
                .map_err(ros_err)?,
            _node: node,
        })
    }

    /// Waits until a reader matched the images and the odometry; `false` on timeout.
    pub fn wait_for_reader(&self, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            if self.image.matched() > 0 && self.odometry.matched() > 0 {
                // the reader's other topics match in the same discovery round
                std::thread::sleep(Duration::from_millis(500));
                return true;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        false
    }

    /// Sends one message.
    pub fn send(&self, m: &Played) -> Result<(), ScenarioError> {
        match m {
            Played::Image(x) => self.image.send(x),
            Played::CameraInfo(x) => self.camera_info.send(x),
            Played::Odometry(x) => self.odometry.send(x),
            Played::TfStatic(x) => self.tf_static.send(x),
        }
        .map_err(ros_err)
    }

    /// Sends `messages` paced by their log times at `speed` (1: real time).
    pub fn play(&self, messages: &[(f64, Played)], speed: f64) -> Result<(), ScenarioError> {
        self.play_shifted(messages, speed, 0.0)
    }

    /// [`BagPlayer::play`] with every header stamp `shift` seconds later (a recording
    /// played again after itself keeps the clock going); `/tf_static` only when `shift`
    /// is 0.
    pub fn play_shifted(
        &self,
        messages: &[(f64, Played)],
        speed: f64,
        shift: f64,
    ) -> Result<(), ScenarioError> {
        let Some(t0) = messages.first().map(|m| m.0) else {
            return Ok(());
        };
        let start = Instant::now();
        for (t, m) in messages {
            let due = start + Duration::from_secs_f64(((t - t0) / speed.max(1e-3)).max(0.0));
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
            if shift == 0.0 {
                self.send(m)?;
                continue;
            }
            let later = |h: &tagnav_io::ros::msg::Header| {
                let mut h = h.clone();
                h.stamp = tagnav_io::ros::msg::Time::from_seconds(h.stamp.to_seconds() + shift)
                    .unwrap_or(h.stamp);
                h
            };
            let m = match m {
                Played::Image(x) => Played::Image(Image {
                    header: later(&x.header),
                    ..x.clone()
                }),
                Played::CameraInfo(x) => Played::CameraInfo(Box::new(CameraInfo {
                    header: later(&x.header),
                    ..(**x).clone()
                })),
                Played::Odometry(x) => Played::Odometry(Box::new(Odometry {
                    header: later(&x.header),
                    ..(**x).clone()
                })),
                Played::TfStatic(_) => continue,
            };
            self.send(&m)?;
        }
        Ok(())
    }
}
