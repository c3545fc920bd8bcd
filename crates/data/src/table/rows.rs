//! The rows of a file: one row at a time, plain rows straight from the read buffer, and
//! blocks of whole lines parsed by several threads; [`scan`] drives them.

use super::*;

/// How the data rows of a file are read: the header's columns, units and delimiter,
/// and the decimal separator found so far.
#[derive(Clone)]
pub(crate) struct RowParser<'a> {
    pub(crate) name: &'a str,
    pub(crate) delim: u8,
    pub(crate) slots: Vec<u8>,
    /// Columns of time, length, force.
    pub(crate) cols: [usize; 3],
    pub(crate) stim: Option<usize>,
    pub(crate) time_div: f64,
    pub(crate) length_div: f64,
    /// Factor bringing force to its stored unit (grams-force → mN).
    pub(crate) force_mul: f64,
    pub(crate) nums: Numbers<'a>,
    pub(crate) ranges: Vec<(usize, usize)>,
    pub(crate) last_t: f64,
    /// Whether [`RowParser::plain_rows`] reads (see [`Par`]).
    pub(crate) plain: bool,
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
pub(crate) const BATCH: usize = 256;

pub(crate) struct Batch {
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
pub(crate) struct Block {
    pub(crate) time: Vec<f64>,
    pub(crate) length: Vec<f64>,
    pub(crate) force: Vec<f64>,
    pub(crate) stim: Vec<bool>,
    /// Lines in the block, and the line of its first data row (0: none).
    pub(crate) lines: u64,
    pub(crate) first_row_line: u64,
    /// The first fault, if any (rows before it are kept).
    pub(crate) fault: Option<ReadError>,
}

/// Parse the lines of `bytes` into `b` (emptied first); the bytes are handed back.
pub(crate) fn parse_block(parser: &RowParser<'_>, bytes: Vec<u8>, b: &mut Block) -> Vec<u8> {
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
pub(crate) fn shifted(e: ReadError, by: u64) -> ReadError {
    match e {
        ReadError::Line { path, line, msg } => ReadError::Line { path, line: line + by, msg },
        e => e,
    }
}

/// A reading thread of [`parallel`]: parse the blocks it is handed until the jobs end,
/// reusing spare buffers and blocks.
pub(crate) fn worker(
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
pub(crate) fn parallel<R: std::io::Read, S: Sink>(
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
pub(crate) struct Par {
    pub(crate) min_bytes: u64,
    pub(crate) block: Option<usize>,
    pub(crate) chunk: usize,
    pub(crate) plain: bool,
}

pub(crate) const PAR: Par = Par { min_bytes: 1 << 20, block: None, chunk: 1 << 17, plain: true };

/// Read `path`'s header and stream its rows to `sink`: one at a time, plain rows from
/// the read buffer, and the rest of a large file in blocks on `threads` threads (see
/// [`Par`]); what the header said and how the numbers were read.
pub(crate) fn scan<S: Sink>(path: &Path, sink: &mut S, threads: usize, par: Par) -> Result<CsvLayout, ReadError> {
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
