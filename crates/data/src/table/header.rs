//! The header row: its delimiter, the columns of each role and their units, a `# hillfit
//! synth:` line before it, and the notes on what was read.

use super::*;
use crate::options::MN_PER_GRAM_FORCE;

pub(crate) fn is_blank(line: &[u8]) -> bool {
    line.iter().all(u8::is_ascii_whitespace)
}

/// The columns the reader uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Kind {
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
pub(crate) enum Unit {
    Time(f64),
    Length(LengthUnit, f64),
    /// The unit stored and the factor that brings a value to it (gf → mN: 9.80665).
    Force(ForceUnit, f64),
    Any,
}

pub(crate) fn unit_of(kind: Kind, unit: &str) -> Option<Unit> {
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
pub(crate) fn classify(cell: &str) -> Result<Option<(Kind, Option<Unit>)>, String> {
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

pub(crate) const ACCEPTED: &str = "accepted (any case): time or t, length or position, force, stim (stimulus, ttl); \
units as in \"Time (s)\", \"Length [mm]\", \"force_N\" (time s, ms; length mm, m, µm, L0; force N, mN, g, P0)";

/// Whether an unread heading looks like a stimulus channel (so that leaving it out
/// would silently drop the pulses).
pub(crate) fn looks_like_stim(cell: &str) -> bool {
    let c = cell.to_ascii_lowercase();
    ["stim", "ttl", "trigger", "pulse"].iter().any(|w| c.contains(w))
}

/// The header as understood, for one delimiter.
#[derive(Clone, Debug)]
pub(crate) struct Header {
    pub(crate) delim: u8,
    pub(crate) columns: Vec<String>,
    /// Column index and unit of time, length, force and stim (first match of each).
    pub(crate) found: [Option<(usize, Option<Unit>)>; 4],
    /// The first column of ours with an unknown unit.
    pub(crate) bad_unit: Option<String>,
    /// The first role given by two columns: `(role, first column, second column)`,
    /// column indices from 0.
    pub(crate) twice: Option<(Kind, usize, usize)>,
    /// The first unread column whose heading looks like a stimulus channel.
    pub(crate) stim_like: Option<usize>,
}

impl Header {
    pub(crate) fn parse(line: &str, delim: u8, ranges: &mut Vec<(usize, usize)>) -> Result<Header, &'static str> {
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
pub(crate) fn sniff(path: &str, line_no: u64, line: &str) -> Result<Header, ReadError> {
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

/// The first line of a `hillfit synth` file: the units of its unit-less header.
pub const SYNTH_LINE: &str = "# hillfit synth:";

/// The units a `# hillfit synth:` comment states: `length in L0 (L0 = 7.3 mm)`,
/// `force in P0 (P0 = 60 N)`, as `(L0 mm, P0 N)`.
pub(crate) fn synth_units(line: &str) -> Option<(f64, f64)> {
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
pub(crate) type SynthScale = Option<(f64, f64)>;

/// The header: the first line that is neither blank nor a `#` comment (a UTF-8 byte
/// order mark dropped), sniffed; and what a `# hillfit synth:` comment before it said.
pub(crate) fn read_header<R: std::io::Read>(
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
pub(crate) struct HeaderColumns {
    /// Index and divisor to seconds.
    pub(crate) time: (usize, f64),
    /// Index, unit named in the header, and divisor to that unit.
    pub(crate) length: (usize, Option<LengthUnit>, f64),
    /// Index, unit named in the header, and factor to that unit.
    pub(crate) force: (usize, Option<ForceUnit>, f64),
    pub(crate) stim: Option<usize>,
}

pub(crate) fn columns_of(header: &Header, name: &str, hl: u64) -> Result<HeaderColumns, ReadError> {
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
pub(crate) fn notes_of(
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
pub(crate) fn roles_note(name: &str, header: &Header) -> Option<String> {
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
