//! [`BagReader`]: an MCAP file's messages in file order, streamed with memory bounded by one
//! chunk (see the module docs of [`crate::bag`]).

use super::decompress::{decoded_len, ChunkDecoder};
use super::framer::{ChunkHead, Framer};
use super::summary::{read_summary, NoSummary, SummaryData};
use super::{opcode_name, BagMessage, ChannelInfo, MAX_RECORD_BYTES};
use crate::IoError;
use mcap::records::{op, Record};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::McapError;
use std::collections::{BTreeMap, HashMap};
use std::fmt;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Compressed chunks declaring more than this (16 MiB) are decoded once to check that size
/// before the reader allocates it ([`BagReader::verify_chunk_size`]): writers make chunks of
/// a few MiB, so only chunks of one very large message pay the second decode.
pub const VERIFY_CHUNKS_OVER: u64 = 16 << 20;
/// The largest piece read from the file at once: big requests (a whole uncompressed chunk)
/// are filled in pieces of this size.
const READ_PIECE: usize = 1 << 20;
/// The file buffer for the reader's many small requests (record heads).
const FILE_BUFFER: usize = 64 << 10;
/// Opcode, channel id (2), sequence (4), log time (8), publish time (8): a message's header.
const MESSAGE_HEADER_LEN: usize = 22;

/// A top-level record of the file: where it starts, its kind and declared body length.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RecordAt {
    /// The record's opcode (0x06: Chunk, 0x05: Message, ..).
    pub opcode: u8,
    /// The byte offset of its opcode.
    pub offset: u64,
    /// The body length its head declares.
    pub declared_len: u64,
}

impl RecordAt {
    /// The offset just past the record (saturating for absurd lengths).
    pub fn end(&self) -> u64 {
        self.offset
            .saturating_add(9)
            .saturating_add(self.declared_len)
    }

    /// The record kind's name, e.g. `Chunk`.
    pub fn kind(&self) -> &'static str {
        opcode_name(self.opcode)
    }
}

/// Why a [`BagReader`] stopped before the end of the data section.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagStop {
    /// The file.
    pub file: PathBuf,
    /// The offset where reading stopped: the end of the file when truncated.
    pub offset: u64,
    /// The record that was cut or bad (a chunk, for anything inside one); `None` when the
    /// file ends between records, or inside a record's 9-byte head.
    pub inside: Option<RecordAt>,
    /// Messages delivered before the stop.
    pub messages_read: u64,
    /// `true`: the file ends early (the stream ended quietly); `false`: an error, returned
    /// by [`BagReader::next_message`], stopped it.
    pub truncated: bool,
}

impl BagStop {
    /// The stop as an error, for a caller that refuses truncated bags.
    pub fn to_error(&self) -> IoError {
        IoError::BagTruncated {
            file: self.file.clone(),
            offset: self.offset,
            inside: self.inside_text(),
            messages_read: self.messages_read,
        }
    }

    fn inside_text(&self) -> String {
        match self.inside {
            Some(r) => format!(
                " inside the {} record at offset {} (declared {} bytes)",
                r.kind(),
                r.offset,
                r.declared_len
            ),
            None => String::new(),
        }
    }
}

impl fmt::Display for BagStop {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        let how = if self.truncated {
            "truncated"
        } else {
            "stopped by an error"
        };
        write!(
            f,
            "{}: {how} at byte {}{}: {} messages read before",
            self.file.display(),
            self.offset,
            self.inside_text(),
            self.messages_read
        )
    }
}

/// Whether the bag's summary section could be used.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SummaryState {
    /// Read: channels and counts are known up front.
    Present,
    /// The file has no footer (a recording cut short): channels appear as they are read.
    NoFooter,
    /// The footer says no summary was written.
    NotWritten,
    /// The footer or summary is damaged (what is wrong); the data is read without it.
    Unusable(String),
}

/// What a bag holds: by its summary when present, else by one pass over it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagSummary {
    /// The channels with their message counts.
    pub channels: Vec<ChannelInfo>,
    /// All messages.
    pub message_count: u64,
    /// The earliest log time (ns), `None` without messages.
    pub start_ns: Option<u64>,
    /// The latest log time (ns), `None` without messages.
    pub end_ns: Option<u64>,
    /// Whether the figures come from the summary (else from reading every message).
    pub from_summary: bool,
    /// Why the pass ended early (truncated bag), when it did.
    pub stop: Option<BagStop>,
}

