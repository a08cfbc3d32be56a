//! [`Series`]: one stamped trajectory of a run's log (the truth, the odometry, a method's
//! tag-only or filtered poses), every entry kept exactly (`f64`), its memory bounded
//! however long the run.
//!
//! A series with a spill folder ([`Series::spill_to`], the run's output folder) keeps its
//! last [`SPILL_KEEP`] + [`SPILL_BLOCK`] entries at most in memory: each time the tail is
//! full, its oldest [`SPILL_BLOCK`] entries are appended to a temporary file in that folder
//! (32 bytes an entry: stamp, x, y, theta as little-endian `f64`, so they read back bit for
//! bit). The file is unlinked as soon as it is opened where the system allows it (Unix), so
//! nothing is left behind even by a killed run; elsewhere it is removed when the series is
//! dropped. Readers stream it back in blocks of [`READ_BLOCK`] entries ([`Series::iter`]),
//! each reader with its own position (positional reads), so several may read at once.
//!
//! Without a spill folder (the default: short runs, tests, `nav`) a series is a plain
//! vector. A series whose spill file cannot be written keeps its entries in memory from
//! there on ([`Series::spill_note`] says why): a run never loses data for want of disk.
//! A read of the spill file that fails ends that reader early; the error is kept and
//! reported by [`Series::check`], which the outputs call before they are final.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use tagnav_core::Se2;

/// A stamped pose: time (s) and `map_from_base`.
pub type Stamped = (f64, Se2);

/// Entries a spilling series keeps in memory behind its newest one: room for a ground
/// truth pose recorded a little out of order (a frame's exposure before its step).
pub const SPILL_KEEP: usize = 256;
/// Entries written to the spill file at once: 4096 (128 KiB), a few seconds of a run.
pub const SPILL_BLOCK: usize = 4096;
/// Entries a reader of a spilled series reads at once (32 KiB).
pub const READ_BLOCK: usize = 1024;
/// Bytes of one entry on disk.
const ENTRY_BYTES: usize = 32;

/// Numbers the spill files of one process apart.
static SPILL_COUNTER: AtomicU64 = AtomicU64::new(0);

/// One stamped trajectory (see the module docs).
#[derive(Default)]
pub struct Series {
    /// The entries not on disk: all of them, or the newest when spilling.
    tail: Vec<Stamped>,
    /// The spill file holding the oldest entries.
    disk: Option<Spill>,
    /// Where to spill; `None`: in memory.
    dir: Option<PathBuf>,
    /// Why spilling stopped, if it did.
    note: Option<String>,
    /// The first failed read of the spill file (kind and message).
    read_error: Mutex<Option<(std::io::ErrorKind, String)>>,
}

/// The spill file of a series.
struct Spill {
    file: File,
    /// The file's path while it exists (it could not be unlinked at once).
    path: Option<PathBuf>,
    /// Where it was created (for messages).
    name: PathBuf,
    /// Entries on disk: the first `len` of the series.
    len: usize,
}

impl Drop for Spill {
    fn drop(&mut self) {
        if let Some(path) = self.path.take() {
            let _ = std::fs::remove_file(path);
        }
    }
}

impl Spill {
    /// A new, empty spill file in `dir`.
    fn create(dir: &Path) -> std::io::Result<Spill> {
        let n = SPILL_COUNTER.fetch_add(1, Ordering::Relaxed);
        let name = dir.join(format!(".tagnav-log-{}-{n}.bin", std::process::id()));
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create_new(true)
            .open(&name)?;
        // Unlinked at once where an open file may be (Unix): gone with the process.
        let path = match std::fs::remove_file(&name) {
            Ok(()) => None,
            Err(_) => Some(name.clone()),
        };
        Ok(Spill {
            file,
            path,
            name,
            len: 0,
        })
    }
}

