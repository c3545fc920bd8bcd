//! The CSV format of INTERFACE.md ("Measured data"): a header row naming `time` (s),
//! `length`, `force` and optionally `stim` (0/1), in any order and case; other columns
//! are ignored. `position` is accepted for `length` (workloopR's name). Read as a
//! stream of bounded lines ([`crate::lines`]): rows are handed to a callback one at a
//! time, so memory is bounded by what the caller keeps, and a file that is not text (a
//! NUL byte) or has a line over 1 MiB fails at that line, before the rest is read.

use std::path::Path;

use crate::error::ReadError;
use crate::lines::{self, LineReader, quote, quote_text};
use crate::trace::Trace;

/// One data row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Row {
    pub time: f64,
    pub length: f64,
    pub force: f64,
    /// `None` when the file has no `stim` column.
    pub stim: Option<bool>,
}

/// Field ranges of `line` split at `delim` into `out`; a field in double quotes has
/// them removed (`""` inside is kept as it is: no number contains one). Errors on a
/// quote left open.
fn split_fields(line: &[u8], delim: u8, out: &mut Vec<(usize, usize)>) -> Result<(), &'static str> {
    out.clear();
    if memchr::memchr(b'"', line).is_none() {
        let mut s = 0;
        for i in memchr::memchr_iter(delim, line) {
            out.push((s, i));
            s = i + 1;
        }
        out.push((s, line.len()));
        return Ok(());
    }
    let mut i = 0;
    loop {
        // Leading blanks before an opening quote.
        let mut j = i;
        while j < line.len() && (line[j] == b' ' || line[j] == b'\t') && line[j] != delim {
            j += 1;
        }
        if j < line.len() && line[j] == b'"' {
            let open = j + 1;
            let mut k = open;
            let close = loop {
                match memchr::memchr(b'"', &line[k..]) {
                    None => return Err("a quoted field is not closed"),
                    Some(q) if line.get(k + q + 1) == Some(&b'"') => k += q + 2,
                    Some(q) => break k + q,
                }
            };
            out.push((open, close));
            // Up to the next delimiter (blanks only).
            let rest = close + 1;
            match memchr::memchr(delim, &line[rest..]) {
                Some(d) => {
                    if !line[rest..rest + d].iter().all(u8::is_ascii_whitespace) {
                        return Err("text after a closing quote");
                    }
                    i = rest + d + 1;
                }
                None => {
                    if !line[rest..].iter().all(u8::is_ascii_whitespace) {
                        return Err("text after a closing quote");
                    }
                    return Ok(());
                }
            }
        } else {
            match memchr::memchr(delim, &line[i..]) {
                Some(d) => {
                    out.push((i, i + d));
                    i += d + 1;
                }
                None => {
                    out.push((i, line.len()));
                    return Ok(());
                }
            }
        }
    }
}

fn is_blank(line: &[u8]) -> bool {
    line.iter().all(u8::is_ascii_whitespace)
}

fn parse(path: &str, line: u64, name: &str, cell: &[u8]) -> Result<f64, ReadError> {
    let cell = cell.trim_ascii();
    let v: f64 = std::str::from_utf8(cell)
        .ok()
        .and_then(|t| t.parse().ok())
        .ok_or_else(|| ReadError::line(path, line, format!("{name}: {} is not a number", quote(cell))))?;
    if !v.is_finite() {
        return Err(ReadError::line(path, line, format!("{name}: {} is not a finite number", quote(cell))));
    }
    Ok(v)
}