/// A record of the data section, owned, out of the reader's borrow.
enum Item {
    Message {
        channel_id: u16,
        sequence: u32,
        log_time_ns: u64,
        publish_time_ns: u64,
        data: Vec<u8>,
    },
    Schema(u16, String, String),
    Channel(mcap::records::Channel),
    End,
    Other,
}

/// Streams the messages of an MCAP file (see the module docs).
pub struct BagReader {
    path: PathBuf,
    file: BufReader<File>,
    file_len: u64,
    linear: LinearReader,
    framer: Framer,
    schemas: HashMap<u16, (Arc<str>, String)>,
    channels: BTreeMap<u16, ChannelInfo>,
    summary: SummaryState,
    statistics: Option<mcap::records::Statistics>,
    stop: Option<BagStop>,
    done: bool,
    messages_read: u64,
}

impl BagReader {
    /// Opens a bag: checks the magic, reads the summary (through the footer) when there is
    /// one, and positions the stream at the first record.
    pub fn open(path: &Path) -> Result<BagReader, IoError> {
        let read_err = |source| IoError::Read {
            file: path.to_path_buf(),
            source,
        };
        let mut file = File::open(path).map_err(read_err)?;
        let file_len = file.metadata().map_err(read_err)?.len();
        let mut magic = [0u8; 8];
        let got = read_up_to(&mut file, &mut magic).map_err(read_err)?;
        if got < magic.len() || magic != mcap::MAGIC {
            let found = if got == 0 {
                "empty file".to_string()
            } else {
                let hex: Vec<String> = magic[..got].iter().map(|b| format!("{b:02x}")).collect();
                format!("{got} bytes, starting with {}", hex.join(" "))
            };
            return Err(IoError::BagNotMcap {
                file: path.to_path_buf(),
                found,
            });
        }
        let (summary, data) = match read_summary(&mut file, file_len) {
            Ok(data) => (SummaryState::Present, data),
            Err(NoSummary::NoFooter) => (SummaryState::NoFooter, SummaryData::default()),
            Err(NoSummary::NotWritten) => (SummaryState::NotWritten, SummaryData::default()),
            Err(NoSummary::Unusable(why)) => (SummaryState::Unusable(why), SummaryData::default()),
        };
        use std::io::Seek;
        file.seek(std::io::SeekFrom::Start(0)).map_err(read_err)?;
        let options = LinearReaderOptions::default()
            .with_prevalidate_chunk_crcs(true)
            .with_validate_data_section_crc(true)
            .with_record_length_limit(MAX_RECORD_BYTES);
        let mut linear = LinearReader::new_with_options(options);
        for decoder in [ChunkDecoder::zstd(), ChunkDecoder::lz4()] {
            linear
                .add_decompressor(decoder)
                .map_err(|e| corrupt(path, 0, "reader setup", e))?;
        }
        let mut reader = BagReader {
            path: path.to_path_buf(),
            file: BufReader::with_capacity(FILE_BUFFER, file),
            file_len,
            linear,
            framer: Framer::default(),
            schemas: HashMap::new(),
            channels: BTreeMap::new(),
            summary,
            statistics: data.statistics,
            stop: None,
            done: false,
            messages_read: 0,
        };
        for (id, (name, encoding)) in data.schemas {
            reader.schemas.insert(id, (name.into(), encoding));
        }
        for c in data.channels {
            reader.add_channel(c);
        }
        Ok(reader)
    }

    /// The channels known so far (all of them when the summary was read), by id.
    pub fn channels(&self) -> Vec<ChannelInfo> {
        self.channels.values().cloned().collect()
    }

    /// The channel of id `id`, if known.
    pub fn channel(&self, id: u16) -> Option<&ChannelInfo> {
        self.channels.get(&id)
    }

    /// Whether the summary was read, and if not why.
    pub fn summary_state(&self) -> &SummaryState {
        &self.summary
    }

    /// The file's length in bytes.
    pub fn file_len(&self) -> u64 {
        self.file_len
    }

    /// Bytes read so far (for a progress bar against [`file_len`](Self::file_len)).
    pub fn position(&self) -> u64 {
        self.framer.pos
    }

    /// Messages delivered so far.
    pub fn messages_read(&self) -> u64 {
        self.messages_read
    }

    /// After the stream ended: why it ended early (truncated, or stopped by an error); `None`
    /// when it ended cleanly (or has not ended).
    pub fn stop(&self) -> Option<&BagStop> {
        self.stop.as_ref()
    }

