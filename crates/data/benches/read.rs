//! CSV reading speed: a 1-million-row, 4-column file (about 36 MB). Run with
//! `scripts/bench.sh read` or `cargo bench -p hillfit-data --bench read`. The `old_*`
//! benches run the reader as it was before the byte-level parser (`benches/old_reader.rs`: the
//! `csv` crate and `str::parse`) on the same file, as the baseline; run one bench per
//! process, alternating, to compare them under the same load: `scripts/bench.sh
//! read-rounds [N] [BENCH]` does that (each run is `cargo bench -p hillfit-data --bench
//! read -- --exact read::old_read_csv_1m_rows`, then `read::read_csv_1m_rows`; a plain
//! filter is a pattern, and `read_csv_1m` would match both).

use std::io::Write;
use std::path::PathBuf;
use std::sync::OnceLock;

fn main() {
    // Written before timing starts, so that no sample includes it.
    file();
    divan::main();
    if let Some(p) = FILE.get() {
        let _ = std::fs::remove_file(p);
    }
}

static FILE: OnceLock<PathBuf> = OnceLock::new();

/// A 1e6-row CSV of realistic-looking numbers, written once per run.
fn file() -> &'static PathBuf {
    FILE.get_or_init(|| {
        let p = std::env::temp_dir().join(format!("hillfit-bench-{}.csv", std::process::id()));
        let mut w = std::io::BufWriter::new(std::fs::File::create(&p).unwrap());
        writeln!(w, "time,length,force,stim").unwrap();
        for i in 0..1_000_000u64 {
            let t = i as f64 * 1e-4;
            writeln!(
                w,
                "{t:.7},{:.9},{:.7},{}",
                (t * 28.0).sin() * 1.575,
                1700.0 + 900.0 * (t * 3.0).cos(),
                (i % 357 < 2) as u8
            )
            .unwrap();
        }
        w.flush().unwrap();
        p
    })
}

#[divan::bench(sample_count = 10)]
fn read_csv_1m_rows() -> usize {
    hillfit_data::read_csv(file()).unwrap().time_s.len()
}

/// The new reader with two parsing threads.
#[divan::bench(sample_count = 10)]
fn read_csv_2threads_1m_rows() -> usize {
    hillfit_data::read_csv_threads(file(), 2).unwrap().time_s.len()
}

#[divan::bench(sample_count = 10)]
fn scan_csv_1m_rows() -> u64 {
    let mut s = 0.0;
    let n = hillfit_data::scan_csv(file(), |r| s += r.force).unwrap();
    divan::black_box(s);
    n
}

mod old_reader;

#[divan::bench(sample_count = 10)]
fn old_read_csv_1m_rows() -> usize {
    old_reader::read_csv(file()).unwrap().time_s.len()
}

#[divan::bench(sample_count = 10)]
fn old_scan_csv_1m_rows() -> u64 {
    let mut s = 0.0;
    let n = old_reader::scan_csv(file(), |r| s += r.force).unwrap();
    divan::black_box(s);
    n
}
