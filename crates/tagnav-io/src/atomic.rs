//! The one way tagnav writes a file: whole, or not at all.
//!
//! [`write_atomic`] writes the bytes to a temporary sibling `dir/.name.tmp-<pid>`, flushes
//! it to disk and renames it over the target. A rename within one file system is atomic, so
//! a reader (or a crash) never sees half a file; on failure the temporary file is removed
//! and the target is left as it was.

use crate::IoError;
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

/// `dir/.name.tmp-<pid>`: a sibling of `path`, so that the rename stays on one file system.
fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".to_string());
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}

/// Writes `bytes` to `path` atomically (temporary sibling file, then rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    let tmp = temp_path(path);
    let result = (|| {
        let mut f = File::create(&tmp)?;
        f.write_all(bytes)?;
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

/// Reads a text file.
pub fn read_text(path: &Path) -> Result<String, IoError> {
    std::fs::read_to_string(path).map_err(|source| IoError::Read {
        file: path.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_whole_files_and_leaves_no_temporary() {
        let d = std::env::temp_dir().join(format!("tagnav-io-atomic-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let p = d.join("a.txt");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        let names: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("a.txt")]);
        // a folder that does not exist: the error names the target
        let e = write_atomic(&d.join("missing").join("b.txt"), b"x").unwrap_err();
        assert!(matches!(e, IoError::Write { .. }), "{e}");
        assert!(e.to_string().contains("b.txt"), "{e}");
        std::fs::remove_dir_all(&d).unwrap();
    }
}