/// Reads `buf.len()` bytes of `file` at `offset`, without moving a shared position.
#[cfg(unix)]
fn read_at(file: &File, buf: &mut [u8], offset: u64) -> std::io::Result<()> {
    std::os::unix::fs::FileExt::read_exact_at(file, buf, offset)
}

/// Writes `buf` into `file` at `offset`.
#[cfg(unix)]
fn write_at(file: &File, buf: &[u8], offset: u64) -> std::io::Result<()> {
    std::os::unix::fs::FileExt::write_all_at(file, buf, offset)
}

/// Reads `buf.len()` bytes of `file` at `offset` (every caller passes its own offset).
#[cfg(windows)]
fn read_at(file: &File, mut buf: &mut [u8], mut offset: u64) -> std::io::Result<()> {
    use std::os::windows::fs::FileExt;
    while !buf.is_empty() {
        let n = file.seek_read(buf, offset)?;
        if n == 0 {
            return Err(std::io::ErrorKind::UnexpectedEof.into());
        }
        buf = &mut buf[n..];
        offset += n as u64;
    }
    Ok(())
}

/// Writes `buf` into `file` at `offset`.
#[cfg(windows)]
fn write_at(file: &File, mut buf: &[u8], mut offset: u64) -> std::io::Result<()> {
    use std::os::windows::fs::FileExt;
    while !buf.is_empty() {
        let n = file.seek_write(buf, offset)?;
        if n == 0 {
            return Err(std::io::ErrorKind::WriteZero.into());
        }
        buf = &buf[n..];
        offset += n as u64;
    }
    Ok(())
}

/// No positional file access here: series stay in memory.
#[cfg(not(any(unix, windows)))]
fn read_at(_: &File, _: &mut [u8], _: u64) -> std::io::Result<()> {
    Err(std::io::ErrorKind::Unsupported.into())
}

/// No positional file access here: series stay in memory.
#[cfg(not(any(unix, windows)))]
fn write_at(_: &File, _: &[u8], _: u64) -> std::io::Result<()> {
    Err(std::io::ErrorKind::Unsupported.into())
}

/// The 32 bytes of an entry.
fn encode(entry: &Stamped, out: &mut Vec<u8>) {
    let (t, p) = entry;
    for v in [*t, p.x, p.y, p.theta] {
        out.extend_from_slice(&v.to_le_bytes());
    }
}

/// The entries of `bytes` (a whole number of entries).
fn decode(bytes: &[u8], out: &mut Vec<Stamped>) {
    for e in bytes.chunks_exact(ENTRY_BYTES) {
        let mut v = [0.0; 4];
        for (v, b) in v.iter_mut().zip(e.chunks_exact(8)) {
            let mut le = [0u8; 8];
            le.copy_from_slice(b);
            *v = f64::from_le_bytes(le);
        }
        // The fields as they were: `Se2::new` would wrap theta again.
        out.push((
            v[0],
            Se2 {
                x: v[1],
                y: v[2],
                theta: v[3],
            },
        ));
    }
}

impl Series {
    /// An empty series in memory.
    pub fn new() -> Series {
        Series::default()
    }

    /// Spills to a temporary file in `dir` once longer than the memory it may hold (see
    /// the module docs); entries already held are spilled with the next ones.
    pub fn spill_to(&mut self, dir: &Path) {
        self.dir = Some(dir.to_path_buf());
    }

    /// Entries in the series.
    pub fn len(&self) -> usize {
        self.on_disk() + self.tail.len()
    }

    /// No entries.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Entries on disk (the oldest).
    pub fn on_disk(&self) -> usize {
        self.disk.as_ref().map_or(0, |d| d.len)
    }

    /// Why the series stopped spilling and holds its entries in memory, if it did.
    pub fn spill_note(&self) -> Option<&str> {
        self.note.as_deref()
    }

