//! The CSV format of INTERFACE.md ("Measured data", and "Additions (second round)" for
//! units, delimiters and comments): a header row naming `time`, `length`, `force` and
//! optionally `stim` (0/1), in any order and case; other columns are ignored.
//! `t` is accepted for `time` and `position` for `length` (workloopR's name).
//!
//! As rigs and spreadsheets write it:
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
//! that line, before the rest is read. Numbers are parsed from the bytes in
//! place, no `String` per field: a plain row (`[-+]digits.digits` fields, no quotes or
//! blanks) by an exact fast path (Clinger's, digits eight at a time), anything else by
//! `fast-float2`, with the same values. Plain rows are parsed straight from the read
//! buffer, each ending at its own `\n` or `\r\n` (no line is found first), and a row
//! shaped as the one before it (fields ending at the same offsets, as fixed-decimal
//! writers make them) has its fields read from where they must start; any other line
//! goes through the bounded line reader, so the bounds and messages are the same
//! (unit tests compare the two readings). [`read_csv_threads`] can hand the rest of a
//! large file, once its first 64 rows have fixed the decimal separator, to several
//! threads in blocks of whole lines; [`read_csv`] and [`scan_csv`] stay on the calling
//! thread.

use std::path::Path;

use crate::options::{ForceUnit, LengthUnit};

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
            "stim" | "stimulus" | "stimulation" | "ttl" | "trigger" => Kind::Stim,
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
            Kind::Force => "N, mN, g (grams-force), P0",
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
    /// The unit stored and the factor that brings a value to it (gf → mN: 9.80665).
    Force(ForceUnit, f64),
    Any,
}

/// mN per gram-force (standard gravity).
pub const MN_PER_GRAM_FORCE: f64 = 9.806_65;

