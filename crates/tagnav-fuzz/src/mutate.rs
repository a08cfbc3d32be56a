//! Seeded byte mutations of valid inputs.
//!
//! Every case is made from a [`Rng`] and the target's corpus, so a seed reproduces the
//! whole run:
//!
//! ```text
//! 1 case in 16:  purely random bytes (length 0..=max_len)
//! otherwise:     a corpus entry, then 1..=MAX_STACK of
//!                bit flip | byte set to an edge value | u32/u64 set to an edge value
//!                (length fields) | insertion of random bytes or a dictionary token |
//!                deletion of a range | truncation | duplication of a range |
//!                splice with another corpus entry
//! ```
//!
//! The result is cut to `max_len` bytes, so memory per case stays bounded.

use tagnav_core::Rng;

/// Most mutations stacked on one case: a few keep the input close to valid, so that the
/// deeper parsing stages are reached.
pub const MAX_STACK: u64 = 4;

/// Bytes that sit at the edges of signed/unsigned ranges and ASCII classes.
const EDGE_BYTES: [u8; 10] = [0x00, 0x01, 0x7F, 0x80, 0xFF, b'0', b'-', b'\n', b'"', b'9'];

/// 32-bit values that break length and count fields: zero, one, just past small buffers,
/// the sign bit, the maximum.
const EDGE_U32: [u32; 8] = [
    0,
    1,
    0x10,
    0xFFFF,
    0x7FFF_FFFF,
    0x8000_0000,
    0xFFFF_FFFE,
    0xFFFF_FFFF,
];

/// The byte mutator of one run.
pub struct Mutator {
    rng: Rng,
    max_len: usize,
}

impl Mutator {
    /// A mutator drawing from `seed`; cases are at most `max_len` bytes.
    pub fn new(seed: u64, max_len: usize) -> Self {
        Self {
            rng: Rng::new(seed),
            max_len,
        }
    }

    fn below(&mut self, n: usize) -> usize {
        self.rng.below(n as u64) as usize
    }

    fn byte(&mut self) -> u8 {
        (self.rng.next_u64() & 0xFF) as u8
    }

    /// Random bytes of a random length up to `max_len` (biased to short ones).
    pub fn random_bytes(&mut self) -> Vec<u8> {
        let cap = if self.rng.below(4) == 0 {
            self.max_len
        } else {
            self.max_len.min(256)
        };
        let n = self.below(cap + 1);
        (0..n).map(|_| self.byte()).collect()
    }

    /// The next case: a mutated corpus entry (or random bytes, see the module docs).
    /// `dictionary` holds tokens of the target's format (YAML keys, numbers, magics).
    pub fn case(&mut self, corpus: &[Vec<u8>], dictionary: &[&[u8]]) -> Vec<u8> {
        if corpus.is_empty() || self.rng.below(16) == 0 {
            return self.random_bytes();
        }
        let mut data = corpus[self.below(corpus.len())].clone();
        let n = 1 + self.rng.below(MAX_STACK);
        for _ in 0..n {
            self.mutate_once(&mut data, corpus, dictionary);
        }
        data.truncate(self.max_len);
        data
    }

    fn mutate_once(&mut self, data: &mut Vec<u8>, corpus: &[Vec<u8>], dictionary: &[&[u8]]) {
        let len = data.len();
        match self.rng.below(10) {
            0 if len > 0 => {
                let i = self.below(len);
                data[i] ^= 1 << self.below(8);
            }
            1 if len > 0 => {
                let i = self.below(len);
                data[i] = EDGE_BYTES[self.below(EDGE_BYTES.len())];
            }
            2 if len >= 4 => {
                let i = self.below(len - 3);
                let v = EDGE_U32[self.below(EDGE_U32.len())];
                let bytes = if self.rng.below(2) == 0 {
                    v.to_le_bytes()
                } else {
                    v.to_be_bytes()
                };
                data[i..i + 4].copy_from_slice(&bytes);
            }
            3 if len >= 8 => {
                let i = self.below(len - 7);
                let v = [0u64, u64::MAX, 1 << 40, i64::MAX as u64][self.below(4)];
                data[i..i + 8].copy_from_slice(&v.to_le_bytes());
            }
            4 => {
                let at = self.below(len + 1);
                let n = 1 + self.below(16);
                let bytes: Vec<u8> = (0..n).map(|_| self.byte()).collect();
                data.splice(at..at, bytes);
            }
            5 if !dictionary.is_empty() => {
                let at = self.below(len + 1);
                let token = dictionary[self.below(dictionary.len())];
                data.splice(at..at, token.iter().copied());
            }
            6 if len > 0 => {
                let at = self.below(len);
                let n = 1 + self.below((len - at).min(64));
                data.drain(at..at + n);
            }
            7 => data.truncate(self.below(len + 1)),
            8 if len > 0 => {
                let at = self.below(len);
                let n = 1 + self.below((len - at).min(256));
                let copy = data[at..at + n].to_vec();
                let to = self.below(len + 1);
                data.splice(to..to, copy);
            }
            _ => {
                // Splice: our head, another entry's tail.
                let other = &corpus[self.below(corpus.len())];
                let cut = self.below(len + 1);
                let from = self.below(other.len() + 1);
                data.truncate(cut);
                data.extend_from_slice(&other[from..]);
            }
        }
    }
}

/// FNV-1a 64 of `bytes`: names a crash file by its content.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01B3)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_cases_and_length_is_capped() {
        let corpus = vec![b"hello: world\n".to_vec(), vec![0u8; 300]];
        let mut a = Mutator::new(7, 100);
        let mut b = Mutator::new(7, 100);
        let mut changed = 0;
        for _ in 0..500 {
            let x = a.case(&corpus, &[b"nan"]);
            assert_eq!(x, b.case(&corpus, &[b"nan"]));
            assert!(x.len() <= 100);
            changed += usize::from(!corpus.contains(&x));
        }
        assert!(changed > 400, "only {changed} of 500 cases were mutated");
    }
}
