#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! The detector keeps and reuses its buffers: after a short warm-up, processing the same
//! 1280x720 frame again and again leaves the live heap exactly where it was, and the peak
//! heap of one call stays put. Measured with a counting global allocator (this test binary
//! only; a single test so nothing else allocates meanwhile).
//!
//! The default run does [`FRAMES_QUICK`] frames (dev profile); the 10,000-frame run of
//! issue 2 is `cargo test --release -p tagnav-vision --test memory -- --ignored --nocapture`.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use tagnav_core::GrayImage;
use tagnav_vision::{Detector, DetectorConfig};

struct Counting;
// A counting allocator must implement the unsafe `GlobalAlloc` trait (test code only; it
// forwards every call to `System` unchanged).
static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            let now = LIVE.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            if new_size >= layout.size() {
                let now = LIVE.fetch_add(new_size - layout.size(), Ordering::Relaxed) + new_size
                    - layout.size();
                PEAK.fetch_max(now, Ordering::Relaxed);
            } else {
                LIVE.fetch_sub(layout.size() - new_size, Ordering::Relaxed);
            }
        }
        p
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Frames processed by the default (dev-profile) run.
const FRAMES_QUICK: usize = 60;
/// Frames of issue 2's memory check (release run, `--ignored`).
const FRAMES_FULL: usize = 10_000;
/// Frames allowed for the buffers to reach their steady size.
const WARMUP_FRAMES: usize = 3;

fn frame() -> GrayImage {
    if let Some(data) = tagnav_testdata::shared_data(env!("CARGO_MANIFEST_DIR")) {
        let p = data.join("real-tags/images/photonvision__GeneralField2.png");
        if let Ok(img) = image::open(&p) {
            let img = img.to_luma8();
            let (w, h) = img.dimensions();
            return GrayImage::from_vec(w as usize, h as usize, img.into_raw()).unwrap();
        }
    }
    println!("shared/data not found: using a generated 1280x720 frame");
    let fam = tagnav_core::TagFamilyKind::Tag36h11.family();
    let bm = fam.render(5).unwrap();
    let data = (0..1280 * 720)
        .map(|i| {
            let (x, y) = (i % 1280, i / 1280);
            if (200..500).contains(&x) && (200..500).contains(&y) {
                if bm.is_white((x - 200) / 30, (y - 200) / 30) {
                    230
                } else {
                    25
                }
            } else {
                (x / 8) as u8
            }
        })
        .collect();
    GrayImage::from_vec(1280, 720, data).unwrap()
}

fn run(frames: usize) {
    let img = frame();
    let mut det = Detector::new(DetectorConfig::default()).unwrap();
    let before = LIVE.load(Ordering::Relaxed);
    let mut steady = None;
    let mut max_peak = 0;
    let mut n_dets = None;
    for i in 0..frames {
        let base = LIVE.load(Ordering::Relaxed);
        PEAK.store(base, Ordering::Relaxed);
        let dets = det.detect(&img).unwrap();
        let peak = PEAK.load(Ordering::Relaxed) - before;
        // same frame, same answer
        assert_eq!(*n_dets.get_or_insert(dets.len()), dets.len());
        drop(dets);
        let live = LIVE.load(Ordering::Relaxed) - before;
        if i == WARMUP_FRAMES {
            // no printing inside the loop: the test harness's output capture allocates
            steady = Some((live, peak));
        } else if let Some((s_live, s_peak)) = steady {
            assert_eq!(
                live, s_live,
                "frame {i}: live heap {live} != {s_live} (grew)"
            );
            assert!(peak <= s_peak, "frame {i}: peak {peak} > {s_peak}");
        }
        max_peak = max_peak.max(peak);
    }
    println!(
        "{frames} frames of {}x{}: live heap steady at {} bytes, max peak during one detect {max_peak} bytes ({:.1} MB), decode tables {} bytes",
        img.width(),
        img.height(),
        steady.unwrap().0,
        max_peak as f64 / 1e6,
        det.decode_table_bytes()
    );
}

#[test]
fn buffers_are_reused_and_memory_does_not_grow() {
    run(FRAMES_QUICK);
}

#[test]
#[ignore = "10,000 frames: run in release (see module docs)"]
fn ten_thousand_frames_do_not_grow_memory() {
    run(FRAMES_FULL);
}
