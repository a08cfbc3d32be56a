//! Value parsers of the command-line options: numbers are checked where clap parses them,
//! and the message names the allowed range ("--t-max-diff: -1 is not in 0..=1000000 s").
//!
//! Numeric options take `allow_negative_numbers`, so that `--duration -1` reaches the
//! parser and gets the range in the message instead of clap's "unexpected argument".
//! Counts and durations that would hold the machine's memory are bounded; the bound can
//! be raised by an environment variable, which the message names.

/// A parser of `f64` in `lo..=hi` (finite), `unit` in the message.
pub fn f64_in(
    lo: f64,
    hi: f64,
    unit: &'static str,
) -> impl Fn(&str) -> Result<f64, String> + Clone + Send + Sync + 'static {
    move |s: &str| {
        let v: f64 = s
            .trim()
            .parse()
            .map_err(|_| format!("{s:?} is not a number (allowed: {lo}..={hi}{unit})"))?;
        if !v.is_finite() || v < lo || v > hi {
            return Err(format!("{s} is not in {lo}..={hi}{unit}"));
        }
        Ok(v)
    }
}

/// A parser of `f32` in `lo..=hi` (finite).
pub fn f32_in(
    lo: f32,
    hi: f32,
    unit: &'static str,
) -> impl Fn(&str) -> Result<f32, String> + Clone + Send + Sync + 'static {
    let p = f64_in(f64::from(lo), f64::from(hi), unit);
    move |s: &str| p(s).map(|v| v as f32)
}

/// A parser of an integer count in `lo..=hi`; `raise` (may be empty) says how to raise
/// the upper bound.
pub fn count_in(
    lo: usize,
    hi: usize,
    raise: &'static str,
) -> impl Fn(&str) -> Result<usize, String> + Clone + Send + Sync + 'static {
    move |s: &str| {
        let v: usize = s
            .trim()
            .parse()
            .map_err(|_| format!("{s:?} is not a whole number (allowed: {lo}..={hi})"))?;
        if v < lo || v > hi {
            return Err(format!("{s} is not in {lo}..={hi}{raise}"));
        }
        Ok(v)
    }
}

/// A strict boolean: `1/true/yes/on` or `0/false/no/off`, any case.
pub fn strict_bool(s: &str) -> Result<bool, String> {
    match s.trim().to_ascii_lowercase().as_str() {
        "1" | "true" | "yes" | "on" => Ok(true),
        "0" | "false" | "no" | "off" => Ok(false),
        _ => Err(format!(
            "{s:?} is not a boolean (1, true, yes, on or 0, false, no, off)"
        )),
    }
}

/// A bound that an environment variable may raise (a whole number; other values are
/// ignored).
pub fn bound_from_env(env: &str, default: f64) -> f64 {
    std::env::var(env)
        .ok()
        .and_then(|v| v.trim().parse::<f64>().ok())
        .filter(|v| v.is_finite() && *v > 0.0)
        .unwrap_or(default)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_are_checked_and_named() {
        let p = f64_in(0.0, 10.0, " s");
        assert_eq!(p("2.5"), Ok(2.5));
        assert_eq!(p("-1").unwrap_err(), "-1 is not in 0..=10 s");
        assert!(p("NaN").unwrap_err().contains("0..=10 s"));
        assert!(p("inf").is_err());
        assert!(p("two").unwrap_err().contains("not a number"));
        let c = count_in(1, 5, " (raise it with X)");
        assert_eq!(c("3"), Ok(3));
        assert_eq!(c("0").unwrap_err(), "0 is not in 1..=5 (raise it with X)");
        assert!(c("-1").is_err());
        assert_eq!(strict_bool("Off"), Ok(false));
        assert_eq!(strict_bool("1"), Ok(true));
        assert!(strict_bool("maybe").unwrap_err().contains("not a boolean"));
    }
}