fn unit_of(kind: Kind, unit: &str) -> Option<Unit> {
    let u = unit.trim().to_lowercase();
    Some(match (kind, u.as_str()) {
        (Kind::Time, "s") => Unit::Time(1.0),
        (Kind::Time, "ms") => Unit::Time(1000.0),
        (Kind::Length, "mm") => Unit::Length(LengthUnit::Mm, 1.0),
        (Kind::Length, "m") => Unit::Length(LengthUnit::M, 1.0),
        (Kind::Length, "l0") => Unit::Length(LengthUnit::L0, 1.0),
        (Kind::Length, "um" | "\u{b5}m" | "\u{3bc}m") => Unit::Length(LengthUnit::Mm, 1000.0),
        (Kind::Force, "n") => Unit::Force(ForceUnit::N, 1.0),
        (Kind::Force, "mn") => Unit::Force(ForceUnit::MN, 1.0),
        (Kind::Force, "g" | "gf" | "g-force" | "grams" | "gram-force") => Unit::Force(ForceUnit::MN, MN_PER_GRAM_FORCE),
        (Kind::Force, "p0") => Unit::Force(ForceUnit::P0, 1.0),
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

const ACCEPTED: &str = "accepted (any case): time or t, length or position, force, stim (stimulus, ttl); \
units as in \"Time (s)\", \"Length [mm]\", \"force_N\" (time s, ms; length mm, m, µm, L0; force N, mN, g, P0)";

/// Whether an unread heading looks like a stimulus channel (so that leaving it out
/// would silently drop the pulses).
fn looks_like_stim(cell: &str) -> bool {
    let c = cell.to_ascii_lowercase();
    ["stim", "ttl", "trigger", "pulse"].iter().any(|w| c.contains(w))
}

/// The header as understood, for one delimiter.
#[derive(Clone, Debug)]
struct Header {
    delim: u8,
    columns: Vec<String>,
    /// Column index and unit of time, length, force and stim (first match of each).
    found: [Option<(usize, Option<Unit>)>; 4],
    /// The first column of ours with an unknown unit.
    bad_unit: Option<String>,
    /// The first role given by two columns: `(role, first column, second column)`,
    /// column indices from 0.
    twice: Option<(Kind, usize, usize)>,
    /// The first unread column whose heading looks like a stimulus channel.
    stim_like: Option<usize>,
}

impl Header {
    fn parse(line: &str, delim: u8, ranges: &mut Vec<(usize, usize)>) -> Result<Header, &'static str> {
        split_fields(line.as_bytes(), delim, ranges)?;
        let columns: Vec<String> = ranges.iter().map(|&(a, b)| line[a..b].trim().to_owned()).collect();
        let mut found: [Option<(usize, Option<Unit>)>; 4] = [None; 4];
        let mut bad_unit = None;
        let mut twice = None;
        let mut stim_like = None;
        for (i, c) in columns.iter().enumerate() {
            if matches!(classify(c), Ok(None)) && looks_like_stim(c) {
                stim_like.get_or_insert(i);
            }
            match classify(c) {
                Ok(Some((k, u))) => match found[k as usize] {
                    None => found[k as usize] = Some((i, u)),
                    Some((first, _)) => {
                        twice.get_or_insert((k, first, i));
                    }
                },
                Ok(None) => {}
                Err(m) => {
                    bad_unit.get_or_insert(m);
                }
            }
        }
        Ok(Header { delim, columns, found, bad_unit, twice, stim_like })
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
    if let Some((k, a, b)) = h.twice {
        return Err(ReadError::line(
            path,
            line_no,
            format!(
                "columns {} (column {}) and {} (column {}) are both the {} column; keep one (rename or remove the other)",
                quote_text(&h.columns[a]),
                a + 1,
                quote_text(&h.columns[b]),
                b + 1,
                k.name()
            ),
        ));
    }
    if h.complete() {
        if let Some(i) = h.stim_like
            && h.found[Kind::Stim as usize].is_none()
        {
            return Err(ReadError::line(
                path,
                line_no,
                format!(
                    "column {} (column {}) looks like the stimulus channel but is not read as one, so no pulse \
                     would be found; head it \"stim\" (or \"stim (V)\", \"stimulus\", \"ttl\"), or rename it \
                     if it is not the stimulus",
                    quote_text(&h.columns[i]),
                    i + 1
                ),
            ));
        }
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

#[derive(Clone, Copy)]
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
#[inline(always)]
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
    let mut nd = digits(s, &mut i, &mut m);
    let mut frac = 0usize;
    if s.get(i) == Some(&dec) {
        i += 1;
        frac = digits(s, &mut i, &mut m);
        nd += frac;
    }
    if nd == 0 || nd > 19 || frac > 22 || m > (1u64 << 53) {
        return None;
    }
    let v = m as f64 / POW10[frac];
    *p = i;
    Some(if neg { -v } else { v })
}

/// The run of ASCII digits at `s[i..]`, up to eight, read from one 8-byte word (the
/// SWAR method of fast_float: three multiplications instead of one per digit): its
/// value and length. `None` when fewer than eight bytes are left.
#[inline(always)]
fn digit_run(s: &[u8], i: usize) -> Option<(u64, usize)> {
    let b: [u8; 8] = s.get(i..i + 8)?.try_into().ok()?;
    let v = u64::from_le_bytes(b);
    let digits = v.wrapping_sub(0x3030_3030_3030_3030);
    // The lowest flagged byte is the first that is not a digit (borrows and carries
    // only run upwards from a flagged byte).
    let other = (v.wrapping_add(0x4646_4646_4646_4646) | digits) & 0x8080_8080_8080_8080;
    let n = (other.trailing_zeros() / 8) as usize;
    if n == 0 {
        return Some((0, 0));
    }
    // The n digits into the top bytes, zeros below: the value of "00…0ddd".
    let d = digits << (8 * (8 - n));
    let d = d.wrapping_mul(10).wrapping_add(d >> 8);
    const MASK: u64 = 0x0000_00FF_0000_00FF;
    let d = (d & MASK)
        .wrapping_mul(0x000F_4240_0000_0064)
        .wrapping_add(((d >> 16) & MASK).wrapping_mul(0x0000_2710_0000_0001))
        >> 32;
    Some((d, n))
}

/// Exact powers of ten up to 1e8.
const POW10_U64: [u64; 9] = [1, 10, 100, 1000, 10_000, 100_000, 1_000_000, 10_000_000, 100_000_000];

/// Read the digits at `s[*i..]` into `m`; returns how many.
#[inline(always)]
fn digits(s: &[u8], i: &mut usize, m: &mut u64) -> usize {
    let start = *i;
    while let Some((d, n)) = digit_run(s, *i) {
        *m = m.wrapping_mul(POW10_U64[n]).wrapping_add(d);
        *i += n;
        if n < 8 {
            return *i - start;
        }
    }
    while let Some(&c) = s.get(*i) {
        let d = c.wrapping_sub(b'0');
        if d > 9 {
            break;
        }
        *m = m.wrapping_mul(10).wrapping_add(u64::from(d));
        *i += 1;
    }
    *i - start
}

/// Column slot of a row: time, length, force, stim, or not read.
const SKIP: u8 = u8::MAX;

/// The fields of a plain row at `s[p..]` (numbers as [`fast_number`] reads them, no
/// quotes, no blanks, exactly `slots.len()` fields; a column not read holds no quote, NUL
/// or line terminator): the values read and where the last field ends. `None` sends
/// the line to the general path, which reads everything else and words the errors.
/// Where each field ended is put in `ends` (offsets from `p`, the first [`SHAPE`]).
#[inline(always)]
fn fast_fields(
    s: &[u8],
    mut p: usize,
    delim: u8,
    slots: &[u8],
    dec: u8,
    ends: &mut [usize; SHAPE],
) -> Option<([f64; 4], usize)> {
    let mut v = [0.0; 4];
    let last = slots.len() - 1;
    let start = p;
    for (c, &slot) in slots.iter().enumerate() {
        if slot == SKIP {
            while let Some(&b) = s.get(p) {
                if b == delim || b == b'\n' || b == b'\r' {
                    break;
                }
                if b == b'"' || b == 0 {
                    return None;
                }
                p += 1;
            }
        } else {
            put(&mut v, slot, fast_number(s, &mut p, dec)?);
        }
        if let Some(e) = ends.get_mut(c) {
            *e = p - start;
        }
        if c < last {
            if s.get(p) != Some(&delim) {
                return None;
            }
            p += 1;
        }
    }
    Some((v, p))
}

/// `v[slot] = x`, with constant indices: `v` stays in registers (indexed by the slot it
/// went through the stack, and reading it back as a pair of values stalled).
#[inline(always)]
fn put(v: &mut [f64; 4], slot: u8, x: f64) {
    match slot {
        0 => v[0] = x,
        1 => v[1] = x,
        2 => v[2] = x,
        _ => v[3] = x,
    }
}

/// Rows of at most this many fields have their shape remembered ([`same_shape`]).
const SHAPE: usize = 8;

/// The line at `s[p..]` read as [`fast_line`] reads it, for a line of the same shape as
/// the last (its fields end at `ends`, offsets from `p`, as in files written with a
/// fixed number of decimals): each field is read from where it must start, not from
/// where the field before it ended, so the fields are read at once rather than one
/// after the other; each must end where `ends` says, else `None` (and the caller reads
/// the line field by field). The same values and bounds as [`fast_line`].
#[inline(always)]
fn same_shape(
    s: &[u8],
    p: usize,
    delim: u8,
    slots: &[u8],
    dec: u8,
    ends: &[usize; SHAPE],
) -> Option<([f64; 4], usize)> {
    let last = slots.len() - 1;
    let e = p + *ends.get(last)?;
    let next = match s.get(e..e + 2) {
        Some([b'\n', _]) => e + 1,
        Some(b"\r\n") => e + 2,
        // The last line of `s` without a byte after it: field by field.
        _ => return None,
    };
    let mut v = [0.0; 4];
    let mut ok = true;
    let mut start = p;
    for (c, (&slot, &end)) in slots.iter().zip(ends).enumerate() {
        let end = p + end;
        if slot == SKIP {
            ok &= s[start..end].iter().all(|&b| b != delim && b != b'"' && b != 0 && b != b'\n' && b != b'\r');
        } else if end == start + 1 {
            // One digit (a stim column): the value `fast_number` gives.
            let d = s[start].wrapping_sub(b'0');
            ok &= d <= 9;
            put(&mut v, slot, f64::from(d));
        } else {
            let mut q = start;
            put(&mut v, slot, fast_number(s, &mut q, dec)?);
            ok &= q == end;
        }
        if c < last {
            ok &= s[end] == delim;
        }
        start = end + 1;
    }
    ok.then_some((v, next))
}

/// [`fast_fields`] for the line `l` (without its terminator).
#[inline]
fn fast_row(l: &[u8], delim: u8, slots: &[u8], dec: u8) -> Option<[f64; 4]> {
    fast_fields(l, 0, delim, slots, dec, &mut [0; SHAPE]).filter(|&(_, e)| e == l.len()).map(|(v, _)| v)
}

/// [`fast_fields`] for the line at `s[p..]` of a buffer of lines: the values and where
/// the next line starts. Only a line ended by `\n` or `\r\n` within `s`, of at most
/// [`lines::MAX_LINE`] bytes, is taken (it holds no NUL: see [`fast_fields`]), so what
/// this reads meets the bounds of [`LineReader::next_line`]; a lone `\r`, a line cut
/// by the end of `s` and a blank line are left to it.
#[inline(always)]
fn fast_line(
    s: &[u8],
    p: usize,
    delim: u8,
    slots: &[u8],
    dec: u8,
    ends: &mut [usize; SHAPE],
) -> Option<([f64; 4], usize)> {
    let (v, e) = fast_fields(s, p, delim, slots, dec, ends)?;
    let next = match s.get(e) {
        Some(b'\n') => e + 1,
        Some(b'\r') if s.get(e + 1) == Some(&b'\n') => e + 2,
        _ => return None,
    };
    (e - p <= lines::MAX_LINE).then_some((v, next))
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
    /// Units named in the header, or by a `# hillfit synth:` line before it (`None`:
    /// not named; `[data]` or the command's flags say).
    pub length_unit: Option<LengthUnit>,
    pub force_unit: Option<ForceUnit>,
    /// The muscle's `L0` (mm) and `P0` (N) a `# hillfit synth:` line states.
    pub l0_mm: Option<f64>,
    pub p0_n: Option<f64>,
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
    scan(path, &mut Each(each), 1, PAR)
}

/// Where [`scan`] puts rows.
trait Sink {
    fn row(&mut self, r: Row);
    /// Called once, after the first data row, with about how many rows are still to come
    /// (from the file's size and that row's length).
    fn reserve(&mut self, _rows: usize) {}
    /// Rows in columns, in order (`stim`: when the file has the column).
    fn rows(&mut self, time: &[f64], length: &[f64], force: &[f64], stim: Option<&[bool]>) {
        for i in 0..time.len() {
            self.row(Row { time: time[i], length: length[i], force: force[i], stim: stim.map(|s| s[i]) });
        }
    }
    /// Rows parsed by another thread, in order (only sinks that [`scan`] is asked to
    /// read in parallel need it).
    fn append(&mut self, b: &Block) {
        for i in 0..b.time.len() {
            self.row(Row { time: b.time[i], length: b.length[i], force: b.force[i], stim: b.stim.get(i).copied() });
        }
    }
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
    fn rows(&mut self, time: &[f64], length: &[f64], force: &[f64], stim: Option<&[bool]>) {
        self.0.time_s.extend_from_slice(time);
        self.0.length.extend_from_slice(length);
        self.0.force.extend_from_slice(force);
        if let Some(s) = stim {
            self.0.stim.extend_from_slice(s);
        }
    }
    fn append(&mut self, b: &Block) {
        self.0.time_s.extend_from_slice(&b.time);
        self.0.length.extend_from_slice(&b.length);
        self.0.force.extend_from_slice(&b.force);
        self.0.stim.extend_from_slice(&b.stim);
    }
}

/// How the data rows of a file are read: the header's columns, units and delimiter,
/// and the decimal separator found so far.
#[derive(Clone)]
struct RowParser<'a> {
    name: &'a str,
    delim: u8,
    slots: Vec<u8>,
    /// Columns of time, length, force.
    cols: [usize; 3],
    stim: Option<usize>,
    time_div: f64,
    length_div: f64,
    /// Factor bringing force to its stored unit (grams-force → mN).
    force_mul: f64,
    nums: Numbers<'a>,
    ranges: Vec<(usize, usize)>,
    last_t: f64,
    /// Whether [`RowParser::plain_rows`] reads (see [`Par`]).
    plain: bool,
}

impl RowParser<'_> {
    /// The data row `l` at `line`; `None` for a blank line.
    #[inline]
    fn row(&mut self, line: u64, l: &[u8]) -> Result<Option<Row>, ReadError> {
        let dec = match self.nums.decimal {
            Decimal::Point(_) => b'.',
            Decimal::Comma(_) => b',',
            Decimal::Unknown => 0,
        };
        let (mut time, mut length, mut force, stim) =
            match fast_row(l, self.delim, &self.slots, dec).filter(|_| dec != 0) {
                Some(v) => (v[0], v[1], v[2], self.stim.map(|_| v[3] != 0.0)),
                None => {
                    // The general path: quotes, blanks, exponents, text, errors.
                    if is_blank(l) {
                        return Ok(None);
                    }
                    split_fields(l, self.delim, &mut self.ranges).map_err(|m| ReadError::line(self.name, line, m))?;
                    if self.ranges.len() != self.slots.len() {
                        return Err(ReadError::line(
                            self.name,
                            line,
                            format!("row has {} fields, the header has {}", self.ranges.len(), self.slots.len()),
                        ));
                    }
                    let ranges = &self.ranges;
                    let cell = |i: usize| &l[ranges[i].0..ranges[i].1];
                    let [ti, li, fi] = self.cols;
                    let time = self.nums.parse(line, "time", cell(ti))?;
                    let length = self.nums.parse(line, "length", cell(li))?;
                    let force = self.nums.parse(line, "force", cell(fi))?;
                    let stim = match self.stim {
                        Some(i) => Some(match cell(i).trim_ascii() {
                            b"0" => false,
                            b"1" => true,
                            c => self.nums.parse(line, "stim", c)? != 0.0,
                        }),
                        None => None,
                    };
                    (time, length, force, stim)
                }
            };
        if self.time_div != 1.0 {
            time /= self.time_div;
        }
        if time <= self.last_t {
            return Err(ReadError::line(
                self.name,
                line,
                format!("time {time} s does not increase (previous {} s)", self.last_t),
            ));
        }
        self.last_t = time;
        if self.length_div != 1.0 {
            length /= self.length_div;
        }
        if self.force_mul != 1.0 {
            force *= self.force_mul;
        }
        Ok(Some(Row { time, length, force, stim }))
    }
}

impl RowParser<'_> {
    /// The plain rows at the start of `buf` (see [`fast_line`]) handed to `each` in
    /// columns (time, length, force, stim when the file has it), up to [`BATCH`] at a
    /// time, up to the first line the general path must read (one that is not plain, a
    /// time that does not increase, a line cut by the end of `buf`): the bytes and lines
    /// taken. The same rows as [`RowParser::row`] gives line by line, without finding
    /// each line first.
    #[inline]
    fn plain_rows(&mut self, buf: &[u8], each: impl FnMut(&[f64], &[f64], &[f64], Option<&[bool]>)) -> (usize, u64) {
        // For the usual widths a loop over a known number of fields: not unrolled (perf
        // annotate), but 1-2 % faster than the general loop (scan_csv, 4 alternating runs).
        match self.slots.len() {
            3 => self.plain_rows_of::<3>(buf, each),
            4 => self.plain_rows_of::<4>(buf, each),
            5 => self.plain_rows_of::<5>(buf, each),
            _ => self.plain_rows_of::<0>(buf, each),
        }
    }

    /// [`RowParser::plain_rows`] for rows of `N` fields (`0`: any number).
    #[inline(always)]
    fn plain_rows_of<const N: usize>(
        &mut self,
        buf: &[u8],
        mut each: impl FnMut(&[f64], &[f64], &[f64], Option<&[bool]>),
    ) -> (usize, u64) {
        let dec = match self.nums.decimal {
            Decimal::Point(_) if self.plain => b'.',
            Decimal::Comma(_) if self.plain => b',',
            _ => return (0, 0),
        };
        let has_stim = self.stim.is_some();
        let (mut p, mut n) = (0, 0);
        let mut batch = Batch { time: [0.0; BATCH], length: [0.0; BATCH], force: [0.0; BATCH], stim: [false; BATCH] };
        let mut k = 0;
        // The shape of the last row, when it can be remembered.
        let mut ends = [0; SHAPE];
        let mut shaped = false;
        loop {
            let (delim, slots) = (self.delim, if N == 0 { &self.slots[..] } else { &self.slots[..N] });
            let r = match shaped.then(|| same_shape(buf, p, delim, slots, dec, &ends)).flatten() {
                Some(r) => r,
                None => match fast_line(buf, p, delim, slots, dec, &mut ends) {
                    Some(r) => {
                        shaped = slots.len() <= SHAPE;
                        r
                    }
                    None => break,
                },
            };
            let (v, next) = r;
            let time = if self.time_div != 1.0 { v[0] / self.time_div } else { v[0] };
            if time <= self.last_t {
                break;
            }
            self.last_t = time;
            let length = if self.length_div != 1.0 { v[1] / self.length_div } else { v[1] };
            batch.time[k % BATCH] = time;
            batch.length[k % BATCH] = length;
            batch.force[k % BATCH] = if self.force_mul != 1.0 { v[2] * self.force_mul } else { v[2] };
            batch.stim[k % BATCH] = v[3] != 0.0;
            k += 1;
            if k == BATCH {
                batch.hand(k, has_stim, &mut each);
                k = 0;
            }
            p = next;
            n += 1;
        }
        batch.hand(k, has_stim, &mut each);
        (p, n)
    }
}

/// Rows handed on together by [`RowParser::plain_rows`].
const BATCH: usize = 256;

struct Batch {
    time: [f64; BATCH],
    length: [f64; BATCH],
    force: [f64; BATCH],
    stim: [bool; BATCH],
}

impl Batch {
    /// The first `k` rows to `each`.
    #[inline]
    fn hand(&self, k: usize, has_stim: bool, each: &mut impl FnMut(&[f64], &[f64], &[f64], Option<&[bool]>)) {
        if k > 0 {
            each(&self.time[..k], &self.length[..k], &self.force[..k], has_stim.then(|| &self.stim[..k]));
        }
    }
}

/// The rows of a block of lines read by a worker of [`parallel`], line numbers counted
/// from the block's start.
#[derive(Default)]
struct Block {
    time: Vec<f64>,
    length: Vec<f64>,
    force: Vec<f64>,
    stim: Vec<bool>,
    /// Lines in the block, and the line of its first data row (0: none).
    lines: u64,
    first_row_line: u64,
    /// The first fault, if any (rows before it are kept).
    fault: Option<ReadError>,
}

/// Parse the lines of `bytes` into `b` (emptied first); the bytes are handed back.
fn parse_block(parser: &RowParser<'_>, bytes: Vec<u8>, b: &mut Block) -> Vec<u8> {
    let mut p = parser.clone();
    p.last_t = f64::NEG_INFINITY;
    b.time.clear();
    b.length.clear();
    b.force.clear();
    b.stim.clear();
    b.lines = 0;
    b.first_row_line = 0;
    b.fault = None;
    let mut rd = LineReader::from_vec(p.name, bytes);
    loop {
        let (time, length, force, stim) = (&mut b.time, &mut b.length, &mut b.force, &mut b.stim);
        let (bytes, k) = p.plain_rows(rd.buffered(), |t, l, f, s| {
            time.extend_from_slice(t);
            length.extend_from_slice(l);
            force.extend_from_slice(f);
            if let Some(s) = s {
                stim.extend_from_slice(s);
            }
        });
        if k > 0 && b.first_row_line == 0 {
            b.first_row_line = rd.line_number() + 1;
        }
        rd.skip(bytes, k);
        let r = match rd.next_line() {
            Ok(None) => break,
            Ok(Some((line, l))) => p.row(line, l).map(|r| (line, r)),
            Err(e) => Err(e),
        };
        match r {
            Ok((line, Some(r))) => {
                if b.first_row_line == 0 {
                    b.first_row_line = line;
                }
                b.time.push(r.time);
                b.length.push(r.length);
                b.force.push(r.force);
                if let Some(s) = r.stim {
                    b.stim.push(s);
                }
            }
            Ok((_, None)) => {}
            Err(e) => {
                b.fault = Some(e);
                break;
            }
        }
    }
    b.lines = rd.line_number();
    rd.into_vec()
}

/// `e` with its line number moved on by `by`.
fn shifted(e: ReadError, by: u64) -> ReadError {
    match e {
        ReadError::Line { path, line, msg } => ReadError::Line { path, line: line + by, msg },
        e => e,
    }
}

/// A reading thread of [`parallel`]: parse the blocks it is handed until the jobs end,
/// reusing spare buffers and blocks.
fn worker(
    template: &RowParser<'_>,
    jobs: &std::sync::Mutex<std::sync::mpsc::Receiver<(usize, Vec<u8>)>>,
    results: &std::sync::mpsc::Sender<(usize, Block)>,
    (spare_bytes, spare_blocks): (&std::sync::Mutex<Vec<Vec<u8>>>, &std::sync::Mutex<Vec<Block>>),
) {
    loop {
        let job = match jobs.lock() {
            Ok(rx) => rx.recv(),
            Err(_) => return,
        };
        let Ok((i, bytes)) = job else { return };
        let mut b = spare_blocks.lock().ok().and_then(|mut v| v.pop()).unwrap_or_default();
        let bytes = parse_block(template, bytes, &mut b);
        if let Ok(mut v) = spare_bytes.lock() {
            v.push(bytes);
        }
        if results.send((i, b)).is_err() {
            return;
        }
    }
}

/// Read the rest of `rd` in blocks of whole lines parsed by `threads` workers, merged
/// into `sink` in order; the same rows, checks and errors (the first in file order) as
/// reading line by line. Returns the rows read.
fn parallel<R: std::io::Read, S: Sink>(
    rd: &mut LineReader<'_, R>,
    parser: &mut RowParser<'_>,
    sink: &mut S,
    threads: usize,
    block_size: usize,
) -> Result<u64, ReadError> {
    use std::sync::{Mutex, mpsc};
    let mut base = rd.line_number();
    let mut rows = 0u64;
    let template: &RowParser<'_> = parser;
    let mut last_t = parser.last_t;
    let (job_tx, job_rx) = mpsc::sync_channel::<(usize, Vec<u8>)>(threads);
    let job_rx = Mutex::new(job_rx);
    // Buffers and blocks go round and round: no fresh memory per block.
    let spare_bytes: Mutex<Vec<Vec<u8>>> = Mutex::new(Vec::new());
    let spare_blocks: Mutex<Vec<Block>> = Mutex::new(Vec::new());
    let result = std::thread::scope(|scope| -> Result<(), ReadError> {
        // Owned here: returning drops it, and the workers stop.
        let job_tx = job_tx;
        let (res_tx, res_rx) = mpsc::channel::<(usize, Block)>();
        for _ in 0..threads {
            let (job_rx, res_tx, spare_bytes, spare_blocks) = (&job_rx, res_tx.clone(), &spare_bytes, &spare_blocks);
            scope.spawn(move || worker(template, job_rx, &res_tx, (spare_bytes, spare_blocks)));
        }
        drop(res_tx);
        let (mut sent, mut merged, mut done) = (0usize, 0usize, false);
        let mut pending = std::collections::BTreeMap::new();
        loop {
            while !done && sent - merged < 2 * threads {
                let mut bytes = spare_bytes.lock().ok().and_then(|mut v| v.pop()).unwrap_or_default();
                if rd.take_block(block_size, &mut bytes)? {
                    if job_tx.send((sent, bytes)).is_err() {
                        return Err(ReadError::file(parser.name, "a reading thread stopped"));
                    }
                    sent += 1;
                } else {
                    done = true;
                }
            }
            if merged == sent {
                return Ok(());
            }
            let Ok((i, b)) = res_rx.recv() else {
                return Err(ReadError::file(parser.name, "a reading thread stopped"));
            };
            pending.insert(i, b);
            while let Some(b) = pending.remove(&merged) {
                if let Some(&t) = b.time.first()
                    && t <= last_t
                {
                    return Err(ReadError::line(
                        parser.name,
                        base + b.first_row_line,
                        format!("time {t} s does not increase (previous {last_t} s)"),
                    ));
                }
                sink.append(&b);
                rows += b.time.len() as u64;
                if let Some(&t) = b.time.last() {
                    last_t = t;
                }
                if let Some(e) = b.fault {
                    return Err(shifted(e, base));
                }
                base += b.lines;
                merged += 1;
                if let Ok(mut v) = spare_blocks.lock() {
                    v.push(b);
                }
            }
        }
    });
    parser.last_t = last_t;
    result.map(|()| rows)
}

/// How [`scan`] reads: in parallel from this many bytes of data left after the first
/// 64 rows, in blocks of this size (`None`: an eighth of the rest per thread, 64 KiB to
/// 4 MiB); `chunk` bytes read at a time; `plain`: plain rows straight from the read
/// buffer ([`RowParser::plain_rows`]; off only in tests, for the line-by-line reading
/// it must equal).
#[derive(Clone, Copy)]
struct Par {
    min_bytes: u64,
    block: Option<usize>,
    chunk: usize,
    plain: bool,
}

const PAR: Par = Par { min_bytes: 1 << 20, block: None, chunk: 1 << 17, plain: true };

/// The header: the first line that is neither blank nor a `#` comment (a UTF-8 byte
/// order mark dropped), sniffed.
/// The first line of a `hillfit synth` file: the units of its unit-less header.
pub const SYNTH_LINE: &str = "# hillfit synth:";

/// The units a `# hillfit synth:` comment states: `length in L0 (L0 = 7.3 mm)`,
/// `force in P0 (P0 = 60 N)`, as `(L0 mm, P0 N)`.
fn synth_units(line: &str) -> Option<(f64, f64)> {
    let rest = line.trim().strip_prefix(SYNTH_LINE)?;
    let number_after = |key: &str, unit: &str| -> Option<f64> {
        let i = rest.find(key)? + key.len();
        let tail = rest[i..].trim_start();
        let end = tail.find(unit)?;
        tail[..end].trim().parse::<f64>().ok().filter(|v| *v > 0.0 && v.is_finite())
    };
    Some((number_after("L0 =", "mm")?, number_after("P0 =", "N")?))
}

/// `L0` (mm) and `P0` (N) of a `# hillfit synth:` line.
type SynthScale = Option<(f64, f64)>;

/// The header line and what a `# hillfit synth:` comment before it said.
fn read_header<R: std::io::Read>(
    rd: &mut LineReader<'_, R>,
    name: &str,
) -> Result<(u64, Header, SynthScale), ReadError> {
    let mut synth = None;
    loop {
        match rd.next_line()? {
            None => {
                return Err(ReadError::line(
                    name,
                    rd.line_number().max(1),
                    "no header row (the file is empty or holds only comments): header has no time column",
                ));
            }
            Some((n, l)) => {
                let l = if n == 1 { l.strip_prefix(b"\xef\xbb\xbf").unwrap_or(l) } else { l };
                if is_blank(l) || l.trim_ascii_start().starts_with(b"#") {
                    if let Ok(text) = std::str::from_utf8(l) {
                        synth = synth.or_else(|| synth_units(text));
                    }
                    continue;
                }
                let text = match std::str::from_utf8(l) {
                    Ok(t) => t.to_owned(),
                    Err(_) => l.iter().map(|&b| b as char).collect(),
                };
                return Ok((n, sniff(name, n, &text)?, synth));
            }
        }
    }
}

/// The header's time, length, force and stimulus columns with their units.
struct HeaderColumns {
    /// Index and divisor to seconds.
    time: (usize, f64),
    /// Index, unit named in the header, and divisor to that unit.
    length: (usize, Option<LengthUnit>, f64),
    /// Index, unit named in the header, and factor to that unit.
    force: (usize, Option<ForceUnit>, f64),
    stim: Option<usize>,
}

fn columns_of(header: &Header, name: &str, hl: u64) -> Result<HeaderColumns, ReadError> {
    let col = |k: Kind| header.found[k as usize];
    let (Some((ti, tu)), Some((li, lu)), Some((fi, fu))) = (col(Kind::Time), col(Kind::Length), col(Kind::Force))
    else {
        return Err(ReadError::line(name, hl, "header has no time column"));
    };
    let time_div = match tu {
        Some(Unit::Time(d)) => d,
        _ => 1.0,
    };
    let (length_unit, length_div) = match lu {
        Some(Unit::Length(u, d)) => (Some(u), d),
        _ => (None, 1.0),
    };
    let (force_unit, force_mul) = match fu {
        Some(Unit::Force(u, m)) => (Some(u), m),
        _ => (None, 1.0),
    };
    Ok(HeaderColumns {
        time: (ti, time_div),
        length: (li, length_unit, length_div),
        force: (fi, force_unit, force_mul),
        stim: col(Kind::Stim).map(|(i, _)| i),
    })
}

/// What the reader did that the user should know: decimal commas, converted units.
fn notes_of(
    name: &str,
    delim: u8,
    decimal: Decimal,
    (time_div, length_div, force_mul): (f64, f64, f64),
) -> Vec<String> {
    let mut notes = Vec::new();
    let delim_name = match delim {
        b';' => "semicolon",
        b'\t' => "tab",
        _ => "comma",
    };
    if let Decimal::Comma(l) = decimal {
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
    if force_mul != 1.0 {
        notes.push(format!("{name}: force read in grams-force and converted to mN (× {MN_PER_GRAM_FORCE})"));
    }
    notes
}

/// A note naming the column taken for each role, when a heading is not the role's own
/// name (`Stimulus` for stim, `Position (mm)` for length): the user sees what was read.
fn roles_note(name: &str, header: &Header) -> Option<String> {
    let roles = [Kind::Time, Kind::Length, Kind::Force, Kind::Stim];
    let taken: Vec<(Kind, usize)> =
        roles.iter().filter_map(|&k| header.found[k as usize].map(|(i, _)| (k, i))).collect();
    // The heading's name before any unit: `Time (s)` is `time`, `Position (mm)` is not
    // `length`.
    let base = |c: &str| c.split(['(', '[', '_', '/', ' ']).next().unwrap_or("").trim().to_ascii_lowercase();
    let own = |k: Kind, name: &str| {
        name == k.name() || (k, name) == (Kind::Length, "position") || (k, name) == (Kind::Time, "t")
    };
    if taken.iter().all(|&(k, i)| own(k, &base(&header.columns[i]))) {
        return None;
    }
    let parts: Vec<String> = taken
        .iter()
        .map(|&(k, i)| format!("{} = {} (column {})", k.name(), quote_text(&header.columns[i]), i + 1))
        .collect();
    let stim = if header.found[Kind::Stim as usize].is_none() { "; no stimulus column" } else { "" };
    Some(format!("{name}: columns read as {}{stim}", parts.join(", ")))
}

fn scan<S: Sink>(path: &Path, sink: &mut S, threads: usize, par: Par) -> Result<CsvLayout, ReadError> {
    let name = path.display().to_string();
    let file = lines::open(path, &name)?;
    let size = file.metadata().ok().filter(|m| m.is_file()).map_or(0, |m| m.len());
    let mut rd = LineReader::new(&name, file, par.chunk);
    let (hl, header, synth) = read_header(&mut rd, &name)?;
    let HeaderColumns {
        time: (ti, time_div),
        length: (li, length_unit, length_div),
        force: (fi, force_unit, force_mul),
        stim: si,
    } = columns_of(&header, &name, hl)?;
    let delim = header.delim;
    let width = header.columns.len();
    let slot = |i: usize| [Some(ti), Some(li), Some(fi), si].iter().position(|&c| c == Some(i));
    let mut p = RowParser {
        name: &name,
        delim,
        slots: (0..width).map(|i| slot(i).map_or(SKIP, |k| k as u8)).collect(),
        cols: [ti, li, fi],
        stim: si,
        time_div,
        length_div,
        force_mul,
        nums: Numbers { path: &name, decimal: if delim == b',' { Decimal::Point(hl) } else { Decimal::Unknown } },
        ranges: Vec::with_capacity(width),
        last_t: f64::NEG_INFINITY,
        plain: par.plain,
    };
    let mut n = 0u64;
    // Whether the choice of reading in parallel has been made (after 64 rows).
    let mut chosen = threads <= 1;
    loop {
        // After the first row, plain rows straight from the read buffer.
        if n > 0 && chosen {
            let (bytes, k) = p.plain_rows(rd.buffered(), |t, l, f, s| sink.rows(t, l, f, s));
            rd.skip(bytes, k);
            n += k;
        }
        let Some((line, l)) = rd.next_line()? else { break };
        let line_len = l.len();
        let Some(r) = p.row(line, l)? else { continue };
        sink.row(r);
        n += 1;
        if n == 1 {
            let rest = size.saturating_sub(rd.consumed()) / (line_len as u64 + 1);
            sink.reserve(rest.min(1 << 26) as usize);
        }
        // With the decimal separator known, the rest of a large file may be read in
        // blocks by several threads.
        if chosen || n < 64 {
            continue;
        }
        chosen = true;
        if p.nums.decimal != Decimal::Unknown && !rd.saw_lone_cr() {
            let rest = size.saturating_sub(rd.consumed());
            if rest >= par.min_bytes {
                let block = par.block.unwrap_or((rest / (8 * threads as u64)).clamp(64 << 10, 4 << 20) as usize);
                n += parallel(&mut rd, &mut p, sink, threads, block)?;
                break;
            }
        }
    }
    if n == 0 {
        return Err(ReadError::file(&name, "no data rows"));
    }
    let mut notes = notes_of(&name, delim, p.nums.decimal, (time_div, length_div, force_mul));
    notes.extend(roles_note(&name, &header));
    // A hillfit synth file's unit-less columns are in L0 and P0, with the muscle's
    // L0 and P0 on its first line.
    let (length_unit, l0_mm) = match (length_unit, synth) {
        (None, Some((l0, _))) => (Some(LengthUnit::L0), Some(l0)),
        (u, _) => (u, None),
    };
    let (force_unit, p0_n) = match (force_unit, synth) {
        (None, Some((_, p0))) => (Some(ForceUnit::P0), Some(p0)),
        (u, _) => (u, None),
    };
    Ok(CsvLayout {
        header_line: hl,
        columns: header.columns,
        delimiter: delim,
        length_unit,
        force_unit,
        l0_mm,
        p0_n,
        has_stim: si.is_some(),
        decimal_comma: matches!(p.nums.decimal, Decimal::Comma(_)),
        rows: n,
        notes,
    })
}

/// Read a whole CSV file into a [`Trace`]: time in s, length and force in the units the
/// header names (`length_unit`, `force_unit`; `None` where it names none: the `[data]`
/// table says), with the layout's `notes`. Read on the calling thread: on this
/// project's shared 2-core machines a second thread cost more than it saved
/// (`scripts/bench.sh read-rounds`); [`read_csv_threads`] uses more.
pub fn read_csv(path: &Path) -> Result<Trace, ReadError> {
    read_csv_threads(path, 1)
}

/// [`read_csv`] with `threads` parsing threads (`0` or `1`: the calling thread only),
/// for callers with idle cores (e.g. the CLI's `--threads`). The result, errors
/// included, is the same for any number.
pub fn read_csv_threads(path: &Path, threads: usize) -> Result<Trace, ReadError> {
    let mut tr = Trace { source: path.display().to_string(), ..Default::default() };
    let layout = scan(path, &mut Columns(&mut tr), threads.min(64), PAR)?;
    tr.length_unit = layout.length_unit;
    tr.force_unit = layout.force_unit;
    (tr.l0_mm, tr.p0_n) = (layout.l0_mm, layout.p0_n);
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

    fn read_with(path: &Path, threads: usize, block: usize, chunk: usize, plain: bool) -> Result<Trace, String> {
        let mut tr = Trace { source: path.display().to_string(), ..Default::default() };
        let par = Par { min_bytes: 0, block: Some(block), chunk, plain };
        let layout = scan(path, &mut Columns(&mut tr), threads, par).map_err(|e| e.to_string())?;
        tr.notes = layout.notes;
        Ok(tr)
    }

    /// Reading plain rows straight from the buffer, and in parallel, gives what reading
    /// line by line gives: the same rows, and the same first error.
    #[test]
    fn parallel_and_plain_reading_give_the_same_rows_and_errors() {
        let dir = std::env::temp_dir().join(format!("hillfit-par-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut base: Vec<String> = vec!["time;x;length;force;stim".into()];
        for i in 0..400 {
            let row = match i % 9 {
                0 => format!("{};\"q;r\";{};{:e};1", i, i as f64 * 0.5, i as f64 * 3.0),
                4 => String::new(),
                _ => format!("{};{};{};{};0", i, i % 5, (i as f64 * 0.1).sin(), i * 7),
            };
            base.push(row);
        }
        let long_skipped = format!("650;{};1;2;0", "x".repeat(crate::lines::MAX_LINE));
        let faults: [&str; 15] = [
            "1;2;3;4;0",
            "x;1;2;3;0",
            "500;1;2\0;3;0",
            "600;1;2;3",
            "",
            "  ",
            "700;1;nan;3;0",
            "800;1;2;3;0;9",
            "5,5;1;2;3;0",
            "505;a\0b;1;2;0",
            "510;1;2;3;0\r511;1;2;3;0",
            &long_skipped,
            "520;\"q\";1;2;0",
            "530;1;1e3;2;0",
            "540;1;2;3;0\r",
        ];
        let mut state = 99u64;
        let mut next = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 33) as usize
        };
        // Rows of one shape (fixed decimals), as most rigs write them: read by `same_shape`.
        let mut fixed: Vec<String> = vec!["time;x;length;force;stim".into()];
        for i in 0..400 {
            fixed.push(format!(
                "{:06.1};{};{:.4};{:08.3};{}",
                i as f64 + 0.5,
                i % 10,
                (i as f64 * 0.01).sin(),
                i,
                i % 2
            ));
        }
        for case in 0..120 {
            let mut lines = if case % 2 == 0 { fixed.clone() } else { base.clone() };
            let k = 60 + next() % 340;
            if case > 0 {
                lines[k] = faults[case % faults.len()].to_owned();
            }
            if case % 6 == 4 {
                // The shape of its neighbours, but not a number where one must end.
                let t = k as f64 - 0.5;
                lines[k] = [format!("{t:06.1};3;0.12x4;{k:08.3};1"), format!("{t:06.1};3;0.1234;{k:08.3};1x")]
                    [case % 12 / 6]
                    .clone();
            }
            if case % 10 == 7 {
                lines[k + 1] = "9".repeat(MAX_LINE_FOR_TEST);
            }
            if case % 4 == 1 {
                lines[0] = "time (ms);x;length [um];force;stim".into();
            }
            let eol = if case % 3 == 0 { "\r\n" } else { "\n" };
            let p = dir.join(format!("par{case}.csv"));
            std::fs::write(&p, lines.join(eol) + eol).unwrap();
            let want = read_with(&p, 1, 1 << 20, 1 << 17, false);
            for chunk in [64, 100, 4096, 1 << 17] {
                let got = read_with(&p, 1, 1 << 20, chunk, true);
                assert_eq!(got, want, "case {case}, line {k}, one thread, chunks of {chunk}");
            }
            for (threads, block) in [(2, 1), (2, 7), (3, 64), (2, 1000), (4, 333)] {
                let got = read_with(&p, threads, block, 1 << 17, true);
                assert_eq!(got, want, "case {case}, line {k}, {threads} threads, blocks of {block}");
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    const MAX_LINE_FOR_TEST: usize = crate::lines::MAX_LINE + 5;

    #[test]
    fn digit_runs() {
        for text in ["", "1", "12345678", "123456789012", "0000000001", "12a45678", "9.5", "99999999999999999999x"] {
            let b = format!("{text};;;;;;;;;");
            let (mut i, mut m) = (0, 0u64);
            let n = digits(b.as_bytes(), &mut i, &mut m);
            let want = text.bytes().take_while(u8::is_ascii_digit).count();
            assert_eq!((n, i), (want, want), "{text}");
            if want <= 19 {
                assert_eq!(m, text[..want].parse::<u64>().unwrap_or(0), "{text}");
            }
        }
        let mut p = 0;
        assert_eq!(fast_number(b"-12.5", &mut p, b'.'), Some(-12.5));
        assert_eq!(p, 5);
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
