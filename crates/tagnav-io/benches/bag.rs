#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Reading a bag of camera frames: 150 VGA mono8 frames (30 Hz, 5 s), 307200-byte payloads
//! behind a 48-byte header, written once to a temporary file; the bench reads every message
//! (`next_message` loop, touching the data). Frames per second = 150 / time per iteration;
//! the goal is at least 20x real time (600 frames/s) on one core.
//!
//! `read_and_decode_*`: the same frames as real `sensor_msgs/msg/Image` messages (CDR),
//! each decoded to a message and then to a gray image, as `localize --bag` does.
//!
//! ```text
//! cargo bench -p tagnav-io --bench bag -- --warm-up-time 1 --measurement-time 3
//! ```

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use std::path::PathBuf;
use tagnav_core::GrayImage;
use tagnav_io::ros::convert::{gray_to_image, image_into_gray};
use tagnav_io::ros::msg::{Header, Image, Time};
use tagnav_io::{from_cdr, to_cdr, BagReader, BagWriter, RosMessage};

const FRAMES: u64 = 150;
const FRAME_BYTES: usize = 640 * 480;
const HEADER_BYTES: usize = 48;

fn write_bag() -> PathBuf {
    let path = std::env::temp_dir().join(format!("tagnav-bench-bag-{}.mcap", std::process::id()));
    let mut w = BagWriter::create(&path).unwrap();
    let ch = w
        .add_channel("/camera/image_raw", "sensor_msgs/msg/Image", "uint8[] data")
        .unwrap();
    let mut payload = vec![0u8; HEADER_BYTES + FRAME_BYTES];
    for f in 0..FRAMES {
        for (k, p) in payload.iter_mut().enumerate() {
            *p = (k as u64 ^ f) as u8;
        }
        let t = f * 1_000_000_000 / 30;
        w.write(ch, t, t, &payload).unwrap();
    }
    w.finish().unwrap()
}

fn read_frames(c: &mut Criterion) {
    let path = write_bag();
    let mut g = c.benchmark_group("bag");
    g.throughput(Throughput::Elements(FRAMES));
    g.sample_size(10);
    g.bench_function("read_150_vga_mono8_frames", |b| {
        b.iter(|| {
            let mut r = BagReader::open(&path).unwrap();
            let (mut n, mut sum) = (0u64, 0u64);
            while let Some(m) = r.next_message() {
                let m = m.unwrap();
                sum += u64::from(m.data[m.data.len() / 2]) + m.data.len() as u64;
                n += 1;
            }
            assert_eq!(n, FRAMES);
            sum
        })
    });
    g.finish();
    let _ = std::fs::remove_file(&path);
}

fn write_image_bag() -> PathBuf {
    let path = std::env::temp_dir().join(format!("tagnav-bench-img-{}.mcap", std::process::id()));
    let mut w = BagWriter::create(&path).unwrap();
    let ch = w
        .add_channel("/camera/image_raw", Image::TYPE_NAME, Image::DEFINITION)
        .unwrap();
    for f in 0..FRAMES {
        let px: Vec<u8> = (0..FRAME_BYTES).map(|k| (k as u64 ^ f) as u8).collect();
        let img = GrayImage::from_vec(640, 480, px).unwrap();
        let t = f * 1_000_000_000 / 30;
        let header = Header::new(Time::from_nanoseconds(t as i64).unwrap(), "camera");
        w.write(ch, t, t, &to_cdr(&gray_to_image(&img, header)))
            .unwrap();
    }
    w.finish().unwrap()
}

fn read_and_decode(c: &mut Criterion) {
    let path = write_image_bag();
    let mut g = c.benchmark_group("bag");
    g.throughput(Throughput::Elements(FRAMES));
    g.sample_size(10);
    g.bench_function("read_and_decode_150_vga_mono8_images", |b| {
        b.iter(|| {
            let mut r = BagReader::open(&path).unwrap();
            let (mut n, mut sum) = (0u64, 0u64);
            while let Some(m) = r.next_message() {
                let msg: Image = from_cdr(&m.unwrap().data).unwrap();
                let gray = image_into_gray(msg).unwrap();
                sum += u64::from(gray.data()[gray.data().len() / 2]);
                n += 1;
            }
            assert_eq!(n, FRAMES);
            sum
        })
    });
    g.finish();
    let _ = std::fs::remove_file(&path);
}

criterion_group!(benches, read_frames, read_and_decode);
criterion_main!(benches);
