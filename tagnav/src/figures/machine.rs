//! The machine a table was measured on: CPU model and core count (`/proc/cpuinfo`), the
//! operating system (`/etc/os-release`, kernel release), the build's vector paths, and the
//! UTC date.
//!
//! The date comes from the system clock as days since 1970-01-01, turned into a
//! proleptic Gregorian date by counting 400-year eras (146 097 days each):
//!
//! ```text
//! z = days + 719468            (days since 0000-03-01)
//! era = z div 146097, doe = z - 146097 era
//! yoe = (doe - doe/1460 + doe/36524 - doe/146096) / 365
//! doy = doe - (365 yoe + yoe/4 - yoe/100), mp = (5 doy + 2) / 153
//! day = doy - (153 mp + 2)/5 + 1, month = mp + 3 (mp < 10) else mp - 9
//! year = yoe + 400 era (+1 when month <= 2)
//! ```

use std::time::{SystemTime, UNIX_EPOCH};

/// Where the table was measured.
#[derive(Debug, Clone, PartialEq)]
pub struct Machine {
    /// CPU model name (`model name` in `/proc/cpuinfo`), or `unknown CPU`.
    pub cpu: String,
    /// Logical cores (`processor` lines in `/proc/cpuinfo`, else what the OS reports).
    pub cores: usize,
    /// Operating system and kernel, e.g. `Debian GNU/Linux 12 (bookworm), Linux 6.1.0`.
    pub os: String,
    /// Which code paths ran: an AVX2 build, or a portable one with or without its
    /// run-time x86-64-v3 paths.
    pub build: &'static str,
    /// UTC date, `YYYY-MM-DD`.
    pub date: String,
}

impl Machine {
    /// This machine, now.
    pub fn current() -> Machine {
        let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
        let (cpu, cores) = parse_cpuinfo(&cpuinfo);
        let cores = if cores > 0 {
            cores
        } else {
            std::thread::available_parallelism().map_or(1, |n| n.get())
        };
        let secs = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        let (y, m, d) = civil_from_days((secs / 86_400) as i64);
        Machine {
            cpu: cpu.unwrap_or_else(|| "unknown CPU".to_string()),
            cores,
            os: os_name(),
            build: build_name(),
            date: format!("{y:04}-{m:02}-{d:02}"),
        }
    }

    /// The header line above the table.
    pub fn header(&self) -> String {
        format!(
            "Measured {} UTC on {} ({} cores), {}; {}.",
            self.date, self.cpu, self.cores, self.os, self.build
        )
    }
}

/// The CPU model and the number of `processor` entries of a `/proc/cpuinfo` text.
fn parse_cpuinfo(text: &str) -> (Option<String>, usize) {
    let mut model = None;
    let mut cores = 0;
    for line in text.lines() {
        let Some((key, value)) = line.split_once(':') else {
            continue;
        };
        match key.trim() {
            "processor" => cores += 1,
            "model name" if model.is_none() => model = Some(value.trim().to_string()),
            _ => {}
        }
    }
    (model, cores)
}

/// `PRETTY_NAME` of `/etc/os-release` and the kernel release, else the OS family name.
fn os_name() -> String {
    let pretty = std::fs::read_to_string("/etc/os-release")
        .ok()
        .and_then(|t| {
            t.lines().find_map(|l| {
                l.strip_prefix("PRETTY_NAME=")
                    .map(|v| v.trim_matches('"').to_string())
            })
        });
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease")
        .ok()
        .map(|k| k.trim().to_string());
    match (pretty, kernel) {
        (Some(p), Some(k)) => format!("{p}, {} {k}", kernel_name()),
        (Some(p), None) => p,
        (None, Some(k)) => format!("{} {k}", kernel_name()),
        (None, None) => std::env::consts::OS.to_string(),
    }
}

/// `Linux` on Linux, else the OS family name.
fn kernel_name() -> &'static str {
    if cfg!(target_os = "linux") {
        "Linux"
    } else {
        std::env::consts::OS
    }
}

/// The code paths that run: a whole build for AVX2 (`RUSTFLAGS="-C target-cpu=..."`), or
/// the portable build with its x86-64-v3 one-thread paths picked at run time, or without.
pub fn build_name() -> &'static str {
    if cfg!(target_feature = "avx2") {
        "AVX2 build"
    } else if tagnav_core::simd::fast_path_active() {
        "portable build, x86-64-v3 paths"
    } else {
        "portable build, baseline paths"
    }
}

/// (year, month, day) of a count of days since 1970-01-01 (see the module docs).
fn civil_from_days(days: i64) -> (i64, u32, u32) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let month = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let year = yoe + era * 400 + i64::from(month <= 2);
    (year, month, day)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(59), (1970, 3, 1));
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
        assert_eq!(civil_from_days(20_818), (2026, 12, 31));
        assert_eq!(civil_from_days(-1), (1969, 12, 31));
    }

    #[test]
    fn cpuinfo() {
        let text = "processor\t: 0\nmodel name\t: Test CPU @ 2.0GHz\n\nprocessor\t: 1\nmodel name\t: Test CPU @ 2.0GHz\n";
        assert_eq!(
            parse_cpuinfo(text),
            (Some("Test CPU @ 2.0GHz".to_string()), 2)
        );
        assert_eq!(parse_cpuinfo(""), (None, 0));
    }
}
