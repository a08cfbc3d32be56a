#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! ROS 2 bags (MCAP): tagnav's writer read back by its reader; bags of an independent writer
//! (the Python `mcap` package, `tools/mcap_fixture.py`) read message by message; damaged
//! bags (truncated, flipped bytes, unknown compression, absurd lengths) give the documented
//! stop or error, never a panic.

use std::path::{Path, PathBuf};
use tagnav_io::bag::{BagReader, BagWriter, SummaryState};
use tagnav_io::{BagMessage, IoError};

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tagnav-bag-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// A message as the fixture's `.jsonl` lists it.
#[derive(Debug, Clone, PartialEq)]
struct Expected {
    topic: String,
    sequence: u32,
    log_time: u64,
    publish_time: u64,
    data: Vec<u8>,
}

fn expected() -> Vec<Expected> {
    let text = std::fs::read_to_string(fixture("mcap_messages.jsonl")).unwrap();
    text.lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            let hex = v["hex"].as_str().unwrap();
            let data = (0..hex.len())
                .step_by(2)
                .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap())
                .collect::<Vec<u8>>();
            assert_eq!(data.len() as u64, v["len"].as_u64().unwrap());
            Expected {
                topic: v["topic"].as_str().unwrap().to_string(),
                sequence: v["sequence"].as_u64().unwrap() as u32,
                log_time: v["log_time"].as_u64().unwrap(),
                publish_time: v["publish_time"].as_u64().unwrap(),
                data,
            }
        })
        .collect()
}

fn as_expected(m: &BagMessage) -> Expected {
    Expected {
        topic: m.topic.to_string(),
        sequence: m.sequence,
        log_time: m.log_time_ns,
        publish_time: m.publish_time_ns,
        data: m.data.clone(),
    }
}

/// Every message until the stream ends; panics on an error.
fn read_all(r: &mut BagReader) -> Vec<BagMessage> {
    let mut out = vec![];
    while let Some(m) = r.next_message() {
        out.push(m.unwrap());
    }
    out
}

/// The top-level records of an MCAP file: (opcode, offset, body length).
fn records(bytes: &[u8]) -> Vec<(u8, usize, usize)> {
    let mut out = vec![];
    let mut at = 8;
    while at + 9 <= bytes.len() - 8 {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        out.push((bytes[at], at, len));
        if bytes[at] == 0x02 {
            break;
        }
        at += 9 + len;
    }
    out
}

/// Offsets of the fields of a chunk record at `at`: (crc field, compression string start).
fn chunk_fields(at: usize) -> (usize, usize) {
    let body = at + 9;
    (body + 24, body + 28)
}

