//! The CSV dialect of tagnav's text files: a header line naming the columns, fields split
//! at commas and trimmed, blank lines and lines starting with `#` skipped.

/// Data lines of a CSV text: `(1-based line number, fields)`, comments and blanks skipped.
pub(crate) fn csv_lines(text: &str) -> impl Iterator<Item = (usize, Vec<&str>)> {
    text.lines().enumerate().filter_map(|(i, l)| {
        let l = l.trim();
        (!l.is_empty() && !l.starts_with('#'))
            .then(|| (i + 1, l.split(',').map(str::trim).collect()))
    })
}
