//! The receiving thread: waits on every subscription (one `mio` poll), decodes each sample
//! into an [`Inbound`] (images to gray, odometry to a reading, calibration to a camera
//! model) and hands it to the [`Inbox`]. Decoding here lets the pipeline thread spend its
//! time on the frames.

use super::inbox::{Inbound, Inbox};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tagnav_core::OdometryReading;
use tagnav_io::ros::convert;
use tagnav_io::ros::msg;
use tagnav_ros::mio::{Events, Poll, Token};
use tagnav_ros::{RosError, Subscription};

/// How long one wait lasts before the stop flag is looked at again.
const POLL_TIMEOUT: Duration = Duration::from_millis(50);

/// Where the images come from.
pub(crate) enum ImageSub {
    Raw(Subscription<msg::Image>),
    Compressed(Subscription<msg::CompressedImage>),
}

/// Where the odometry comes from.
pub(crate) enum OdomSub {
    Odometry(Subscription<msg::Odometry>),
    /// Joint states and the names of the left and right wheel joints' keys.
    Joints(Subscription<msg::JointState>),
}

/// The subscriptions the thread owns.
pub(crate) struct Subscriptions {
    /// One per camera, in the cameras' order.
    pub image: Vec<ImageSub>,
    /// One per camera, in the cameras' order.
    pub camera_info: Vec<Subscription<msg::CameraInfo>>,
    pub odometry: Option<OdomSub>,
    pub tf_static: Subscription<msg::TFMessage>,
    pub initial_pose: Subscription<msg::PoseWithCovarianceStamped>,
    /// Pixel limit for compressed images.
    pub max_pixels: usize,
}

fn seconds(t: &msg::Time) -> f64 {
    t.to_nanoseconds() as f64 / 1e9
}

/// Left and right wheel angles of a joint state: the joints whose names contain `left`
/// and `right` (the bag reader's rule).
fn wheel_angles(js: &msg::JointState) -> Result<(f64, f64), String> {
    let find =
        |key: &str| {
            let hits: Vec<usize> = js
                .name
                .iter()
                .enumerate()
                .filter(|(_, n)| n.to_ascii_lowercase().contains(key))
                .map(|(i, _)| i)
                .collect();
            match hits.as_slice() {
                [i] => js.position.get(*i).copied().ok_or_else(|| {
                    format!("{} names, {} positions", js.name.len(), js.position.len())
                }),
                [] => Err(format!("no joint named *{key}* in {:?}", js.name)),
                _ => Err(format!("several joints named *{key}* in {:?}", js.name)),
            }
        };
    Ok((find("left")?, find("right")?))
}

/// The `(x, y, yaw)` block of a ROS 6x6 pose covariance (row-major, the axes x, y, z,
/// roll, pitch, yaw: rows and columns 0, 1 and 5; geometry_msgs/PoseWithCovariance).
pub(crate) fn planar_block(c: &[f64; 36]) -> nalgebra::Matrix3<f64> {
    const AT: [usize; 3] = [0, 1, 5];
    nalgebra::Matrix3::from_fn(|i, j| c[AT[i] * 6 + AT[j]])
}

impl Subscriptions {
    fn register(&mut self, poll: &Poll) -> Result<(), RosError> {
        let r = poll.registry();
        for (k, image) in self.image.iter_mut().enumerate() {
            match image {
                ImageSub::Raw(s) => s.register(r, Token(100 + k))?,
                ImageSub::Compressed(s) => s.register(r, Token(100 + k))?,
            }
        }
        for (k, info) in self.camera_info.iter_mut().enumerate() {
            info.register(r, Token(1000 + k))?;
        }
        match &mut self.odometry {
            Some(OdomSub::Odometry(s)) => s.register(r, Token(2))?,
            Some(OdomSub::Joints(s)) => s.register(r, Token(2))?,
            None => {}
        }
        self.tf_static.register(r, Token(3))?;
        self.initial_pose.register(r, Token(4))
    }

