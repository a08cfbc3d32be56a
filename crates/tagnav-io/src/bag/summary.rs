//! The summary section, found through the footer at the end of the file: the channel list
//! and the statistics (message counts per channel, first and last log time) without reading
//! the data.
//!
//! The file ends with `Footer` (opcode 0x02, length 20: `summary_start u64,
//! summary_offset_start u64, summary_crc u32`) and the magic. `summary_crc` is the CRC-32 of
//! the bytes from `summary_start` to the footer's `summary_crc` field (0: not computed).

use super::framer::{MAGIC_LEN, RECORD_HEAD};
use super::MAX_RECORD_BYTES;
use mcap::records::{Channel, Record, Statistics};
use std::collections::HashMap;
use std::io::{Read, Seek, SeekFrom};

/// Footer record: head + 20 bytes of body.
const FOOTER_LEN: u64 = RECORD_HEAD + 20;

/// What the summary section holds that the reader needs.
#[derive(Debug, Default)]
pub(crate) struct SummaryData {
    /// Schema id -> (name, encoding).
    pub(crate) schemas: HashMap<u16, (String, String)>,
    /// The channels, in summary order.
    pub(crate) channels: Vec<Channel>,
    /// The statistics record, if written.
    pub(crate) statistics: Option<Statistics>,
}

/// Why there is no usable summary.
pub(crate) enum NoSummary {
    /// The file does not end with a footer (a recording cut short).
    NoFooter,
    /// The footer says the writer wrote no summary.
    NotWritten,
    /// The footer or summary is damaged: what is wrong.
    Unusable(String),
}

/// Reads the summary of the file of length `len`.
pub(crate) fn read_summary(
    file: &mut (impl Read + Seek),
    len: u64,
) -> Result<SummaryData, NoSummary> {
    let io = |e: std::io::Error| NoSummary::Unusable(format!("cannot read the footer: {e}"));
    if len < MAGIC_LEN * 2 + FOOTER_LEN {
        return Err(NoSummary::NoFooter);
    }
    let footer_at = len - MAGIC_LEN - FOOTER_LEN;
    let mut tail = [0u8; (FOOTER_LEN + MAGIC_LEN) as usize];
    file.seek(SeekFrom::Start(footer_at)).map_err(io)?;
    file.read_exact(&mut tail).map_err(io)?;
    let (footer, magic) = tail.split_at(FOOTER_LEN as usize);
    let head_ok = footer.first() == Some(&0x02) && footer.get(1..9) == Some(&20u64.to_le_bytes());
    if magic != mcap::MAGIC || !head_ok {
        return Err(NoSummary::NoFooter);
    }
    let field = |at: usize| -> u64 {
        let mut b = [0u8; 8];
        if let Some(s) = footer.get(at..at + 8) {
            b.copy_from_slice(s);
        }
        u64::from_le_bytes(b)
    };
    let summary_start = field(9);
    let summary_crc = field(25) as u32;
    if summary_start == 0 {
        return Err(NoSummary::NotWritten);
    }
    if summary_start < MAGIC_LEN || summary_start > footer_at {
        return Err(NoSummary::Unusable(format!(
            "summary start {summary_start} outside the file's data (footer at {footer_at})"
        )));
    }
    let summary_len = footer_at - summary_start;
    if summary_len > MAX_RECORD_BYTES as u64 {
        return Err(NoSummary::Unusable(format!(
            "summary of {summary_len} bytes exceeds the limit of {MAX_RECORD_BYTES}"
        )));
    }
    let mut bytes = vec![0u8; summary_len as usize];
    file.seek(SeekFrom::Start(summary_start)).map_err(io)?;
    file.read_exact(&mut bytes).map_err(io)?;
    if summary_crc != 0 {
        let mut h = crc32fast::Hasher::new();
        h.update(&bytes);
        h.update(footer.get(..25).unwrap_or(&[]));
        let calculated = h.finalize();
        if calculated != summary_crc {
            return Err(NoSummary::Unusable(format!(
                "summary CRC mismatch: footer says {summary_crc:08x}, computed {calculated:08x}"
            )));
        }
    }
    parse_summary(&bytes, summary_start)
}

/// Parses the records of the summary section `bytes` (at file offset `start`).
fn parse_summary(mut bytes: &[u8], start: u64) -> Result<SummaryData, NoSummary> {
    let mut out = SummaryData::default();
    let mut offset = start;
    while !bytes.is_empty() {
        let bad = |what: String| NoSummary::Unusable(format!("record at offset {offset}: {what}"));
        let (head, rest) = bytes
            .split_at_checked(RECORD_HEAD as usize)
            .ok_or_else(|| bad("cut short".into()))?;
        let opcode = head.first().copied().unwrap_or(0);
        let mut lb = [0u8; 8];
        lb.copy_from_slice(head.get(1..9).unwrap_or(&[0; 8]));
        let len = u64::from_le_bytes(lb);
        let body_len = usize::try_from(len)
            .ok()
            .filter(|&l| l <= rest.len())
            .ok_or_else(|| bad(format!("length {len} past the summary's end")))?;
        let (body, rest) = rest.split_at(body_len);
        match mcap::parse_record(opcode, body).map_err(|e| bad(e.to_string()))? {
            Record::Schema { header, .. } => {
                out.schemas
                    .insert(header.id, (header.name, header.encoding));
            }
            Record::Channel(c) => out.channels.push(c),
            Record::Statistics(s) => out.statistics = Some(s),
            _ => {}
        }
        offset += RECORD_HEAD + len;
        bytes = rest;
    }
    Ok(out)
}
