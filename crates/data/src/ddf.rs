//! Aurora Scientific DMC `.ddf` files (as read by workloopR): a `DMC… Data File` line,
//! `Sample Frequency (Hz): N`, a tab-separated `Calibration Data:` table (channel, units,
//! scale in units/V, offset in V, TADs), a free-text `Test Comments:` block, a
//! `Protocol Array:` ended by an empty line, then `Test Data in Volts:` with a header
//! `Sample AI0 … Stim`. Value = (volts + offset) × scale; time = sample / rate.
//! Files may be Latin-1 (µ in units): bytes are decoded as ISO-8859-1.

use std::io::Read;
use std::path::Path;

use crate::options::{ForceUnit, LengthUnit};

use crate::error::ReadError;
use crate::lines::{LineReader, quote_text};
use crate::trace::Trace;

pub use crate::protocol::{Action, ProtocolStep};

/// The lines of a `.ddf` file, decoded as ISO-8859-1 (a file) or taken as UTF-8 text
/// ([`parse_ddf`]'s argument), within the bounds of [`crate::lines`].
struct Lines<'a, R> {
    path: &'a str,
    r: LineReader<'a, R>,
    latin1: bool,
}

impl<'a, R: Read> Lines<'a, R> {
    fn next(&mut self) -> Result<Option<(u64, String)>, ReadError> {
        let latin1 = self.latin1;
        Ok(self.r.next_line()?.map(|(n, b)| {
            let text =
                if latin1 { b.iter().map(|&c| c as char).collect() } else { String::from_utf8_lossy(b).into_owned() };
            (n, text)
        }))
    }
    /// Advance to the line starting with `marker`; error if the file ends first.
    fn seek(&mut self, marker: &str) -> Result<u64, ReadError> {
        while let Some((n, l)) = self.next()? {
            if l.trim_start().starts_with(marker) {
                return Ok(n);
            }
        }
        Err(ReadError::file(self.path, format!("no {marker:?} section")))
    }
}

fn number(path: &str, line: u64, what: &str, s: &str) -> Result<f64, ReadError> {
    let s = s.trim();
    let v: f64 =
        s.parse().map_err(|_| ReadError::line(path, line, format!("{what}: {} is not a number", quote_text(s))))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(ReadError::line(path, line, format!("{what}: {} is not a finite number", quote_text(s))))
    }
}

/// The ranges header numbers must lie in (INTERFACE.md "Measured data"): wide enough
/// for any rig, narrow enough that times, lengths and forces stay printable and
/// plottable.
pub mod limits {
    /// `Sample Frequency (Hz)`, Hz.
    pub const SAMPLE_HZ: (f64, f64) = (1e-3, 1e7);
    /// Largest calibration scale, units/V, in magnitude (negative for an inverted axis).
    pub const SCALE: f64 = 1e9;
    /// Largest calibration offset, V, in magnitude.
    pub const OFFSET_V: f64 = 1e3;
    /// Protocol times (waits, offsets, durations, s), frequencies (Hz), widths (ms),
    /// counts (pulses, cycles) and amplitudes (file units, in magnitude): from 0 to this.
    pub const PROTOCOL: f64 = 1e6;
    /// Largest `Sample` number: integers up to it are exact in a double.
    pub const SAMPLE: f64 = 9_007_199_254_740_992.0;
}

/// `v` within `[lo, hi]`, or an error naming the file, the line, what it is and the
/// range.
fn in_range(path: &str, line: u64, what: &str, v: f64, (lo, hi): (f64, f64), unit: &str) -> Result<f64, ReadError> {
    if (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        let (v, lo, hi) = (show(v), show(lo), show(hi));
        Err(ReadError::line(path, line, format!("{what} = {v} is out of range: it must be from {lo} to {hi}{unit}")))
    }
}

/// A number for a message: plain within `[1e-4, 1e7]` in magnitude, else in
/// scientific notation (so 1e308 is not written with 309 digits).
fn show(v: f64) -> String {
    if v == 0.0 || (1e-4..=1e7).contains(&v.abs()) { format!("{v}") } else { format!("{v:e}") }
}

/// A protocol action's parameter names with their units, in the file's order.
fn params(path: &str, line: u64, action: &str, text: &str, names: &[(&str, &str)]) -> Result<Vec<f64>, ReadError> {
    let want = names.len();
    let v: Vec<f64> = text.split(',').map(|p| number(path, line, action, p)).collect::<Result<_, _>>()?;
    if v.len() < want {
        return Err(ReadError::line(path, line, format!("{action} needs {want} parameters, found {}", v.len())));
    }
    for (&x, (name, unit)) in v.iter().zip(names) {
        let lo = if *name == "amplitude" { -limits::PROTOCOL } else { 0.0 };
        in_range(path, line, &format!("{action} {name}"), x, (lo, limits::PROTOCOL), unit)?;
    }
    Ok(v)
}

