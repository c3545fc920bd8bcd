//! Readers: the real workloopR files, and malformed input answered with an error that
//! names the file and the fault (never a panic).

use std::fs;
use std::path::PathBuf;

use hillfit_data::{DataOptions, ForceUnit, LengthUnit, Offset};
use hillfit_data::{ReadError, read_csv, read_ddf, read_trace};
use hillfit_model::params::Muscle;

use crate::fixture;

fn scratch(name: &str, text: &[u8]) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hillfit-data-{}", std::process::id()));
    fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    fs::write(&p, text).unwrap();
    p
}

#[test]
fn ddf_channels_units_protocol_and_pulses() {
    let tr = read_ddf(&fixture("workloopR/workloop.ddf")).unwrap();
    assert_eq!(tr.time_s.len(), 3244);
    assert_eq!(tr.length_unit, Some(LengthUnit::Mm));
    assert_eq!(tr.force_unit, Some(ForceUnit::MN));
    // First row: AI0 0.503939 V × 1 mm/V; AI1 0.609743 V × 500 mN/V.
    assert!((tr.length[0] - 0.503939).abs() < 1e-12 && (tr.force[0] - 304.8715).abs() < 1e-9);
    assert!((tr.time_s[1] - 1e-4).abs() < 1e-15);
    assert_eq!(tr.cycle_frequency(), Some(28.0));
    assert_eq!(tr.train_frequency(), Some(28.0));
    let p = tr.pulse_times();
    assert_eq!(p.len(), 24, "4 pulses in each of 6 cycles");
    assert!((p[0] - 0.0121).abs() < 1e-12 && (p[1] - 0.0154).abs() < 1e-12);
    let m = tr.normalise(&DataOptions::default(), &Muscle { l0: 10.0, p0: 2.0, ..Default::default() }, 0.0075).unwrap();
    assert_eq!(m.trains.len(), 6);
    assert!(m.trains.iter().all(|t| t.pulses.len() == 4));
    assert!((m.length_l0[0] - 0.0503939).abs() < 1e-12, "mm / l0");
    assert!((m.force_p0[0] - 0.30487150 / 2.0).abs() < 1e-9, "mN / 1000 / p0");
}

#[test]
fn twitch_and_tetanus_protocols() {
    let tw = read_ddf(&fixture("workloopR/twitch.ddf")).unwrap();
    assert_eq!(tw.time_s.len(), 4001);
    assert_eq!(tw.pulse_times(), vec![0.1001], "the stimulus channel rises at sample 1001");
    let te = read_ddf(&fixture("workloopR/tetanus.ddf")).unwrap();
    assert_eq!(te.pulse_times().len(), 22);
    assert!(te.cycle_frequency().is_none());
}

#[test]
fn csv_with_workloopr_headers_and_units() {
    let tr = read_csv(&fixture("workloopR/twitch_csv/twitch004.ddf.csv")).unwrap();
    assert_eq!(tr.time_s.len(), 4001);
    assert_eq!(tr.pulse_times().len(), 1);
    let opts = DataOptions {
        length_unit: Some(LengthUnit::Mm),
        force_unit: Some(ForceUnit::MN),
        gear_ratio: Some(2.0),
        force_offset: Offset::Keyword("baseline".into()),
        ..Default::default()
    };
    let m = tr.normalise(&opts, &Muscle { l0: 5.0, p0: 1.0, ..Default::default() }, 0.0075).unwrap();
    let before: Vec<f64> =
        m.time_s.iter().zip(&m.force_p0).filter(|(t, _)| **t < m.pulses[0]).map(|(_, f)| *f).collect();
    let mean = before.iter().sum::<f64>() / before.len() as f64;
    assert!(mean.abs() < 1e-12, "baseline removed: {mean}");
    assert!((m.length_l0[0] - (-6.004655 / 2.0 / 5.0)).abs() < 1e-12, "position ÷ gear ÷ l0");
}

fn err(r: Result<hillfit_data::Trace, ReadError>) -> String {
    match r {
        Err(e) => e.to_string(),
        Ok(_) => panic!("accepted"),
    }
}