/// Stream the rows of a CSV file to `each`; returns the number of rows. Errors name
/// the file and line: missing columns, ragged rows, non-numeric or non-finite cells,
/// time not strictly increasing, no rows, binary data, a line over 1 MiB.
pub fn scan_csv<F: FnMut(Row)>(path: &Path, mut each: F) -> Result<u64, ReadError> {
    let name = path.display().to_string();
    let file = lines::open(path, &name)?;
    let mut rd = LineReader::new(&name, file, 1 << 20);
    let mut ranges = Vec::new();
    // The header: the first line that is not blank.
    let (hl, header) = loop {
        match rd.next_line()? {
            None => {
                return Err(ReadError::line(
                    &name,
                    rd.line_number().max(1),
                    "no header row (the file is empty): header has no time column",
                ));
            }
            Some((_, l)) if is_blank(l) => continue,
            Some((n, l)) => {
                split_fields(l, b',', &mut ranges).map_err(|m| ReadError::line(&name, n, m))?;
                let cells: Vec<String> = ranges
                    .iter()
                    .map(|&(a, b)| String::from_utf8_lossy(&l[a..b]).trim().trim_start_matches('\u{feff}').to_owned())
                    .collect();
                break (n, cells);
            }
        }
    };
    let find = |names: &[&str]| header.iter().position(|h| names.contains(&h.to_ascii_lowercase().as_str()));
    let col = |names: &[&str], what: &str| {
        find(names).ok_or_else(|| {
            let found: Vec<String> = header.iter().take(12).map(|h| quote_text(h)).collect();
            let more = if header.len() > 12 { format!(" and {} more", header.len() - 12) } else { String::new() };
            ReadError::line(
                &name,
                hl,
                format!("header has no {what} column; columns found: {}{more}", found.join(", ")),
            )
        })
    };
    let (ti, li, fi) =
        (col(&["time", "t"], "time")?, col(&["length", "position"], "length")?, col(&["force"], "force")?);
    let si = find(&["stim"]);
    let width = header.len();
    let mut n = 0u64;
    let mut last_t = f64::NEG_INFINITY;
    while let Some((line, l)) = rd.next_line()? {
        if is_blank(l) {
            continue;
        }
        split_fields(l, b',', &mut ranges).map_err(|m| ReadError::line(&name, line, m))?;
        if ranges.len() != width {
            return Err(ReadError::line(
                &name,
                line,
                format!("row has {} fields, the header has {width}", ranges.len()),
            ));
        }
        let cell = |i: usize| &l[ranges[i].0..ranges[i].1];
        let time = parse(&name, line, "time", cell(ti))?;
        if time <= last_t {
            return Err(ReadError::line(&name, line, format!("time {time} does not increase (previous {last_t})")));
        }
        last_t = time;
        let length = parse(&name, line, "length", cell(li))?;
        let force = parse(&name, line, "force", cell(fi))?;
        let stim = match si {
            Some(i) => Some(parse(&name, line, "stim", cell(i))? != 0.0),
            None => None,
        };
        each(Row { time, length, force, stim });
        n += 1;
    }
    if n == 0 {
        return Err(ReadError::file(&name, "no data rows"));
    }
    Ok(n)
}

/// Read a whole CSV file into a [`Trace`] (units unknown: the `[data]` table says).
pub fn read_csv(path: &Path) -> Result<Trace, ReadError> {
    let mut tr = Trace { source: path.display().to_string(), ..Default::default() };
    let mut has_stim = false;
    scan_csv(path, |r| {
        tr.time_s.push(r.time);
        tr.length.push(r.length);
        tr.force.push(r.force);
        if let Some(s) = r.stim {
            has_stim = true;
            tr.stim.push(s);
        }
    })?;
    if !has_stim {
        tr.stim.clear();
    }
    Ok(tr)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn split(line: &str) -> Result<Vec<String>, &'static str> {
        let mut r = Vec::new();
        split_fields(line.as_bytes(), b',', &mut r)?;
        Ok(r.iter().map(|&(a, b)| line[a..b].to_owned()).collect())
    }

    #[test]
    fn fields_with_and_without_quotes() {
        assert_eq!(split("a,b,,c").unwrap(), ["a", "b", "", "c"]);
        assert_eq!(split("\"a,1\", \"b\" ,c").unwrap(), ["a,1", "b", "c"]);
        assert_eq!(split("\"x\"\"y\",").unwrap(), ["x\"\"y", ""]);
        assert!(split("\"open,1").is_err());
        assert!(split("\"a\"b,1").is_err());
    }
}