    /// Reserves memory for `n` more entries: all of them in memory, at most a tail's worth
    /// when spilling.
    pub fn reserve(&mut self, n: usize) {
        let n = if self.dir.is_some() {
            n.min(SPILL_KEEP + SPILL_BLOCK)
        } else {
            n
        };
        self.tail.reserve_exact(n);
    }

    /// Appends an entry.
    pub fn push(&mut self, t: f64, pose: Se2) {
        self.tail.push((t, pose));
        if self.dir.is_some() && self.tail.len() >= SPILL_KEEP + SPILL_BLOCK {
            self.spill_block();
        }
    }

    /// Writes the oldest [`SPILL_BLOCK`] entries of the tail to the spill file; on an
    /// error, stops spilling (the entries stay in memory).
    fn spill_block(&mut self) {
        let Some(dir) = self.dir.clone() else {
            return;
        };
        if self.disk.is_none() {
            match Spill::create(&dir) {
                Ok(s) => self.disk = Some(s),
                Err(e) => return self.stop_spilling(&dir, &e),
            }
        }
        let Some(disk) = self.disk.as_mut() else {
            return;
        };
        let n = SPILL_BLOCK.min(self.tail.len());
        let mut bytes = Vec::with_capacity(n * ENTRY_BYTES);
        for e in self.tail.iter().take(n) {
            encode(e, &mut bytes);
        }
        let offset = (disk.len * ENTRY_BYTES) as u64;
        match write_at(&disk.file, &bytes, offset) {
            Ok(()) => {
                disk.len += n;
                self.tail.drain(..n);
            }
            Err(e) => {
                let name = disk.name.clone();
                self.stop_spilling(&name, &e);
            }
        }
    }

    fn stop_spilling(&mut self, what: &Path, e: &std::io::Error) {
        self.dir = None;
        self.note = Some(format!(
            "{}: cannot write the run's log there ({e}); the rest of it is kept in memory",
            what.display()
        ));
    }

    /// Entry `i`, if there is one (a read of the spill file for an old entry).
    pub fn get(&self, i: usize) -> Option<Stamped> {
        let on_disk = self.on_disk();
        if i >= on_disk {
            return self.tail.get(i - on_disk).copied();
        }
        let mut out = Vec::with_capacity(1);
        self.read_disk(i, 1, &mut out);
        out.pop()
    }

    /// The first entry.
    pub fn first(&self) -> Option<Stamped> {
        self.get(0)
    }

    /// The newest entry.
    pub fn last(&self) -> Option<Stamped> {
        self.len().checked_sub(1).and_then(|i| self.get(i))
    }

    /// Reads `n` entries from `start` of the spill file into `out`; on an error keeps it for
    /// [`Series::check`] and reads nothing.
    fn read_disk(&self, start: usize, n: usize, out: &mut Vec<Stamped>) {
        let Some(disk) = &self.disk else {
            return;
        };
        let mut bytes = vec![0u8; n * ENTRY_BYTES];
        match read_at(&disk.file, &mut bytes, (start * ENTRY_BYTES) as u64) {
            Ok(()) => decode(&bytes, out),
            Err(e) => {
                if let Ok(mut slot) = self.read_error.lock() {
                    if slot.is_none() {
                        *slot = Some((e.kind(), format!("{}: {e}", disk.name.display())));
                    }
                }
            }
        }
    }

    /// Every read of the spill file succeeded so far; else the first error.
    pub fn check(&self) -> std::io::Result<()> {
        match self.read_error.lock() {
            Ok(slot) => match &*slot {
                Some((kind, message)) => Err(std::io::Error::new(*kind, message.clone())),
                None => Ok(()),
            },
            Err(_) => Err(std::io::Error::other("a reader of the run's log failed")),
        }
    }

