//! The one way the commands write to stdout: errors are returned, never a panic.
//!
//! `println!` panics ("failed printing to stdout", status 101) when stdout is a closed pipe
//! (`tagnav eval ... | head -c1`) or a full disk (`> /dev/full`). Every command prints
//! through [`outln!`]/[`out!`] (one line or text) or a [`Console`] (many lines, buffered),
//! whose errors are [`StdoutError`]s; `main` ends the program on one: quietly with
//! [`BROKEN_PIPE_STATUS`] when the reader went away, with a message and status 1 otherwise.

use std::fmt;
use std::io::{self, BufWriter, StdoutLock, Write};

/// Exit status when stdout's reader has gone away: 128 + SIGPIPE (13), what a shell
/// reports for a C tool killed by the signal, so `set -o pipefail` scripts see the same.
pub const BROKEN_PIPE_STATUS: u8 = 141;

/// Writing to stdout failed (closed pipe, full disk, ...).
#[derive(Debug)]
pub struct StdoutError(pub io::Error);

impl fmt::Display for StdoutError {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(
            f,
            "cannot write to stdout: {}",
            tagnav_io::file::os_reason(&self.0)
        )
    }
}

impl std::error::Error for StdoutError {}

impl StdoutError {
    /// True when the reader of stdout has gone away (a closed pipe).
    pub fn is_broken_pipe(&self) -> bool {
        self.0.kind() == io::ErrorKind::BrokenPipe
    }

    /// The stdout error in an error chain, if any: directly, or wrapped in the
    /// `io::Error` a [`Console`] returns.
    pub fn find(e: &anyhow::Error) -> Option<&StdoutError> {
        e.chain().find_map(|c| {
            c.downcast_ref::<StdoutError>().or_else(|| {
                c.downcast_ref::<io::Error>()
                    .and_then(|io| io.get_ref())
                    .and_then(|inner| inner.downcast_ref::<StdoutError>())
            })
        })
    }
}

/// Wraps an error of stdout so that `main` knows it for one (kind kept).
fn wrap(e: io::Error) -> io::Error {
    io::Error::new(e.kind(), StdoutError(e))
}

/// Writes formatted text to stdout and flushes it; the error is a [`StdoutError`].
pub fn print(args: fmt::Arguments) -> Result<(), StdoutError> {
    let mut lock = io::stdout().lock();
    lock.write_fmt(args)
        .and_then(|()| lock.flush())
        .map_err(StdoutError)
}

/// `println!` that returns `Result<(), StdoutError>` instead of panicking.
macro_rules! outln {
    () => {
        $crate::cli::out::print(format_args!("\n"))
    };
    ($($arg:tt)*) => {
        $crate::cli::out::print(format_args!("{}\n", format_args!($($arg)*)))
    };
}

/// `print!` that returns `Result<(), StdoutError>` instead of panicking.
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::cli::out::print(format_args!($($arg)*))
    };
}

pub(crate) use {out, outln};

/// Buffered, locked stdout for commands that print many lines (`detect`, `pose`,
/// `locate`); every error it returns carries a [`StdoutError`].
pub struct Console {
    inner: BufWriter<StdoutLock<'static>>,
}

impl Console {
    /// Locks stdout for this command.
    pub fn new() -> Console {
        Console {
            inner: BufWriter::new(io::stdout().lock()),
        }
    }
}

impl Default for Console {
    fn default() -> Self {
        Console::new()
    }
}

impl Write for Console {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.inner.write(buf).map_err(wrap)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush().map_err(wrap)
    }
}
