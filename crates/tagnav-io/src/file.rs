//! The one way tagnav opens an input file: regular files only, size-capped, never blocking.
//!
//! [`open_input`] refuses what is not a regular file (a directory, a named pipe, a device,
//! a socket) with [`IoError::NotRegularFile`] **before** anything is read: the file type is
//! checked with `metadata` (which follows symlinks, so a link to a regular file is fine),
//! the file is then opened with `O_NONBLOCK` (so that a FIFO swapped in between the check
//! and the open cannot block the open) and the type of the opened handle is checked again.
//!
//! [`read_text`] reads a text file through [`open_input`] with a size cap ([`TextKind`]):
//! the size from the metadata is checked first, and the read itself is bounded by `take()`,
//! so that an endless input stops at the cap. A UTF-8 byte-order mark at the start is
//! dropped (editors on Windows write one; YAML, CSV and TUM have no use for it).

use crate::IoError;
use std::fs::{File, Metadata};
use std::io::Read;
use std::path::Path;

/// `O_NONBLOCK` of `<fcntl.h>`: open() of a FIFO without a writer returns at once instead
/// of waiting for one. Linux's value (`0o4000`, asm-generic/fcntl.h); the BSDs and macOS
/// use `0x0004` (sys/fcntl.h). It changes nothing for the regular files we then read.
#[cfg(target_os = "linux")]
const O_NONBLOCK: i32 = 0o4000;
/// `O_NONBLOCK` of `<fcntl.h>` on macOS and the BSDs (sys/fcntl.h).
#[cfg(all(unix, not(target_os = "linux")))]
const O_NONBLOCK: i32 = 0x0004;

/// Cap of a configuration file (camera, robot, tag map, world YAML): 4 MiB. The largest
/// real one (a tag map of a few thousand tags) is well under 1 MiB; the cap keeps a wrong
/// file (a video, `/dev/zero` through a link) from being parsed as YAML.
pub const MAX_CONFIG_BYTES: u64 = 4 << 20;
/// Cap of a table (odometry CSV, TUM trajectory, times.csv): 256 MiB, about 6 million
/// lines of odometry (17 hours at 100 Hz), within what the readers can hold in memory.
pub const MAX_TABLE_BYTES: u64 = 256 << 20;
/// Environment variable that raises (or lowers) the cap of configuration files, in MiB.
pub const MAX_CONFIG_ENV: &str = "TAGNAV_MAX_CONFIG_MIB";
/// Environment variable that raises (or lowers) the cap of tables, in MiB.
pub const MAX_TABLE_ENV: &str = "TAGNAV_MAX_TABLE_MIB";
/// How to raise the cap of configuration files, for the message.
const RAISE_CONFIG: &str = "set TAGNAV_MAX_CONFIG_MIB to a size in MiB to raise it";
/// How to raise the cap of tables, for the message.
const RAISE_TABLE: &str = "set TAGNAV_MAX_TABLE_MIB to a size in MiB to raise it";

/// The UTF-8 encoding of U+FEFF, the byte-order mark.
const UTF8_BOM: &str = "\u{feff}";

/// What kind of text file is read: it sets the size cap.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TextKind {
    /// A YAML configuration file: [`MAX_CONFIG_BYTES`], or [`MAX_CONFIG_ENV`].
    Config,
    /// A CSV or TUM table: [`MAX_TABLE_BYTES`], or [`MAX_TABLE_ENV`].
    Table,
}

impl TextKind {
    /// The cap in bytes and how to raise it (for the message).
    pub fn limit(self) -> (u64, &'static str) {
        let (default, env, raise) = match self {
            TextKind::Config => (MAX_CONFIG_BYTES, MAX_CONFIG_ENV, RAISE_CONFIG),
            TextKind::Table => (MAX_TABLE_BYTES, MAX_TABLE_ENV, RAISE_TABLE),
        };
        let from_env = std::env::var(env)
            .ok()
            .and_then(|v| v.trim().parse::<u64>().ok())
            .filter(|&mib| mib > 0)
            .map(|mib| mib.saturating_mul(1 << 20));
        (from_env.unwrap_or(default), raise)
    }
}

/// What a non-regular file is, for messages ("a directory", "a named pipe (FIFO)", ...).
pub fn file_type_name(meta: &Metadata) -> &'static str {
    let t = meta.file_type();
    if t.is_dir() {
        return "a directory";
    }
    if t.is_symlink() {
        return "a symbolic link";
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a named pipe (FIFO)";
        }
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if t.is_file() {
        "a regular file"
    } else {
        "not a regular file"
    }
}

/// The system's reason of an I/O error without the trailing `(os error N)`:
/// "No such file or directory", "Too many levels of symbolic links".
pub fn os_reason(e: &std::io::Error) -> String {
    let s = e.to_string();
    match (e.raw_os_error(), s.rfind(" (os error ")) {
        (Some(_), Some(k)) => s[..k].to_string(),
        _ => s,
    }
}

fn read_error(path: &Path, source: std::io::Error) -> IoError {
    IoError::Read {
        file: path.to_path_buf(),
        source,
    }
}

fn not_regular(path: &Path, meta: &Metadata) -> IoError {
    IoError::NotRegularFile {
        file: path.to_path_buf(),
        kind: file_type_name(meta),
    }
}

