//! CDR (XCDR1, "plain CDR"), the serialisation ROS 2's rmw layers write and rosbag2 stores.
//!
//! Layout (OMG DDS-XTypes 1.3, section 7.4.3.4 for XCDR1; the facts, not any code, are used):
//!
//! ```text
//! header   2 bytes representation id (0x0000 = CDR big-endian, 0x0001 = CDR little-endian)
//!          2 bytes options (written 0x0000, ignored on read)
//! body     every primitive of size n (1, 2, 4, 8) starts at an offset that is a multiple
//!          of n, counted from the first byte after the header; the gap is zero padding
//! bool     1 byte (0 = false; any other value is read as true)
//! string   u32 length including the terminating NUL, the bytes, the NUL
//! T[]      u32 element count, then the elements (each aligned as its own type)
//! T[N]     the N elements, no count
//! ```
//!
//! [`CdrWriter`] always writes little-endian. [`CdrReader`] reads both byte orders and
//! **never panics**: every read checks the bounds and fails with [`IoError::Cdr`] naming the
//! message type, the byte offset (from the start of the buffer, header included) and a
//! [`CdrFault`] with the numbers; a sequence count is checked against the bytes that remain
//! before anything is allocated, so a corrupt count of 4e9 costs nothing.

use crate::IoError;
use std::fmt;

/// Length of the encapsulation header.
pub const HEADER_LEN: usize = 4;
/// Representation id of little-endian plain CDR (what tagnav writes).
const CDR_LE: [u8; 2] = [0x00, 0x01];
/// Representation id of big-endian plain CDR.
const CDR_BE: [u8; 2] = [0x00, 0x00];
/// Elements reserved up front for a sequence, at most: larger sequences grow as their
/// elements are actually decoded, so memory follows the bytes really present.
const MAX_PREALLOC: usize = 4096;

/// What is wrong with CDR bytes (the numbers of [`IoError::Cdr`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CdrFault {
    /// Fewer than four bytes: no encapsulation header.
    NoHeader {
        /// Bytes present.
        len: usize,
    },
    /// An encapsulation other than plain CDR (XCDR2, parameter lists, ...).
    UnsupportedEncapsulation {
        /// The two representation-id bytes.
        id: [u8; 2],
    },
    /// A read past the end of the buffer.
    Truncated {
        /// Bytes the read needs (padding included).
        needed: usize,
        /// Bytes left.
        available: usize,
    },
    /// A sequence count larger than the remaining bytes can hold.
    CountTooLarge {
        /// The count read.
        count: u32,
        /// Least encoded size of one element.
        element_size: usize,
        /// Bytes left after the count.
        remaining: usize,
    },
    /// A string whose last byte (counted by its length) is not NUL.
    StringNotTerminated {
        /// The length read (NUL included).
        length: u32,
    },
    /// A string whose bytes are not UTF-8.
    StringNotUtf8 {
        /// The length read (NUL included).
        length: u32,
    },
}

impl fmt::Display for CdrFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NoHeader { len } => {
                write!(f, "{len} bytes, too short for the 4-byte encapsulation header")
            }
            Self::UnsupportedEncapsulation { id } => write!(
                f,
                "encapsulation 0x{:02x}{:02x} is not plain CDR (0x0000 or 0x0001)",
                id[0], id[1]
            ),
            Self::Truncated { needed, available } => {
                write!(f, "needs {needed} more bytes, {available} left")
            }
            Self::CountTooLarge {
                count,
                element_size,
                remaining,
            } => write!(
                f,
                "sequence count {count} of elements of at least {element_size} bytes exceeds the {remaining} bytes left"
            ),
            Self::StringNotTerminated { length } => {
                write!(f, "string of length {length} is not NUL-terminated")
            }
            Self::StringNotUtf8 { length } => write!(f, "string of length {length} is not UTF-8"),
        }
    }
}

