//! The processing order of a streamed recording (a bag): odometry readings and camera
//! frames come in the order they were logged, and leave in the order the folder recording
//! gives (see the [module docs](super)): each reading `k` at stamp `t_k`, then the frames
//! that arrived in `(t_(k-1), t_k]`.
//!
//! A frame therefore waits for the first reading stamped at or after its arrival. A reading
//! is logged when it arrives, so that reading is logged after the frame, and the wait is
//! one odometry period. When the odometry stops (a gap, or its end), a frame does not wait
//! for ever: it leaves once it has waited [`ArrivalOrder::max_wait_s`] of log time, and all
//! waiting frames leave at the end of the stream.

use super::SensorEvent;
use std::collections::VecDeque;
use tagnav_core::Odometry;

/// How long a frame waits for its odometry reading by default (s of log time): longer than
/// any odometry period a robot has (10-100 Hz), short enough to hold a few frames only.
pub const DEFAULT_MAX_WAIT_S: f64 = 1.0;

/// A frame (or detections) waiting for the reading at or after its arrival.
#[derive(Debug)]
struct Waiting {
    arrival: f64,
    event: SensorEvent,
}

/// Reorders logged events into processing order (module docs).
#[derive(Debug)]
pub struct ArrivalOrder {
    waiting: VecDeque<Waiting>,
    ready: VecDeque<SensorEvent>,
    /// How long a frame waits for its reading (s of log time).
    pub max_wait_s: f64,
}

impl Default for ArrivalOrder {
    fn default() -> Self {
        ArrivalOrder {
            waiting: VecDeque::new(),
            ready: VecDeque::new(),
            max_wait_s: DEFAULT_MAX_WAIT_S,
        }
    }
}

impl ArrivalOrder {
    /// An odometry reading, logged at `log_time` (s): it leaves next, followed by the
    /// frames that arrived by its stamp.
    pub fn push_odometry(&mut self, odometry: Odometry, log_time: f64) {
        self.release_older_than(log_time);
        self.ready.push_back(SensorEvent::Odometry(odometry));
        while self
            .waiting
            .front()
            .is_some_and(|w| w.arrival <= odometry.stamp)
        {
            if let Some(w) = self.waiting.pop_front() {
                self.ready.push_back(w.event);
            }
        }
    }

    /// A camera frame or detections that arrived at `arrival` (s, its log time).
    pub fn push_frame(&mut self, event: SensorEvent, arrival: f64) {
        self.release_older_than(arrival);
        self.waiting.push_back(Waiting { arrival, event });
    }

    /// The next event in processing order, if one is ready.
    pub fn pop(&mut self) -> Option<SensorEvent> {
        self.ready.pop_front()
    }

    /// The end of the stream: every waiting frame is ready.
    pub fn finish(&mut self) {
        self.ready.extend(self.waiting.drain(..).map(|w| w.event));
    }

    /// Frames that have waited longer than [`Self::max_wait_s`] by `now` leave without
    /// their reading.
    fn release_older_than(&mut self, now: f64) {
        while self
            .waiting
            .front()
            .is_some_and(|w| now - w.arrival > self.max_wait_s)
        {
            if let Some(w) = self.waiting.pop_front() {
                self.ready.push_back(w.event);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::{CameraFrame, FolderRecording, FrameEntry, ImageSource, RecordingSource};
    use super::*;
    use std::path::PathBuf;
    use tagnav_core::OdometryReading;

    fn odom(stamp: f64) -> Odometry {
        Odometry {
            stamp,
            reading: OdometryReading::Twist { v: 0.0, w: 0.0 },
        }
    }

    fn frame(stamp: f64) -> SensorEvent {
        SensorEvent::Frame(CameraFrame {
            stamp,
            arrival: stamp,
            image: ImageSource::File(PathBuf::from(format!("{stamp}.png"))),
            camera: 0,
        })
    }

    fn name(e: &SensorEvent) -> (&'static str, f64) {
        match e {
            SensorEvent::Odometry(o) => ("o", o.stamp),
            SensorEvent::Frame(f) => ("f", f.stamp),
            SensorEvent::Detections(d) => ("d", d.stamp),
            SensorEvent::Prior(p) => ("p", p.stamp),
        }
    }

    /// Log-ordered events (frames logged at their arrival, readings at their stamp, a
    /// frame before a reading of the same time) give the folder recording's order.
    #[test]
    fn gives_the_folder_order() {
        // (stamp, arrival) of frames; readings every 0.1 s
        let frames = [
            (0.0, 0.02),
            (0.1, 0.12),
            (0.2, 0.2),
            (0.25, 0.3),
            (0.5, 0.6),
        ];
        let readings = [0.0, 0.1, 0.2, 0.3];
        let mut logged: Vec<(f64, bool, f64)> = frames
            .iter()
            .map(|&(s, a)| (a, false, s))
            .chain(readings.iter().map(|&t| (t, true, t)))
            .collect();
        logged.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut order = ArrivalOrder::default();
        let mut out = Vec::new();
        for (log, is_odom, stamp) in logged {
            if is_odom {
                order.push_odometry(odom(stamp), log);
            } else {
                let SensorEvent::Frame(mut f) = frame(stamp) else {
                    unreachable!()
                };
                f.arrival = log;
                order.push_frame(SensorEvent::Frame(f), log);
            }
            while let Some(e) = order.pop() {
                out.push(name(&e));
            }
        }
        order.finish();
        while let Some(e) = order.pop() {
            out.push(name(&e));
        }
        let entries = frames
            .iter()
            .map(|&(stamp, arrival)| FrameEntry {
                path: PathBuf::from(format!("{stamp}.png")),
                stamp,
                arrival,
            })
            .collect();
        let mut folder = FolderRecording::new(
            "r".into(),
            entries,
            readings.iter().map(|&t| odom(t)).collect(),
        );
        let mut expected = Vec::new();
        while let Some(e) = folder.next_event() {
            expected.push(name(&e.unwrap()));
        }
        assert_eq!(out, expected);
        assert_eq!(out.len(), 9);
    }

    /// Without odometry a frame waits at most `max_wait_s`, then leaves in arrival order.
    #[test]
    fn frames_do_not_wait_for_ever() {
        let mut order = ArrivalOrder::default();
        order.push_frame(frame(0.0), 0.0);
        order.push_frame(frame(0.5), 0.5);
        assert!(order.pop().is_none());
        order.push_frame(frame(1.2), 1.2);
        assert_eq!(order.pop().map(|e| name(&e)), Some(("f", 0.0)));
        assert!(order.pop().is_none());
        order.finish();
        let rest: Vec<_> = std::iter::from_fn(|| order.pop())
            .map(|e| name(&e))
            .collect();
        assert_eq!(rest, vec![("f", 0.5), ("f", 1.2)]);
    }
}
