//! The timed fuzz runner:
//!
//! ```text
//! fuzz TARGET|all --seconds N [--seed S] [--max-rss-mb M] [--hang-seconds H]
//! fuzz seed-corpus        (re)write the seeds of every target into corpus/<target>/
//! fuzz list
//! ```
//!
//! `all` splits N seconds evenly across the targets. The committed corpus is run unmutated
//! first, then mutated cases until the time is spent. A panic or a broken property writes
//! the input to `corpus/<target>/crash-<hash>`; a case running past H seconds (default 10)
//! to `hang-<hash>`, the process's resident memory past M MB (default 1024) to
//! `oom-<hash>`; each ends the run with status 1.

use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tagnav_fuzz::{campaign, crash_name, load_corpus, run_case, seeds, Budget, Target, TARGETS};

/// A case slower than this is a hang (s): the slowest seed case takes milliseconds.
const DEFAULT_HANG_SECONDS: u64 = 10;
/// Resident memory (MB) past which the run stops: the readers cap their inputs far lower.
const DEFAULT_MAX_RSS_MB: u64 = 1024;
/// How often the watchdog looks (ms).
const WATCH_MS: u64 = 100;

struct Args {
    target: String,
    seconds: f64,
    seed: u64,
    hang: Duration,
    max_rss_mb: u64,
}

fn parse_args() -> Result<Args, String> {
    let mut it = std::env::args().skip(1);
    let target = it
        .next()
        .ok_or("usage: fuzz TARGET|all|list|seed-corpus --seconds N [--seed S]")?;
    let mut a = Args {
        target,
        seconds: 10.0,
        seed: 1,
        hang: Duration::from_secs(DEFAULT_HANG_SECONDS),
        max_rss_mb: DEFAULT_MAX_RSS_MB,
    };
    while let Some(flag) = it.next() {
        let value = it.next().ok_or(format!("{flag} needs a value"))?;
        let bad = |e: &dyn std::fmt::Display| format!("{flag} {value:?}: {e}");
        match flag.as_str() {
            "--seconds" => {
                a.seconds = value.parse().map_err(|e| bad(&e))?;
                if !(a.seconds.is_finite() && a.seconds >= 0.0 && a.seconds <= 1e7) {
                    return Err(format!("--seconds {value}: must be in [0, 1e7]"));
                }
            }
            "--seed" => a.seed = value.parse().map_err(|e| bad(&e))?,
            "--hang-seconds" => a.hang = Duration::from_secs(value.parse().map_err(|e| bad(&e))?),
            "--max-rss-mb" => a.max_rss_mb = value.parse().map_err(|e| bad(&e))?,
            _ => return Err(format!("unknown option {flag}")),
        }
    }
    Ok(a)
}

/// Resident memory of this process (MB), from `/proc/self/statm` (pages of 4 KiB).
fn rss_mb() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/statm").ok()?;
    let pages: u64 = s.split_whitespace().nth(1)?.parse().ok()?;
    Some(pages * 4 / 1024)
}

fn save(target: &str, kind: &str, input: &[u8]) -> String {
    let dir = seeds::corpus_dir(target);
    let path = dir.join(crash_name(kind, input));
    let r = std::fs::create_dir_all(&dir).and_then(|_| std::fs::write(&path, input));
    match r {
        Ok(()) => path.display().to_string(),
        Err(e) => format!("(could not write {}: {e})", path.display()),
    }
}

/// The case in flight, for the watchdog: its input and start (ms since the run began;
/// `u64::MAX` between cases).
struct InFlight {
    input: Mutex<Vec<u8>>,
    started_ms: AtomicU64,
    /// Set when the target's run is over: its watchdog ends.
    done: AtomicBool,
}