    /// The next message in file order. `None` at the end of the data section, or where a
    /// truncated file ends (then [`stop`](Self::stop) says where). After an error the stream
    /// ends, except for a message on an unknown channel, after which reading goes on.
    /// Messages come as stored, also when their log times are out of order.
    pub fn next_message(&mut self) -> Option<Result<BagMessage, IoError>> {
        loop {
            match self.next_item(true)? {
                Err(e) => return Some(Err(e)),
                Ok(Item::Message {
                    channel_id,
                    sequence,
                    log_time_ns,
                    publish_time_ns,
                    data,
                }) => {
                    let Some(channel) = self.channels.get(&channel_id) else {
                        return Some(Err(self.unknown_channel(channel_id)));
                    };
                    self.messages_read += 1;
                    return Some(Ok(BagMessage {
                        channel_id,
                        topic: channel.topic.clone(),
                        type_name: channel.type_name.clone(),
                        sequence,
                        log_time_ns,
                        publish_time_ns,
                        data,
                    }));
                }
                Ok(_) => {}
            }
        }
    }

    /// What the bag holds: channels, counts and log-time span, by the summary's statistics
    /// when present, else by one pass over every message (then a truncated bag's summary
    /// carries its [`BagStop`]).
    pub fn scan(path: &Path) -> Result<BagSummary, IoError> {
        let mut reader = BagReader::open(path)?;
        if let (SummaryState::Present, Some(stats)) = (&reader.summary, &reader.statistics) {
            let mut channels = reader.channels();
            for c in &mut channels {
                c.message_count = Some(
                    stats
                        .channel_message_counts
                        .get(&c.id)
                        .copied()
                        .unwrap_or(0),
                );
            }
            let any = stats.message_count > 0;
            return Ok(BagSummary {
                channels,
                message_count: stats.message_count,
                start_ns: any.then_some(stats.message_start_time),
                end_ns: any.then_some(stats.message_end_time),
                from_summary: true,
                stop: None,
            });
        }
        let mut counts: BTreeMap<u16, u64> = BTreeMap::new();
        let (mut start, mut end) = (None::<u64>, None::<u64>);
        while let Some(item) = reader.next_item(false) {
            if let Item::Message {
                channel_id,
                log_time_ns,
                ..
            } = item?
            {
                if !reader.channels.contains_key(&channel_id) {
                    return Err(reader.unknown_channel(channel_id));
                }
                *counts.entry(channel_id).or_default() += 1;
                start = Some(start.map_or(log_time_ns, |s| s.min(log_time_ns)));
                end = Some(end.map_or(log_time_ns, |e| e.max(log_time_ns)));
                reader.messages_read += 1;
            }
        }
        let mut channels = reader.channels();
        for c in &mut channels {
            c.message_count = Some(counts.get(&c.id).copied().unwrap_or(0));
        }
        Ok(BagSummary {
            channels,
            message_count: counts.values().sum(),
            start_ns: start,
            end_ns: end,
            from_summary: false,
            stop: reader.stop.clone(),
        })
    }

    fn unknown_channel(&self, channel_id: u16) -> IoError {
        IoError::BagUnknownChannel {
            file: self.path.clone(),
            offset: self.here().map_or(self.framer.pos, |r| r.offset),
            channel_id,
        }
    }

    /// The record being read, or else the last one read.
    fn here(&self) -> Option<RecordAt> {
        self.framer.current().or(self.framer.last())
    }

    fn add_channel(&mut self, c: mcap::records::Channel) {
        let (type_name, schema_encoding) = match self.schemas.get(&c.schema_id) {
            Some((name, encoding)) => (name.clone(), encoding.clone()),
            None => (Arc::from(""), String::new()),
        };
        let message_count = self
            .channels
            .get(&c.id)
            .and_then(|old| old.message_count)
            .or_else(|| {
                let stats = self.statistics.as_ref()?;
                Some(
                    stats
                        .channel_message_counts
                        .get(&c.id)
                        .copied()
                        .unwrap_or(0),
                )
            });
        let info = ChannelInfo {
            id: c.id,
            topic: c.topic.as_str().into(),
            type_name,
            schema_encoding,
            message_encoding: c.message_encoding,
            message_count,
        };
        // The same channel again (data section after summary): keep the shared strings.
        if self.channels.get(&c.id).is_some_and(|old| {
            old.topic == info.topic
                && old.type_name == info.type_name
                && old.message_encoding == info.message_encoding
        }) {
            return;
        }
        self.channels.insert(c.id, info);
    }

