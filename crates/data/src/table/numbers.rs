//! Numbers from bytes in place: fields split at the delimiter, the decimal separator
//! fixed by the first number, and the exact fast path for plain rows.

use super::*;

/// Field ranges of `line` split at `delim` into `out`; a field in double quotes has
/// them removed (`""` inside is kept as it is: no number contains one). Errors on a
/// quote left open.
pub(crate) fn split_fields(line: &[u8], delim: u8, out: &mut Vec<(usize, usize)>) -> Result<(), &'static str> {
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

/// The decimal separator of a `;`- or tab-delimited file, set by its first number
/// with a `.` or a `,` (at line `.1`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Decimal {
    Unknown,
    Point(u64),
    Comma(u64),
}

#[derive(Clone, Copy)]
pub(crate) struct Numbers<'a> {
    pub(crate) path: &'a str,
    pub(crate) decimal: Decimal,
}

impl Numbers<'_> {
    #[inline]
    pub(crate) fn parse(&mut self, line: u64, name: &str, cell: &[u8]) -> Result<f64, ReadError> {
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
pub(crate) const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20,
    1e21, 1e22,
];

/// The common number `[-+]digits[<dec>digits]` at `s[*p..]`, read by Clinger's fast
/// path: at most 2^53 as an integer mantissa and at most 22 decimals, so mantissa and
/// power of ten are exact and the one division rounds correctly (the value a full
/// parser gives). `None` for anything else (exponents, more digits, text), which the
/// caller hands to `fast-float2`.
#[inline(always)]
pub(crate) fn fast_number(s: &[u8], p: &mut usize, dec: u8) -> Option<f64> {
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
pub(crate) fn digit_run(s: &[u8], i: usize) -> Option<(u64, usize)> {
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
pub(crate) const POW10_U64: [u64; 9] = [1, 10, 100, 1000, 10_000, 100_000, 1_000_000, 10_000_000, 100_000_000];

/// Read the digits at `s[*i..]` into `m`; returns how many.
#[inline(always)]
pub(crate) fn digits(s: &[u8], i: &mut usize, m: &mut u64) -> usize {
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
pub(crate) const SKIP: u8 = u8::MAX;

/// The fields of a plain row at `s[p..]` (numbers as [`fast_number`] reads them, no
/// quotes, no blanks, exactly `slots.len()` fields; a column not read holds no quote, NUL
/// or line terminator): the values read and where the last field ends. `None` sends
/// the line to the general path, which reads everything else and words the errors.
/// Where each field ended is put in `ends` (offsets from `p`, the first [`SHAPE`]).
#[inline(always)]
pub(crate) fn fast_fields(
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
pub(crate) fn put(v: &mut [f64; 4], slot: u8, x: f64) {
    match slot {
        0 => v[0] = x,
        1 => v[1] = x,
        2 => v[2] = x,
        _ => v[3] = x,
    }
}

/// Rows of at most this many fields have their shape remembered ([`same_shape`]).
pub(crate) const SHAPE: usize = 8;

/// The line at `s[p..]` read as [`fast_line`] reads it, for a line of the same shape as
/// the last (its fields end at `ends`, offsets from `p`, as in files written with a
/// fixed number of decimals): each field is read from where it must start, not from
/// where the field before it ended, so the fields are read at once rather than one
/// after the other; each must end where `ends` says, else `None` (and the caller reads
/// the line field by field). The same values and bounds as [`fast_line`].
#[inline(always)]
pub(crate) fn same_shape(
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
pub(crate) fn fast_row(l: &[u8], delim: u8, slots: &[u8], dec: u8) -> Option<[f64; 4]> {
    fast_fields(l, 0, delim, slots, dec, &mut [0; SHAPE]).filter(|&(_, e)| e == l.len()).map(|(v, _)| v)
}

/// [`fast_fields`] for the line at `s[p..]` of a buffer of lines: the values and where
/// the next line starts. Only a line ended by `\n` or `\r\n` within `s`, of at most
/// [`lines::MAX_LINE`] bytes, is taken (it holds no NUL: see [`fast_fields`]), so what
/// this reads meets the bounds of [`LineReader::next_line`]; a lone `\r`, a line cut
/// by the end of `s` and a blank line are left to it.
#[inline(always)]
pub(crate) fn fast_line(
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
