//! The CSV format of INTERFACE.md ("Measured data", and "Additions (second round)" for
//! units, delimiters and comments): a header row naming `time`, `length`, `force` and
//! optionally `stim` (0/1), in any order and case; other columns are ignored.
//! `t` is accepted for `time` and `position` for `length` (workloopR's name).
//!
//! As rigs and spreadsheets write it (issue #13 §3):
//! * a column name may carry its unit: `Time (s)`, `Length [mm]`, `Force (mN)`,
//!   `force_N`, `length/mm`, `t ms`; unit names are case-insensitive: time `s`, `ms`
//!   (converted to s); length `mm`, `m`, `µm`/`um` (read as mm ÷ 1000), `L0`; force `N`,
//!   `mN`, `P0`; any unit in brackets on `stim`. A known column with an unknown unit in
//!   brackets (`Force (lbf)`) is an error. Header units are the file's units: they
//!   stand where `[data]` gives none (see [`Trace::normalise`]).
//! * the delimiter (comma, semicolon or tab) is the one that splits the header into
//!   the columns needed; a UTF-8 byte-order mark, blank lines, and lines starting with
//!   `#` before the header are skipped; a header that is not UTF-8 is read as Latin-1.
//! * decimal commas are **parsed** in `;`- and tab-delimited files: the first number
//!   with a `,` or a `.` sets the file's decimal separator, a later number with the
//!   other one is an error (so `1,234` after `0.5` is never misread as 1.234); the
//!   layout's `notes` and [`Trace::notes`] say that commas were read, for the caller to
//!   print. A comma-delimited file has decimal points.
//! * a header that matches nothing is an error listing the columns found and the names
//!   accepted.
//!
//! Read in one pass over the bytes as a stream of bounded lines ([`crate::lines`]):
//! rows are handed to a callback one at a time, so memory is bounded by what the caller
//! keeps, and a file that is not text (a NUL byte) or has a line over 1 MiB fails at
//! that line, before the rest is read. Numbers are parsed by `fast-float2` from the
//! bytes in place (no `String` per field).

use std::path::Path;

use hillfit_model::params::{ForceUnit, LengthUnit};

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

/// The columns the reader uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Time,
    Length,
    Force,
    Stim,
}

impl Kind {
    fn of(name: &str) -> Option<Kind> {
        Some(match name.to_ascii_lowercase().as_str() {
            "time" | "t" => Kind::Time,
            "length" | "position" => Kind::Length,
            "force" => Kind::Force,
            "stim" => Kind::Stim,
            _ => return None,
        })
    }
    fn name(self) -> &'static str {
        match self {
            Kind::Time => "time",
            Kind::Length => "length",
            Kind::Force => "force",
            Kind::Stim => "stim",
        }
    }
    fn units(self) -> &'static str {
        match self {
            Kind::Time => "s, ms",
            Kind::Length => "mm, m, µm, L0",
            Kind::Force => "N, mN, P0",
            Kind::Stim => "any",
        }
    }
}

/// A unit from the header: the unit stored in the [`Trace`] and the divisor that
/// brings a value to it (ms → s: 1000; µm → mm: 1000).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Unit {
    Time(f64),
    Length(LengthUnit, f64),
    Force(ForceUnit),
    Any,
}

fn unit_of(kind: Kind, unit: &str) -> Option<Unit> {
    let u = unit.trim().to_lowercase();
    Some(match (kind, u.as_str()) {
        (Kind::Time, "s") => Unit::Time(1.0),
        (Kind::Time, "ms") => Unit::Time(1000.0),
        (Kind::Length, "mm") => Unit::Length(LengthUnit::Mm, 1.0),
        (Kind::Length, "m") => Unit::Length(LengthUnit::M, 1.0),
        (Kind::Length, "l0") => Unit::Length(LengthUnit::L0, 1.0),
        (Kind::Length, "um" | "\u{b5}m" | "\u{3bc}m") => Unit::Length(LengthUnit::Mm, 1000.0),
        (Kind::Force, "n") => Unit::Force(ForceUnit::N),
        (Kind::Force, "mn") => Unit::Force(ForceUnit::MN),
        (Kind::Force, "p0") => Unit::Force(ForceUnit::P0),
        (Kind::Stim, _) => Unit::Any,
        _ => return None,
    })
}

