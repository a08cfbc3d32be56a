//! Prints what a ROS 2 bag (MCAP) holds, per topic: type, encodings, message count and
//! log-time span, by reading every message (streamed: memory stays at about one chunk).
//!
//! ```text
//! cargo run --release -p tagnav-io --example bag_stat -- BAG.mcap
//! ```

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;
use tagnav_io::BagReader;

fn main() -> ExitCode {
    let Some(path) = std::env::args_os().nth(1).map(PathBuf::from) else {
        eprintln!("usage: bag_stat BAG.mcap");
        return ExitCode::from(2);
    };
    let mut reader = match BagReader::open(&path) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    // per channel: count, first and last log time, payload bytes
    let mut seen: BTreeMap<u16, (u64, u64, u64, u64)> = BTreeMap::new();
    let mut failed = false;
    while let Some(m) = reader.next_message() {
        match m {
            Ok(m) => {
                let e = seen
                    .entry(m.channel_id)
                    .or_insert((0, m.log_time_ns, m.log_time_ns, 0));
                e.0 += 1;
                e.1 = e.1.min(m.log_time_ns);
                e.2 = e.2.max(m.log_time_ns);
                e.3 += m.data.len() as u64;
            }
            Err(e) => {
                eprintln!("error: {e}");
                failed = true;
            }
        }
    }
    println!("{}: {:?}", path.display(), reader.summary_state());
    for c in reader.channels() {
        let (n, first, last, bytes) = seen.get(&c.id).copied().unwrap_or((0, 0, 0, 0));
        println!(
            "{:<30} {:<32} {}/{} {:>8} msgs ({:?} in summary) {:>12} bytes  {:.3} s",
            c.topic,
            c.type_name,
            c.schema_encoding,
            c.message_encoding,
            n,
            c.message_count,
            bytes,
            (last.saturating_sub(first)) as f64 * 1e-9
        );
    }
    if let Some(stop) = reader.stop() {
        eprintln!("warning: {stop}");
    }
    if failed {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    }
}
