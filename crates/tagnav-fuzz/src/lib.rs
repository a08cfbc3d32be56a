//! # tagnav-fuzz: fuzz harnesses in pure Rust (dev only)
//!
//! No libFuzzer (it builds C++): a seeded byte [`mutate::Mutator`] feeds each target of
//! [`targets::TARGETS`] cases made from its committed corpus (`corpus/<target>/`, the
//! repository's own valid files, see [`seeds`]), and the runner catches panics
//! (`catch_unwind`). Each target asserts "no panic, no hang, bounded memory" (an `Err` of
//! the reader is fine) and a cheap property of what it accepted (a config re-parses from
//! its own YAML, a CDR message re-encodes to the same bytes, a decoded image is within
//! its pixel limit).
//!
//! ```text
//! cargo test -p tagnav-fuzz                                   every target, bounded cases
//! cargo run --release -p tagnav-fuzz -- TARGET --seconds N [--seed S]
//! cargo run --release -p tagnav-fuzz -- all --seconds 60      the time split across targets
//! cargo run --release -p tagnav-fuzz -- seed-corpus           rewrite the seeds' files
//! ```
//!
//! A failing case is written to `corpus/<target>/crash-<fnv1a hex>` (hangs: `hang-*`,
//! memory: `oom-*`); committed, it is run unmutated by the smoke test, a regression test.

pub mod mutate;
pub mod seeds;
pub mod targets;

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::{Duration, Instant};
pub use targets::{Target, Verdict, Violation, TARGETS};

/// How a case failed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Failure {
    /// The reader panicked (the message).
    Panic(String),
    /// The reader returned something that breaks the target's property.
    Violation(String),
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Failure::Panic(m) => write!(f, "panic: {m}"),
            Failure::Violation(m) => write!(f, "violation: {m}"),
        }
    }
}

/// Runs one case, catching a panic.
pub fn run_case(target: &Target, bytes: &[u8]) -> Result<Verdict, Failure> {
    match catch_unwind(AssertUnwindSafe(|| (target.run)(bytes))) {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(Violation(m))) => Err(Failure::Violation(m)),
        Err(payload) => {
            let m = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "(no message)".to_string());
            Err(Failure::Panic(m))
        }
    }
}

/// The committed corpus of `target` (file name, bytes), sorted by name. An absent folder
/// is an empty corpus.
pub fn load_corpus(target: &str) -> std::io::Result<Vec<(String, Vec<u8>)>> {
    let dir = seeds::corpus_dir(target);
    let mut out = Vec::new();
    let entries = match std::fs::read_dir(&dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(out),
        Err(e) => return Err(e),
    };
    for entry in entries {
        let entry = entry?;
        if entry.file_type()?.is_file() {
            let name = entry.file_name().to_string_lossy().into_owned();
            out.push((name, std::fs::read(entry.path())?));
        }
    }
    out.sort();
    Ok(out)
}

/// Counts of a campaign.
#[derive(Debug, Clone, Default)]
pub struct Stats {
    /// Cases run.
    pub cases: u64,
    /// Cases the reader accepted.
    pub accepted: u64,
    /// Slowest case.
    pub slowest: Duration,
    /// Wall time.
    pub elapsed: Duration,
}

/// When a campaign stops.
#[derive(Debug, Clone, Copy)]
pub enum Budget {
    /// After this many mutated cases.
    Cases(u64),
    /// At this instant.
    Until(Instant),
}

/// A failing case.
#[derive(Debug, Clone)]
pub struct Crash {
    /// The input.
    pub input: Vec<u8>,
    /// What went wrong.
    pub failure: Failure,
}

/// Runs `target` on mutated cases of `corpus` (seeded by `seed`) until `budget` is spent
/// or a case fails. `before` is called with each input before it runs (the runner's
/// watchdog keeps it, to save it when the case hangs).
pub fn campaign(
    target: &Target,
    corpus: &[Vec<u8>],
    seed: u64,
    budget: Budget,
    mut before: impl FnMut(&[u8]),
) -> Result<Stats, (Stats, Crash)> {
    let start = Instant::now();
    let mut m = mutate::Mutator::new(seed, target.max_len);
    let mut stats = Stats::default();
    loop {
        match budget {
            Budget::Cases(n) if stats.cases >= n => break,
            Budget::Until(t) if Instant::now() >= t => break,
            _ => {}
        }
        let input = m.case(corpus, target.dictionary);
        before(&input);
        let t0 = Instant::now();
        let r = run_case(target, &input);
        stats.slowest = stats.slowest.max(t0.elapsed());
        stats.cases += 1;
        match r {
            Ok(Verdict::Accepted) => stats.accepted += 1,
            Ok(Verdict::Refused) => {}
            Err(failure) => {
                stats.elapsed = start.elapsed();
                return Err((stats, Crash { input, failure }));
            }
        }
    }
    stats.elapsed = start.elapsed();
    Ok(stats)
}

/// The file name a failing input is saved under: `<kind>-<fnv1a of the bytes, hex>`.
pub fn crash_name(kind: &str, input: &[u8]) -> String {
    format!("{kind}-{:016x}", mutate::fnv1a(input))
}