/// What a header cell names: `Ok(None)` for a column the reader does not use, an error
/// for one of its columns with a unit in brackets that it does not know.
fn classify(cell: &str) -> Result<Option<(Kind, Option<Unit>)>, String> {
    let c = cell.trim();
    if let Some(k) = Kind::of(c) {
        return Ok(Some((k, None)));
    }
    for (open, close) in [('(', ')'), ('[', ']')] {
        if let Some(inner) = c.strip_suffix(close)
            && let Some(i) = inner.rfind(open)
            && let Some(k) = Kind::of(inner[..i].trim())
        {
            let unit = &inner[i + 1..];
            return match unit_of(k, unit) {
                Some(u) => Ok(Some((k, Some(u)))),
                None => Err(format!(
                    "column {}: unknown {} unit {} (accepted, in any case: {})",
                    quote_text(c),
                    k.name(),
                    quote_text(unit.trim()),
                    k.units()
                )),
            };
        }
    }
    if let Some(i) = c.rfind(['_', '/', ' '])
        && let Some(k) = Kind::of(c[..i].trim())
        && k != Kind::Stim
        && let Some(u) = unit_of(k, &c[i + 1..])
    {
        return Ok(Some((k, Some(u))));
    }
    Ok(None)
}

const ACCEPTED: &str = "accepted (any case): time or t, length or position, force, stim; \
a unit may follow as in \"Time (s)\", \"Length [mm]\", \"force_N\" (time s, ms; length mm, m, µm, L0; force N, mN, P0)";

/// The header as understood, for one delimiter.
#[derive(Clone, Debug)]
struct Header {
    delim: u8,
    columns: Vec<String>,
    /// Column index and unit of time, length, force and stim (first match of each).
    found: [Option<(usize, Option<Unit>)>; 4],
    /// The first column of ours with an unknown unit.
    bad_unit: Option<String>,
}

impl Header {
    fn parse(line: &str, delim: u8, ranges: &mut Vec<(usize, usize)>) -> Result<Header, &'static str> {
        split_fields(line.as_bytes(), delim, ranges)?;
        let columns: Vec<String> = ranges.iter().map(|&(a, b)| line[a..b].trim().to_owned()).collect();
        let mut found = [None; 4];
        let mut bad_unit = None;
        for (i, c) in columns.iter().enumerate() {
            match classify(c) {
                Ok(Some((k, u))) => {
                    let slot = &mut found[k as usize];
                    if slot.is_none() {
                        *slot = Some((i, u));
                    }
                }
                Ok(None) => {}
                Err(m) => {
                    bad_unit.get_or_insert(m);
                }
            }
        }
        Ok(Header { delim, columns, found, bad_unit })
    }
    fn complete(&self) -> bool {
        self.found[..3].iter().all(Option::is_some)
    }
}

/// Split a header line at the delimiter that gives the needed columns.
fn sniff(path: &str, line_no: u64, line: &str) -> Result<Header, ReadError> {
    let mut ranges = Vec::new();
    let mut best: Option<Header> = None;
    let mut fault = None;
    for delim in [b',', b';', b'\t'] {
        let h = match Header::parse(line, delim, &mut ranges) {
            Ok(h) => h,
            Err(m) => {
                fault.get_or_insert(m);
                continue;
            }
        };
        let better = match &best {
            None => true,
            Some(b) => (h.complete(), h.columns.len()) > (b.complete(), b.columns.len()),
        };
        if better {
            best = Some(h);
        }
    }
    let Some(h) = best else {
        return Err(ReadError::line(path, line_no, fault.unwrap_or("header cannot be split")));
    };
    if h.complete() {
        return Ok(h);
    }
    if let Some(m) = &h.bad_unit {
        return Err(ReadError::line(path, line_no, m.clone()));
    }
    let missing = [Kind::Time, Kind::Length, Kind::Force].into_iter().find(|&k| h.found[k as usize].is_none());
    let found: Vec<String> = h.columns.iter().take(12).map(|c| quote_text(c)).collect();
    let more = if h.columns.len() > 12 { format!(" and {} more", h.columns.len() - 12) } else { String::new() };
    Err(ReadError::line(
        path,
        line_no,
        format!(
            "header has no {} column; columns found: {}{more}; {ACCEPTED}",
            missing.map_or("time", Kind::name),
            found.join(", ")
        ),
    ))
}

/// The decimal separator of a `;`- or tab-delimited file, set by its first number
/// with a `.` or a `,` (at line `.1`).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Decimal {
    Unknown,
    Point(u64),
    Comma(u64),
}

struct Numbers<'a> {
    path: &'a str,
    decimal: Decimal,
}