    /// Takes every waiting sample, images first (a camera logs a frame before the
    /// odometry of the same instant).
    fn drain(&mut self, inbox: &Inbox) {
        let warn = |e: RosError| inbox.push(Inbound::Warning(e.to_string()));
        let max_pixels = self.max_pixels;
        loop {
            let mut any = false;
            // one sample per topic per round keeps the topics' relative order close to
            // the order of arrival
            for (camera, sub) in self.image.iter_mut().enumerate() {
                let image = match sub {
                    ImageSub::Raw(s) => s.take().map(|r| {
                        r.map(|r| {
                            let stamp = seconds(&r.message.header.stamp);
                            let topic = s.topic().to_string();
                            let frame_id = r.message.header.frame_id.clone();
                            (
                                stamp,
                                frame_id,
                                convert::image_into_gray(r.message),
                                r.taken,
                                topic,
                            )
                        })
                    }),
                    ImageSub::Compressed(s) => s.take().map(|r| {
                        r.map(|r| {
                            let stamp = seconds(&r.message.header.stamp);
                            (
                                stamp,
                                r.message.header.frame_id.clone(),
                                convert::compressed_to_gray(&r.message, max_pixels),
                                r.taken,
                                s.topic().to_string(),
                            )
                        })
                    }),
                };
                if let Some(image) = image {
                    any = true;
                    match image {
                        Ok((stamp, frame_id, Ok(image), taken, _)) => inbox.push(Inbound::Image {
                            stamp,
                            frame_id,
                            image,
                            taken,
                            camera,
                        }),
                        Ok((stamp, _, Err(e), _, topic)) => inbox.push(Inbound::Warning(format!(
                            "{topic}: image at {stamp:.3} s skipped: {e}"
                        ))),
                        Err(e) => warn(e),
                    }
                }
            }
            for (index, sub) in self.camera_info.iter_mut().enumerate() {
                if let Some(info) = sub.take() {
                    any = true;
                    match info {
                        Ok(r) => match convert::camera_info_to_model(&r.message) {
                            Ok(camera) => inbox.push(Inbound::CameraInfo {
                                camera,
                                frame_id: r
                                    .message
                                    .header
                                    .frame_id
                                    .trim_start_matches('/')
                                    .to_string(),
                                index,
                            }),
                            Err(e) => inbox.push(Inbound::Warning(format!(
                                "{}: calibration refused: {e}",
                                sub.topic()
                            ))),
                        },
                        Err(e) => warn(e),
                    }
                }
            }
            let odom = match &mut self.odometry {
                Some(OdomSub::Odometry(s)) => s.take().map(|r| {
                    r.map_err(|e| e.to_string()).and_then(|r| {
                        let o = &r.message;
                        convert::pose_to_se2(&o.pose.pose)
                            .map(|p| (seconds(&o.header.stamp), OdometryReading::Pose(p)))
                            .map_err(|e| format!("{}: {e}", s.topic()))
                    })
                }),
                Some(OdomSub::Joints(s)) => s.take().map(|r| {
                    r.map_err(|e| e.to_string()).and_then(|r| {
                        wheel_angles(&r.message)
                            .map(|(left, right)| {
                                (
                                    seconds(&r.message.header.stamp),
                                    OdometryReading::WheelAngles { left, right },
                                )
                            })
                            .map_err(|e| format!("{}: {e}", s.topic()))
                    })
                }),
                None => None,
            };
            if let Some(odom) = odom {
                any = true;
                match odom {
                    Ok((stamp, reading)) => inbox.push(Inbound::Odometry { stamp, reading }),
                    Err(e) => inbox.push(Inbound::Warning(e)),
                }
            }
            if let Some(tf) = self.tf_static.take() {
                any = true;
                match tf {
                    Ok(r) => {
                        let mut out = Vec::new();
                        for t in &r.message.transforms {
                            match convert::transform_to_se3(&t.transform) {
                                Ok(x) => out.push((
                                    t.header.frame_id.trim_start_matches('/').to_string(),
                                    t.child_frame_id.trim_start_matches('/').to_string(),
                                    x,
                                )),
                                Err(e) => inbox.push(Inbound::Warning(format!(
                                    "{}: transform {} -> {} refused: {e}",
                                    self.tf_static.topic(),
                                    t.header.frame_id,
                                    t.child_frame_id
                                ))),
                            }
                        }
                        inbox.push(Inbound::TfStatic(out));
                    }
                    Err(e) => warn(e),
                }
            }
            if let Some(p) = self.initial_pose.take() {
                any = true;
                match p {
                    Ok(r) => {
                        let m = &r.message;
                        match convert::pose_to_se2(&m.pose.pose) {
                            Ok(map_from_base) => inbox.push(Inbound::InitialPose {
                                stamp: seconds(&m.header.stamp),
                                frame_id: m.header.frame_id.trim_start_matches('/').to_string(),
                                map_from_base,
                                covariance: planar_block(&m.pose.covariance),
                            }),
                            Err(e) => inbox.push(Inbound::Warning(format!(
                                "{}: pose refused: {e}",
                                self.initial_pose.topic()
                            ))),
                        }
                    }
                    Err(e) => warn(e),
                }
            }
            if !any {
                return;
            }
        }
    }
}

/// Runs the receiving loop until `stop` is set; closes the inbox when it ends.
pub(crate) fn receive(
    mut subs: Subscriptions,
    inbox: Arc<Inbox>,
    stop: Arc<AtomicBool>,
) -> Result<(), RosError> {
    let mut poll = Poll::new().map_err(|source| RosError::Poll {
        topic: "(all)".into(),
        source,
    })?;
    subs.register(&poll)?;
    let mut events = Events::with_capacity(16);
    while !stop.load(Ordering::Relaxed) {
        if let Err(e) = poll.poll(&mut events, Some(POLL_TIMEOUT)) {
            if e.kind() != std::io::ErrorKind::Interrupted {
                inbox.push(Inbound::Warning(format!("waiting for messages: {e}")));
            }
        }
        subs.drain(&inbox);
    }
    inbox.close();
    Ok(())
}
