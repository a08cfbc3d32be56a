//! Pure-Rust chunk decompressors for the MCAP reader: `"zstd"` through `ruzstd`, `"lz4"`
//! (the LZ4 *frame* format, linked or independent blocks, optional checksums) through
//! `lz4_flex::frame`.
//!
//! Both follow the sans-io contract of [`mcap::sans_io::Decompressor`] in the simplest way
//! that is correct: every compressed byte the reader passes is taken (consumed, nothing
//! written, which counts as progress); the reader passes an empty input only once the chunk's
//! compressed bytes are all delivered, and then the collected bytes are decoded whole (all
//! frames, skippable ones skipped) and handed out as the output buffers allow. The reader
//! holds the whole chunk anyway (it validates the chunk CRC before yielding a record), so
//! this costs no more than one chunk of memory, and it leaves frame parsing to the decoders'
//! `io::Read` front ends, which handle every frame option. The output is capped at
//! [`MAX_RECORD_BYTES`](super::MAX_RECORD_BYTES) so a corrupt frame cannot allocate without
//! bound.

use super::MAX_RECORD_BYTES;
use mcap::sans_io::decompressor::{DecompressResult, Decompressor};
use mcap::{McapError, McapResult};
use std::io::Read;

/// The two codecs MCAP writers use for chunks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Codec {
    Zstd,
    Lz4,
}

impl Codec {
    fn name(self) -> &'static str {
        match self {
            Codec::Zstd => "zstd",
            Codec::Lz4 => "lz4",
        }
    }
}

/// A chunk decompressor of one codec (see the module docs for how it meets the contract).
pub(crate) struct ChunkDecoder {
    codec: Codec,
    /// The chunk's compressed bytes collected so far.
    compressed: Vec<u8>,
    /// The decoded chunk, once decoded.
    decoded: Option<Vec<u8>>,
    /// How much of `decoded` was handed out.
    handed: usize,
}

impl ChunkDecoder {
    /// The `"zstd"` decoder.
    pub(crate) fn zstd() -> ChunkDecoder {
        ChunkDecoder::new(Codec::Zstd)
    }

    /// The `"lz4"` decoder.
    pub(crate) fn lz4() -> ChunkDecoder {
        ChunkDecoder::new(Codec::Lz4)
    }

    fn new(codec: Codec) -> ChunkDecoder {
        ChunkDecoder {
            codec,
            compressed: Vec::new(),
            decoded: None,
            handed: 0,
        }
    }
}

/// Skippable frames of zstd and LZ4 alike: magic `0x184D2A50..=0x184D2A5F`, a u32 size,
/// then that many bytes (RFC 8878 section 3.1.2; LZ4 frame format spec, skippable frames).
fn skippable_len(input: &[u8]) -> Option<usize> {
    let magic = u32::from_le_bytes(input.get(..4)?.try_into().ok()?);
    if magic & 0xFFFF_FFF0 != 0x184D_2A50 {
        return None;
    }
    let size = u32::from_le_bytes(input.get(4..8)?.try_into().ok()?);
    Some(8usize.saturating_add(size as usize))
}

fn decode_error(what: impl std::fmt::Display) -> McapError {
    McapError::DecompressionError(what.to_string())
}

/// Reads `reader` to its end into `out`, refusing more than [`MAX_RECORD_BYTES`] in all.
fn read_capped(reader: impl Read, out: &mut Vec<u8>) -> McapResult<()> {
    let room = (MAX_RECORD_BYTES as u64 + 1).saturating_sub(out.len() as u64);
    reader
        .take(room)
        .read_to_end(out)
        .map_err(|e| decode_error(format!("corrupt frame: {e}")))?;
    if out.len() > MAX_RECORD_BYTES {
        return Err(decode_error(format!(
            "decoded chunk exceeds the limit of {MAX_RECORD_BYTES} bytes"
        )));
    }
    Ok(())
}

/// Calls `each` with a decoder of every frame of `input` in turn (skippable frames
/// skipped); each decoder stops at its frame's end, so `input` then starts at the next.
fn for_each_frame(
    codec: Codec,
    mut input: &[u8],
    mut each: impl FnMut(&mut dyn Read) -> McapResult<()>,
) -> McapResult<()> {
    while !input.is_empty() {
        if let Some(skip) = skippable_len(input) {
            input = input.get(skip..).unwrap_or(&[]);
            continue;
        }
        let before = input.len();
        match codec {
            Codec::Zstd => {
                let mut d = ruzstd::decoding::StreamingDecoder::new(&mut input)
                    .map_err(|e| decode_error(format!("zstd frame header: {e}")))?;
                each(&mut d)?;
            }
            Codec::Lz4 => each(&mut lz4_flex::frame::FrameDecoder::new(&mut input))?,
        }
        if input.len() == before {
            return Err(decode_error(format!(
                "{} frame made no progress",
                codec.name()
            )));
        }
    }
    Ok(())
}

/// Decodes every frame of `input`.
fn decode(codec: Codec, input: &[u8]) -> McapResult<Vec<u8>> {
    let mut out = Vec::new();
    for_each_frame(codec, input, |frame| read_capped(frame, &mut out))?;
    Ok(out)
}