    /// The next record of interest; `None` at the end. Messages keep their bytes only when
    /// `with_data`.
    fn next_item(&mut self, with_data: bool) -> Option<Result<Item, IoError>> {
        loop {
            if self.done {
                return None;
            }
            let event = match self.linear.next_event() {
                None => {
                    self.done = true;
                    return None;
                }
                Some(Err(e)) => return self.fail(e),
                Some(Ok(event)) => event,
            };
            let item = match event {
                LinearReadEvent::ReadRequest(n) => {
                    if let Err(e) = self.fill(n) {
                        return self.fail_with(e);
                    }
                    if self.done {
                        return None;
                    }
                    continue;
                }
                LinearReadEvent::Record { opcode, data } => to_item(opcode, data, with_data),
            };
            match item {
                Ok(Item::Schema(id, name, encoding)) => {
                    self.schemas.insert(id, (name.into(), encoding));
                }
                Ok(Item::Channel(c)) => self.add_channel(c),
                Ok(Item::End) => {
                    self.done = true;
                    return None;
                }
                Ok(Item::Other) => {}
                Ok(message) => return Some(Ok(message)),
                Err((what, message, source)) => {
                    let offset = self.here().map_or(self.framer.pos, |r| r.offset);
                    let e = IoError::BagCorrupt {
                        file: self.path.clone(),
                        offset,
                        what,
                        message,
                        source: source.map(Box::new),
                    };
                    return self.fail_with(e);
                }
            }
        }
    }

    /// Feeds the reader up to `n` more bytes of the file (at most one piece), then checks
    /// the record being read against the limit and the file's end.
    fn fill(&mut self, n: usize) -> Result<(), IoError> {
        let want = n.clamp(1, READ_PIECE);
        let buf = self.linear.insert(want);
        let got = read_up_to(&mut self.file, buf).map_err(|source| IoError::Read {
            file: self.path.clone(),
            source,
        })?;
        self.framer.feed(buf.get(..got).unwrap_or(&[]));
        self.linear.notify_read(got);
        if let Some(rec) = self.framer.current() {
            if rec.declared_len > MAX_RECORD_BYTES as u64 {
                return Err(IoError::BagCorrupt {
                    file: self.path.clone(),
                    offset: rec.offset,
                    what: format!("{} record", rec.kind()),
                    message: format!(
                        "declared length {} exceeds the limit of {MAX_RECORD_BYTES} bytes",
                        rec.declared_len
                    ),
                    source: None,
                });
            }
            if rec.end() > self.file_len {
                self.truncated(Some(rec));
            }
        }
        if let Some(head) = self.framer.take_chunk_head() {
            self.verify_chunk_size(&head)?;
        }
        Ok(())
    }

    /// Checks a large compressed chunk's declared size against what its data decodes to,
    /// before the MCAP reader allocates that size: a header field alone (a flipped bit, a
    /// hostile file) must not cost hundreds of megabytes. Chunks up to
    /// [`VERIFY_CHUNKS_OVER`] are not checked (their allocation is small), nor chunks the
    /// file ends inside (the truncation is reported as such).
    fn verify_chunk_size(&self, head: &ChunkHead) -> Result<(), IoError> {
        if head.compression.is_empty()
            || head.uncompressed_size <= VERIFY_CHUNKS_OVER
            || head.uncompressed_size > MAX_RECORD_BYTES as u64
            || head.data_offset.saturating_add(head.compressed_size) > self.file_len
        {
            return Ok(());
        }
        let corrupt = |message: String| IoError::BagCorrupt {
            file: self.path.clone(),
            offset: head.at.offset,
            what: "Chunk record".to_string(),
            message,
            source: None,
        };
        let read_err = |source| IoError::Read {
            file: self.path.clone(),
            source,
        };
        use std::io::Seek;
        let mut file = File::open(&self.path).map_err(read_err)?;
        file.seek(std::io::SeekFrom::Start(head.data_offset))
            .map_err(read_err)?;
        // At most MAX_RECORD_BYTES: the record holding it passed that limit.
        let mut compressed = vec![0u8; head.compressed_size as usize];
        let got = read_up_to(&mut file, &mut compressed).map_err(read_err)?;
        compressed.truncate(got);
        match decoded_len(&head.compression, &compressed, head.uncompressed_size) {
            Ok(Some(n)) if n == head.uncompressed_size => Ok(()),
            Ok(Some(n)) => Err(corrupt(format!(
                "declares {} uncompressed bytes, its {} data decodes to {n}",
                head.uncompressed_size, head.compression
            ))),
            Ok(None) => Ok(()),
            Err(e) => Err(corrupt(format!(
                "declares {} uncompressed bytes, its {} data does not decode to that: {e}",
                head.uncompressed_size, head.compression
            ))),
        }
    }

