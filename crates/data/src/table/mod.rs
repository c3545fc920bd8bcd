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

mod header;
mod numbers;
mod rows;

pub use crate::options::MN_PER_GRAM_FORCE;
pub use header::SYNTH_LINE;
use header::*;
use numbers::*;
use rows::*;
/// One data row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Row {
    pub time: f64,
    pub length: f64,
    pub force: f64,
    /// `None` when the file has no `stim` column.
    pub stim: Option<bool>,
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
mod tests;