/// Opens an input file for reading: regular files only (symlinks to them are fine), never
/// blocking (see the module docs). Returns the file and its size.
pub fn open_input(path: &Path) -> Result<(File, u64), IoError> {
    let meta = std::fs::metadata(path).map_err(|e| read_error(path, e))?;
    if !meta.is_file() {
        return Err(not_regular(path, &meta));
    }
    let mut options = std::fs::OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(O_NONBLOCK);
    }
    let file = options.open(path).map_err(|e| read_error(path, e))?;
    let meta = file.metadata().map_err(|e| read_error(path, e))?;
    if !meta.is_file() {
        return Err(not_regular(path, &meta));
    }
    Ok((file, meta.len()))
}

/// Reads a whole input file as bytes, at most `cap` of them (`raise` says how to raise
/// the cap, for the message).
pub fn read_bytes(path: &Path, cap: u64, raise: &'static str) -> Result<Vec<u8>, IoError> {
    let too_large = || IoError::FileTooLarge {
        file: path.to_path_buf(),
        limit_bytes: cap,
        raise,
    };
    let (file, len) = open_input(path)?;
    if len > cap {
        return Err(too_large());
    }
    let mut bytes = Vec::with_capacity(len as usize);
    // One byte past the cap tells a file that grew (or never ends) from one at the cap.
    file.take(cap.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| read_error(path, e))?;
    if bytes.len() as u64 > cap {
        return Err(too_large());
    }
    Ok(bytes)
}

/// Reads a text file (UTF-8) of the given kind: regular files only, capped, the
/// byte-order mark dropped.
pub fn read_text(path: &Path, kind: TextKind) -> Result<String, IoError> {
    let (cap, raise) = kind.limit();
    let bytes = read_bytes(path, cap, raise)?;
    let mut text = String::from_utf8(bytes).map_err(|e| IoError::NotUtf8 {
        file: path.to_path_buf(),
        offset: e.utf8_error().valid_up_to(),
    })?;
    if text.starts_with(UTF8_BOM) {
        text.drain(..UTF8_BOM.len());
    }
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn temp_dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("tagnav-io-file-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn refuses_directories_devices_and_fifos_without_blocking() {
        let d = temp_dir("kinds");
        let e = read_text(&d, TextKind::Config).unwrap_err();
        assert!(
            matches!(
                e,
                IoError::NotRegularFile {
                    kind: "a directory",
                    ..
                }
            ),
            "{e}"
        );
        assert!(!e.to_string().contains("os error"), "{e}");
        let e = read_text(Path::new("/dev/zero"), TextKind::Config).unwrap_err();
        assert!(
            matches!(
                e,
                IoError::NotRegularFile {
                    kind: "a character device",
                    ..
                }
            ),
            "{e}"
        );
        let fifo = d.join("pipe");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        if made.map(|s| s.success()).unwrap_or(false) {
            // No writer: a blocking open would wait forever.
            let e = read_text(&fifo, TextKind::Table).unwrap_err();
            assert!(
                matches!(
                    e,
                    IoError::NotRegularFile {
                        kind: "a named pipe (FIFO)",
                        ..
                    }
                ),
                "{e}"
            );
        }
        // A missing file and a symlink loop keep the system's own reason.
        let e = read_text(&d.join("missing.yaml"), TextKind::Config).unwrap_err();
        assert!(matches!(e, IoError::Read { .. }), "{e}");
        #[cfg(unix)]
        {
            let a = d.join("loop_a");
            let b = d.join("loop_b");
            std::os::unix::fs::symlink(&b, &a).unwrap();
            std::os::unix::fs::symlink(&a, &b).unwrap();
            let e = read_text(&a, TextKind::Config).unwrap_err();
            assert!(e.to_string().contains("symbolic links"), "{e}");
        }
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn caps_the_size_and_follows_symlinks_to_regular_files() {
        let d = temp_dir("cap");
        let big = d.join("big.yaml");
        std::fs::write(&big, vec![b'#'; (MAX_CONFIG_BYTES + 1) as usize]).unwrap();
        let e = read_text(&big, TextKind::Config).unwrap_err();
        assert!(
            matches!(
                e,
                IoError::FileTooLarge {
                    limit_bytes: MAX_CONFIG_BYTES,
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains(MAX_CONFIG_ENV), "{e}");
        // the same file is a fine table
        assert_eq!(
            read_text(&big, TextKind::Table).unwrap().len() as u64,
            MAX_CONFIG_BYTES + 1
        );
        #[cfg(unix)]
        {
            let link = d.join("link.yaml");
            std::fs::write(d.join("small.yaml"), "a: 1\n").unwrap();
            std::os::unix::fs::symlink(d.join("small.yaml"), &link).unwrap();
            assert_eq!(read_text(&link, TextKind::Config).unwrap(), "a: 1\n");
        }
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn drops_the_byte_order_mark_and_names_bad_utf8() {
        let d = temp_dir("bom");
        let p = d.join("a.csv");
        std::fs::write(&p, "\u{feff}# t,x\n1,2\n").unwrap();
        assert_eq!(read_text(&p, TextKind::Table).unwrap(), "# t,x\n1,2\n");
        std::fs::write(&p, b"ok\n\xff\xfe").unwrap();
        let e = read_text(&p, TextKind::Table).unwrap_err();
        assert!(matches!(e, IoError::NotUtf8 { offset: 3, .. }), "{e}");
        std::fs::remove_dir_all(&d).unwrap();
    }
}