#[test]
fn workloopr_malformed_examples_are_errors_naming_the_fault() {
    let e = err(read_ddf(&fixture("workloopR/testthat/bad_units.ddf")));
    assert!(e.contains("bad_units.ddf") && e.contains("units") && e.contains("inch"), "{e}");
    let e = err(read_ddf(&fixture("workloopR/testthat/invalid_exp.ddf")));
    assert!(e.contains("invalid_exp.ddf") && e.contains("line 17") && e.contains("Stimulus-Strange"), "{e}");
    let e = err(read_ddf(&fixture("workloopR/testthat/non-numeric.ddf")));
    assert!(e.contains("non-numeric.ddf") && e.contains("line 26"), "{e}");
    // A CSV without time/length/force columns.
    let e = err(read_csv(&fixture("workloopR/testthat/manual_import.csv")));
    assert!(e.contains("manual_import.csv") && e.contains("line 1") && e.contains("time"), "{e}");
}

#[test]
fn malformed_csv_files_name_file_and_line() {
    for (name, text, needle) in [
        ("ragged.csv", "time,length,force\n0,1,2\n0.1,1\n", "line 3"),
        ("text.csv", "time,length,force\n0,1,2\n0.1,abc,2\n", "line 3"),
        ("nan.csv", "time,length,force\n0,1,2\n0.1,NaN,2\n", "line 3"),
        ("back.csv", "time,length,force\n0,1,2\n0.2,1,2\n0.1,1,2\n", "line 4"),
        ("same.csv", "time,length,force\n0,1,2\n0,1,2\n", "line 3"),
        ("empty.csv", "time,length,force\n", "no data rows"),
        ("nohead.csv", "", "no time column"),
        ("noforce.csv", "time,length\n0,1\n", "force"),
    ] {
        let p = scratch(name, text.as_bytes());
        let e = err(read_csv(&p));
        assert!(e.contains(name) && e.contains(needle), "{name}: {e}");
    }
}

#[test]
fn malformed_ddf_files_name_file_and_line() {
    let good = fs::read(fixture("workloopR/workloop.ddf")).unwrap();
    let text = String::from_utf8(good.clone()).unwrap();
    let cases: Vec<(&str, String, &str)> = vec![
        ("nohdr.ddf", text.replacen("DMCv5.3 Data File", "Hello", 1), "line 1"),
        ("norate.ddf", text.replacen("Sample Frequency (Hz): 10000", "", 1), "Sample Frequency"),
        ("zerorate.ddf", text.replacen("Sample Frequency (Hz): 10000", "Sample Frequency (Hz): 0", 1), "line 2"),
        ("nodata.ddf", text.split("Test Data in Volts:").next().unwrap().to_owned(), "Test Data in Volts"),
        ("cut.ddf", text.replacen("26\t", "26\t0.1\n", 1), "line"),
        ("scale.ddf", text.replacen("1.000000\t500.000000", "x\t500.000000", 1), "line 9"),
    ];
    for (name, body, needle) in cases {
        let p = scratch(name, body.as_bytes());
        let e = err(read_ddf(&p));
        assert!(e.contains(name) && e.contains(needle), "{name}: {e}");
    }
    // Latin-1 µ in units reads as micrometres.
    let mut latin = good.clone();
    let at = text.find("Units\tmm").unwrap() + 6;
    latin.splice(at..at + 2, [0xB5u8, b'm']);
    let tr = read_ddf(&scratch("latin.ddf", &latin)).unwrap();
    assert!((tr.length[0] - 0.503939e-3).abs() < 1e-15, "µm → mm");
    assert!(read_trace(&scratch("x.txt", b"time,length,force\n0,1,2\n")).is_ok());
}

#[test]
fn random_bytes_never_panic() {
    // A cheap fuzz: truncations and byte flips of a valid file are errors or traces.
    let good = fs::read(fixture("workloopR/twitch.ddf")).unwrap();
    let mut state = 12345u64;
    for i in 0..200 {
        let mut b = good[..(good.len() * (i + 1) / 200).min(good.len())].to_vec();
        for _ in 0..5 {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let k = (state >> 33) as usize % b.len().max(1);
            if let Some(x) = b.get_mut(k) {
                *x = (state >> 20) as u8;
            }
        }
        let p = scratch("fuzz.ddf", &b);
        let _ = read_ddf(&p);
        let p = scratch("fuzz.csv", &b);
        let _ = read_csv(&p);
    }
}

