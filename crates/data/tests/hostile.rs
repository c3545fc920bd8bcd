//! Hostile and careless input: devices, sparse files, enormous lines, binary
//! data and non-finite or huge numbers are errors that name the file and line, found
//! at once and in bounded memory; nothing loops or panics on NaN, infinity or huge values.

use std::fs;
use std::path::PathBuf;

use hillfit_data::workloop::{self, CycleDef};
use hillfit_data::{DataOptions, ForceUnit, LengthUnit, Offset};
use hillfit_data::{ReadError, Trace, read_csv, read_ddf, read_trace, scan_csv};
use hillfit_model::params::Muscle;

use crate::fixture;

fn scratch(name: &str, text: &[u8]) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hillfit-hostile-{}", std::process::id()));
    fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    fs::write(&p, text).unwrap();
    p
}

fn err<T>(r: Result<T, ReadError>) -> String {
    match r {
        Err(e) => e.to_string(),
        Ok(_) => panic!("accepted"),
    }
}

/// Peak resident memory of this process so far, bytes (Linux).
fn peak_rss() -> Option<u64> {
    let s = fs::read_to_string("/proc/self/status").ok()?;
    let kb: u64 = s.lines().find(|l| l.starts_with("VmHWM:"))?.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

const MB: u64 = 1 << 20;

#[cfg(target_os = "linux")]
#[test]
fn dev_zero_is_binary_data_at_line_1() {
    let before = peak_rss();
    let z = std::path::Path::new("/dev/zero");
    let e = err(read_csv(z));
    assert!(e.contains("/dev/zero") && e.contains("line 1") && e.contains("binary"), "{e}");
    let e = err(read_ddf(z));
    assert!(e.contains("/dev/zero") && e.contains("line 1") && e.contains("binary"), "{e}");
    let e = err(scan_csv(z, |_| {}));
    assert!(e.contains("binary"), "{e}");
    if let (Some(b), Some(a)) = (before, peak_rss()) {
        assert!(a.saturating_sub(b) < 64 * MB, "peak memory grew by {} bytes", a - b);
    }
}

#[test]
fn a_folder_is_refused() {
    let dir = std::env::temp_dir();
    let e = err(read_csv(&dir));
    assert!(e.contains("folder"), "{e}");
    assert!(read_ddf(&dir).is_err());
}

#[test]
fn sparse_2_gb_files_fail_at_line_1_in_bounded_memory() {
    let dir = std::env::temp_dir().join(format!("hillfit-sparse-{}", std::process::id()));
    fs::create_dir_all(&dir).unwrap();
    for name in ["sparse.csv", "sparse.ddf"] {
        let p = dir.join(name);
        let f = fs::File::create(&p).unwrap();
        if f.set_len(2 << 30).is_err() {
            continue; // a filesystem without sparse files
        }
        drop(f);
        let before = peak_rss();
        let e = err(read_trace(&p));
        let grew = peak_rss().zip(before).map(|(a, b)| a.saturating_sub(b));
        fs::remove_file(&p).unwrap();
        assert!(e.contains(name) && e.contains("line 1") && e.contains("binary"), "{e}");
        if let Some(g) = grew {
            assert!(g < 64 * MB, "{name}: peak memory grew by {g} bytes");
        }
    }
    // A sparse tail after a good start fails at the first line of zeros.
    let p = dir.join("tail.csv");
    fs::write(&p, "time,length,force\n0,1,2\n").unwrap();
    fs::OpenOptions::new().write(true).open(&p).unwrap().set_len(1 << 30).unwrap();
    let e = err(read_csv(&p));
    fs::remove_file(&p).unwrap();
    assert!(e.contains("line 3") && e.contains("binary"), "{e}");
}

#[test]
fn a_10_mb_line_is_a_short_error() {
    let mut long = b"time,length,force\n0,1,2\n".to_vec();
    long.extend(std::iter::repeat_n(b'9', 10_000_000));
    long.extend_from_slice(b",1,2\n");
    let e = err(read_csv(&scratch("long.csv", &long)));
    assert!(e.contains("line 3") && e.contains("longer") && e.len() < 300, "{} bytes: {e}", e.len());
    // The same as the first line, and in a .ddf.
    let e = err(read_csv(&scratch("longhead.csv", &long[24..])));
    assert!(e.contains("line 1") && e.len() < 300, "{e}");
    let mut ddf = fs::read(fixture("workloopR/twitch.ddf")).unwrap();
    ddf.extend_from_slice(&long[24..]);
    let e = err(read_ddf(&scratch("long.ddf", &ddf)));
    assert!(e.contains("longer") && e.len() < 300, "{e}");
    let e = err(read_ddf(&scratch("longfirst.ddf", &long[24..])));
    assert!(e.contains("line 1") && e.len() < 300, "{e}");
}

#[test]
fn bad_input_is_quoted_in_at_most_80_characters() {
    // Under the line limit, a 500 kB cell or column name is quoted short.
    let cell = "x".repeat(500_000);
    let e = err(read_csv(&scratch("cell.csv", format!("time,length,force\n0,{cell},2\n").as_bytes())));
    assert!(e.contains("line 2") && e.contains('…') && e.len() < 300, "{e}");
    let e = err(read_csv(&scratch("head.csv", format!("time,length,{cell}\n0,1,2\n").as_bytes())));
    assert!(e.contains("force") && e.len() < 400, "{} bytes: {e}", e.len());
    let wide = vec!["c"; 100_000].join(",");
    let e = err(read_csv(&scratch("wide.csv", format!("{wide}\n").as_bytes())));
    assert!(e.contains("more") && e.len() < 400, "{} bytes: {e}", e.len());
    let good = fs::read_to_string(fixture("workloopR/workloop.ddf")).unwrap();
    let bad = good.replacen("1.000000\t500.000000", &format!("{cell}\t500.000000"), 1);
    let e = err(read_ddf(&scratch("cell.ddf", bad.as_bytes())));
    assert!(e.contains("line 9") && e.len() < 300, "{e}");
}

#[test]
fn nul_bytes_are_binary_data_at_their_line() {
    let e = err(read_csv(&scratch("nul.csv", b"time,length,force\n0,1,2\n0.1,1\0,2\n")));
    assert!(e.contains("line 3") && e.contains("binary"), "{e}");
    let mut ddf = fs::read(fixture("workloopR/twitch.ddf")).unwrap();
    ddf[5] = 0;
    let e = err(read_ddf(&scratch("nul.ddf", &ddf)));
    assert!(e.contains("binary") && e.contains("line 1"), "{e}");
}

#[test]
fn non_finite_values_are_errors_naming_file_line_and_column() {
    for (name, text, needle) in [
        ("inf.csv", "time,length,force\n0,1,2\n0.1,1,1.8e308\n", "line 3"),
        ("ninf.csv", "time,length,force\n0,1,-1e309\n", "line 2"),
        ("nan.csv", "time,length,force\n0,1,2\n0.1,1,NaN\n", "line 3"),
        ("inft.csv", "time,length,force\n0,1,2\ninf,1,2\n", "line 3"),
        ("stim.csv", "time,length,force,stim\n0,1,2,nan\n", "line 2"),
    ] {
        let e = err(read_csv(&scratch(name, text.as_bytes())));
        assert!(e.contains(name) && e.contains(needle) && e.contains("finite"), "{name}: {e}");
    }
    // A .ddf force scale of 1e308: (volts + offset) × scale overflows.
    let good = fs::read_to_string(fixture("workloopR/workloop.ddf")).unwrap();
    let bad = good.replacen("1.000000\t500.000000", "1.000000\t1e308", 1);
    let e = err(read_ddf(&scratch("scale.ddf", bad.as_bytes())));
    assert!(e.contains("scale.ddf") && e.contains("line 9") && e.contains("AI1") && e.contains("out of range"), "{e}");
    let bad = good.replacen("1.000000\t500.000000", "1.000000\tinf", 1);
    assert!(err(read_ddf(&scratch("infscale.ddf", bad.as_bytes()))).contains("line 9"));
}

fn huge_trace() -> Trace {
    // Forces of ±1.7e308 are finite and read as they are; what follows must not hang.
    let mut text = String::from("time,length,force,stim\n");
    for i in 0..2000 {
        let f = if i % 2 == 0 { "1.7e308" } else { "-1.7e308" };
        text += &format!("{},{},{f},{}\n", i as f64 * 1e-3, (i as f64 * 0.05).sin(), (i % 100 == 5) as u8);
    }
    read_csv(&scratch("huge.csv", text.as_bytes())).unwrap()
}

#[test]
fn huge_values_make_conversion_fail_by_name_not_hang() {
    let tr = huge_trace();
    assert_eq!(tr.force[0], 1.7e308);
    let muscle = Muscle { l0: 10.0, p0: 2.0, ..Default::default() };
    // In P0 with gear ratio 10, force × 10 overflows.
    let opts = DataOptions { gear_ratio: Some(10.0), ..Default::default() };
    let e = err(tr.normalise(&opts, &muscle, 0.0075));
    assert!(e.contains("huge.csv") && e.contains("force") && e.contains("sample 1"), "{e}");
    // The baseline mean of ±1.7e308 overflows while summing.
    let opts = DataOptions { force_offset: Offset::Keyword("baseline".into()), ..Default::default() };
    let r = tr.normalise(&opts, &muscle, 0.0075);
    if let Ok(m) = &r {
        assert!(m.force_p0.iter().all(|f| f.is_finite()));
    }
    // Units that shrink the values keep them finite.
    let opts = DataOptions { force_unit: Some(ForceUnit::MN), length_unit: Some(LengthUnit::Mm), ..Default::default() };
    let m = tr.normalise(&opts, &muscle, 0.0075).unwrap();
    assert!(m.force_p0.iter().all(|f| f.is_finite()));
    let mut t2 = tr.clone();
    t2.length_unit = Some(LengthUnit::Mm);
    t2.force_unit = Some(ForceUnit::N);
    let e = err(t2.si(2.0));
    assert!(e.contains("huge.csv") && e.contains("finite"), "{e}");
    // The work-loop analysis on huge forces ends.
    let (l, f) = (&tr.length, &tr.force);
    let _ = workloop::analyze(&tr.time_s, l, f, 1000.0, 8.0, CycleDef::Lo);
    let _ = workloop::mean_fv_power(l, f, 1000.0);
}

#[test]
fn analysis_functions_end_on_nan_infinity_and_huge_input() {
    let n = 3000;
    let sine: Vec<f64> = (0..n).map(|i| (i as f64 * 0.01).sin()).collect();
    let nan = vec![f64::NAN; n];
    let inf: Vec<f64> = (0..n).map(|i| if i % 3 == 0 { f64::INFINITY } else { f64::NEG_INFINITY }).collect();
    let huge: Vec<f64> = sine.iter().map(|x| x * f64::MAX).collect();
    let mut mixed = sine.clone();
    mixed[100] = f64::NAN;
    mixed[200] = f64::INFINITY;
    let t: Vec<f64> = (0..n).map(|i| i as f64 * 1e-3).collect();
    for x in [&sine, &nan, &inf, &huge, &mixed] {
        let _ = workloop::filtfilt(&workloop::butter2(0.05), x);
        for nups in [0, 1, 10, usize::MAX] {
            let _ = workloop::find_peaks(x, nups);
        }
        for (fs, fc) in
            [(1000.0, 1.6), (1000.0, 0.0), (f64::NAN, 1.0), (1000.0, f64::NAN), (f64::INFINITY, 1.0), (1e300, 1e-300)]
        {
            for def in [CycleDef::Lo, CycleDef::P2p, CycleDef::T2t] {
                let _ = workloop::cycle_bounds(x, fs, fc, def);
                let _ = workloop::analyze(&t, x, x, fs, fc, def);
            }
        }
        let _ = workloop::mean_fv_power(x, x, 1000.0);
        let _ = workloop::cycle_work(x, x);
    }
    // Unequal or empty slices.
    let _ = workloop::mean_fv_power(&sine, &[], 1000.0);
    let _ = workloop::analyze(&t[..10], &sine, &sine[..20], 1000.0, 1.0, CycleDef::P2p);
    let _ = workloop::find_peaks(&[], 3);
    // Pulse grouping on NaN, infinite and huge times and frequencies.
    let pulses = [f64::NAN, 0.0, f64::INFINITY, 1e308, -1e308, f64::NEG_INFINITY, 0.1];
    for gap in [None, Some(f64::NAN), Some(0.0), Some(f64::INFINITY)] {
        for f in [None, Some(0.0), Some(f64::NAN), Some(f64::INFINITY), Some(-5.0), Some(1e-308)] {
            let _ = hillfit_data::pulses::group_trains(&pulses, gap, f, f64::NAN);
            let _ = hillfit_data::pulses::group_trains(&pulses[1..2], gap, f, 0.0);
        }
    }
}

#[test]
fn non_finite_conversions_are_refused_by_normalise() {
    let tr = read_csv(&scratch("ok.csv", b"time,length,force\n0,1,2\n0.1,1,3\n")).unwrap();
    // A zero l0 makes the length scale infinite.
    let muscle = Muscle { l0: 0.0, p0: 2.0, ..Default::default() };
    let opts = DataOptions { length_unit: Some(LengthUnit::Mm), ..Default::default() };
    let e = err(tr.normalise(&opts, &muscle, 0.0075));
    assert!(e.contains("ok.csv") && e.contains("length") && e.contains("finite"), "{e}");
}

#[test]
fn one_sample_is_too_few_not_unevenly_spaced() {
    let tr = read_csv(&scratch("one.csv", b"time,length,force\n0,1,2\n")).unwrap();
    assert_eq!(tr.uniform_dt(), None);
    let e = err(tr.sample_interval());
    assert!(e.contains("one.csv") && e.contains("too few samples (1)"), "{e}");
    let tr = read_csv(&scratch("uneven.csv", b"time,length,force\n0,1,2\n0.1,1,2\n0.3,1,2\n")).unwrap();
    let e = err(tr.sample_interval());
    assert!(e.contains("uneven.csv") && e.contains("not uniformly spaced"), "{e}");
    let tr = read_csv(&scratch("even.csv", b"time,length,force\n0,1,2\n0.1,1,2\n0.2,1,2\n")).unwrap();
    assert!((tr.sample_interval().unwrap() - 0.1).abs() < 1e-15);
    assert_eq!(Trace::default().sample_interval().map_err(|e| e.to_string().contains("(0)")), Err(true));
}

#[test]
fn a_time_jump_is_named_where_the_times_jump() {
    // 1000 samples at 1 ms with a jump of 1000 s after sample 400: the mean interval is
    // about 1 s, but the message names the jump, not the first regular interval.
    let mut text = String::from("time,length,force\n");
    for i in 0..1000 {
        let t = i as f64 * 1e-3 + if i >= 400 { 1000.0 } else { 0.0 };
        text.push_str(&format!("{t},1,2\n"));
    }
    let tr = read_csv(&scratch("jump.csv", text.as_bytes())).unwrap();
    let e = err(tr.sample_interval());
    assert!(e.contains("jump.csv") && e.contains("between samples 400 and 401") && e.contains("0.399 s"), "{e}");
    assert!(e.contains("typical interval is 0.001"), "{e}");
    // workloopR-style times of an isometric `.ddf` say the same.
    let ddf = Trace { source: "jump.ddf".into(), ..tr };
    let e = err(hillfit_data::isometric::workloopr_times(&ddf));
    assert!(e.contains("between samples 400 and 401"), "{e}");
}

#[cfg(target_os = "linux")]
#[test]
fn a_fifo_is_read_with_the_same_bounds() {
    // A named pipe: good data reads as from a file; zeros fail at their line.
    let dir = std::env::temp_dir().join(format!("hillfit-fifo-{}", std::process::id()));
    fs::create_dir_all(&dir).unwrap();
    for (name, body, ok) in
        [("good.csv", &b"time,length,force\n0,1,2\n0.1,1,3\n"[..], true), ("zero.csv", &[0u8; 4096][..], false)]
    {
        let p = dir.join(name);
        let made = std::process::Command::new("mkfifo").arg(&p).status().is_ok_and(|s| s.success());
        if !made {
            return; // no mkfifo here
        }
        let writer = {
            let (p, body) = (p.clone(), body.to_vec());
            std::thread::spawn(move || {
                use std::io::Write;
                if let Ok(mut f) = fs::OpenOptions::new().write(true).open(&p) {
                    let _ = f.write_all(&body);
                }
            })
        };
        let r = read_csv(&p);
        writer.join().unwrap();
        fs::remove_file(&p).unwrap();
        match (r, ok) {
            (Ok(tr), true) => assert_eq!(tr.force, vec![2.0, 3.0]),
            (Err(e), false) => assert!(e.to_string().contains("line 1") && e.to_string().contains("binary"), "{e}"),
            (r, _) => panic!("{name}: {r:?}"),
        }
    }
}

/// `text` with the first `from` replaced by `to` (which must be there).
fn edited(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "{from:?} not in the file");
    text.replacen(from, to, 1)
}

