//! [`BagWriter`]: ROS 2 bags that rosbag2, Foxglove, Lichtblick and Rerun open.
//!
//! One `.mcap` file with profile `ros2`, chunked ([`CHUNK_BYTES`]), with message indexes,
//! chunk indexes, statistics, summary offsets and all CRCs (the `mcap` crate's writer does
//! the layout). Schemas are `ros2msg` (one per type, shared by its channels), messages `cdr`.
//! It is written to a temporary sibling (`dir/.name.tmp-<pid>`) renamed over the target by
//! [`BagWriter::finish`], so no reader sees half a bag; a writer dropped unfinished removes
//! its temporary file. `ros2 bag play file.mcap` plays such a file directly (rosbag2 needs a
//! `metadata.yaml` only for a bag directory).

use super::{ROS2_MESSAGE_ENCODING, ROS2_PROFILE, ROS2_SCHEMA_ENCODING};
use crate::IoError;
use mcap::records::MessageHeader;
use mcap::{McapError, WriteOptions, Writer};
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Target uncompressed chunk size: 4 MiB, a dozen VGA frames; the reader holds one chunk.
pub const CHUNK_BYTES: u64 = 4 << 20;
/// The file buffer between the writer and the disk.
const WRITE_BUFFER: usize = 1 << 20;

type McapWriter = Writer<BufWriter<File>>;

/// Writes a ROS 2 bag (see the module docs).
pub struct BagWriter {
    path: PathBuf,
    tmp: PathBuf,
    writer: Option<McapWriter>,
    /// Schema id per type name.
    schemas: HashMap<String, u16>,
    /// (channel id, type name) per topic.
    topics: HashMap<String, (u16, String)>,
    /// Next sequence number per channel.
    sequences: HashMap<u16, u32>,
}

/// `dir/.name.tmp-<pid>`: a sibling of `path`, so that the rename stays on one file system
/// (the pattern of [`crate::write_atomic`]).
fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out.mcap".to_string());
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}

impl BagWriter {
    /// Starts a bag at `path` (written to a temporary sibling until [`finish`](Self::finish)).
    pub fn create(path: &Path) -> Result<BagWriter, IoError> {
        // the write_atomic policy: through symbolic links, never over a special file
        let target = crate::atomic::resolve_output(path)?;
        let path = target.as_path();
        let tmp = temp_path(path);
        let file = File::create(&tmp).map_err(|source| IoError::Write {
            file: path.to_path_buf(),
            source,
        })?;
        let options = WriteOptions::new()
            .profile(ROS2_PROFILE)
            .library(format!("tagnav {}", env!("CARGO_PKG_VERSION")))
            .compression(None)
            .chunk_size(Some(CHUNK_BYTES));
        let writer = match options.create(BufWriter::with_capacity(WRITE_BUFFER, file)) {
            Ok(w) => w,
            Err(e) => {
                let _ = std::fs::remove_file(&tmp);
                return Err(write_err(path, "cannot start the bag", e));
            }
        };
        Ok(BagWriter {
            path: path.to_path_buf(),
            tmp,
            writer: Some(writer),
            schemas: HashMap::new(),
            topics: HashMap::new(),
            sequences: HashMap::new(),
        })
    }

    /// Adds a channel of ROS 2 type `type_name` (e.g. `sensor_msgs/msg/Image`) whose
    /// `ros2msg` definition is `definition`; returns its id. The same topic again returns the
    /// same id (an error if with another type).
    pub fn add_channel(
        &mut self,
        topic: &str,
        type_name: &str,
        definition: &str,
    ) -> Result<u16, IoError> {
        self.add_channel_with_metadata(topic, type_name, definition, &BTreeMap::new())
    }