    /// The entries in order, read as they are asked for.
    pub fn iter(&self) -> SeriesIter<'_> {
        SeriesIter {
            series: self,
            next: 0,
            end: self.len(),
            block: Vec::new(),
            block_start: 0,
        }
    }

    /// All entries in memory (for the rare reader that needs them at random).
    pub fn to_vec(&self) -> Vec<Stamped> {
        self.iter().collect()
    }

    /// Removes every entry (and the spill file); the spill folder stays.
    pub fn clear(&mut self) {
        self.tail.clear();
        self.disk = None;
    }

    /// Inserts an entry in stamp order unless one with the same stamp is there (the
    /// series is in stamp order): after the last entry with a stamp `<= t`. An entry older
    /// than the whole tail of a spilled series brings the series back into memory (never
    /// seen in a run: the tail spans seconds).
    pub fn insert_in_order(&mut self, t: f64, pose: Se2) {
        let at = self.tail.partition_point(|p| p.0 <= t);
        if at == 0 && self.on_disk() > 0 {
            match self.get(self.on_disk() - 1) {
                Some(last) if last.0 <= t => {
                    if last.0 != t {
                        self.tail.insert(0, (t, pose));
                    }
                    return;
                }
                Some(_) => self.unspill(),
                None => return,
            }
            return self.insert_in_order(t, pose);
        }
        let seen = at
            .checked_sub(1)
            .and_then(|i| self.tail.get(i))
            .is_some_and(|p| p.0 == t);
        if !seen {
            self.tail.insert(at, (t, pose));
            if self.dir.is_some() && self.tail.len() >= SPILL_KEEP + SPILL_BLOCK {
                self.spill_block();
            }
        }
    }

    /// Reads the spill file back into memory and spills no more.
    fn unspill(&mut self) {
        let mut all = Vec::with_capacity(self.len());
        if let Some(disk) = &self.disk {
            self.read_disk(0, disk.len, &mut all);
        }
        all.append(&mut self.tail);
        self.tail = all;
        self.disk = None;
        self.dir = None;
    }
}

impl From<Vec<Stamped>> for Series {
    fn from(tail: Vec<Stamped>) -> Series {
        Series {
            tail,
            ..Series::default()
        }
    }
}

impl FromIterator<Stamped> for Series {
    fn from_iter<I: IntoIterator<Item = Stamped>>(iter: I) -> Series {
        Series::from(iter.into_iter().collect::<Vec<_>>())
    }
}

/// A copy in memory (a spilled series is read whole).
impl Clone for Series {
    fn clone(&self) -> Series {
        Series::from(self.to_vec())
    }
}

impl PartialEq for Series {
    fn eq(&self, other: &Series) -> bool {
        self.len() == other.len() && self.iter().eq(other.iter())
    }
}

impl std::fmt::Debug for Series {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Series")
            .field("len", &self.len())
            .field("on_disk", &self.on_disk())
            .field("first", &self.first())
            .field("last", &self.last())
            .finish()
    }
}

/// The entries of a [`Series`] in order (see [`Series::iter`]).
#[derive(Clone)]
pub struct SeriesIter<'a> {
    series: &'a Series,
    /// Index of the next entry.
    next: usize,
    /// One past the last entry.
    end: usize,
    /// Entries read from the spill file, the first being entry `block_start`.
    block: Vec<Stamped>,
    block_start: usize,
}