    /// Ends the stream quietly: the file ends inside `inside` (or between records).
    fn truncated(&mut self, inside: Option<RecordAt>) {
        self.done = true;
        self.stop = Some(BagStop {
            file: self.path.clone(),
            offset: self.file_len,
            inside,
            messages_read: self.messages_read,
            truncated: true,
        });
    }

    /// Maps an error of the MCAP reader; a truncation ends the stream quietly.
    fn fail(&mut self, e: McapError) -> Option<Result<Item, IoError>> {
        let here = self.here();
        let offset = here.map_or(self.framer.pos, |r| r.offset);
        let file = self.path.clone();
        let err = match e {
            McapError::UnexpectedEof => {
                let inside = self.framer.current();
                self.truncated(inside);
                return None;
            }
            McapError::BadChunkCrc { saved, calculated } => IoError::BagCrc {
                file,
                what: "chunk",
                offset,
                recorded: saved,
                computed: calculated,
            },
            McapError::BadDataCrc { saved, calculated } => IoError::BagCrc {
                file,
                what: "data section",
                offset,
                recorded: saved,
                computed: calculated,
            },
            McapError::UnsupportedCompression(compression) => IoError::BagCompression {
                file,
                offset,
                compression,
            },
            other => IoError::BagCorrupt {
                file,
                offset,
                what: here.map_or("record head".to_string(), |r| {
                    format!("{} record", r.kind())
                }),
                message: other.to_string(),
                source: Some(Box::new(other)),
            },
        };
        self.fail_with(err)
    }

    /// Ends the stream with `err`, noting where.
    fn fail_with(&mut self, err: IoError) -> Option<Result<Item, IoError>> {
        self.done = true;
        self.stop = Some(BagStop {
            file: self.path.clone(),
            offset: self.framer.pos,
            inside: self.here(),
            messages_read: self.messages_read,
            truncated: false,
        });
        Some(Err(err))
    }
}

type ItemError = (String, String, Option<McapError>);

/// Parses a record the reader yielded into an owned [`Item`].
fn to_item(opcode: u8, data: &[u8], with_data: bool) -> Result<Item, ItemError> {
    let bad = |e: McapError| {
        (
            format!("{} record", opcode_name(opcode)),
            e.to_string(),
            Some(e),
        )
    };
    Ok(match opcode {
        op::MESSAGE => {
            let Some((head, body)) = data.split_at_checked(MESSAGE_HEADER_LEN) else {
                return Err((
                    "Message record".into(),
                    format!("{} bytes, shorter than a message header", data.len()),
                    None,
                ));
            };
            let mut h = [0u8; MESSAGE_HEADER_LEN];
            h.copy_from_slice(head);
            let [c0, c1, s0, s1, s2, s3, l @ ..] = h;
            let (log, publish) = l.split_at(8);
            let u64_of = |b: &[u8]| {
                let mut a = [0u8; 8];
                a.copy_from_slice(b);
                u64::from_le_bytes(a)
            };
            Item::Message {
                channel_id: u16::from_le_bytes([c0, c1]),
                sequence: u32::from_le_bytes([s0, s1, s2, s3]),
                log_time_ns: u64_of(log),
                publish_time_ns: u64_of(publish),
                data: if with_data { body.to_vec() } else { Vec::new() },
            }
        }
        op::SCHEMA | op::CHANNEL => match mcap::parse_record(opcode, data).map_err(bad)? {
            Record::Schema { header, .. } => Item::Schema(header.id, header.name, header.encoding),
            Record::Channel(c) => Item::Channel(c),
            _ => Item::Other,
        },
        op::DATA_END | op::FOOTER => Item::End,
        _ => Item::Other,
    })
}

/// Reads until `buf` is full or the file ends; returns the bytes read.
fn read_up_to(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut got = 0;
    while got < buf.len() {
        match r.read(buf.get_mut(got..).unwrap_or(&mut [])) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(got)
}

fn corrupt(path: &Path, offset: u64, what: &str, e: McapError) -> IoError {
    IoError::BagCorrupt {
        file: path.to_path_buf(),
        offset,
        what: what.to_string(),
        message: e.to_string(),
        source: Some(Box::new(e)),
    }
}