impl Numbers<'_> {
    #[inline]
    fn parse(&mut self, line: u64, name: &str, cell: &[u8]) -> Result<f64, ReadError> {
        let cell = cell.trim_ascii();
        let v = match self.decimal {
            Decimal::Point(_) => fast_float2::parse::<f64, _>(cell).ok(),
            Decimal::Comma(_) => self.comma(cell),
            Decimal::Unknown => match memchr::memchr2(b'.', b',', cell).map(|i| cell[i]) {
                Some(b',') if !cell.contains(&b'.') => {
                    let v = self.comma(cell);
                    if v.is_some() {
                        self.decimal = Decimal::Comma(line);
                    }
                    v
                }
                Some(b'.') => {
                    let v = fast_float2::parse::<f64, _>(cell).ok();
                    if v.is_some() {
                        self.decimal = Decimal::Point(line);
                    }
                    v
                }
                _ => fast_float2::parse::<f64, _>(cell).ok(),
            },
        };
        match v {
            Some(v) if v.is_finite() => Ok(v),
            Some(_) => Err(ReadError::line(self.path, line, format!("{name}: {} is not a finite number", quote(cell)))),
            None => Err(ReadError::line(
                self.path,
                line,
                format!("{name}: {} is not a number{}", quote(cell), self.why(cell)),
            )),
        }
    }

    /// A number with a decimal comma: `,` read as `.`; a `.` is refused.
    fn comma(&self, cell: &[u8]) -> Option<f64> {
        let mut buf = [0u8; 64];
        if cell.len() > buf.len() || cell.contains(&b'.') {
            return None;
        }
        for (b, &c) in buf.iter_mut().zip(cell) {
            *b = if c == b',' { b'.' } else { c };
        }
        fast_float2::parse::<f64, _>(&buf[..cell.len()]).ok()
    }

    fn why(&self, cell: &[u8]) -> String {
        match self.decimal {
            Decimal::Point(l) if cell.contains(&b',') => {
                format!(
                    " (the file uses decimal points, as at line {l}; decimal commas are read only in a file without them)"
                )
            }
            Decimal::Comma(l) if cell.contains(&b'.') => {
                format!(
                    " (the file uses decimal commas, as at line {l}; a decimal point or thousands separator is not read)"
                )
            }
            _ => String::new(),
        }
    }
}

/// Powers of ten exact in `f64`.
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20,
    1e21, 1e22,
];

/// The common number `[-+]digits[<dec>digits]` at `s[*p..]`, read by Clinger's fast
/// path: at most 2^53 as an integer mantissa and at most 22 decimals, so mantissa and
/// power of ten are exact and the one division rounds correctly (the value a full
/// parser gives). `None` for anything else (exponents, more digits, text), which the
/// caller hands to `fast-float2`.
#[inline]
fn fast_number(s: &[u8], p: &mut usize, dec: u8) -> Option<f64> {
    let mut i = *p;
    let neg = match s.get(i) {
        Some(b'-') => {
            i += 1;
            true
        }
        Some(b'+') => {
            i += 1;
            false
        }
        _ => false,
    };
    let mut m: u64 = 0;
    let mut nd = 0usize;
    while let Some(&c) = s.get(i) {
        let d = c.wrapping_sub(b'0');
        if d > 9 {
            break;
        }
        m = m.wrapping_mul(10).wrapping_add(u64::from(d));
        nd += 1;
        i += 1;
    }
    let mut frac = 0usize;
    if s.get(i) == Some(&dec) {
        i += 1;
        while let Some(&c) = s.get(i) {
            let d = c.wrapping_sub(b'0');
            if d > 9 {
                break;
            }
            m = m.wrapping_mul(10).wrapping_add(u64::from(d));
            frac += 1;
            i += 1;
        }
        nd += frac;
    }
    if nd == 0 || nd > 19 || frac > 22 || m > (1u64 << 53) {
        return None;
    }
    let v = m as f64 / POW10[frac];
    *p = i;
    Some(if neg { -v } else { v })
}

/// Column slot of a row: time, length, force, stim, or not read.
const SKIP: u8 = u8::MAX;

/// A plain row (numbers as [`fast_number`] reads them, no quotes, no blanks, exactly
/// `slots.len()` fields) read in one pass; `None` sends the line to the general path,
/// which reads everything else and words the errors.
#[inline]
fn fast_row(l: &[u8], delim: u8, slots: &[u8], dec: u8) -> Option<[f64; 4]> {
    let mut v = [0.0; 4];
    let mut p = 0;
    let last = slots.len() - 1;
    for (c, &slot) in slots.iter().enumerate() {
        if slot == SKIP {
            match memchr::memchr2(delim, b'"', &l[p..]) {
                Some(d) if l[p + d] == delim => p += d,
                Some(_) => return None,
                None => p = l.len(),
            }
        } else {
            v[slot as usize] = fast_number(l, &mut p, dec)?;
        }
        if c < last {
            if l.get(p) != Some(&delim) {
                return None;
            }
            p += 1;
        } else if p != l.len() {
            return None;
        }
    }
    Some(v)
}