impl Iterator for SeriesIter<'_> {
    type Item = Stamped;

    fn next(&mut self) -> Option<Stamped> {
        if self.next >= self.end {
            return None;
        }
        let i = self.next;
        let on_disk = self.series.on_disk();
        let entry = if i >= on_disk {
            self.series.tail.get(i - on_disk).copied()
        } else {
            let in_block = i.checked_sub(self.block_start);
            match in_block.and_then(|k| self.block.get(k)) {
                Some(e) => Some(*e),
                None => {
                    self.block.clear();
                    self.block_start = i;
                    let n = READ_BLOCK.min(on_disk - i);
                    self.series.read_disk(i, n, &mut self.block);
                    self.block.first().copied()
                }
            }
        };
        match entry {
            Some(e) => {
                self.next += 1;
                Some(e)
            }
            None => {
                // A failed read (kept for `check`): the reader ends here.
                self.next = self.end;
                None
            }
        }
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let n = self.end - self.next;
        (0, Some(n))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry(i: usize) -> Stamped {
        let t = i as f64 / 150.0;
        // theta outside (-pi, pi] on purpose: stored as it is, not wrapped
        (
            t,
            Se2 {
                x: t.sin() * 1e-3 + 0.1,
                y: -t / 3.0,
                theta: 4.0 + t,
            },
        )
    }

    fn temp_dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("tagnav-series-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_spilled_series_reads_back_bit_for_bit_with_a_bounded_tail() {
        let dir = temp_dir("spill");
        let mut s = Series::new();
        s.spill_to(&dir);
        let n = 5 * SPILL_BLOCK + 123;
        for i in 0..n {
            let (t, p) = entry(i);
            s.push(t, p);
            assert!(s.tail.len() < SPILL_KEEP + SPILL_BLOCK);
        }
        assert_eq!(s.len(), n);
        assert!(s.on_disk() >= 4 * SPILL_BLOCK, "{}", s.on_disk());
        let want: Vec<Stamped> = (0..n).map(entry).collect();
        assert_eq!(s.to_vec(), want);
        assert_eq!(s.get(7), Some(entry(7)));
        assert_eq!(s.first(), Some(entry(0)));
        assert_eq!(s.last(), Some(entry(n - 1)));
        // two readers at once, each at its own place
        let (mut a, mut b) = (s.iter(), s.iter().skip(3000));
        assert_eq!(a.next(), Some(entry(0)));
        assert_eq!(b.next(), Some(entry(3000)));
        assert_eq!(a.nth(2999), Some(entry(3000)));
        assert!(s.check().is_ok());
        assert_eq!(s, Series::from(want));
        // the file is unlinked at once: nothing in the folder
        let left: Vec<_> = std::fs::read_dir(&dir).unwrap().collect();
        assert!(left.is_empty(), "{left:?}");
        drop(s);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn insertion_in_order_matches_the_vector_rule_across_the_spill() {
        let dir = temp_dir("insert");
        let mut spilled = Series::new();
        spilled.spill_to(&dir);
        let mut plain: Vec<Stamped> = Vec::new();
        let insert_plain = |v: &mut Vec<Stamped>, (t, p): Stamped| {
            let at = v.partition_point(|q| q.0 <= t);
            if !(at > 0 && v[at - 1].0 == t) {
                v.insert(at, (t, p));
            }
        };
        for i in 0..3 * SPILL_BLOCK {
            // a step, a frame a little before it, and a repeat of the step's stamp
            let step = entry(2 * i + 1);
            let frame = (step.0 - 0.001, step.1);
            for e in [step, frame, step] {
                spilled.insert_in_order(e.0, e.1);
                insert_plain(&mut plain, e);
            }
        }
        assert!(spilled.on_disk() > 0);
        // an entry older than the whole tail: back into memory, still in order
        let old = (0.5, entry(1).1);
        spilled.insert_in_order(old.0, old.1);
        insert_plain(&mut plain, old);
        assert_eq!(spilled.to_vec(), plain);
        assert_eq!(spilled.on_disk(), 0);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_folder_that_cannot_be_written_keeps_the_series_in_memory() {
        let mut s = Series::new();
        s.spill_to(Path::new("/nonexistent/tagnav/spill"));
        for i in 0..2 * SPILL_BLOCK {
            let (t, p) = entry(i);
            s.push(t, p);
        }
        assert_eq!(s.on_disk(), 0);
        assert!(s
            .spill_note()
            .is_some_and(|n| n.contains("/nonexistent/tagnav/spill")));
        assert_eq!(
            s.to_vec(),
            (0..2 * SPILL_BLOCK).map(entry).collect::<Vec<_>>()
        );
    }
}