/// The length `input` (a chunk's records compressed with `compression`) decodes to, found
/// without keeping the output; `None` for a name that is no codec of this reader. Stops
/// with an error past `cap` bytes.
pub(crate) fn decoded_len(compression: &str, input: &[u8], cap: u64) -> McapResult<Option<u64>> {
    let codec = match compression {
        "zstd" => Codec::Zstd,
        "lz4" => Codec::Lz4,
        _ => return Ok(None),
    };
    let mut total = 0u64;
    for_each_frame(codec, input, |frame| {
        let room = (cap + 1).saturating_sub(total);
        total += std::io::copy(&mut frame.take(room), &mut std::io::sink())
            .map_err(|e| decode_error(format!("corrupt frame: {e}")))?;
        if total > cap {
            return Err(decode_error(format!("decodes to more than {cap} bytes")));
        }
        Ok(())
    })?;
    Ok(Some(total))
}

impl Decompressor for ChunkDecoder {
    fn next_read_size(&self) -> usize {
        // any amount: the reader then passes 64 KiB pieces
        0
    }

    fn decompress(&mut self, src: &[u8], dst: &mut [u8]) -> McapResult<DecompressResult> {
        if self.decoded.is_none() {
            if !src.is_empty() {
                if self.compressed.len().saturating_add(src.len()) > MAX_RECORD_BYTES {
                    return Err(decode_error("compressed chunk exceeds the record limit"));
                }
                self.compressed.extend_from_slice(src);
                return Ok(DecompressResult {
                    consumed: src.len(),
                    wrote: 0,
                });
            }
            let decoded = decode(self.codec, &self.compressed)?;
            self.compressed = Vec::new();
            self.decoded = Some(decoded);
        }
        let decoded = self.decoded.as_deref().unwrap_or(&[]);
        let rest = decoded.get(self.handed..).unwrap_or(&[]);
        let n = rest.len().min(dst.len());
        if let (Some(to), Some(from)) = (dst.get_mut(..n), rest.get(..n)) {
            to.copy_from_slice(from);
        }
        self.handed += n;
        // Input after the decoded frames (none by the contract) is taken and ignored.
        Ok(DecompressResult {
            consumed: src.len(),
            wrote: n,
        })
    }

    fn reset(&mut self) -> McapResult<()> {
        self.compressed = Vec::new();
        self.decoded = None;
        self.handed = 0;
        Ok(())
    }

    fn name(&self) -> &'static str {
        self.codec.name()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Drives a decoder as the reader does: pieces in, then empty input until done.
    fn drive(d: &mut ChunkDecoder, input: &[u8], out_len: usize) -> McapResult<Vec<u8>> {
        let mut out = vec![0u8; out_len];
        let mut pos = 0;
        for piece in input.chunks(7) {
            let r = d.decompress(piece, &mut out[pos..])?;
            assert_eq!(r.consumed, piece.len());
            pos += r.wrote;
        }
        while pos < out_len {
            let end = (pos + 3).min(out_len);
            let r = d.decompress(&[], &mut out[pos..end])?;
            if r.wrote == 0 {
                break;
            }
            pos += r.wrote;
        }
        out.truncate(pos);
        Ok(out)
    }

    #[test]
    fn lz4_frames_round_trip_through_the_contract() {
        let data: Vec<u8> = (0..200_000u32)
            .map(|i| (i % 251) as u8 ^ (i / 7) as u8)
            .collect();
        let mut enc = lz4_flex::frame::FrameEncoder::new(Vec::new());
        std::io::Write::write_all(&mut enc, &data).unwrap();
        let mut compressed = enc.finish().unwrap();
        // two frames in one chunk, a skippable frame between them
        compressed.extend([0x5a, 0x2a, 0x4d, 0x18, 2, 0, 0, 0, 9, 9]);
        let mut enc = lz4_flex::frame::FrameEncoder::new(Vec::new());
        std::io::Write::write_all(&mut enc, b"tail").unwrap();
        compressed.extend(enc.finish().unwrap());
        let mut d = ChunkDecoder::lz4();
        let out = drive(&mut d, &compressed, data.len() + 4).unwrap();
        assert_eq!(&out[..data.len()], &data[..]);
        assert_eq!(&out[data.len()..], b"tail");
        d.reset().unwrap();
        // garbage is an error, not a panic
        let e = drive(&mut d, &[0x04, 0x22, 0x4d, 0x18, 0xff, 0xff, 0xff], 10);
        assert!(matches!(e, Err(McapError::DecompressionError(_))), "{e:?}");
    }

    #[test]
    fn zstd_frames_and_skippable_frames_decode() {
        let data: Vec<u8> = (0..100_000u32).map(|i| (i % 13) as u8).collect();
        let frame = ruzstd::encoding::compress_to_vec(
            &data[..],
            ruzstd::encoding::CompressionLevel::Fastest,
        );
        let mut input = vec![0x50, 0x2a, 0x4d, 0x18, 3, 0, 0, 0, 1, 2, 3];
        input.extend(&frame);
        let mut d = ChunkDecoder::zstd();
        assert_eq!(drive(&mut d, &input, data.len()).unwrap(), data);
        d.reset().unwrap();
        let e = drive(&mut d, &[0x28, 0xb5, 0x2f, 0xfd, 0xff], 10);
        assert!(matches!(e, Err(McapError::DecompressionError(_))), "{e:?}");
    }
}