    /// [`add_channel`](Self::add_channel) with channel metadata, e.g. rosbag2's
    /// `offered_qos_profiles` (a YAML list of QoS profiles, for a latched `/tf_static`).
    pub fn add_channel_with_metadata(
        &mut self,
        topic: &str,
        type_name: &str,
        definition: &str,
        metadata: &BTreeMap<String, String>,
    ) -> Result<u16, IoError> {
        if let Some((id, ty)) = self.topics.get(topic) {
            if ty == type_name {
                return Ok(*id);
            }
            return Err(self.usage(format!(
                "topic {topic} added as {ty}, then again as {type_name}"
            )));
        }
        let path = self.path.clone();
        let writer = open_writer(&mut self.writer, &path)?;
        let schema = match self.schemas.get(type_name) {
            Some(&id) => id,
            None => {
                let id = writer
                    .add_schema(type_name, ROS2_SCHEMA_ENCODING, definition.as_bytes())
                    .map_err(|e| write_err(&path, "cannot add a schema", e))?;
                self.schemas.insert(type_name.to_string(), id);
                id
            }
        };
        let id = writer
            .add_channel(schema, topic, ROS2_MESSAGE_ENCODING, metadata)
            .map_err(|e| write_err(&path, "cannot add a channel", e))?;
        self.topics
            .insert(topic.to_string(), (id, type_name.to_string()));
        Ok(id)
    }

    /// Writes one message (CDR bytes) on `channel`.
    pub fn write(
        &mut self,
        channel: u16,
        log_time_ns: u64,
        publish_time_ns: u64,
        data: &[u8],
    ) -> Result<(), IoError> {
        if !self.topics.values().any(|(id, _)| *id == channel) {
            return Err(self.usage(format!("write on channel {channel}, never added")));
        }
        let seq = self.sequences.entry(channel).or_insert(0);
        let sequence = *seq;
        *seq = seq.wrapping_add(1);
        let path = self.path.clone();
        let header = MessageHeader {
            channel_id: channel,
            sequence,
            log_time: log_time_ns,
            publish_time: publish_time_ns,
        };
        open_writer(&mut self.writer, &path)?
            .write_to_known_channel(&header, data)
            .map_err(|e| write_err(&path, "cannot write a message", e))
    }

    /// Writes the summary (schemas, channels, statistics, chunk indexes), the footer, and
    /// renames the file into place; returns its path.
    pub fn finish(mut self) -> Result<PathBuf, IoError> {
        let path = self.path.clone();
        let mut writer = self
            .writer
            .take()
            .ok_or_else(|| self.usage("finished twice".into()))?;
        let result = (|| {
            writer
                .finish()
                .map_err(|e| write_err(&path, "cannot finish the bag", e))?;
            let file = writer
                .into_inner()
                .into_inner()
                .map_err(|e| IoError::Write {
                    file: path.clone(),
                    source: e.into_error(),
                })?;
            let io = |source| IoError::Write {
                file: path.clone(),
                source,
            };
            file.sync_all().map_err(io)?;
            drop(file);
            std::fs::rename(&self.tmp, &path).map_err(io)
        })();
        if result.is_err() {
            let _ = std::fs::remove_file(&self.tmp);
        }
        result.map(|()| path)
    }

    fn usage(&self, message: String) -> IoError {
        IoError::BagWrite {
            file: self.path.clone(),
            message,
            source: None,
        }
    }
}

impl Drop for BagWriter {
    fn drop(&mut self) {
        if let Some(writer) = self.writer.take() {
            drop(writer);
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// The writer, unless finished.
fn open_writer<'a>(
    writer: &'a mut Option<McapWriter>,
    path: &Path,
) -> Result<&'a mut McapWriter, IoError> {
    writer.as_mut().ok_or_else(|| IoError::BagWrite {
        file: path.to_path_buf(),
        message: "writer already finished".into(),
        source: None,
    })
}

fn write_err(path: &Path, what: &str, e: McapError) -> IoError {
    IoError::BagWrite {
        file: path.to_path_buf(),
        message: format!("{what}: {e}"),
        source: Some(Box::new(e)),
    }
}
