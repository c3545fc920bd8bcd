//! The CSV reader as it was before the byte-level parser (the `csv` crate, `str::parse` per cell),
//! kept only as the baseline that `benches/read.rs` measures the new reader against.

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use hillfit_data::table::Row;
use hillfit_data::{ReadError, Trace};

fn line_err(path: &str, line: u64, msg: impl Into<String>) -> ReadError {
    ReadError::Line { path: path.to_owned(), line, msg: msg.into() }
}

fn parse(path: &str, line: u64, name: &str, cell: &[u8]) -> Result<f64, ReadError> {
    let text = std::str::from_utf8(cell).map_err(|_| line_err(path, line, format!("{name}: not text")))?;
    let v: f64 = text
        .trim()
        .parse()
        .map_err(|_| line_err(path, line, format!("{name}: {:?} is not a number", String::from_utf8_lossy(cell))))?;
    if !v.is_finite() {
        return Err(line_err(path, line, format!("{name}: {text} is not a finite number")));
    }
    Ok(v)
}

pub fn scan_csv<F: FnMut(Row)>(path: &Path, mut each: F) -> Result<u64, ReadError> {
    let name = path.display().to_string();
    let file = File::open(path).map_err(|e| ReadError::Io { path: name.clone(), msg: e.to_string() })?;
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(false)
        .buffer_capacity(1 << 20)
        .from_reader(BufReader::with_capacity(1 << 20, file));
    let headers = rdr.byte_headers().map_err(|e| csv_error(&name, e))?.clone();
    let find = |names: &[&str]| {
        headers.iter().position(|h| {
            let h = String::from_utf8_lossy(h).trim().trim_start_matches('\u{feff}').to_ascii_lowercase();
            names.contains(&h.as_str())
        })
    };
    let col = |names: &[&str], what: &str| {
        find(names).ok_or_else(|| line_err(&name, 1, format!("header has no {what} column")))
    };
    let (ti, li, fi) =
        (col(&["time", "t"], "time")?, col(&["length", "position"], "length")?, col(&["force"], "force")?);
    let si = find(&["stim"]);
    let mut rec = csv::ByteRecord::new();
    let mut n = 0u64;
    let mut last_t = f64::NEG_INFINITY;
    while rdr.read_byte_record(&mut rec).map_err(|e| csv_error(&name, e))? {
        let line = rec.position().map_or(n + 2, |p| p.line());
        let time = parse(&name, line, "time", &rec[ti])?;
        if time <= last_t {
            return Err(line_err(&name, line, format!("time {time} does not increase (previous {last_t})")));
        }
        last_t = time;
        let length = parse(&name, line, "length", &rec[li])?;
        let force = parse(&name, line, "force", &rec[fi])?;
        let stim = match si {
            Some(i) => Some(parse(&name, line, "stim", &rec[i])? != 0.0),
            None => None,
        };
        each(Row { time, length, force, stim });
        n += 1;
    }
    Ok(n)
}

fn csv_error(path: &str, e: csv::Error) -> ReadError {
    let line = e.position().map_or(0, |p| p.line());
    ReadError::Line { path: path.to_owned(), line, msg: e.to_string() }
}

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