fn parse_action(path: &str, line: u64, name: &str, text: &str) -> Result<Action, ReadError> {
    Ok(match name {
        "Stimulus-Train" => {
            let names = [
                ("offset", " s"),
                ("pulse frequency", " Hz"),
                ("width", " ms"),
                ("pulses", ""),
                ("train frequency", " Hz"),
            ];
            let p = params(path, line, name, text, &names)?;
            if p[3].fract() != 0.0 {
                return Err(ReadError::line(path, line, format!("{name} pulses = {}: must be a whole number", p[3])));
            }
            Action::StimulusTrain {
                offset_s: p[0],
                pulse_hz: p[1],
                width_ms: p[2],
                pulses: p[3] as u32,
                train_hz: p[4],
            }
        }
        "Sine Wave" => {
            let p = params(
                path,
                line,
                name,
                text,
                &[("frequency", " Hz"), ("amplitude", " (file units)"), ("cycles", "")],
            )?;
            Action::SineWave { frequency_hz: p[0], amplitude: p[1], cycles: p[2] }
        }
        "Stimulus-Twitch" => {
            let p = params(path, line, name, text, &[("offset", " s"), ("width", " ms")])?;
            Action::StimulusTwitch { offset_s: p[0], width_ms: p[1] }
        }
        "Stimulus-Tetanus" => {
            let names = [("offset", " s"), ("pulse frequency", " Hz"), ("width", " ms"), ("duration", " s")];
            let p = params(path, line, name, text, &names)?;
            Action::StimulusTetanus { offset_s: p[0], pulse_hz: p[1], width_ms: p[2], duration_s: p[3] }
        }
        "Stop" => Action::Stop,
        other => {
            return Err(ReadError::line(
                path,
                line,
                format!(
                    "unknown protocol action {} (known: Stimulus-Train, Sine Wave, Stimulus-Twitch, Stimulus-Tetanus, Stop)",
                    quote_text(other)
                ),
            ));
        }
    })
}

/// Read a `.ddf` file: position from the first channel with length units, force from
/// the first with force units, stimulus from the `Stim` column. The file is read as a
/// stream of bounded lines (INTERFACE.md "Measured data"; [`crate::lines`]): the first
/// line is checked before anything else is read, so a file that is not a DMC data file
/// fails at once whatever its size.
pub fn read_ddf(path: &Path) -> Result<Trace, ReadError> {
    let name = path.display().to_string();
    let file = crate::lines::open(path, &name)?;
    parse(&name, Lines { path: &name, r: LineReader::new(&name, file, 1 << 16), latin1: true })
}

/// Parse the text of a `.ddf` file (see [`read_ddf`]); `name` is used in messages.
pub fn parse_ddf(name: &str, text: &str) -> Result<Trace, ReadError> {
    parse(name, Lines { path: name, r: LineReader::new(name, text.as_bytes(), 1 << 16), latin1: false })
}

/// `(volts + offset) × scale` for a data cell, finite or an error naming file, line and column.
fn scaled(name: &str, line: u64, column: &str, volts: f64, offset: f64, scale: f64) -> Result<f64, ReadError> {
    let v = (volts + offset) * scale;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(ReadError::line(
            name,
            line,
            format!("{}: ({volts} V + offset {offset} V) × scale {scale} is not a finite number", quote_text(column)),
        ))
    }
}

fn parse<R: Read>(name: &str, mut ls: Lines<'_, R>) -> Result<Trace, ReadError> {
    match ls.next()? {
        Some((_, l)) if l.starts_with("DMC") && l.contains("Data File") => {}
        _ => return Err(ReadError::line(name, 1, "not a DMC data file: the first line must match \"DMC… Data File\"")),
    }
    let (rate, cal_line) = header(name, &mut ls)?;
    let (pos, force) = calibration(name, &mut ls, cal_line)?;
    ls.seek("Protocol Array:")?;
    let protocol = protocol(name, &mut ls)?;
    ls.seek("Test Data in Volts:")?;
    let tr = Trace {
        source: name.to_owned(),
        length_unit: Some(pos.unit),
        force_unit: Some(force.unit),
        protocol,
        ..Default::default()
    };
    data(name, &mut ls, rate, &pos, &force, tr)
}

