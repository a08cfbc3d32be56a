//! The one way tagnav writes a file: whole, or not at all.
//!
//! [`write_atomic`] writes the bytes to a new temporary sibling `dir/.name.tmp-<pid>`,
//! flushes it to disk and renames it over the target. A rename within one file system is
//! atomic, so a reader (or a crash) never sees half a file; on any failure (a full disk,
//! say) the temporary file is removed and the target is left as it was.
//!
//! - A target that is a symbolic link is written through: the link's target is replaced,
//!   the link stays.
//! - A target that exists and is not a regular file (a device such as `/dev/full`, a named
//!   pipe, a folder) is refused with [`IoError::OutputNotRegular`] and left alone. Writing
//!   through to it cannot keep the promise of a whole file (a pipe's reader sees a half
//!   file when we fail, a device has no "rename"), and opening a FIFO for writing can block;
//!   replacing it would destroy a node the user did not mean as a file.
//!
//! [`lock_folder`] takes an exclusive lock on an output folder for a run, so that two runs
//! into one folder do not mix their files.

use crate::IoError;
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Name of the lock file a run keeps in its output folder.
pub const LOCK_FILE_NAME: &str = ".tagnav.lock";

/// Symbolic links followed at most when resolving an output path (Linux's own limit).
const MAX_SYMLINK_HOPS: usize = 40;

/// `dir/.name.tmp-<pid>`: a sibling of `path`, so that the rename stays on one file system.
fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".to_string());
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}

/// The path a write to `path` replaces: `path` itself, or the file its symbolic links
/// lead to (which need not exist yet). Errors for a loop of links.
pub(crate) fn resolve_output(path: &Path) -> Result<PathBuf, IoError> {
    let write_err = |source| IoError::Write {
        file: path.to_path_buf(),
        source,
    };
    let mut p = path.to_path_buf();
    for _ in 0..MAX_SYMLINK_HOPS {
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let link = std::fs::read_link(&p).map_err(write_err)?;
                p = match p.parent() {
                    Some(dir) if link.is_relative() => dir.join(link),
                    _ => link,
                };
            }
            Ok(m) if !m.is_file() => {
                return Err(IoError::OutputNotRegular {
                    file: path.to_path_buf(),
                    kind: crate::file::file_type_name(&m),
                })
            }
            Ok(_) => return Ok(p),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(p),
            Err(e) => return Err(write_err(e)),
        }
    }
    Err(write_err(std::io::Error::other(format!(
        "more than {MAX_SYMLINK_HOPS} symbolic links (a loop?)"
    ))))
}

/// Writes `bytes` to `path` atomically (temporary sibling file, then rename). See the
/// module docs for symbolic links and special files.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    let target = resolve_output(path)?;
    let tmp = temp_path(&target);
    let existing = std::fs::metadata(&target).ok();
    // A leftover of an earlier process with our pid: it is ours to remove.
    let _ = std::fs::remove_file(&tmp);
    let result = (|| {
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)?;
        if let Some(m) = &existing {
            // Keep the permissions of the file we replace.
            f.set_permissions(m.permissions())?;
        }
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, &target)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(|source| IoError::Write {
        file: path.to_path_buf(),
        source,
    })
}