#[test]
fn every_ddf_header_number_is_range_checked_where_read() {
    let good = fs::read_to_string(fixture("workloopR/workloop.ddf")).unwrap();
    let rate = "Sample Frequency (Hz): 10000";
    let scales = "Scale (units/V)\t1.000000\t500.000000\t0.200000";
    let offsets = "Offset (volts)\t0.000000\t0.000000";
    let train = ".012, 300, 0.2, 4, 28";
    let cases: Vec<(&str, String, &str, &str)> = vec![
        // What, the edited file, the line, the value as the message gives it.
        ("huge rate", edited(&good, rate, "Sample Frequency (Hz): 1e308"), "line 2", "1e308"),
        ("tiny rate", edited(&good, rate, "Sample Frequency (Hz): 1e-300"), "line 2", "1e-300"),
        ("zero rate", edited(&good, rate, "Sample Frequency (Hz): 0"), "line 2", "= 0 "),
        ("negative rate", edited(&good, rate, "Sample Frequency (Hz): -5"), "line 2", "-5"),
        ("huge scale", edited(&good, scales, "Scale (units/V)\t1.000000\t5e12\t0.200000"), "line 9", "5e12"),
        ("unused channel", edited(&good, scales, "Scale (units/V)\t1.000000\t500.000000\t-1e200"), "line 9", "AI2"),
        ("huge offset", edited(&good, offsets, "Offset (volts)\t0.000000\t-2e9"), "line 10", "-2e9"),
        ("wait", edited(&good, "0.010000\tSine Wave", "-1\tSine Wave"), "line 18", "-1"),
        ("train offset", edited(&good, train, "-0.5, 300, 0.2, 4, 28"), "line 17", "offset = -0.5"),
        ("pulse rate", edited(&good, train, ".012, 1e300, 0.2, 4, 28"), "line 17", "1e300"),
        ("width", edited(&good, train, ".012, 300, 1e7, 4, 28"), "line 17", "width"),
        ("pulses", edited(&good, train, ".012, 300, 0.2, 1e10, 28"), "line 17", "pulses = 1e10"),
        ("fractional pulses", edited(&good, train, ".012, 300, 0.2, 2.5, 28"), "line 17", "2.5"),
        ("negative pulses", edited(&good, train, ".012, 300, 0.2, -3, 28"), "line 17", "-3"),
        ("train rate", edited(&good, train, ".012, 300, 0.2, 4, 1e9"), "line 17", "1e9"),
        ("sine frequency", edited(&good, "28,3.15,6", "1e300,3.15,6"), "line 18", "1e300"),
        ("sine amplitude", edited(&good, "28,3.15,6", "28,-3e9,6"), "line 18", "-3e9"),
        ("sine cycles", edited(&good, "28,3.15,6", "28,3.15,-6"), "line 18", "cycles"),
        ("sample number", edited(&good, "\n5\t0.506842", "\n5.5\t0.506842"), "line 31", "5.5"),
        ("huge sample", edited(&good, "\n5\t0.506842", "\n1e300\t0.506842"), "line 31", "1e300"),
    ];
    for (what, text, line, value) in cases {
        let e = err(read_ddf(&scratch("range.ddf", text.as_bytes())));
        assert!(e.contains("range.ddf") && e.contains(line) && e.contains(value), "{what}: {e}");
        assert!(e.len() < 300, "{what}: a long message: {e}");
    }
    // The isometric protocols' values too.
    let twitch = fs::read_to_string(fixture("workloopR/twitch.ddf")).unwrap();
    let e = err(read_ddf(&scratch("tw.ddf", edited(&twitch, ".1,.2\t", ".1,-2\t").as_bytes())));
    assert!(e.contains("tw.ddf") && e.contains("Stimulus-Twitch width = -2"), "{e}");
    let tetanus = fs::read_to_string(fixture("workloopR/tetanus.ddf")).unwrap();
    let e = err(read_ddf(&scratch("te.ddf", edited(&tetanus, ".1,275,.2, .081", ".1,275,.2, 1e8").as_bytes())));
    assert!(e.contains("te.ddf") && e.contains("Stimulus-Tetanus duration = 1e8"), "{e}");
    // The limits are wide: the bundled files, a 1 MHz rate and a negative scale read.
    for text in [
        good.clone(),
        edited(&good, rate, "Sample Frequency (Hz): 1000000"),
        edited(&good, scales, "Scale (units/V)\t-1.000000\t500.000000\t0.200000"),
    ] {
        read_ddf(&scratch("wide.ddf", text.as_bytes())).unwrap();
    }
}