/// The sample rate, Hz, and the line of `Calibration Data:`.
fn header<R: Read>(name: &str, ls: &mut Lines<'_, R>) -> Result<(f64, u64), ReadError> {
    let mut rate = None;
    let cal_line = loop {
        let Some((n, l)) = ls.next()? else {
            return Err(ReadError::file(name, "no \"Calibration Data:\" section"));
        };
        if let Some(v) = l.strip_prefix("Sample Frequency (Hz):") {
            let r = number(name, n, "Sample Frequency (Hz)", v)?;
            rate = Some(in_range(name, n, "Sample Frequency (Hz)", r, limits::SAMPLE_HZ, " Hz")?);
        }
        if l.starts_with("Calibration Data:") {
            break n;
        }
    };
    Ok((rate.ok_or_else(|| ReadError::file(name, "no \"Sample Frequency (Hz):\" line"))?, cal_line))
}

/// A data channel chosen by its units `U`: its name, units and calibration.
struct Channel<U> {
    name: String,
    unit: U,
    scale: f64,
    offset: f64,
}

/// The position and force channels, the first with length and with force units.
type Channels = (Channel<LengthUnit>, Channel<ForceUnit>);

fn calibration<R: Read>(name: &str, ls: &mut Lines<'_, R>, cal_line: u64) -> Result<Channels, ReadError> {
    let mut table: Vec<(u64, Vec<String>)> = Vec::new();
    for _ in 0..5 {
        let (n, l) = ls.next()?.ok_or_else(|| ReadError::line(name, cal_line, "calibration table is cut short"))?;
        table.push((n, l.split('\t').map(str::to_owned).collect()));
    }
    let row = |label: &str| {
        table
            .iter()
            .find(|(_, r)| r.first().is_some_and(|c| c.trim() == label))
            .map(|(n, r)| (*n, r.as_slice()))
            .ok_or_else(|| ReadError::line(name, cal_line, format!("calibration table has no {label:?} row")))
    };
    let (_, channels) = row("Channel")?;
    let (_, units) = row("Units")?;
    let (sl, scales) = row("Scale (units/V)")?;
    let (ol, offsets) = row("Offset (volts)")?;
    let cal = |i: usize, r: &[String], line: u64, what: &str, limit: f64, unit: &str| -> Result<f64, ReadError> {
        let cell = r.get(i).map_or("", |s| s.as_str());
        let what = format!("{what} of {}", quote_text(channels[i].trim()));
        let v = number(name, line, &what, cell)?;
        in_range(name, line, &what, v, (-limit, limit), unit)
    };
    // Every channel's calibration is checked, used or not: a number out of range means a
    // corrupt table.
    for (i, c) in channels.iter().enumerate().skip(1) {
        if c.trim().is_empty() {
            continue;
        }
        cal(i, scales, sl, "scale", limits::SCALE, " units/V")?;
        cal(i, offsets, ol, "offset", limits::OFFSET_V, " V")?;
    }
    let channel = |i: usize, k: f64| -> Result<(String, f64, f64), ReadError> {
        let scale = cal(i, scales, sl, "scale", limits::SCALE, " units/V")?;
        Ok((channels[i].trim().to_owned(), k * scale, cal(i, offsets, ol, "offset", limits::OFFSET_V, " V")?))
    };
    let (mut pos, mut force) = (None, None);
    for i in 1..channels.len() {
        let u = units.get(i).map_or("", |u| u.trim());
        let lu = match u {
            "mm" => Some((LengthUnit::Mm, 1.0)),
            "m" => Some((LengthUnit::M, 1.0)),
            // µ as Latin-1 (one byte) or as UTF-8 read byte by byte.
            "um" | "\u{b5}m" | "\u{c2}\u{b5}m" => Some((LengthUnit::Mm, 1e-3)),
            _ => None,
        };
        let fu = match u {
            "mN" => Some(ForceUnit::MN),
            "N" => Some(ForceUnit::N),
            _ => None,
        };
        if pos.is_none()
            && let Some((unit, k)) = lu
        {
            let (name, scale, offset) = channel(i, k)?;
            pos = Some(Channel { name, unit, scale, offset });
        }
        if force.is_none()
            && let Some(unit) = fu
        {
            let (name, scale, offset) = channel(i, 1.0)?;
            force = Some(Channel { name, unit, scale, offset });
        }
    }
    let found = || {
        let u: Vec<String> =
            units.iter().skip(1).map(|u| u.trim()).filter(|u| !u.is_empty()).take(12).map(quote_text).collect();
        u.join(", ")
    };
    let pos = pos.ok_or_else(|| {
        ReadError::file(name, format!("no channel with length units (mm, m, µm); units found: {}", found()))
    })?;
    let force = force.ok_or_else(|| {
        ReadError::file(name, format!("no channel with force units (mN, N); units found: {}", found()))
    })?;
    Ok((pos, force))
}

