//! Repeated timings summarised as median and range.
//!
//! A figure is measured `n` times; the table shows the median and, in brackets, the
//! smallest and largest of the `n` samples. Operations far shorter than the clock's
//! resolution are timed in batches: one sample is the wall time of `batch` calls divided
//! by `batch`.

use std::time::Instant;

/// Median and range of a set of samples (any unit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// Median sample (the mean of the two middle ones for an even count).
    pub median: f64,
    /// Smallest sample.
    pub min: f64,
    /// Largest sample.
    pub max: f64,
    /// Number of samples.
    pub n: usize,
}

impl Summary {
    /// The summary of `samples`; `None` for no samples or a non-finite one.
    pub fn of(samples: &[f64]) -> Option<Summary> {
        if samples.is_empty() || samples.iter().any(|s| !s.is_finite()) {
            return None;
        }
        let mut s = samples.to_vec();
        s.sort_by(f64::total_cmp);
        let n = s.len();
        let median = if n % 2 == 1 {
            s[n / 2]
        } else {
            0.5 * (s[n / 2 - 1] + s[n / 2])
        };
        Some(Summary {
            median,
            min: s[0],
            max: s[n - 1],
            n,
        })
    }

    /// Every value multiplied by `k` (unit change).
    pub fn scaled(self, k: f64) -> Summary {
        Summary {
            median: self.median * k,
            min: self.min * k,
            max: self.max * k,
            n: self.n,
        }
    }

    /// `median unit (min-max)` with `decimals` digits after the point (`2.10x (...)` for
    /// the unit `x`, a factor).
    pub fn cell(&self, unit: &str, decimals: usize) -> String {
        let sep = if unit == "x" { "" } else { " " };
        format!(
            "{:.d$}{sep}{unit} ({:.d$}-{:.d$})",
            self.median,
            self.min,
            self.max,
            d = decimals
        )
    }
}

/// Seconds per call of `f`: `samples` samples of `batch` calls each (after one untimed
/// call, which warms caches and buffers). Stops at the first error.
pub fn seconds_per_call<E>(
    samples: usize,
    batch: usize,
    mut f: impl FnMut() -> Result<(), E>,
) -> Result<Vec<f64>, E> {
    f()?;
    let batch = batch.max(1);
    let mut out = Vec::with_capacity(samples);
    for _ in 0..samples.max(1) {
        let t = Instant::now();
        for _ in 0..batch {
            f()?;
        }
        out.push(t.elapsed().as_secs_f64() / batch as f64);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_and_range() {
        let s = Summary::of(&[3.0, 1.0, 2.0]);
        assert_eq!(
            s,
            Some(Summary {
                median: 2.0,
                min: 1.0,
                max: 3.0,
                n: 3
            })
        );
        assert_eq!(Summary::of(&[1.0, 4.0]).map(|s| s.median), Some(2.5));
        assert_eq!(Summary::of(&[]), None);
        assert_eq!(Summary::of(&[1.0, f64::NAN]), None);
        let c = Summary::of(&[1.0, 2.0, 4.0]).map(|s| s.scaled(1e3).cell("ms", 1));
        assert_eq!(c.as_deref(), Some("2000.0 ms (1000.0-4000.0)"));
    }

    #[test]
    fn counts_calls() {
        let mut calls = 0;
        let v = seconds_per_call::<()>(3, 4, || {
            calls += 1;
            Ok(())
        });
        assert_eq!(v.map(|v| v.len()), Ok(3));
        assert_eq!(calls, 1 + 3 * 4);
    }
}
