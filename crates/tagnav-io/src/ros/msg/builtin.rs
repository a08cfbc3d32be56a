//! `builtin_interfaces` (Time, Duration) and the `std_msgs` tagnav uses (Header, ColorRGBA).

ros_message! {
    /// `builtin_interfaces/msg/Time`: a point in time, seconds and nanoseconds since the
    /// clock's epoch.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash, PartialOrd, Ord)]
    pub struct Time = "builtin_interfaces/msg/Time", t_time!();
    {
        /// Whole seconds.
        sec: i32,
        /// Nanoseconds past `sec`, in `0..1e9`.
        nanosec: u32,
    }
}

ros_message! {
    /// `builtin_interfaces/msg/Duration`: a span, seconds and nanoseconds.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
    pub struct Duration = "builtin_interfaces/msg/Duration", t_duration!();
    {
        /// Whole seconds.
        sec: i32,
        /// Nanoseconds past `sec`, in `0..1e9`.
        nanosec: u32,
    }
}

/// Nanoseconds per second.
const NS_PER_S: i64 = 1_000_000_000;

impl Time {
    /// The time `t` seconds after the epoch, rounded to the nearest nanosecond; `None` when
    /// `t` is not finite or outside what `sec: i32` can hold.
    pub fn from_seconds(t: f64) -> Option<Self> {
        if !t.is_finite() {
            return None;
        }
        let ns = (t * 1e9).round();
        if ns < i32::MIN as f64 * 1e9 || ns >= (i32::MAX as f64 + 1.0) * 1e9 {
            return None;
        }
        Self::from_nanoseconds(ns as i64)
    }

    /// The time `ns` nanoseconds after the epoch; `None` outside what `sec: i32` can hold.
    pub fn from_nanoseconds(ns: i64) -> Option<Self> {
        let sec = i32::try_from(ns.div_euclid(NS_PER_S)).ok()?;
        Some(Self {
            sec,
            nanosec: ns.rem_euclid(NS_PER_S) as u32,
        })
    }

    /// Nanoseconds after the epoch.
    pub fn to_nanoseconds(&self) -> i64 {
        i64::from(self.sec) * NS_PER_S + i64::from(self.nanosec)
    }

    /// Seconds after the epoch.
    pub fn to_seconds(&self) -> f64 {
        f64::from(self.sec) + f64::from(self.nanosec) * 1e-9
    }
}

ros_message! {
    /// `std_msgs/msg/Header`: stamp and coordinate frame of a message.
    #[derive(Debug, Clone, PartialEq, Default)]
    pub struct Header = "std_msgs/msg/Header", concat!(t_header!(), dep!("builtin_interfaces/Time", t_time!()));
    {
        /// Acquisition (or computation) time.
        stamp: Time,
        /// The frame the data is expressed in.
        frame_id: String,
    }
}

impl Header {
    /// A header at `stamp` in `frame_id`.
    pub fn new(stamp: Time, frame_id: &str) -> Self {
        Self {
            stamp,
            frame_id: frame_id.to_string(),
        }
    }
}

ros_message! {
    /// `std_msgs/msg/ColorRGBA`: a colour, each channel in `0..=1`.
    #[derive(Debug, Clone, Copy, PartialEq, Default)]
    pub struct ColorRGBA = "std_msgs/msg/ColorRGBA", t_color!();
    {
        /// Red.
        r: f32,
        /// Green.
        g: f32,
        /// Blue.
        b: f32,
        /// Opacity (0 transparent, 1 opaque).
        a: f32,
    }
}
