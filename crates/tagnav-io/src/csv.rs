//! The CSV dialect of tagnav's text files: a header line naming the columns, fields split
//! at commas and trimmed, blank lines and lines starting with `#` skipped; and the bounds
//! of the numbers in CSV and TUM files.
//!
//! Numbers must be finite and within a bound of their kind: a value past it is a wrong
//! file or a wrong unit (a position of 1e308 m overflows every sum of squares to infinity
//! and stalls the alignment), never a robot's data.

/// Largest magnitude of a stamp (s): 1e11 s is over 3000 years of Unix time.
pub const MAX_ABS_STAMP_S: f64 = 1e11;
/// Largest magnitude of a position (m) or a quaternion component: 1000 km, far past any
/// map a robot drives in, and small enough that sums of squares of a whole run stay exact
/// enough and finite.
pub const MAX_ABS_POSITION_M: f64 = 1e6;
/// Largest magnitude of an angle (rad) or of a speed (m/s, rad/s) in odometry.
pub const MAX_ABS_RATE: f64 = 1e6;
/// Largest magnitude of a cumulative encoder count: 2^53, the largest integer an `f64`
/// holds exactly, so that tick differences stay exact.
pub const MAX_ABS_TICKS: i64 = 1 << 53;

/// Data lines of a CSV text: `(1-based line number, fields)`, comments and blanks skipped
/// (a byte-order mark at the start too).
pub(crate) fn csv_lines(text: &str) -> impl Iterator<Item = (usize, Vec<&str>)> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    text.lines().enumerate().filter_map(|(i, l)| {
        let l = l.trim();
        (!l.is_empty() && !l.starts_with('#'))
            .then(|| (i + 1, l.split(',').map(str::trim).collect()))
    })
}

/// Parses field `name` = `text` as a finite number of magnitude at most `bound`; the
/// message (without file and line) says what is wrong and the allowed range.
pub(crate) fn bounded_number(name: &str, text: &str, bound: f64) -> Result<f64, String> {
    let v: f64 = text
        .parse()
        .map_err(|_| format!("{name} = {text:?} is not a number"))?;
    if !v.is_finite() {
        return Err(format!("{name} = {text:?} is not finite"));
    }
    if v.abs() > bound {
        return Err(format!(
            "{name} = {text:?} is outside the range -{bound:e}..={bound:e} (a wrong file or unit?)"
        ));
    }
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_finite_and_bounded() {
        assert_eq!(bounded_number("x", "1.5", MAX_ABS_POSITION_M), Ok(1.5));
        let e = bounded_number("x", "1e308", MAX_ABS_POSITION_M).unwrap_err();
        assert!(e.contains("1e6"), "{e}");
        assert!(bounded_number("x", "nan", 1.0)
            .unwrap_err()
            .contains("finite"));
        assert!(bounded_number("x", "one", 1.0)
            .unwrap_err()
            .contains("not a number"));
    }

    #[test]
    fn the_byte_order_mark_is_not_part_of_the_header() {
        let lines: Vec<_> = csv_lines("\u{feff}t,v,w\n1,2,3\n").collect();
        assert_eq!(lines[0], (1, vec!["t", "v", "w"]));
    }
}
