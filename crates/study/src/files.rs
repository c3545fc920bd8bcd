//! A sweep's files in its output folder: `sweep.csv` written in grid order (at once or
//! through resumable chunk files), `optima.csv` streamed from it, and `hillfit merge`'s
//! join of shard folders (`shard.txt` records each share).

use std::fs;
use std::io::{BufRead, BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

use hillfit_data::csvout::CsvWriter;

use crate::optima::{self, Block, FrequencyBest, OPTIMA_HEADER, Point};
use crate::run::{CHUNK, HEADER, PASSIVE_COLUMNS, header, parse_shard, run_chunks, run_range};
use crate::{Grid, StudyError};

/// Grids this large keep their CSVs only: no plots, and nothing held in memory.
pub const PLOT_LIMIT: usize = 200_000;

fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> StudyError {
    let what = what.into();
    move |source| StudyError::Io { what, source }
}

/// `path` with the `sweep.csv` header `head` written; rows follow as the text the
/// sweep's [`CsvWriter`] made (run chunks are copied as they are).
fn create(path: &Path, name: &str, head: &str) -> Result<BufWriter<fs::File>, StudyError> {
    let file = BufWriter::new(fs::File::create(path).map_err(io(format!("creating {name}")))?);
    CsvWriter::with_header(file, head.split(',')).and_then(CsvWriter::into_inner).map_err(io(format!("writing {name}")))
}

/// Run conditions `[start, end)` of `g` into `dir/sweep.csv`; `tick` counts finished
/// conditions.
pub fn write_sweep(
    dir: &Path,
    g: &Grid,
    (start, end): (u64, u64),
    tick: &(dyn Fn(u64) + Sync),
) -> Result<(), StudyError> {
    let mut w = create(&dir.join("sweep.csv"), "sweep.csv", &header(g))?;
    run_range(g, start, end, &mut |text| w.write_all(text.as_bytes()), tick)?;
    w.flush().map_err(io("writing sweep.csv"))
}

/// [`write_sweep`] through chunk files (`chunks/K.csv`, each renamed into place when
/// whole), skipping those already there, then joined into `sweep.csv`: byte for byte the
/// file of an uninterrupted run.
pub fn write_chunked(
    dir: &Path,
    g: &Grid,
    (start, end): (u64, u64),
    tick: &(dyn Fn(u64) + Sync),
) -> Result<(), StudyError> {
    let chunks = dir.join("chunks");
    fs::create_dir_all(&chunks).map_err(io("creating chunks"))?;
    let file = |k: u64| chunks.join(format!("{k:010}.csv"));
    let have = |k: u64| file(k).is_file();
    let mut write = |k: u64, text: &str| -> std::io::Result<()> {
        let part = chunks.join(format!("{k:010}.part"));
        fs::write(&part, text)?;
        fs::rename(&part, file(k))
    };
    run_chunks(g, start, end, &have, &mut write, tick)?;
    let mut w = create(&dir.join("sweep.csv"), "sweep.csv", &header(g))?;
    for k in 0..(end - start).div_ceil(CHUNK) {
        let mut r = fs::File::open(file(k)).map_err(io(format!("reading chunk {k}")))?;
        std::io::copy(&mut r, &mut w).map_err(io("writing sweep.csv"))?;
    }
    w.flush().map_err(io("writing sweep.csv"))?;
    fs::remove_dir_all(&chunks).map_err(io("removing chunks"))
}

/// What [`finish`] read from a finished `sweep.csv`.
pub struct Finished {
    /// Rows of `sweep.csv`.
    pub rows: u64,
    /// The best condition of each frequency.
    pub best: Vec<FrequencyBest>,
    /// Points, blocks and frequencies for the plots; `None` for grids of
    /// [`PLOT_LIMIT`] rows or more.
    pub plot: Option<(Vec<Point>, Vec<Block>, Vec<f64>)>,
}

/// Write `dir/optima.csv` from `dir/sweep.csv`, streaming (memory stays bounded for any
/// grid); points are kept for the plots of small grids.
pub fn finish(dir: &Path) -> Result<Finished, StudyError> {
    let (mut points, mut blocks, mut best, mut freqs) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let file = BufWriter::new(fs::File::create(dir.join("optima.csv")).map_err(io("creating optima.csv"))?);
    let mut w = CsvWriter::with_header(file, OPTIMA_HEADER.split(',')).map_err(io("writing optima.csv"))?;
    let file = fs::File::open(dir.join("sweep.csv")).map_err(io("reading sweep.csv"))?;
    let rows = optima::scan(
        BufReader::new(file),
        "sweep.csv",
        &mut |p| {
            if freqs.len() < PLOT_LIMIT && !freqs.contains(&p.frequency) {
                freqs.push(p.frequency);
            }
            if points.len() < PLOT_LIMIT {
                points.push(*p);
            }
        },
        &mut |b| {
            if blocks.len() < PLOT_LIMIT {
                blocks.push(*b);
            }
            if best.len() < PLOT_LIMIT {
                optima::add_best(&mut best, b);
            }
            optima::optima_row(&mut w, b)
        },
    )?;
    w.into_inner().and_then(|mut w| w.flush()).map_err(io("writing optima.csv"))?;
    let plot = (rows < PLOT_LIMIT as u64).then_some((points, blocks, freqs));
    Ok(Finished { rows, best, plot })
}

/// The text of `shard.txt` for share `spec` (`I/N`) holding conditions `[start, end)` of
/// grid `g`, run from a sweep file whose SHA-256 is `sha256`: four lines (the share,
/// start, end, the grid's length), then `key = value` lines identifying the sweep
/// (`config_sha256` and [`Grid::identity`]).
pub fn shard_txt(spec: &str, (start, end): (u64, u64), g: &Grid, sha256: &str) -> String {
    let mut t = format!("{spec}\n{start}\n{end}\n{}\nconfig_sha256 = \"{sha256}\"\n", g.len());
    for (k, v) in g.identity() {
        t.push_str(&format!("{k} = {}\n", v.replace('\n', "\\n").replace('\r', "\\r")));
    }
    t
}

/// What a shard folder's `shard.txt` says: its share `(i, n)`, the grid's length and
/// the `key = value` pairs that identify its sweep.
struct ShardMeta {
    i: u64,
    n: u64,
    len: u64,
    identity: Vec<(String, String)>,
}

/// Largest `shard.txt` read (its grid lists are at most as long as a sweep file).
const SHARD_TXT_LIMIT: u64 = 64 << 20;

/// A shard folder's `shard.txt`.
fn read_shard(dir: &Path) -> Result<ShardMeta, StudyError> {
    let path = dir.join("shard.txt");
    let mut meta = String::new();
    fs::File::open(&path)
        .and_then(|f| f.take(SHARD_TXT_LIMIT).read_to_string(&mut meta))
        .map_err(|source| StudyError::ShardFolder { dir: dir.to_owned(), path: path.clone(), source })?;
    let l: Vec<&str> = meta.lines().collect();
    let bad = || StudyError::Malformed { path: path.clone() };
    let (i, n) = parse_shard(l.first().ok_or_else(bad)?).map_err(|_| bad())?;
    let len: u64 = l.get(3).and_then(|v| v.parse().ok()).ok_or_else(bad)?;
    let identity: Vec<(String, String)> = l
        .iter()
        .skip(4)
        .map(|line| line.split_once(" = ").map(|(k, v)| (k.to_owned(), v.to_owned())).ok_or_else(bad))
        .collect::<Result<_, _>>()?;
    if !identity.iter().any(|(k, _)| k == "config_sha256") {
        return Err(StudyError::ShardUnidentified { dir: dir.to_owned() });
    }
    Ok(ShardMeta { i, n, len, identity })
}

/// How shard `b` differs from shard `a` (`None`: the same sweep): the grid's axes and
/// keys first (the first three that differ), else the sweep files' SHA-256.
fn difference(a: &[(String, String)], b: &[(String, String)]) -> Option<String> {
    let get = |m: &[(String, String)], k: &str| m.iter().find(|(x, _)| x == k).map(|(_, v)| v.clone());
    let mut keys: Vec<&str> = a.iter().map(|(k, _)| k.as_str()).collect();
    keys.extend(b.iter().map(|(k, _)| k.as_str()).filter(|k| a.iter().all(|(x, _)| x != k)));
    let show = |v: Option<String>| v.unwrap_or_else(|| "(absent)".into());
    let differ: Vec<String> = keys
        .iter()
        .filter(|k| **k != "config_sha256" && get(a, k) != get(b, k))
        .map(|k| format!("{k} = {} here, {} there", show(get(b, k)), show(get(a, k))))
        .collect();
    if !differ.is_empty() {
        let more = if differ.len() > 3 { format!(" (and {} more)", differ.len() - 3) } else { String::new() };
        return Some(format!("{}{more}", differ[..differ.len().min(3)].join("; ")));
    }
    let (ha, hb) = (get(a, "config_sha256"), get(b, "config_sha256"));
    (ha != hb).then(|| format!("the sweep file's SHA-256 is {} here, {} there", show(hb), show(ha)))
}

/// Join the `sweep.csv` of shard folders (any order; each of the N exactly once, all
/// from the same sweep: the same sweep file's SHA-256 and grid in `shard.txt`) into
/// `out/sweep.csv`; returns `(N, grid length)`. A shard of another sweep is refused,
/// naming its folder, the first shard's and what differs.
pub fn merge(shards: &[PathBuf], out: &Path) -> Result<(u64, u64), StudyError> {
    if shards.is_empty() {
        return Err(StudyError::NoShards);
    }
    let mut parts: Vec<(u64, &PathBuf)> = Vec::new();
    let (mut total, mut count) = (None, None);
    let mut first: Option<(&PathBuf, Vec<(String, String)>)> = None;
    for dir in shards {
        let ShardMeta { i, n, len, identity } = read_shard(dir)?;
        if let Some((a, ida)) = &first
            && let Some(what) = difference(ida, &identity)
        {
            return Err(StudyError::ShardOtherSweep { dir: dir.clone(), first: (*a).clone(), what });
        }
        if *count.get_or_insert(n) != n || *total.get_or_insert(len) != len {
            return Err(StudyError::ShardMismatch { dir: dir.clone() });
        }
        first.get_or_insert((dir, identity));
        parts.push((i, dir));
    }
    parts.sort();
    let n = count.unwrap_or(0);
    if parts.len() as u64 != n || parts.iter().enumerate().any(|(k, (i, _))| *i != k as u64) {
        return Err(StudyError::ShardCount { n });
    }
    // Every shard's header is one of the two `sweep.csv` headers, the same in all (the
    // shards' identities already agree on the sweep file, `[passive]` included).
    let passive_header = format!("{HEADER}{PASSIVE_COLUMNS}");
    let mut w: Option<(BufWriter<fs::File>, String)> = None;
    for (_, dir) in &parts {
        let path = dir.join("sweep.csv");
        let file = fs::File::open(&path).map_err(|source| StudyError::Open { path: path.clone(), source })?;
        let mut r = BufReader::new(file);
        let mut head = String::new();
        r.by_ref().take(passive_header.len() as u64 + 2).read_line(&mut head).map_err(io("reading a shard"))?;
        let head = head.trim_end_matches('\n');
        if head != HEADER && head != passive_header {
            return Err(StudyError::Header { path });
        }
        let (w, first) = match &mut w {
            Some(w) => w,
            None => w.insert((create(&out.join("sweep.csv"), "sweep.csv", head)?, head.to_owned())),
        };
        if head != first {
            return Err(StudyError::Header { path });
        }
        std::io::copy(&mut r, w).map_err(io(format!("copying {} into sweep.csv", path.display())))?;
    }
    if let Some((mut w, _)) = w {
        w.flush().map_err(io("writing sweep.csv"))?;
    }
    Ok((n, total.unwrap_or(0)))
}