fn watchdog(target: &'static str, flight: Arc<InFlight>, t0: Instant, hang: Duration, max_mb: u64) {
    std::thread::spawn(move || loop {
        std::thread::sleep(Duration::from_millis(WATCH_MS));
        if flight.done.load(Ordering::SeqCst) {
            return;
        }
        let started = flight.started_ms.load(Ordering::SeqCst);
        let now = t0.elapsed().as_millis() as u64;
        let kind = if started != u64::MAX && now.saturating_sub(started) > hang.as_millis() as u64 {
            Some(("hang", format!("a case ran past {} s", hang.as_secs())))
        } else {
            match rss_mb() {
                Some(mb) if mb > max_mb => {
                    Some(("oom", format!("resident memory {mb} MB > {max_mb} MB")))
                }
                _ => None,
            }
        };
        if let Some((kind, why)) = kind {
            let input = flight.input.lock().map(|i| i.clone()).unwrap_or_default();
            eprintln!(
                "{target}: {why}; input saved as {}",
                save(target, kind, &input)
            );
            std::process::exit(1);
        }
    });
}

fn run_target(t: &'static Target, a: &Args, seconds: f64) -> Result<(), String> {
    let corpus = load_corpus(t.name).map_err(|e| format!("{}: corpus: {e}", t.name))?;
    for (name, bytes) in &corpus {
        if let Err(f) = run_case(t, bytes) {
            return Err(format!("{}: corpus file {name} fails: {f}", t.name));
        }
    }
    let inputs: Vec<Vec<u8>> = corpus.into_iter().map(|(_, b)| b).collect();
    let t0 = Instant::now();
    let flight = Arc::new(InFlight {
        input: Mutex::new(Vec::new()),
        started_ms: AtomicU64::new(u64::MAX),
        done: AtomicBool::new(false),
    });
    watchdog(t.name, flight.clone(), t0, a.hang, a.max_rss_mb);
    let until = Budget::Until(t0 + Duration::from_secs_f64(seconds));
    let before = |input: &[u8]| {
        if let Ok(mut i) = flight.input.lock() {
            i.clear();
            i.extend_from_slice(input);
        }
        flight
            .started_ms
            .store(t0.elapsed().as_millis() as u64, Ordering::SeqCst);
    };
    let seed = a.seed ^ tagnav_fuzz::mutate::fnv1a(t.name.as_bytes());
    let r = campaign(t, &inputs, seed, until, before);
    flight.started_ms.store(u64::MAX, Ordering::SeqCst);
    flight.done.store(true, Ordering::SeqCst);
    let (stats, crash) = match r {
        Ok(s) => (s, None),
        Err((s, c)) => (s, Some(c)),
    };
    let secs = stats.elapsed.as_secs_f64();
    println!(
        "{:<13} {:>8.1} s {:>10} cases {:>9.0} cases/s  accepted {:>5.1} %  slowest {:.1} ms  corpus {}  rss {} MB",
        t.name,
        secs,
        stats.cases,
        stats.cases as f64 / secs.max(1e-9),
        100.0 * stats.accepted as f64 / (stats.cases.max(1) as f64),
        stats.slowest.as_secs_f64() * 1e3,
        inputs.len(),
        rss_mb().unwrap_or(0),
    );
    if let Some(c) = crash {
        return Err(format!(
            "{}: {} (input saved as {})",
            t.name,
            c.failure,
            save(t.name, "crash", &c.input)
        ));
    }
    Ok(())
}

fn seed_corpus() -> Result<(), String> {
    for t in TARGETS {
        let dir = seeds::corpus_dir(t.name);
        std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        for (name, bytes) in seeds::seeds(t.name)? {
            let path = dir.join(&name);
            std::fs::write(&path, &bytes).map_err(|e| format!("{}: {e}", path.display()))?;
            println!("{} ({} bytes)", path.display(), bytes.len());
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    let a = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("fuzz: {e}");
            return ExitCode::from(2);
        }
    };
    let r = match a.target.as_str() {
        "list" => {
            TARGETS.iter().for_each(|t| println!("{}", t.name));
            Ok(())
        }
        "seed-corpus" => seed_corpus(),
        "all" => {
            let share = a.seconds / TARGETS.len() as f64;
            TARGETS.iter().try_for_each(|t| run_target(t, &a, share))
        }
        name => match tagnav_fuzz::targets::target(name) {
            Some(t) => run_target(t, &a, a.seconds),
            None => Err(format!("no target {name:?} (fuzz list)")),
        },
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("fuzz: {e}");
            ExitCode::from(1)
        }
    }
}
