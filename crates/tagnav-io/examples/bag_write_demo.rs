//! Writes a small ROS 2 bag with [`tagnav_io::BagWriter`]: `/chatter` as
//! `std_msgs/msg/String` and, with `--frames N`, N 640x480 mono8 frames on `/camera/image_raw`
//! as `sensor_msgs/msg/Image` at 30 Hz, their CDR built by hand. For checking tagnav's
//! bags with independent readers (`tools/check_bag.py`) and for measuring the reader's memory
//! on a large bag (`bag_stat`).
//!
//! ```text
//! cargo run --release -p tagnav-io --example bag_write_demo -- OUT.mcap [--frames N]
//! ```

use std::path::PathBuf;
use std::process::ExitCode;
use tagnav_io::BagWriter;

/// `std_msgs/msg/String` (ros2/common_interfaces).
const STRING_DEF: &str = "string data\n";

/// `sensor_msgs/msg/Image` with its dependencies appended, as rosbag2 stores `ros2msg`
/// schemas (field lists from ros2/common_interfaces and ros2/rcl_interfaces).
const IMAGE_DEF: &str = "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n\
================================================================================\n\
MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n\
================================================================================\n\
MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";

/// A little-endian plain CDR buffer (XCDR1, as ROS 2 writes): a 4-byte encapsulation header
/// `00 01 00 00`, then fields aligned to their size relative to the end of that header.
struct Cdr(Vec<u8>);

impl Cdr {
    fn new() -> Cdr {
        Cdr(vec![0, 1, 0, 0])
    }
    fn align(&mut self, n: usize) {
        while !(self.0.len() - 4).is_multiple_of(n) {
            self.0.push(0);
        }
    }
    fn u32(&mut self, v: u32) {
        self.align(4);
        self.0.extend(v.to_le_bytes());
    }
    fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.0.extend(s.as_bytes());
        self.0.push(0);
    }
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(out) = args.first().map(PathBuf::from) else {
        eprintln!("usage: bag_write_demo OUT.mcap [--frames N]");
        return ExitCode::from(2);
    };
    let frames: u32 = match args.iter().position(|a| a == "--frames") {
        Some(i) => match args.get(i + 1).and_then(|n| n.parse().ok()) {
            Some(n) => n,
            None => {
                eprintln!("--frames needs a number");
                return ExitCode::from(2);
            }
        },
        None => 0,
    };
    match write(&out, frames) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn write(out: &std::path::Path, frames: u32) -> Result<(), tagnav_io::IoError> {
    let mut w = BagWriter::create(out)?;
    let chatter = w.add_channel("/chatter", "std_msgs/msg/String", STRING_DEF)?;
    let t0: u64 = 1_700_000_000_000_000_000;
    for i in 0..10u64 {
        let mut c = Cdr::new();
        c.string(&format!("hello {i}"));
        w.write(chatter, t0 + i * 100_000_000, t0 + i * 100_000_000, &c.0)?;
    }
    if frames > 0 {
        let image = w.add_channel("/camera/image_raw", "sensor_msgs/msg/Image", IMAGE_DEF)?;
        let (width, height) = (640u32, 480u32);
        let mut pixels = vec![0u8; (width * height) as usize];
        for f in 0..frames {
            let t = t0 + u64::from(f) * 1_000_000_000 / 30;
            for (k, p) in pixels.iter_mut().enumerate() {
                *p = (k as u32 ^ f.wrapping_mul(7)) as u8;
            }
            let mut c = Cdr::new();
            c.u32((t / 1_000_000_000) as u32); // stamp.sec (int32; positive here)
            c.u32((t % 1_000_000_000) as u32); // stamp.nanosec
            c.string("camera_optical");
            c.u32(height);
            c.u32(width);
            c.string("mono8");
            c.0.push(0); // is_bigendian
            c.u32(width); // step
            c.u32(pixels.len() as u32);
            c.0.extend(&pixels);
            w.write(image, t, t, &c.0)?;
        }
    }
    let path = w.finish()?;
    println!("wrote {}", path.display());
    Ok(())
}