/// Peak resident memory of this process so far, bytes (Linux).
fn peak_rss() -> Option<u64> {
    let s = fs::read_to_string("/proc/self/status").ok()?;
    let kb: u64 = s.lines().find(|l| l.starts_with("VmHWM:"))?.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

#[test]
fn scanning_streams_in_bounded_memory() {
    // 2 million rows, ~70 MB: streaming keeps the peak far below the file's size.
    let p = std::env::temp_dir().join(format!("hillfit-stream-{}.csv", std::process::id()));
    {
        use std::io::Write;
        let mut w = std::io::BufWriter::new(fs::File::create(&p).unwrap());
        writeln!(w, "time,length,force,stim").unwrap();
        for i in 0..2_000_000u64 {
            writeln!(w, "{:.7},{:.9},{:.7},0", i as f64 * 1e-4, (i as f64).sin(), (i as f64).cos()).unwrap();
        }
    }
    let size = fs::metadata(&p).unwrap().len();
    let Some(before) = peak_rss() else { return };
    let mut sum = 0.0;
    let n = hillfit_data::scan_csv(&p, |r| sum += r.force).unwrap();
    let grew = peak_rss().unwrap().saturating_sub(before);
    fs::remove_file(&p).unwrap();
    assert_eq!(n, 2_000_000);
    assert!(grew < size / 4, "peak memory grew by {grew} bytes reading a {size}-byte file");
}

#[test]
fn threads_do_not_change_what_is_read() {
    // 3 MB: read_csv parses it in blocks on several threads; the trace and the errors
    // are those of one thread.
    use std::fmt::Write;
    let mut text = String::from("# rig\nTime (ms);Length (mm);Force (mN);stim\n");
    for i in 0..100_000u64 {
        let _ = writeln!(
            text,
            "{};{:.6};{:.4};{}",
            i,
            (i as f64 * 0.01).sin(),
            1e3 + (i as f64).cos(),
            (i % 50 == 0) as u8
        );
    }
    let p = scratch("threads.csv", text.as_bytes());
    let one = hillfit_data::read_csv_threads(&p, 1).unwrap();
    assert_eq!(one.time_s.len(), 100_000);
    for n in [0, 2, 3, 8] {
        assert!(hillfit_data::read_csv_threads(&p, n).unwrap() == one, "{n} threads");
    }
    assert!(read_csv(&p).unwrap() == one);
    for (at, bad) in [(70_000, "x"), (99_990, "1;2;3;0"), (250, "7;1;2;0")] {
        let mut t = text.clone();
        let line = t.lines().nth(at).unwrap().to_owned();
        t = t.replacen(&format!("\n{line}\n"), &format!("\n{bad}\n"), 1);
        let p = scratch("threads-bad.csv", t.as_bytes());
        let e1 = hillfit_data::read_csv_threads(&p, 1).unwrap_err();
        let e2 = hillfit_data::read_csv_threads(&p, 2).unwrap_err();
        assert_eq!(e1, e2);
        assert!(e1.to_string().contains(&format!("line {}", at + 1)), "{e1}");
    }
}

mod properties {
    use std::fs;

    use proptest::prelude::*;
    use proptest::test_runner::{Config, RngSeed};

    use super::scratch;
    use crate::fixture;

    fn seeded() -> Config {
        Config { cases: 200, rng_seed: RngSeed::Fixed(2831), ..Config::default() }
    }

    proptest! {
        #![proptest_config(seeded())]

        #[test]
        fn random_bytes_never_panic_either_reader(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
            let p = scratch("prop.bin", &bytes);
            let _ = hillfit_data::read_csv(&p);
            let _ = hillfit_data::read_ddf(&p);
        }

        #[test]
        fn mutated_ddf_files_never_panic(cut in 0usize..4000, at in 0usize..4000, byte in any::<u8>()) {
            let mut b = fs::read(fixture("workloopR/testthat/non-numeric.ddf")).unwrap();
            b.extend_from_slice(&fs::read(fixture("workloopR/workloop.ddf")).unwrap()[..4000]);
            let n = b.len();
            b[at % n] = byte;
            b.truncate(cut.max(1));
            let _ = hillfit_data::read_ddf(&scratch("prop.ddf", &b));
        }

        #[test]
        fn mutated_csv_rows_never_panic(rows in proptest::collection::vec("[-0-9.eE,naif\"]{0,24}", 0..20)) {
            let text = format!("time,length,force,stim\n{}\n", rows.join("\n"));
            let _ = hillfit_data::read_csv(&scratch("prop.csv", text.as_bytes()));
        }
    }
}