/// Writes `path` atomically as [`write_atomic`] does, the bytes coming from `write` through
/// a buffer as it produces them: a long trajectory is never held whole in memory.
pub fn write_atomic_with(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<(), IoError> {
    let tmp = temp_path(path);
    let result = (|| {
        let mut w = std::io::BufWriter::new(File::create(&tmp)?);
        write(&mut w)?;
        let f = w
            .into_inner()
            .map_err(std::io::IntoInnerError::into_error)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(|source| IoError::Write {
        file: path.to_path_buf(),
        source,
    })
}

/// Creates the folder `dir` and its parents (nothing if it exists).
pub fn create_dir(dir: &Path) -> Result<(), IoError> {
    std::fs::create_dir_all(dir).map_err(|source| IoError::Write {
        file: dir.to_path_buf(),
        source,
    })
}

/// Reads a text file of the table kind (CSV, TUM); see [`crate::file::read_text`].
pub fn read_text(path: &Path) -> Result<String, IoError> {
    crate::file::read_text(path, crate::file::TextKind::Table)
}

/// An exclusive lock on an output folder, held until dropped (or the process ends, even
/// by `kill -9`: the system releases the lock with the file descriptor).
#[derive(Debug)]
pub struct FolderLock {
    /// Kept open: the lock lives as long as the handle.
    _file: File,
    /// The lock file.
    path: PathBuf,
    /// The folder, when this lock created it (removed at drop if still empty).
    created: Option<PathBuf>,
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        // Removed while still locked; a run that opened the old file before this removal
        // sees that the path no longer leads to its file and starts again (lock_folder).
        let _ = std::fs::remove_file(&self.path);
        if let Some(dir) = &self.created {
            let _ = std::fs::remove_dir(dir);
        }
    }
}

impl FolderLock {
    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// Attempts at taking a folder's lock when its lock file is removed under us.
const LOCK_ATTEMPTS: usize = 8;

/// Creates `dir` (and its parents) and locks it for this run: the lock file
/// [`LOCK_FILE_NAME`] in it holds an exclusive lock (`File::try_lock`, `flock` on Unix)
/// and this process's id. A second run into the same folder gets
/// [`IoError::FolderLocked`] at once, naming the folder and the other run's pid. The
/// lock is released when the [`FolderLock`] is dropped or the process ends (even by
/// `kill -9`); the drop removes the lock file, and the folder too when this call created
/// it and it is still empty (a run that failed before writing leaves nothing).
pub fn lock_folder(dir: &Path) -> Result<FolderLock, IoError> {
    if let Ok(m) = std::fs::metadata(dir) {
        if !m.is_dir() {
            return Err(IoError::Write {
                file: dir.to_path_buf(),
                source: std::io::Error::other(format!(
                    "is {}, not a folder (--out names a folder)",
                    crate::file::file_type_name(&m)
                )),
            });
        }
    }
    let created = (!dir.exists()).then(|| dir.to_path_buf());
    create_dir(dir)?;
    let path = dir.join(LOCK_FILE_NAME);
    let write_err = |source| IoError::Write {
        file: path.clone(),
        source,
    };
    for _ in 0..LOCK_ATTEMPTS {
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(write_err)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                let pid = std::fs::read_to_string(&path)
                    .ok()
                    .and_then(|s| s.trim().parse::<u32>().ok());
                return Err(IoError::FolderLocked {
                    dir: dir.to_path_buf(),
                    lock: path,
                    pid,
                });
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(write_err(e)),
        }
        if !same_file(&file, &path) {
            // The holder removed the file between our open and our lock: try again.
            continue;
        }
        file.set_len(0).map_err(write_err)?;
        writeln!(file, "{}", std::process::id()).map_err(write_err)?;
        return Ok(FolderLock {
            _file: file,
            path,
            created,
        });
    }
    Err(write_err(std::io::Error::other(
        "the lock file keeps being removed by another run",
    )))
}

/// True when `path` still names the file `file` is open on.
fn same_file(file: &File, path: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        match (file.metadata(), std::fs::metadata(path)) {
            (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = (file, path);
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_dir(name: &str) -> PathBuf {
        let d =
            std::env::temp_dir().join(format!("tagnav-io-atomic-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn names(d: &Path) -> Vec<String> {
        let mut v: Vec<_> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn writes_whole_files_and_leaves_no_temporary() {
        let d = temp_dir("whole");
        let p = d.join("a.txt");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        assert_eq!(names(&d), vec!["a.txt"]);
        // a folder that does not exist: the error names the target
        let e = write_atomic(&d.join("missing").join("b.txt"), b"x").unwrap_err();
        assert!(matches!(e, IoError::Write { .. }), "{e}");
        assert!(e.to_string().contains("b.txt"), "{e}");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn writes_through_symlinks_and_never_replaces_special_files() {
        let d = temp_dir("special");
        std::fs::create_dir(d.join("real")).unwrap();
        std::os::unix::fs::symlink("real/target.txt", d.join("link.txt")).unwrap();
        // a dangling link: its target is created
        write_atomic(&d.join("link.txt"), b"one").unwrap();
        assert_eq!(std::fs::read(d.join("real/target.txt")).unwrap(), b"one");
        write_atomic(&d.join("link.txt"), b"two").unwrap();
        assert!(std::fs::symlink_metadata(d.join("link.txt"))
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(std::fs::read(d.join("real/target.txt")).unwrap(), b"two");
        assert_eq!(names(&d.join("real")), vec!["target.txt"]);
        // a folder and a device are refused and left as they were
        let e = write_atomic(&d.join("real"), b"x").unwrap_err();
        assert!(
            matches!(
                e,
                IoError::OutputNotRegular {
                    kind: "a directory",
                    ..
                }
            ),
            "{e}"
        );
        let e = write_atomic(Path::new("/dev/null"), b"x").unwrap_err();
        assert!(
            matches!(
                e,
                IoError::OutputNotRegular {
                    kind: "a character device",
                    ..
                }
            ),
            "{e}"
        );
        use std::os::unix::fs::FileTypeExt;
        assert!(std::fs::metadata("/dev/null")
            .unwrap()
            .file_type()
            .is_char_device());
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_second_lock_on_a_folder_fails_and_names_the_first_run() {
        let d = temp_dir("lock");
        let first = lock_folder(&d.join("out")).unwrap();
        let e = lock_folder(&d.join("out")).unwrap_err();
        match &e {
            IoError::FolderLocked { pid, .. } => assert_eq!(*pid, Some(std::process::id())),
            other => panic!("{other}"),
        }
        assert!(e.to_string().contains("out"), "{e}");
        let e = lock_folder(Path::new("/dev/null")).unwrap_err();
        assert!(
            e.to_string()
                .contains("is a character device, not a folder"),
            "{e}"
        );
        drop(first);
        // the folder was created by the lock and is empty: gone with it
        assert!(!d.join("out").exists());
        let again = lock_folder(&d.join("out")).unwrap();
        assert!(again.path().ends_with(LOCK_FILE_NAME));
        std::fs::write(d.join("out").join("result.txt"), "x").unwrap();
        drop(again);
        assert_eq!(names(&d.join("out")), vec!["result.txt"]);
        std::fs::remove_dir_all(&d).unwrap();
    }
}