/// Builds a CDR message: the little-endian encapsulation header, then the body.
#[derive(Debug, Clone)]
pub struct CdrWriter {
    buf: Vec<u8>,
}

impl Default for CdrWriter {
    fn default() -> Self {
        Self::new()
    }
}

impl CdrWriter {
    /// A writer holding only the encapsulation header `00 01 00 00`.
    pub fn new() -> Self {
        let mut buf = Vec::with_capacity(256);
        buf.extend_from_slice(&CDR_LE);
        buf.extend_from_slice(&[0, 0]);
        Self { buf }
    }

    /// The message bytes, header included.
    pub fn into_bytes(self) -> Vec<u8> {
        self.buf
    }

    /// Zero padding up to a multiple of `n` (counted after the header).
    fn align(&mut self, n: usize) {
        let body = self.buf.len() - HEADER_LEN;
        let pad = (n - body % n) % n;
        self.buf.resize(self.buf.len() + pad, 0);
    }

    /// One byte.
    pub fn push_u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    /// A bool as one byte (0 or 1).
    pub fn push_bool(&mut self, v: bool) {
        self.buf.push(u8::from(v));
    }
    /// An aligned u16.
    pub fn push_u16(&mut self, v: u16) {
        self.align(2);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// An aligned u32.
    pub fn push_u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// An aligned i32.
    pub fn push_i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// An aligned f32.
    pub fn push_f32(&mut self, v: f32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// An aligned f64.
    pub fn push_f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// A string: u32 length including the NUL, the bytes, the NUL.
    pub fn push_string(&mut self, s: &str) {
        self.push_seq_len(s.len() + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }
    /// A sequence's element count. Panics never: counts past `u32::MAX` cannot occur for
    /// data in memory that a ROS message could carry, and are clamped (the reader then
    /// fails cleanly).
    pub fn push_seq_len(&mut self, n: usize) {
        self.push_u32(u32::try_from(n).unwrap_or(u32::MAX));
    }
    /// A `uint8[]`: count and bytes.
    pub fn push_bytes(&mut self, bytes: &[u8]) {
        self.push_seq_len(bytes.len());
        self.buf.extend_from_slice(bytes);
    }
    /// A sequence `T[]`: count and elements.
    pub fn push_seq<T: CdrField>(&mut self, items: &[T]) {
        self.push_seq_len(items.len());
        for item in items {
            item.write(self);
        }
    }
}

/// Reads a CDR message from a byte slice; see the module docs for the guarantees.
#[derive(Debug, Clone)]
pub struct CdrReader<'a> {
    bytes: &'a [u8],
    pos: usize,
    big_endian: bool,
    type_name: &'static str,
}

impl<'a> CdrReader<'a> {
    /// Checks the encapsulation header; `type_name` names the message in errors.
    pub fn new(bytes: &'a [u8], type_name: &'static str) -> Result<Self, IoError> {
        let fail = |reason| IoError::Cdr {
            type_name,
            offset: 0,
            reason,
        };
        let big_endian = match bytes {
            [a, b, _, _, ..] if [*a, *b] == CDR_LE => false,
            [a, b, _, _, ..] if [*a, *b] == CDR_BE => true,
            [a, b, _, _, ..] => {
                return Err(fail(CdrFault::UnsupportedEncapsulation { id: [*a, *b] }))
            }
            _ => return Err(fail(CdrFault::NoHeader { len: bytes.len() })),
        };
        Ok(Self {
            bytes,
            pos: HEADER_LEN,
            big_endian,
            type_name,
        })
    }

    /// Byte offset of the next read (from the buffer's start, header included).
    pub fn offset(&self) -> usize {
        self.pos
    }

    /// Bytes not yet read.
    pub fn remaining(&self) -> usize {
        self.bytes.len().saturating_sub(self.pos)
    }

    /// True for a big-endian message.
    pub fn is_big_endian(&self) -> bool {
        self.big_endian
    }

    /// An [`IoError::Cdr`] at the current offset.
    pub fn error(&self, reason: CdrFault) -> IoError {
        IoError::Cdr {
            type_name: self.type_name,
            offset: self.pos,
            reason,
        }
    }

    /// Skips the padding before a primitive of size `n` and takes its `n` bytes.
    fn take_aligned<const N: usize>(&mut self) -> Result<[u8; N], IoError> {
        let body = self.pos - HEADER_LEN;
        let pad = (N - body % N) % N;
        let needed = pad + N;
        let available = self.remaining();
        if needed > available {
            return Err(self.error(CdrFault::Truncated { needed, available }));
        }
        let start = self.pos + pad;
        let mut out = [0u8; N];
        if let Some(src) = self.bytes.get(start..start + N) {
            out.copy_from_slice(src);
        }
        self.pos = start + N;
        Ok(out)
    }

    /// `n` unaligned bytes.
    fn take(&mut self, n: usize) -> Result<&'a [u8], IoError> {
        let available = self.remaining();
        match self.bytes.get(self.pos..self.pos.saturating_add(n)) {
            Some(s) if n <= available => {
                self.pos += n;
                Ok(s)
            }
            _ => Err(self.error(CdrFault::Truncated {
                needed: n,
                available,
            })),
        }
    }

    /// One byte.
    pub fn read_u8(&mut self) -> Result<u8, IoError> {
        Ok(self.take_aligned::<1>()?[0])
    }
    /// A bool (any non-zero byte is true).
    pub fn read_bool(&mut self) -> Result<bool, IoError> {
        Ok(self.read_u8()? != 0)
    }
    /// An aligned u16.
    pub fn read_u16(&mut self) -> Result<u16, IoError> {
        let b = self.take_aligned::<2>()?;
        Ok(if self.big_endian {
            u16::from_be_bytes(b)
        } else {
            u16::from_le_bytes(b)
        })
    }
    /// An aligned u32.
    pub fn read_u32(&mut self) -> Result<u32, IoError> {
        let b = self.take_aligned::<4>()?;
        Ok(if self.big_endian {
            u32::from_be_bytes(b)
        } else {
            u32::from_le_bytes(b)
        })
    }
    /// An aligned i32.
    pub fn read_i32(&mut self) -> Result<i32, IoError> {
        Ok(self.read_u32()? as i32)
    }
    /// An aligned f32.
    pub fn read_f32(&mut self) -> Result<f32, IoError> {
        Ok(f32::from_bits(self.read_u32()?))
    }
    /// An aligned f64.
    pub fn read_f64(&mut self) -> Result<f64, IoError> {
        let b = self.take_aligned::<8>()?;
        Ok(f64::from_bits(if self.big_endian {
            u64::from_be_bytes(b)
        } else {
            u64::from_le_bytes(b)
        }))
    }

    /// A sequence count, checked: `count * element_size` must fit in the bytes left.
    pub fn read_seq_len(&mut self, element_size: usize) -> Result<usize, IoError> {
        let count = self.read_u32()?;
        let remaining = self.remaining();
        let n = count as usize;
        if n.saturating_mul(element_size.max(1)) > remaining {
            self.pos -= 4;
            return Err(self.error(CdrFault::CountTooLarge {
                count,
                element_size: element_size.max(1),
                remaining,
            }));
        }
        Ok(n)
    }

    /// A string (length with NUL, bytes, NUL). A length of 0 is read as the empty string.
    pub fn read_string(&mut self) -> Result<String, IoError> {
        let start = self.pos;
        let n = self.read_seq_len(1)?;
        if n == 0 {
            return Ok(String::new());
        }
        let length = n as u32;
        let raw = self.take(n)?;
        let Some((&0, text)) = raw.split_last() else {
            self.pos = start;
            return Err(self.error(CdrFault::StringNotTerminated { length }));
        };
        match std::str::from_utf8(text) {
            Ok(s) => Ok(s.to_string()),
            Err(_) => {
                self.pos = start;
                Err(self.error(CdrFault::StringNotUtf8 { length }))
            }
        }
    }

    /// A `uint8[]`.
    pub fn read_bytes(&mut self) -> Result<Vec<u8>, IoError> {
        let n = self.read_seq_len(1)?;
        Ok(self.take(n)?.to_vec())
    }

    /// A sequence `T[]`.
    pub fn read_seq<T: CdrField>(&mut self) -> Result<Vec<T>, IoError> {
        let n = self.read_seq_len(T::MIN_SIZE)?;
        let mut out = Vec::with_capacity(n.min(MAX_PREALLOC));
        for _ in 0..n {
            out.push(T::read(self)?);
        }
        Ok(out)
    }
}

/// A value with a CDR form: primitives, strings, sequences, fixed arrays and messages.
pub trait CdrField: Sized {
    /// The least number of bytes one value occupies (padding aside), used to check
    /// sequence counts before decoding.
    const MIN_SIZE: usize;
    /// Appends the value.
    fn write(&self, w: &mut CdrWriter);
    /// Reads one value.
    fn read(r: &mut CdrReader<'_>) -> Result<Self, IoError>;
}

macro_rules! primitive_field {
    ($t:ty, $size:expr, $push:ident, $read:ident) => {
        impl CdrField for $t {
            const MIN_SIZE: usize = $size;
            fn write(&self, w: &mut CdrWriter) {
                w.$push(*self);
            }
            fn read(r: &mut CdrReader<'_>) -> Result<Self, IoError> {
                r.$read()
            }
        }
    };
}

primitive_field!(u8, 1, push_u8, read_u8);
primitive_field!(bool, 1, push_bool, read_bool);
primitive_field!(u16, 2, push_u16, read_u16);
primitive_field!(u32, 4, push_u32, read_u32);
primitive_field!(i32, 4, push_i32, read_i32);
primitive_field!(f32, 4, push_f32, read_f32);
primitive_field!(f64, 8, push_f64, read_f64);

impl CdrField for String {
    const MIN_SIZE: usize = 4;
    fn write(&self, w: &mut CdrWriter) {
        w.push_string(self);
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, IoError> {
        r.read_string()
    }
}

/// `uint8[]` (image data, compressed buffers): read and written in one block.
impl CdrField for Vec<u8> {
    const MIN_SIZE: usize = 4;
    fn write(&self, w: &mut CdrWriter) {
        w.push_bytes(self);
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, IoError> {
        r.read_bytes()
    }
}

/// `T[]` for a primitive or string `T` (message types get theirs from `ros_message!`).
macro_rules! seq_field {
    ($($t:ty),*) => {$(
        impl CdrField for Vec<$t> {
            const MIN_SIZE: usize = 4;
            fn write(&self, w: &mut CdrWriter) {
                w.push_seq(self);
            }
            fn read(r: &mut CdrReader<'_>) -> Result<Self, IoError> {
                r.read_seq()
            }
        }
    )*};
}

seq_field!(bool, u16, u32, i32, f32, f64, String);

/// `T[N]`: the elements without a count.
impl<T: CdrField + Copy + Default, const N: usize> CdrField for [T; N] {
    const MIN_SIZE: usize = T::MIN_SIZE * N;
    fn write(&self, w: &mut CdrWriter) {
        for v in self {
            v.write(w);
        }
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, IoError> {
        let mut out = [T::default(); N];
        for slot in &mut out {
            *slot = T::read(r)?;
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alignment_counts_from_after_the_header() {
        let mut w = CdrWriter::new();
        w.push_u8(7);
        w.push_f64(1.5);
        w.push_string("ab");
        let b = w.into_bytes();
        // header, u8, 7 pad, f64, u32 len=3, 'a' 'b' NUL
        assert_eq!(b.len(), 4 + 1 + 7 + 8 + 4 + 3);
        assert_eq!(&b[..5], &[0, 1, 0, 0, 7]);
        assert_eq!(&b[12..20], &1.5f64.to_le_bytes());
        assert_eq!(&b[20..], &[3, 0, 0, 0, b'a', b'b', 0]);
        let mut r = CdrReader::new(&b, "t").unwrap();
        assert_eq!(r.read_u8().unwrap(), 7);
        assert_eq!(r.read_f64().unwrap(), 1.5);
        assert_eq!(r.read_string().unwrap(), "ab");
        assert_eq!(r.remaining(), 0);
    }

    #[test]
    fn big_endian_is_read() {
        // header, u32 42, 4 bytes padding (f64 aligned to 8 after the header), f64
        let mut b = vec![0, 0, 0, 0, 0, 0, 0, 42, 0, 0, 0, 0];
        b.extend_from_slice(&(-2.25f64).to_be_bytes());
        let mut r = CdrReader::new(&b, "t").unwrap();
        assert!(r.is_big_endian());
        assert_eq!(r.read_u32().unwrap(), 42);
        assert_eq!(r.read_f64().unwrap(), -2.25);
        // a whole message
        let t: crate::ros::msg::Time =
            crate::ros::from_cdr(&[0, 0, 0, 0, 0, 0, 0, 5, 0, 0, 0, 6]).unwrap();
        assert_eq!((t.sec, t.nanosec), (5, 6));
    }

    #[test]
    fn bad_headers_and_truncation_carry_the_numbers() {
        let e = CdrReader::new(&[0, 1], "x/msg/Y").unwrap_err();
        assert!(matches!(
            e,
            IoError::Cdr {
                type_name: "x/msg/Y",
                offset: 0,
                reason: CdrFault::NoHeader { len: 2 }
            }
        ));
        let e = CdrReader::new(&[0, 7, 0, 0], "t").unwrap_err();
        assert!(e.to_string().contains("0x0007"), "{e}");
        let mut r = CdrReader::new(&[0, 1, 0, 0, 1, 2, 3], "t").unwrap();
        let e = r.read_u32().unwrap_err();
        assert!(matches!(
            e,
            IoError::Cdr {
                offset: 4,
                reason: CdrFault::Truncated {
                    needed: 4,
                    available: 3
                },
                ..
            }
        ));
    }

    #[test]
    fn huge_counts_are_refused_before_allocating() {
        let b = [0, 1, 0, 0, 0x00, 0x28, 0x6b, 0xee, 1, 2, 3, 4]; // count 4e9
        let mut r = CdrReader::new(&b, "t").unwrap();
        let e = r.read_seq::<f64>().unwrap_err();
        assert!(matches!(
            e,
            IoError::Cdr {
                offset: 4,
                reason: CdrFault::CountTooLarge {
                    count: 4_000_000_000,
                    element_size: 8,
                    remaining: 4
                },
                ..
            }
        ));
        let mut r = CdrReader::new(&b, "t").unwrap();
        assert!(r.read_bytes().is_err());
        let mut r = CdrReader::new(&b, "t").unwrap();
        assert!(r.read_string().is_err());
    }

    #[test]
    fn strings_must_end_in_nul_and_be_utf8() {
        let mut r = CdrReader::new(&[0, 1, 0, 0, 2, 0, 0, 0, b'a', b'b'], "t").unwrap();
        let e = r.read_string().unwrap_err();
        assert!(matches!(
            e,
            IoError::Cdr {
                reason: CdrFault::StringNotTerminated { length: 2 },
                ..
            }
        ));
        let mut r = CdrReader::new(&[0, 1, 0, 0, 2, 0, 0, 0, 0xff, 0], "t").unwrap();
        assert!(matches!(
            r.read_string().unwrap_err(),
            IoError::Cdr {
                reason: CdrFault::StringNotUtf8 { length: 2 },
                ..
            }
        ));
        let mut r = CdrReader::new(&[0, 1, 0, 0, 0, 0, 0, 0], "t").unwrap();
        assert_eq!(r.read_string().unwrap(), "");
    }
}