/// What the header of a CSV file said and how its numbers were read
/// (INTERFACE.md "Additions (second round)").
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CsvLayout {
    /// Line of the header (1-based).
    pub header_line: u64,
    /// The header's cells, trimmed.
    pub columns: Vec<String>,
    /// `b','`, `b';'` or `b'\t'`.
    pub delimiter: u8,
    /// Units named in the header (`None`: not named; `[data]` or the default applies).
    pub length_unit: Option<LengthUnit>,
    pub force_unit: Option<ForceUnit>,
    /// Whether the file has a `stim` column.
    pub has_stim: bool,
    /// Whether numbers were read with decimal commas.
    pub decimal_comma: bool,
    /// Data rows read.
    pub rows: u64,
    /// What a user should be told about how the file was read (decimal commas, time
    /// converted from ms, length from µm).
    pub notes: Vec<String>,
}

/// Stream the rows of a CSV file to `each`; returns the number of rows. Time is in s;
/// length and force in the units of [`scan_csv_layout`]. Errors name the file and line:
/// missing columns, ragged rows, non-numeric or non-finite cells, time not strictly
/// increasing, no rows, binary data, a line over 1 MiB.
pub fn scan_csv<F: FnMut(Row)>(path: &Path, each: F) -> Result<u64, ReadError> {
    scan_csv_layout(path, each).map(|l| l.rows)
}

/// [`scan_csv`], returning what the header said as well.
pub fn scan_csv_layout<F: FnMut(Row)>(path: &Path, each: F) -> Result<CsvLayout, ReadError> {
    struct Each<F>(F);
    impl<F: FnMut(Row)> Sink for Each<F> {
        fn row(&mut self, r: Row) {
            (self.0)(r)
        }
    }
    scan(path, &mut Each(each))
}

/// Where [`scan`] puts rows.
trait Sink {
    fn row(&mut self, r: Row);
    /// Called once, after the first data row, with about how many rows are still to come
    /// (from the file's size and that row's length).
    fn reserve(&mut self, _rows: usize) {}
}

struct Columns<'a>(&'a mut Trace);

impl Sink for Columns<'_> {
    #[inline]
    fn row(&mut self, r: Row) {
        self.0.time_s.push(r.time);
        self.0.length.push(r.length);
        self.0.force.push(r.force);
        if let Some(s) = r.stim {
            self.0.stim.push(s);
        }
    }
    fn reserve(&mut self, rows: usize) {
        self.0.time_s.reserve(rows);
        self.0.length.reserve(rows);
        self.0.force.reserve(rows);
        if !self.0.stim.is_empty() {
            self.0.stim.reserve(rows);
        }
    }
}