#[test]
fn the_ddf_end_of_record_row_is_marked_and_dropped_with_a_note() {
    for f in ["workloop.ddf", "twitch.ddf", "tetanus.ddf", "wl_duration_trials/01_4pulse.ddf"] {
        let mut tr = read_ddf(&fixture(&format!("workloopR/{f}"))).unwrap();
        let n = tr.time_s.len();
        assert_eq!(tr.artefact_rows, 1, "{f}");
        assert_eq!(tr.data_len(), n - 1, "{f}");
        // The artefact: every channel 0 V, so the position reads 0 after real samples.
        assert_eq!(tr.length[n - 1], 0.0, "{f}");
        assert!(tr.length[n - 2] != 0.0, "{f}");
        assert_eq!(tr.drop_artefact(), 1);
        assert_eq!((tr.time_s.len(), tr.length.len(), tr.force.len(), tr.stim.len()), (n - 1, n - 1, n - 1, n - 1));
        assert_eq!(tr.artefact_rows, 0);
        assert!(tr.notes.iter().any(|m| m.contains(f.rsplit('/').next().unwrap()) && m.contains("artefact")), "{f}");
        // Only once.
        assert_eq!(tr.drop_artefact(), 0);
        assert_eq!(tr.time_s.len(), n - 1);
    }
    // A last row with any channel off 0 V is data.
    let good = fs::read_to_string(fixture("workloopR/workloop.ddf")).unwrap();
    let last = good.trim_end().rsplit('\n').next().unwrap().to_owned();
    let kept = good.replacen(&last, &last.replacen("0.000000", "0.000001", 1), 1);
    let mut tr = read_ddf(&scratch("kept.ddf", kept.as_bytes())).unwrap();
    assert_eq!(tr.artefact_rows, 0);
    assert_eq!(tr.drop_artefact(), 0);
    assert!(tr.notes.is_empty());
    // A file whose only row is zeros keeps it (there would be nothing left).
    let head = &good[..good.find("Sample\tAI0").unwrap()];
    let header = good[head.len()..].lines().next().unwrap();
    let one = format!("{head}{header}\n0\t0\t0\t0\t0\t0\t0\t0\t0\t0\t0\t0\n");
    let tr = read_ddf(&scratch("one.ddf", one.as_bytes())).unwrap();
    assert_eq!((tr.time_s.len(), tr.artefact_rows), (1, 0));
    // CSV files have no such row.
    let csv = read_csv(&scratch("z.csv", b"time,length,force\n0,1,2\n0.1,0,0\n")).unwrap();
    assert_eq!(csv.artefact_rows, 0);
}

