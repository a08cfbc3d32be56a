//! What the receiving thread hands the pipeline: decoded messages in the order they were
//! taken, frames bounded ([`MAX_QUEUED_FRAMES`](super::MAX_QUEUED_FRAMES): the oldest
//! waiting frame is dropped for a newer one), everything else kept.

use std::collections::VecDeque;
use std::sync::{Condvar, Mutex};
use std::time::{Duration, Instant};
use tagnav_core::{CameraModel, GrayImage, OdometryReading, Se3};

/// One decoded message.
#[derive(Debug, Clone)]
pub(crate) enum Inbound {
    /// A camera image.
    Image {
        stamp: f64,
        frame_id: String,
        image: GrayImage,
        taken: Instant,
        /// Which camera (index of its topic).
        camera: usize,
    },
    /// A calibration.
    CameraInfo {
        camera: CameraModel,
        frame_id: String,
        /// Which camera (index of its topic).
        index: usize,
    },
    /// An odometry reading as the robot gave it; `pose` is the `Odometry` message's
    /// `odom_from_base` (x, y, yaw), if that is the form.
    Odometry {
        stamp: f64,
        reading: OdometryReading,
    },
    /// A pose to set the filters to (`/initialpose`, RViz's "2D Pose Estimate"): its
    /// header's stamp and frame, `map_from_base`, the `(x, y, yaw)` covariance.
    InitialPose {
        stamp: f64,
        frame_id: String,
        map_from_base: tagnav_core::Se2,
        covariance: nalgebra::Matrix3<f64>,
    },
    /// Static transforms: (parent, child, parent_from_child).
    TfStatic(Vec<(String, String, Se3)>),
    /// Something that could not be used (a sample that does not decode), for the user.
    Warning(String),
}

#[derive(Default)]
struct State {
    queue: VecDeque<Inbound>,
    frames: usize,
    dropped: usize,
    closed: bool,
}

/// The queue between the receiving thread and the pipeline.
#[derive(Default)]
pub(crate) struct Inbox {
    state: Mutex<State>,
    ready: Condvar,
    max_frames: usize,
}

impl Inbox {
    pub(crate) fn new(max_frames: usize) -> Inbox {
        Inbox {
            max_frames: max_frames.max(1),
            ..Inbox::default()
        }
    }

    /// Adds a message; a frame over the bound drops the oldest waiting frame.
    pub(crate) fn push(&self, m: Inbound) {
        let Ok(mut s) = self.state.lock() else {
            return;
        };
        if matches!(m, Inbound::Image { .. }) {
            if s.frames >= self.max_frames {
                if let Some(k) = s
                    .queue
                    .iter()
                    .position(|e| matches!(e, Inbound::Image { .. }))
                {
                    s.queue.remove(k);
                    s.frames -= 1;
                    s.dropped += 1;
                }
            }
            s.frames += 1;
        }
        s.queue.push_back(m);
        self.ready.notify_one();
    }

    /// The next message, waiting at most `timeout`; `None` on timeout or once closed.
    pub(crate) fn pop(&self, timeout: Duration) -> Option<Inbound> {
        let Ok(mut s) = self.state.lock() else {
            return None;
        };
        if s.queue.is_empty() && !s.closed {
            s = match self.ready.wait_timeout(s, timeout) {
                Ok((s, _)) => s,
                Err(_) => return None,
            };
        }
        let m = s.queue.pop_front();
        if matches!(m, Some(Inbound::Image { .. })) {
            s.frames -= 1;
        }
        m
    }

    /// Frames dropped so far because the pipeline was busy.
    pub(crate) fn dropped(&self) -> usize {
        self.state.lock().map_or(0, |s| s.dropped)
    }

    /// No more messages will come.
    pub(crate) fn close(&self) {
        if let Ok(mut s) = self.state.lock() {
            s.closed = true;
        }
        self.ready.notify_all();
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::panic)]
    use super::*;

    fn image(stamp: f64) -> Inbound {
        Inbound::Image {
            stamp,
            frame_id: "cam".into(),
            image: GrayImage::new(2, 2).unwrap(),
            taken: Instant::now(),
            camera: 0,
        }
    }

    #[test]
    fn a_busy_pipeline_loses_the_oldest_frames_and_no_odometry() {
        let inbox = Inbox::new(2);
        let odom = |stamp| Inbound::Odometry {
            stamp,
            reading: OdometryReading::Twist { v: 0.0, w: 0.0 },
        };
        inbox.push(image(0.0));
        inbox.push(odom(0.01));
        inbox.push(image(0.1));
        inbox.push(odom(0.11));
        inbox.push(image(0.2)); // pushes frame 0.0 out
        assert_eq!(inbox.dropped(), 1);
        let mut order = Vec::new();
        while let Some(m) = inbox.pop(Duration::from_millis(1)) {
            order.push(match m {
                Inbound::Image { stamp, .. } => format!("f{stamp}"),
                Inbound::Odometry { stamp, .. } => format!("o{stamp}"),
                _ => panic!(),
            });
        }
        assert_eq!(order, ["o0.01", "f0.1", "o0.11", "f0.2"]);
    }
}