fn scan<S: Sink>(path: &Path, sink: &mut S) -> Result<CsvLayout, ReadError> {
    let name = path.display().to_string();
    let file = lines::open(path, &name)?;
    let size = file.metadata().ok().filter(|m| m.is_file()).map_or(0, |m| m.len());
    let mut reserved = false;
    let mut rd = LineReader::new(&name, file, 1 << 20);
    // The header: the first line that is neither blank nor a `#` comment.
    let (hl, header) = loop {
        match rd.next_line()? {
            None => {
                return Err(ReadError::line(
                    &name,
                    rd.line_number().max(1),
                    "no header row (the file is empty or holds only comments): header has no time column",
                ));
            }
            Some((n, l)) => {
                let l = if n == 1 { l.strip_prefix(b"\xef\xbb\xbf").unwrap_or(l) } else { l };
                if is_blank(l) || l.trim_ascii_start().starts_with(b"#") {
                    continue;
                }
                let text = match std::str::from_utf8(l) {
                    Ok(t) => t.to_owned(),
                    Err(_) => l.iter().map(|&b| b as char).collect(),
                };
                break (n, sniff(&name, n, &text)?);
            }
        }
    };
    let col = |k: Kind| header.found[k as usize];
    let (Some((ti, tu)), Some((li, lu)), Some((fi, fu))) = (col(Kind::Time), col(Kind::Length), col(Kind::Force))
    else {
        return Err(ReadError::line(&name, hl, "header has no time column"));
    };
    let si = col(Kind::Stim).map(|(i, _)| i);
    let time_div = match tu {
        Some(Unit::Time(d)) => d,
        _ => 1.0,
    };
    let (length_unit, length_div) = match lu {
        Some(Unit::Length(u, d)) => (Some(u), d),
        _ => (None, 1.0),
    };
    let force_unit = match fu {
        Some(Unit::Force(u)) => Some(u),
        _ => None,
    };
    let delim = header.delim;
    let width = header.columns.len();
    let mut nums = Numbers { path: &name, decimal: if delim == b',' { Decimal::Point(hl) } else { Decimal::Unknown } };
    let mut ranges = Vec::with_capacity(width);
    let slot = |i: usize| [Some(ti), Some(li), Some(fi), si].iter().position(|&c| c == Some(i));
    let slots: Vec<u8> = (0..width).map(|i| slot(i).map_or(SKIP, |k| k as u8)).collect();
    let mut n = 0u64;
    let mut last_t = f64::NEG_INFINITY;
    while let Some((line, l)) = rd.next_line()? {
        let line_len = l.len();
        let dec = match nums.decimal {
            Decimal::Point(_) => b'.',
            Decimal::Comma(_) => b',',
            Decimal::Unknown => 0,
        };
        let (mut time, mut length, force, stim) = match fast_row(l, delim, &slots, dec).filter(|_| dec != 0) {
            Some(v) => (v[0], v[1], v[2], si.map(|_| v[3] != 0.0)),
            None => {
                // The general path: quotes, blanks, exponents, text, errors.
                if is_blank(l) {
                    continue;
                }
                split_fields(l, delim, &mut ranges).map_err(|m| ReadError::line(&name, line, m))?;
                if ranges.len() != width {
                    return Err(ReadError::line(
                        &name,
                        line,
                        format!("row has {} fields, the header has {width}", ranges.len()),
                    ));
                }
                let cell = |i: usize| &l[ranges[i].0..ranges[i].1];
                let time = nums.parse(line, "time", cell(ti))?;
                let length = nums.parse(line, "length", cell(li))?;
                let force = nums.parse(line, "force", cell(fi))?;
                let stim = match si {
                    Some(i) => Some(match cell(i).trim_ascii() {
                        b"0" => false,
                        b"1" => true,
                        c => nums.parse(line, "stim", c)? != 0.0,
                    }),
                    None => None,
                };
                (time, length, force, stim)
            }
        };
        if time_div != 1.0 {
            time /= time_div;
        }
        if time <= last_t {
            return Err(ReadError::line(&name, line, format!("time {time} s does not increase (previous {last_t} s)")));
        }
        last_t = time;
        if length_div != 1.0 {
            length /= length_div;
        }
        sink.row(Row { time, length, force, stim });
        n += 1;
        if !reserved {
            reserved = true;
            let rest = size.saturating_sub(rd.consumed()) / (line_len as u64 + 1);
            sink.reserve(rest.min(1 << 26) as usize);
        }
    }
    if n == 0 {
        return Err(ReadError::file(&name, "no data rows"));
    }
    let mut notes = Vec::new();
    let delim_name = match delim {
        b';' => "semicolon",
        b'\t' => "tab",
        _ => "comma",
    };
    if let Decimal::Comma(l) = nums.decimal {
        notes.push(format!(
            "{name}: decimal commas read as decimal points ({delim_name}-delimited file, from line {l})"
        ));
    }
    if time_div != 1.0 {
        notes.push(format!("{name}: time read in ms and converted to s"));
    }
    if length_div != 1.0 {
        notes.push(format!("{name}: length read in µm and converted to mm"));
    }
    Ok(CsvLayout {
        header_line: hl,
        columns: header.columns,
        delimiter: delim,
        length_unit,
        force_unit,
        has_stim: si.is_some(),
        decimal_comma: matches!(nums.decimal, Decimal::Comma(_)),
        rows: n,
        notes,
    })
}

/// Read a whole CSV file into a [`Trace`]: time in s, length and force in the units the
/// header names (`length_unit`, `force_unit`; `None` where it names none: the `[data]`
/// table says), with the layout's `notes`.
pub fn read_csv(path: &Path) -> Result<Trace, ReadError> {
    let mut tr = Trace { source: path.display().to_string(), ..Default::default() };
    let layout = scan(path, &mut Columns(&mut tr))?;
    tr.length_unit = layout.length_unit;
    tr.force_unit = layout.force_unit;
    tr.notes = layout.notes;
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