fn write_bytes(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

#[test]
fn writer_round_trip_many_channels_several_chunks() {
    let dir = temp_dir("round-trip");
    let path = dir.join("out.mcap");
    let mut w = BagWriter::create(&path).unwrap();
    let topics = ["/cam/image", "/odom", "/tf", "/joint_states", "/scan"];
    let types = [
        "sensor_msgs/msg/Image",
        "nav_msgs/msg/Odometry",
        "tf2_msgs/msg/TFMessage",
        "sensor_msgs/msg/JointState",
        "sensor_msgs/msg/Image",
    ];
    let ids: Vec<u16> = topics
        .iter()
        .zip(types)
        .map(|(t, ty)| w.add_channel(t, ty, "uint8[] data").unwrap())
        .collect();
    // the same topic again: the same id; with another type: an error
    assert_eq!(w.add_channel("/odom", types[1], "x").unwrap(), ids[1]);
    let e = w
        .add_channel("/odom", "std_msgs/msg/String", "x")
        .unwrap_err();
    assert!(matches!(e, IoError::BagWrite { .. }), "{e}");
    assert!(matches!(
        w.write(999, 0, 0, b"x"),
        Err(IoError::BagWrite { .. })
    ));
    let mut sent = vec![];
    for i in 0..240u64 {
        let c = (i % 5) as usize;
        // the image channel carries 250 kB frames: 12 MB in all, several 4 MiB chunks
        let len = if c == 0 {
            250_000
        } else {
            10 + (i as usize * 13) % 300
        };
        let data: Vec<u8> = (0..len).map(|k| (k as u64 * 7 + i) as u8).collect();
        let t = 1_000_000_000 + i * 33_000_000;
        w.write(ids[c], t, t + 5, &data).unwrap();
        sent.push((topics[c], types[c], t, data));
    }
    assert!(!path.exists(), "the bag appears only when finished");
    assert_eq!(w.finish().unwrap(), path);
    let names: Vec<_> = std::fs::read_dir(&dir).unwrap().collect();
    assert_eq!(names.len(), 1, "no temporary file left");

    let bytes = std::fs::read(&path).unwrap();
    let chunks = records(&bytes).iter().filter(|r| r.0 == 0x06).count();
    assert!(chunks >= 3, "{chunks} chunks");

    let mut r = BagReader::open(&path).unwrap();
    assert_eq!(r.summary_state(), &SummaryState::Present);
    let channels = r.channels();
    assert_eq!(channels.len(), 5);
    for (c, id) in channels.iter().zip(&ids) {
        assert_eq!(c.id, *id);
        assert!(c.is_ros2());
        assert_eq!(c.message_count, Some(48));
    }
    let got = read_all(&mut r);
    assert!(r.stop().is_none());
    assert_eq!(got.len(), sent.len());
    for (i, (m, (topic, ty, t, data))) in got.iter().zip(&sent).enumerate() {
        assert_eq!(&*m.topic, *topic, "message {i}");
        assert_eq!(&*m.type_name, *ty);
        assert_eq!((m.log_time_ns, m.publish_time_ns), (*t, t + 5));
        assert_eq!(m.sequence as usize, i / 5, "per-channel sequence");
        assert_eq!(&m.data, data);
    }
    let s = BagReader::scan(&path).unwrap();
    assert!(s.from_summary);
    assert_eq!(s.message_count, 240);
    assert_eq!(s.start_ns, Some(1_000_000_000));
    assert_eq!(s.end_ns, Some(1_000_000_000 + 239 * 33_000_000));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_dropped_writer_leaves_nothing() {
    let dir = temp_dir("dropped");
    let path = dir.join("out.mcap");
    let mut w = BagWriter::create(&path).unwrap();
    let id = w
        .add_channel("/a", "std_msgs/msg/String", "string data")
        .unwrap();
    w.write(id, 1, 1, b"abc").unwrap();
    drop(w);
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bags_of_an_independent_writer_read_message_by_message() {
    let want = expected();
    assert_eq!(want.len(), 60);
    for name in ["mcap_zstd.mcap", "mcap_lz4.mcap", "mcap_none.mcap"] {
        let path = fixture(name);
        let mut r = BagReader::open(&path).unwrap();
        assert_eq!(r.summary_state(), &SummaryState::Present, "{name}");
        let channels = r.channels();
        assert_eq!(channels.len(), 3, "{name}");
        assert_eq!(&*channels[0].type_name, "std_msgs/msg/ByteMultiArray");
        assert!(channels[0].is_ros2() && channels[1].is_ros2());
        // a non-ROS channel is listed with its encodings, so the caller can tell
        assert_eq!(channels[2].schema_encoding, "jsonschema");
        assert_eq!(channels[2].message_encoding, "json");
        assert!(!channels[2].is_ros2());
        assert!(channels.iter().all(|c| c.message_count == Some(20)));
        let got: Vec<Expected> = read_all(&mut r).iter().map(as_expected).collect();
        assert!(r.stop().is_none(), "{name}: {:?}", r.stop());
        assert_eq!(got, want, "{name}");
        // message 30 was logged before 29: delivered in file order
        assert!(got[30].log_time < got[29].log_time);
        let s = BagReader::scan(&path).unwrap();
        assert_eq!(s.message_count, 60);
        assert_eq!(s.start_ns, Some(want[0].log_time));
        assert_eq!(s.end_ns, Some(want[59].log_time));
    }
}

/// Message counts of each uncompressed chunk of `bytes`, with the chunk's end offset.
fn messages_per_chunk(bytes: &[u8]) -> Vec<(usize, usize)> {
    records(bytes)
        .iter()
        .filter(|r| r.0 == 0x06)
        .map(|&(_, at, len)| {
            let (_, comp) = chunk_fields(at);
            assert_eq!(&bytes[comp..comp + 4], &[0, 0, 0, 0], "uncompressed");
            let mut p = comp + 4 + 8;
            let mut n = 0;
            while p < at + 9 + len {
                let l = u64::from_le_bytes(bytes[p + 1..p + 9].try_into().unwrap()) as usize;
                n += usize::from(bytes[p] == 0x05);
                p += 9 + l;
            }
            (at + 9 + len, n)
        })
        .collect()
}

#[test]
fn truncated_bags_yield_their_complete_chunks_and_say_where_they_stop() {
    let dir = temp_dir("truncated");
    let want = expected();
    for name in ["mcap_none.mcap", "mcap_zstd.mcap", "mcap_lz4.mcap"] {
        let bytes = std::fs::read(fixture(name)).unwrap();
        let data_end = records(&bytes).iter().find(|r| r.0 == 0x0F).unwrap().1;
        let per_chunk = (name == "mcap_none.mcap").then(|| messages_per_chunk(&bytes));
        for cut in (8..bytes.len())
            .step_by(97)
            .chain([data_end, data_end + 3, data_end + 13])
        {
            let p = write_bytes(&dir, "cut.mcap", &bytes[..cut]);
            let mut r = BagReader::open(&p).unwrap();
            assert_ne!(r.summary_state(), &SummaryState::Present);
            let got: Vec<Expected> = read_all(&mut r).iter().map(as_expected).collect();
            assert_eq!(got, want[..got.len()], "{name} cut at {cut}: a prefix");
            // the DataEnd record (9 + 4 bytes) ends the data section
            if cut < data_end + 13 {
                let stop = r.stop().expect("a truncated bag says so");
                assert!(stop.truncated);
                assert_eq!(stop.offset, cut as u64);
                assert_eq!(stop.messages_read, got.len() as u64);
                assert!(stop
                    .to_string()
                    .contains(&format!("truncated at byte {cut}")));
                assert!(
                    matches!(stop.to_error(), IoError::BagTruncated { offset, .. } if offset == cut as u64)
                );
                if let Some(chunks) = &per_chunk {
                    let complete: usize = chunks.iter().filter(|c| c.0 <= cut).map(|c| c.1).sum();
                    assert_eq!(got.len(), complete, "{name} cut at {cut}");
                    if let Some(inside) = stop.inside {
                        assert!(inside.offset < cut as u64 && inside.end() > cut as u64);
                    }
                }
            } else {
                // cut after the data section (in the summary): every message, no stop
                assert_eq!(got.len(), 60);
                assert!(r.stop().is_none());
            }
            let s = BagReader::scan(&p).unwrap();
            assert!(!s.from_summary);
            assert_eq!(s.message_count as usize, got.len());
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_flipped_byte_in_a_chunk_is_a_crc_error_naming_the_chunk() {
    let dir = temp_dir("flipped");
    let mut bytes = std::fs::read(fixture("mcap_none.mcap")).unwrap();
    let chunks: Vec<_> = records(&bytes)
        .into_iter()
        .filter(|r| r.0 == 0x06)
        .collect();
    let (_, at, len) = chunks[2];
    bytes[at + 9 + len - 3] ^= 0x40;
    let p = write_bytes(&dir, "flipped.mcap", &bytes);
    let mut r = BagReader::open(&p).unwrap();
    let per_chunk = messages_per_chunk(&bytes);
    let before = per_chunk[0].1 + per_chunk[1].1;
    let mut n = 0;
    let err = loop {
        match r.next_message() {
            Some(Ok(_)) => n += 1,
            Some(Err(e)) => break e,
            None => panic!("no error"),
        }
    };
    assert_eq!(n, before, "the chunks before come out");
    match &err {
        IoError::BagCrc {
            what,
            offset,
            recorded,
            computed,
            ..
        } => {
            assert_eq!(*what, "chunk");
            assert_eq!(*offset, at as u64);
            assert_ne!(recorded, computed);
        }
        e => panic!("{e}"),
    }
    assert!(
        err.to_string().contains(&format!("chunk at offset {at}")),
        "{err}"
    );
    assert!(r.next_message().is_none(), "the stream ends");
    assert!(!r.stop().unwrap().truncated);

    // a flipped byte outside chunks (a message index) of a bag whose writer computed the
    // data section's CRC (the Python writer leaves it 0): the data section CRC names DataEnd
    let path = dir.join("own.mcap");
    let mut w = BagWriter::create(&path).unwrap();
    let id = w
        .add_channel("/a", "std_msgs/msg/String", "string data")
        .unwrap();
    for i in 0..10u64 {
        w.write(id, i, i, &[i as u8; 40]).unwrap();
    }
    w.finish().unwrap();
    let mut bytes = std::fs::read(&path).unwrap();
    let (_, mi, _) = records(&bytes).into_iter().find(|r| r.0 == 0x07).unwrap();
    let (_, de, _) = records(&bytes).into_iter().find(|r| r.0 == 0x0F).unwrap();
    assert_ne!(&bytes[de + 9..de + 13], &[0; 4], "a data section CRC");
    bytes[mi + 9] ^= 0x01;
    let p = write_bytes(&dir, "flipped2.mcap", &bytes);
    let mut r = BagReader::open(&p).unwrap();
    let mut n = 0;
    let err = loop {
        match r.next_message() {
            Some(Ok(_)) => n += 1,
            Some(Err(e)) => break e,
            None => panic!("no error"),
        }
    };
    assert_eq!(n, 10);
    assert!(
        matches!(err, IoError::BagCrc { what: "data section", offset, .. } if offset == de as u64),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn unknown_compression_is_named() {
    let dir = temp_dir("compression");
    let mut bytes = std::fs::read(fixture("mcap_zstd.mcap")).unwrap();
    let (_, at, _) = records(&bytes).into_iter().find(|r| r.0 == 0x06).unwrap();
    let (_, comp) = chunk_fields(at);
    assert_eq!(&bytes[comp..comp + 8], b"\x04\0\0\0zstd");
    bytes[comp + 4..comp + 8].copy_from_slice(b"brot");
    let p = write_bytes(&dir, "brot.mcap", &bytes);
    let mut r = BagReader::open(&p).unwrap();
    let e = r.next_message().unwrap().unwrap_err();
    assert!(
        matches!(&e, IoError::BagCompression { offset, compression, .. } if *offset == at as u64 && compression == "brot"),
        "{e}"
    );
    assert!(e.to_string().contains("brot"));
    assert!(r.next_message().is_none());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_chunk_declaring_a_huge_uncompressed_size_is_refused_before_it_is_allocated() {
    let dir = temp_dir("declared");
    for name in ["mcap_lz4.mcap", "mcap_zstd.mcap"] {
        let mut bytes = std::fs::read(fixture(name)).unwrap();
        let chunks: Vec<_> = records(&bytes)
            .into_iter()
            .filter(|r| r.0 == 0x06)
            .collect();
        let (_, at, _) = chunks[1];
        // uncompressed_size, after the two stamps of the chunk's body
        let field = at + 9 + 16;
        let declared: u64 = 100 << 20;
        bytes[field..field + 8].copy_from_slice(&declared.to_le_bytes());
        let p = write_bytes(&dir, name, &bytes);
        let mut r = BagReader::open(&p).unwrap();
        let mut n = 0;
        let e = loop {
            match r.next_message() {
                Some(Ok(_)) => n += 1,
                Some(Err(e)) => break e,
                None => panic!("{name}: no error"),
            }
        };
        assert!(
            n > 0 && n < expected().len(),
            "{name}: the first chunk's messages come out, not the rest ({n})"
        );
        assert!(
            matches!(&e, IoError::BagCorrupt { offset, message, .. }
                if *offset == at as u64 && message.contains("declares 104857600 uncompressed bytes")),
            "{name}: {e}"
        );
        assert!(e.to_string().contains(name), "{e}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn not_mcap_empty_short_and_absurd_lengths() {
    let dir = temp_dir("bad");
    for (name, bytes) in [
        ("empty.mcap", &b""[..]),
        ("seven.mcap", &b"\x89MCAP0\r"[..]),
        ("png.mcap", &b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR"[..]),
    ] {
        let p = write_bytes(&dir, name, bytes);
        let e = BagReader::open(&p).err().unwrap();
        assert!(matches!(e, IoError::BagNotMcap { .. }), "{name}: {e}");
        assert!(e.to_string().contains(name), "{e}");
    }
    let missing = BagReader::open(&dir.join("missing.mcap")).err().unwrap();
    assert!(matches!(missing, IoError::Read { .. }));

    let good = std::fs::read(fixture("mcap_lz4.mcap")).unwrap();
    let recs = records(&good);
    let first_chunk = recs.iter().find(|r| r.0 == 0x06).unwrap().1;
    // a record length of 2^62: the header record, then the first chunk
    for at in [8, first_chunk] {
        let mut bytes = good.clone();
        bytes[at + 1..at + 9].copy_from_slice(&(1u64 << 62).to_le_bytes());
        let p = write_bytes(&dir, "huge.mcap", &bytes);
        let mut r = BagReader::open(&p).unwrap();
        let mut n = 0;
        let e = loop {
            match r.next_message() {
                Some(Ok(_)) => n += 1,
                Some(Err(e)) => break e,
                None => panic!("no error"),
            }
        };
        assert_eq!(n, 0);
        assert!(
            matches!(&e, IoError::BagCorrupt { offset, message, .. } if *offset == at as u64 && message.contains("limit")),
            "{e}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_message_on_an_unknown_channel_is_an_error_and_reading_goes_on() {
    let dir = temp_dir("unknown-channel");
    let mut bytes = std::fs::read(fixture("mcap_none.mcap")).unwrap();
    let (_, at, _) = records(&bytes).into_iter().find(|r| r.0 == 0x06).unwrap();
    // zero the chunk's CRC (0: not computed) and the data section's, then retarget the
    // chunk's first message
    let (crc, comp) = chunk_fields(at);
    bytes[crc..crc + 4].fill(0);
    let de = records(&bytes).into_iter().find(|r| r.0 == 0x0F).unwrap().1;
    bytes[de + 9..de + 13].fill(0);
    let mut p = comp + 4 + 8;
    while bytes[p] != 0x05 {
        p += 9 + u64::from_le_bytes(bytes[p + 1..p + 9].try_into().unwrap()) as usize;
    }
    bytes[p + 9..p + 11].copy_from_slice(&999u16.to_le_bytes());
    let path = write_bytes(&dir, "unknown.mcap", &bytes);
    let mut r = BagReader::open(&path).unwrap();
    let e = r.next_message().unwrap().unwrap_err();
    assert!(
        matches!(e, IoError::BagUnknownChannel { channel_id: 999, offset, .. } if offset == at as u64),
        "{e}"
    );
    let rest = read_all(&mut r);
    assert_eq!(rest.len(), 59);
    assert_eq!(rest[0].sequence, 1);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_writer_follows_symlinks_and_never_replaces_a_special_file() {
    let dir = std::env::temp_dir().join(format!("tagnav-bagw-special-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // a symbolic link: the bag is written to its target, the link stays
    let target = dir.join("real.mcap");
    let link = dir.join("link.mcap");
    let _ = std::fs::remove_file(&link);
    std::os::unix::fs::symlink(&target, &link).unwrap();
    let w = tagnav_io::BagWriter::create(&link).unwrap();
    w.finish().unwrap();
    assert!(std::fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    assert!(tagnav_io::BagReader::open(&target).is_ok());
    // a directory in the way is refused, not replaced
    let d = dir.join("folder.mcap");
    std::fs::create_dir_all(&d).unwrap();
    assert!(tagnav_io::BagWriter::create(&d).is_err());
    assert!(d.is_dir());
    std::fs::remove_dir_all(&dir).unwrap();
}
