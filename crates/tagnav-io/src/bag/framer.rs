//! Where in the file the reader is: the top-level records, followed from the bytes as they
//! are fed to the sans-io reader (which does not report offsets).
//!
//! The reader asks for exactly the bytes it needs next and is fed no more, so the record
//! holding the last byte fed is the one it is reading: the chunk whose CRC failed, the record
//! a truncated file ends in.

use super::RecordAt;

/// Length of the magic at the start of an MCAP file.
pub(crate) const MAGIC_LEN: u64 = 8;
/// Opcode (1) and length (8) that start every record.
pub(crate) const RECORD_HEAD: u64 = 9;

/// The top-level record structure of the bytes fed so far.
#[derive(Debug, Default)]
pub(crate) struct Framer {
    /// Bytes fed so far (the offset of the next byte).
    pub(crate) pos: u64,
    /// The head of the current record, as far as fed.
    head: [u8; RECORD_HEAD as usize],
    head_len: usize,
    /// The current record once its head is complete.
    current: Option<RecordAt>,
    /// The last record whose head was complete (for errors after it ended).
    last: Option<RecordAt>,
    /// The first bytes of the current record's body, when it is a chunk (its header).
    chunk_head: Vec<u8>,
    /// The header of the current chunk, once its bytes were fed; taken by the reader.
    chunk: Option<ChunkHead>,
    /// Whether the current chunk's header was reported.
    chunk_reported: bool,
}

/// Opcode of a Chunk record.
const CHUNK_OPCODE: u8 = 0x06;
/// Bytes of a chunk's body captured for its header: the fixed fields (28), the compression
/// name's length (4) and up to 16 bytes of name, the compressed size (8). A longer name is
/// no codec the reader knows, and no header is reported.
const CHUNK_HEAD_CAPTURE: usize = 28 + 4 + 16 + 8;

/// The header of a Chunk record (MCAP spec, "Chunk (op=0x06)": message start and end time,
/// uncompressed size, uncompressed CRC, compression, compressed size, then the records).
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct ChunkHead {
    /// The chunk record's position.
    pub(crate) at: RecordAt,
    /// The size its records take once decompressed, as declared.
    pub(crate) uncompressed_size: u64,
    /// `""`, `"lz4"` or `"zstd"` (or an unknown name).
    pub(crate) compression: String,
    /// The size of the compressed records, as declared.
    pub(crate) compressed_size: u64,
    /// The file offset of the compressed records.
    pub(crate) data_offset: u64,
}

impl ChunkHead {
    /// Parses the captured body prefix `b` of the chunk `at`, once it holds the header.
    fn parse(at: RecordAt, b: &[u8]) -> Option<ChunkHead> {
        let u64_at = |i: usize| Some(u64::from_le_bytes(b.get(i..i + 8)?.try_into().ok()?));
        let name_len = u32::from_le_bytes(b.get(28..32)?.try_into().ok()?) as usize;
        let name = std::str::from_utf8(b.get(32..32 + name_len)?).ok()?;
        Some(ChunkHead {
            at,
            uncompressed_size: u64_at(16)?,
            compression: name.to_string(),
            compressed_size: u64_at(32 + name_len)?,
            data_offset: at.offset + RECORD_HEAD + 32 + name_len as u64 + 8,
        })
    }
}

impl Framer {
    /// Follows `bytes`, the next bytes of the file.
    pub(crate) fn feed(&mut self, mut bytes: &[u8]) {
        while !bytes.is_empty() {
            if self.pos < MAGIC_LEN {
                let n = (MAGIC_LEN - self.pos).min(bytes.len() as u64) as usize;
                self.advance(&mut bytes, n);
            } else if let Some(rec) = self.current {
                let end = rec.end();
                let n = end.saturating_sub(self.pos).min(bytes.len() as u64) as usize;
                if rec.opcode == CHUNK_OPCODE
                    && !self.chunk_reported
                    && self.chunk_head.len() < CHUNK_HEAD_CAPTURE
                {
                    let take = (CHUNK_HEAD_CAPTURE - self.chunk_head.len()).min(n);
                    self.chunk_head
                        .extend_from_slice(bytes.get(..take).unwrap_or(&[]));
                    // Reported once, as soon as the captured bytes hold the whole header.
                    if let Some(head) = ChunkHead::parse(rec, &self.chunk_head) {
                        self.chunk = Some(head);
                        self.chunk_reported = true;
                    }
                }
                self.advance(&mut bytes, n);
                if self.pos >= end {
                    self.current = None;
                }
            } else {
                let n = (RECORD_HEAD as usize - self.head_len).min(bytes.len());
                if let (Some(to), Some(from)) = (
                    self.head.get_mut(self.head_len..self.head_len + n),
                    bytes.get(..n),
                ) {
                    to.copy_from_slice(from);
                }
                self.head_len += n;
                self.advance(&mut bytes, n);
                if self.head_len == RECORD_HEAD as usize {
                    let [opcode, l0, l1, l2, l3, l4, l5, l6, l7] = self.head;
                    let rec = RecordAt {
                        opcode,
                        offset: self.pos - RECORD_HEAD,
                        declared_len: u64::from_le_bytes([l0, l1, l2, l3, l4, l5, l6, l7]),
                    };
                    self.head_len = 0;
                    self.chunk_head.clear();
                    self.chunk_reported = false;
                    self.last = Some(rec);
                    self.current = (rec.declared_len > 0).then_some(rec);
                }
            }
        }
    }

    fn advance(&mut self, bytes: &mut &[u8], n: usize) {
        self.pos += n as u64;
        *bytes = bytes.get(n..).unwrap_or(&[]);
    }

    /// The record whose head was last completed: the one being read, or the one just read.
    pub(crate) fn last(&self) -> Option<RecordAt> {
        self.last
    }

    /// The record being read, if the position is inside one (its head complete).
    pub(crate) fn current(&self) -> Option<RecordAt> {
        self.current
    }

    /// The header of a chunk whose header bytes were just fed, once (then `None` until the
    /// next chunk's).
    pub(crate) fn take_chunk_head(&mut self) -> Option<ChunkHead> {
        self.chunk.take()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn follows_records_across_pieces() {
        let mut file = vec![0u8; 8];
        file.extend([0x01, 3, 0, 0, 0, 0, 0, 0, 0, 7, 7, 7]);
        file.extend([0x06, 2, 0, 0, 0, 0, 0, 0, 0, 5, 5]);
        file.extend([0x0F, 0]);
        for piece in [1usize, 2, 5] {
            let mut f = Framer::default();
            let mut seen = vec![];
            for p in file.chunks(piece) {
                f.feed(p);
                if let Some(r) = f.last() {
                    if seen.last() != Some(&r) {
                        seen.push(r);
                    }
                }
            }
            assert_eq!(seen.len(), 2, "piece {piece}");
            assert_eq!(
                (seen[0].opcode, seen[0].offset, seen[0].declared_len),
                (1, 8, 3)
            );
            assert_eq!(
                (seen[1].opcode, seen[1].offset, seen[1].declared_len),
                (6, 20, 2)
            );
            assert_eq!(f.current(), None, "inside a record head");
            assert_eq!(f.pos, file.len() as u64);
        }
        // all at once: the last complete head is the chunk's, and it is over
        let mut f = Framer::default();
        f.feed(&file);
        assert_eq!(f.last().map(|r| r.offset), Some(20));
        assert_eq!(f.current(), None);
    }
}