#[test]
fn a_role_given_by_two_columns_is_refused_naming_both() {
    for (header, first, second, role) in [
        ("time,length,force,force", "\"force\" (column 3)", "\"force\" (column 4)", "force"),
        ("Time (s),Force (mN),length,force_N", "\"Force (mN)\" (column 2)", "\"force_N\" (column 4)", "force"),
        ("t,time,length,force", "\"t\" (column 1)", "\"time\" (column 2)", "time"),
        ("time;position;length;force", "\"position\" (column 2)", "\"length\" (column 3)", "length"),
        ("time\tlength\tforce\tstim\tStim", "\"stim\" (column 4)", "\"Stim\" (column 5)", "stim"),
    ] {
        let delim = if header.contains(';') {
            ";"
        } else if header.contains('\t') {
            "\t"
        } else {
            ","
        };
        let n = header.split(delim).count();
        let row = vec!["0"; n].join(delim);
        let p = scratch("twice.csv", format!("{header}\n{row}\n{row}\n").as_bytes());
        for e in [err(read_csv(&p)), err(scan_csv(&p, |_| {}))] {
            assert!(e.contains("twice.csv, line 1"), "{header}: {e}");
            assert!(e.contains(first) && e.contains(second), "{header}: {e}");
            assert!(e.contains(&format!("both the {role} column")), "{header}: {e}");
        }
    }
}