/// The protocol array: rows until an empty line.
fn protocol<R: Read>(name: &str, ls: &mut Lines<'_, R>) -> Result<Vec<ProtocolStep>, ReadError> {
    let mut protocol = Vec::new();
    let mut started = false;
    while let Some((n, l)) = ls.next()? {
        if l.trim().is_empty() {
            if started {
                break;
            }
            continue;
        }
        started = true;
        let f: Vec<&str> = l.split('\t').collect();
        if f.len() < 2 {
            return Err(ReadError::line(name, n, "protocol row needs a wait time and an action"));
        }
        let wait_s =
            in_range(name, n, "protocol wait", number(name, n, "protocol wait", f[0])?, (0.0, limits::PROTOCOL), " s")?;
        let action = parse_action(name, n, f[1].trim(), f.get(3).copied().unwrap_or(""))?;
        protocol.push(ProtocolStep { wait_s, action, port: f.get(2).map_or("", |p| p.trim()).to_owned() });
    }
    Ok(protocol)
}

/// The data rows after `Test Data in Volts:`, calibrated, into `tr`.
fn data<R: Read>(
    name: &str,
    ls: &mut Lines<'_, R>,
    rate: f64,
    pos: &Channel<LengthUnit>,
    force: &Channel<ForceUnit>,
    mut tr: Trace,
) -> Result<Trace, ReadError> {
    let (hl, header) = loop {
        let (n, l) = ls.next()?.ok_or_else(|| ReadError::file(name, "no data header after \"Test Data in Volts:\""))?;
        if !l.trim().is_empty() {
            break (n, l.split('\t').map(|h| h.trim().to_owned()).collect::<Vec<_>>());
        }
    };
    let col = |c: &str| {
        header
            .iter()
            .position(|h| h == c)
            .ok_or_else(|| ReadError::line(name, hl, format!("data header has no {} column", quote_text(c))))
    };
    let (si, pc, fc) = (col("Sample")?, col(&pos.name)?, col(&force.name)?);
    let stim_col = header.iter().position(|h| h == "Stim");
    let mut zero_row = false;
    while let Some((n, l)) = ls.next()? {
        if l.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = l.split('\t').collect();
        if f.len() != header.len() {
            return Err(ReadError::line(
                name,
                n,
                format!("row has {} fields, the header has {}", f.len(), header.len()),
            ));
        }
        // Every cell must be a number, used or not: a text cell means a corrupt row.
        for (c, cell) in f.iter().enumerate() {
            if !matches!(cell.trim().parse::<f64>(), Ok(v) if v.is_finite()) {
                return Err(ReadError::line(
                    name,
                    n,
                    format!("{}: {} is not a number", quote_text(&header[c]), quote_text(cell.trim())),
                ));
            }
        }
        let sample = in_range(name, n, "Sample", number(name, n, "Sample", f[si])?, (0.0, limits::SAMPLE), "")?;
        if sample.fract() != 0.0 {
            return Err(ReadError::line(name, n, format!("Sample = {sample}: must be a whole number")));
        }
        let t = sample / rate;
        if let Some(&last) = tr.time_s.last()
            && t <= last
        {
            return Err(ReadError::line(
                name,
                n,
                format!("Sample = {sample} does not increase (the row before is t = {last} s, this one t = {t} s)"),
            ));
        }
        // The DMC software ends a record with a row whose every channel reads exactly
        // 0 V; whether this row is one is known once the file ends.
        zero_row = f.iter().enumerate().all(|(c, cell)| c == si || cell.trim().parse::<f64>() == Ok(0.0));
        tr.time_s.push(t);
        let v = |c: usize, (offset, scale): (f64, f64)| {
            scaled(name, n, &header[c], number(name, n, &header[c], f[c])?, offset, scale)
        };
        tr.length.push(v(pc, (pos.offset, pos.scale))?);
        tr.force.push(v(fc, (force.offset, force.scale))?);
        if let Some(c) = stim_col {
            tr.stim.push(number(name, n, "Stim", f[c])? != 0.0);
        }
    }
    if tr.time_s.is_empty() {
        return Err(ReadError::file(name, "no data rows"));
    }
    tr.artefact_rows = usize::from(zero_row && tr.time_s.len() > 1);
    Ok(tr)
}
