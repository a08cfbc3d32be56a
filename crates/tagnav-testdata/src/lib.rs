//! # tagnav-testdata
//!
//! Dev-only helper of the workspace's tests and benches (a dev-dependency, never published):
//! it finds the project's shared test data, the `shared/data` folder that sits beside the
//! repository (`../shared/data` from the repository root).
//!
//! Where it looks, in order:
//! 1. the folder named by the `TAGNAV_SHARED_DATA` environment variable, if set;
//! 2. the first `shared/data` folder in the crate's directory or one of its ancestors.
//!
//! Tests call [`shared_data`] (or [`shared_path`] for one file or folder in it). When the
//! data is absent the test **fails** with a message that names the places looked in and how
//! to get the data, because CI has the data and a silently skipped test proves nothing.
//! `TAGNAV_SKIP_SHARED=1` turns that failure into a printed `SKIP` line and `None`, for a
//! checkout without the data. Benches, which have synthetic fallbacks, use
//! [`find_shared_data`], which never fails.
// A failing test is a panic: this crate exists to make tests fail with a clear message.
#![allow(clippy::panic)]

use std::path::{Path, PathBuf};

/// Environment variable naming the shared data folder explicitly.
pub const DATA_ENV: &str = "TAGNAV_SHARED_DATA";
/// Environment variable that, set to `1`, makes tests skip instead of fail without the data.
pub const SKIP_ENV: &str = "TAGNAV_SKIP_SHARED";

/// How to get the data, for the failure message.
const HOW_TO_GET: &str = "check out the project's `shared` folder next to the repository \
(so that `../shared/data` exists from the repository root), or set TAGNAV_SHARED_DATA to \
its `data` folder; set TAGNAV_SKIP_SHARED=1 to skip the tests that need it instead";

/// The shared data folder, or `None` when it is absent (no message, no failure).
/// `start` is where the upward search begins: pass `env!("CARGO_MANIFEST_DIR")`.
pub fn find_shared_data(start: &str) -> Option<PathBuf> {
    if let Some(p) = std::env::var_os(DATA_ENV) {
        let p = PathBuf::from(p);
        return p.is_dir().then_some(p);
    }
    Path::new(start)
        .ancestors()
        .map(|a| a.join("shared").join("data"))
        .find(|p| p.is_dir())
}

/// True when `TAGNAV_SKIP_SHARED=1` is set.
pub fn skip_requested() -> bool {
    std::env::var(SKIP_ENV).is_ok_and(|v| v == "1")
}

/// Where [`find_shared_data`] looked, for messages.
fn looked_in(start: &str) -> String {
    match std::env::var_os(DATA_ENV) {
        Some(p) => format!("{DATA_ENV}={}", Path::new(&p).display()),
        None => format!("`shared/data` in {start} and its ancestors"),
    }
}

/// Fails the calling test with a message naming `what` and how to get it, or, with
/// `TAGNAV_SKIP_SHARED=1`, prints that the test skips.
fn absent(what: &str) {
    if skip_requested() {
        println!("SKIP (TAGNAV_SKIP_SHARED=1): {what} not found");
        return;
    }
    panic!("shared test data missing: {what} not found; {HOW_TO_GET}");
}

/// The shared data folder for a test that needs it. Absent: the test fails with a message
/// naming where it looked and how to get the data, unless `TAGNAV_SKIP_SHARED=1` is set,
/// in which case this prints that the test skips and returns `None` (the test returns).
pub fn shared_data(start: &str) -> Option<PathBuf> {
    let found = find_shared_data(start);
    if found.is_none() {
        absent(&looked_in(start));
    }
    found
}

/// A file or folder `relative` to the shared data folder, as [`shared_data`]: the test
/// fails when it is absent (naming the full path) unless `TAGNAV_SKIP_SHARED=1` is set.
pub fn shared_path(start: &str, relative: &str) -> Option<PathBuf> {
    let path = shared_data(start)?.join(relative);
    if path.exists() {
        return Some(path);
    }
    absent(&path.display().to_string());
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_data_from_an_ancestor_or_says_where_it_looked() {
        let dir = std::env::temp_dir().join(format!("tagnav-testdata-{}", std::process::id()));
        let deep = dir.join("a").join("b");
        std::fs::create_dir_all(&deep).unwrap_or_else(|e| panic!("{e}"));
        std::fs::create_dir_all(dir.join("shared").join("data")).unwrap_or_else(|e| panic!("{e}"));
        if std::env::var_os(DATA_ENV).is_none() {
            let start = deep.to_string_lossy().to_string();
            assert_eq!(
                find_shared_data(&start),
                Some(dir.join("shared").join("data"))
            );
            assert!(looked_in(&start).contains(&start));
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
