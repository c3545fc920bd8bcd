//! CSV dialects as rigs and spreadsheets write them (INTERFACE.md
//! "Additions (second round)"): units in the header, `;` and tab delimiters, `#`
//! comments, a byte-order mark, decimal commas, CRLF, quotes. Each gives the same trace
//! as the clean comma file; a header that matches nothing lists what it found.

use std::fs;
use std::path::PathBuf;

use hillfit_data::{DataOptions, ForceUnit, LengthUnit};
use hillfit_data::{ReadError, Trace, read_csv, read_trace, scan_csv_layout};
use hillfit_model::params::Muscle;

fn scratch(name: &str, text: &[u8]) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hillfit-dialects-{}", std::process::id()));
    fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    fs::write(&p, text).unwrap();
    p
}

fn err(r: Result<Trace, ReadError>) -> String {
    match r {
        Err(e) => e.to_string(),
        Ok(_) => panic!("accepted"),
    }
}

/// Sample `i`: time (s, 4 decimals), length (mm), force (mN), stim; some numbers in
/// exponent form so that both of the reader's number paths are used.
fn sample(i: usize) -> (String, String, String, u8) {
    let t = format!("{:.4}", i as f64 * 1e-4);
    let x = (i as f64 * 0.37).sin() * 1.575;
    let l = if i % 7 == 3 { format!("{x:e}") } else { format!("{x:.9}") };
    let f = format!("{:.6}", 1700.0 + 900.0 * (i as f64 * 0.11).cos());
    (t, l, f, (i % 13 < 2) as u8)
}

const ROWS: usize = 300;

fn clean() -> String {
    let mut s = String::from("time,length,force,stim\n");
    for i in 0..ROWS {
        let (t, l, f, st) = sample(i);
        s += &format!("{t},{l},{f},{st}\n");
    }
    s
}

/// A file with header `head`, delimiter `d`, `,` for `.` when `comma`, time in ms when
/// `ms`, length in µm when `um`, lines ended by `eol`.
fn dialect(pre: &str, head: &str, d: &str, comma: bool, ms: bool, um: bool, eol: &str) -> String {
    let mut s = format!("{pre}{head}{eol}");
    for i in 0..ROWS {
        let (mut t, mut l, mut f, st) = sample(i);
        if ms {
            t = format!("{:.1}", i as f64 * 0.1);
        }
        if um {
            l = format!("{}", l.parse::<f64>().unwrap() * 1000.0);
        }
        if comma {
            for v in [&mut t, &mut l, &mut f] {
                *v = v.replace('.', ",");
            }
        }
        s += &format!("{t}{d}{l}{d}{f}{d}{st}{eol}");
    }
    s
}

fn same(a: &[f64], b: &[f64], what: &str, name: &str) {
    assert_eq!(a.len(), b.len(), "{name}: {what} length");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() <= 1e-12 * x.abs().max(1.0), "{name}: {what}[{i}] {x} vs {y}");
    }
}

/// File name, text, the units its header sets, how many notes it gives.
type Case<'a> = (&'a str, String, Option<LengthUnit>, Option<ForceUnit>, usize);

#[test]
fn every_dialect_reads_as_the_clean_file() {
    let base = read_csv(&scratch("clean.csv", clean().as_bytes())).unwrap();
    assert_eq!(base.time_s.len(), ROWS);
    assert!(base.notes.is_empty() && base.length_unit.is_none() && base.force_unit.is_none());
    let bom = "\u{feff}";
    let cases: Vec<Case> = vec![
        (
            "units.csv",
            dialect("", "Time (s),Length (mm),Force (mN),Stim", ",", false, false, false, "\n"),
            Some(LengthUnit::Mm),
            Some(ForceUnit::MN),
            0,
        ),
        (
            "brackets.csv",
            dialect("", "time [s],position [MM],force [mn],stim [V]", ",", false, false, false, "\n"),
            Some(LengthUnit::Mm),
            Some(ForceUnit::MN),
            0,
        ),
        (
            "suffix.csv",
            dialect("", "t_s,length_mm,force_N,stim", ",", false, false, false, "\n"),
            Some(LengthUnit::Mm),
            Some(ForceUnit::N),
            0,
        ),
        ("semi.csv", dialect("", "time;length;force;stim", ";", false, false, false, "\n"), None, None, 0),
        (
            "semicomma.csv",
            dialect("", "Time (s);Length (mm);Force (mN);stim", ";", true, false, false, "\r\n"),
            Some(LengthUnit::Mm),
            Some(ForceUnit::MN),
            1,
        ),
        ("tab.tsv", dialect("", "time\tlength\tforce\tstim", "\t", false, false, false, "\n"), None, None, 0),
        ("tabcomma.tsv", dialect("", "time\tlength\tforce\tstim", "\t", true, false, false, "\n"), None, None, 1),
        (
            "comments.csv",
            dialect("# rig 3, preparation 2\n  # gain 2\n\n", "time,length,force,stim", ",", false, false, false, "\n"),
            None,
            None,
            0,
        ),
        ("bom.csv", dialect(bom, "time,length,force,stim", ",", false, false, false, "\n"), None, None, 0),
        (
            "bomcomment.csv",
            dialect(
                &format!("{bom}# exported\n"),
                "Time (ms)\tPosition (mm)\tForce (P0)\tStim",
                "\t",
                false,
                true,
                false,
                "\r\n",
            ),
            Some(LengthUnit::Mm),
            Some(ForceUnit::P0),
            1,
        ),
        (
            "um.csv",
            dialect("", "time,Length (µm),force,stim", ",", false, false, true, "\n"),
            Some(LengthUnit::Mm),
            None,
            1,
        ),
        (
            "quoted.csv",
            dialect("", "\"Time (s)\",\"Length (mm)\",\"Force (mN)\",\"Stim\"", ",", false, false, false, "\r\n"),
            Some(LengthUnit::Mm),
            Some(ForceUnit::MN),
            0,
        ),
        ("cr.csv", dialect("", "time,length,force,stim", ",", false, false, false, "\r"), None, None, 0),
    ];
    for (name, text, lu, fu, notes) in cases {
        let tr = read_csv(&scratch(name, text.as_bytes())).unwrap_or_else(|e| panic!("{name}: {e}"));
        same(&tr.time_s, &base.time_s, "time", name);
        same(&tr.length, &base.length, "length", name);
        same(&tr.force, &base.force, "force", name);
        assert_eq!(tr.stim, base.stim, "{name}: stim");
        assert_eq!((tr.length_unit, tr.force_unit), (lu, fu), "{name}: units");
        assert_eq!(tr.notes.len(), notes, "{name}: notes {:?}", tr.notes);
        assert!(tr.notes.iter().all(|n| n.contains(name)), "{name}: {:?}", tr.notes);
    }
    // read_trace takes .tsv and others as CSV.
    assert!(read_trace(&scratch("x.tsv", b"time\tlength\tforce\n0\t1\t2\n")).is_ok());
}

#[test]
fn header_units_stand_in_for_data_units() {
    // The clean file with [data] units and the header-unit file without them normalise
    // alike; [data] units, when given, win over the header's.
    let muscle = Muscle { l0: 7.3, p0: 0.06, ..Default::default() };
    let opts = DataOptions { length_unit: Some(LengthUnit::Mm), force_unit: Some(ForceUnit::MN), ..Default::default() };
    let a = read_csv(&scratch("c2.csv", clean().as_bytes())).unwrap().normalise(&opts, &muscle, 0.0075).unwrap();
    let text = dialect("# x\n", "Time (s);Length (mm);Force (mN);stim", ";", true, false, false, "\n");
    let tr = read_csv(&scratch("u2.csv", text.as_bytes())).unwrap();
    let b = tr.normalise(&DataOptions::default(), &muscle, 0.0075).unwrap();
    same(&a.length_l0, &b.length_l0, "length_l0", "u2.csv");
    same(&a.force_p0, &b.force_p0, "force_p0", "u2.csv");
    assert_eq!(a.pulses, b.pulses);
    let over = DataOptions { force_unit: Some(ForceUnit::N), ..Default::default() };
    let c = tr.normalise(&over, &muscle, 0.0075).unwrap();
    assert!((c.force_p0[0] - 1000.0 * b.force_p0[0]).abs() < 1e-9 * c.force_p0[0].abs());
    let (l, f) = tr.si(1.0).unwrap();
    assert!((l[5] - tr.length[5] * 1e-3).abs() < 1e-15 && (f[5] - tr.force[5] * 1e-3).abs() < 1e-12);
}

#[test]
fn layout_reports_delimiter_units_and_decimal_commas() {
    let text = dialect("#c\n", "Time (ms);Length (mm);force_mN", ";", true, true, false, "\n")
        .replace(";0\n", "\n")
        .replace(";1\n", "\n");
    let p = scratch("layout.csv", text.as_bytes());
    let mut n = 0;
    let lay = scan_csv_layout(&p, |_| n += 1).unwrap();
    assert_eq!((lay.header_line, lay.delimiter, lay.rows, n), (2, b';', ROWS as u64, ROWS));
    assert_eq!(lay.columns, ["Time (ms)", "Length (mm)", "force_mN"]);
    assert!(lay.decimal_comma && !lay.has_stim);
    assert_eq!((lay.length_unit, lay.force_unit), (Some(LengthUnit::Mm), Some(ForceUnit::MN)));
    assert!(lay.notes.iter().any(|n| n.contains("decimal commas") && n.contains("semicolon")), "{:?}", lay.notes);
    assert!(lay.notes.iter().any(|n| n.contains("ms")), "{:?}", lay.notes);
}

#[test]
fn unmatched_headers_list_the_columns_found_and_the_names_accepted() {
    for (name, text, found) in [
        ("none.csv", "a;b;c\n1;2;3\n", "\"a\", \"b\", \"c\""),
        ("spread.csv", "Zeit (s),Weg (mm),Kraft (mN)\n0,1,2\n", "\"Zeit (s)\", \"Weg (mm)\", \"Kraft (mN)\""),
        ("noforce.tsv", "time\tlength\ttension\n0\t1\t2\n", "\"time\", \"length\", \"tension\""),
    ] {
        let e = err(read_csv(&scratch(name, text.as_bytes())));
        assert!(e.contains(name) && e.contains("line 1") && e.contains(found), "{name}: {e}");
        assert!(e.contains("accepted") && e.contains("position") && e.contains("Time (s)"), "{name}: {e}");
    }
    let e = err(read_csv(&scratch("lbf.csv", b"# c\nTime (s),Length (mm),Force (lbf)\n0,1,2\n")));
    assert!(e.contains("line 2") && e.contains("lbf") && e.contains("mN"), "{e}");
    let e = err(read_csv(&scratch("sec.csv", b"Time (min);Length;Force\n0;1;2\n")));
    assert!(e.contains("min") && e.contains("ms"), "{e}");
    let e = err(read_csv(&scratch("onlycomments.csv", b"# a\n# b\n")));
    assert!(e.contains("no header row"), "{e}");
}

#[test]
fn decimal_separators_may_not_be_mixed() {
    // A `;` file whose first decimal number uses a point: a later comma is refused.
    let e = err(read_csv(&scratch("mix1.csv", b"time;length;force\n0;1.5;2\n0,1;1;2\n")));
    assert!(e.contains("line 3") && e.contains("decimal points"), "{e}");
    let e = err(read_csv(&scratch("mix2.csv", b"time;length;force\n0;1,5;2\n0.1;1;2\n")));
    assert!(e.contains("line 3") && e.contains("decimal commas"), "{e}");
    // Thousands separators are not numbers.
    let e = err(read_csv(&scratch("thou.csv", b"time;length;force\n0;1.234,5;2\n")));
    assert!(e.contains("line 2") && e.contains("not a number"), "{e}");
    // Integers before the first decimal comma read the same either way.
    let tr = read_csv(&scratch("late.csv", b"time;length;force\n0;0;0\n1;0,5;2,25\n")).unwrap();
    assert_eq!(tr.length, vec![0.0, 0.5]);
    assert_eq!(tr.notes.len(), 1);
    // A comma file cannot have decimal commas, even in quotes.
    let e = err(read_csv(&scratch("qcomma.csv", b"time,length,force\n0,\"1,5\",2\n")));
    assert!(e.contains("line 2") && e.contains("not a number"), "{e}");
}

#[test]
fn rows_that_leave_the_fast_path_read_the_same() {
    // Blanks, quotes, exponents, signs, long mantissas, `inf` in an ignored column.
    let text = "time,x,length,force\n 0 ,inf, 1.5 ,\"2\"\n1e-1,a,+2.,-.5\n2E-1,\"q,r\",12345678901234567890.5,0.00000000000000000000001\n";
    let tr = read_csv(&scratch("slow.csv", text.as_bytes())).unwrap();
    assert_eq!(tr.time_s, vec![0.0, 0.1, 0.2]);
    assert_eq!(tr.length, vec![1.5, 2.0, 12345678901234567890.5]);
    assert_eq!(tr.force, vec![2.0, -0.5, 1e-23]);
}

mod properties {
    use proptest::prelude::*;
    use proptest::test_runner::{Config, RngSeed};

    use super::scratch;
    use hillfit_data::{ForceUnit, LengthUnit};

    fn seeded() -> Config {
        Config { cases: 300, rng_seed: RngSeed::Fixed(1913), ..Config::default() }
    }

    /// A column spelling with the divisor of its values (ms, µm) and the unit it sets.
    fn time_col() -> impl Strategy<Value = (String, f64)> {
        prop_oneof![
            Just(("time".to_owned(), 1.0)),
            Just(("T".to_owned(), 1.0)),
            Just(("Time (s)".to_owned(), 1.0)),
            Just(("TIME [S]".to_owned(), 1.0)),
            Just(("time_ms".to_owned(), 1000.0)),
            Just(("t (ms)".to_owned(), 1000.0)),
            Just(("time/s".to_owned(), 1.0)),
        ]
    }
    fn length_col() -> impl Strategy<Value = (String, Option<LengthUnit>, f64)> {
        prop_oneof![
            Just(("length".to_owned(), None, 1.0)),
            Just(("Position".to_owned(), None, 1.0)),
            Just(("Length (mm)".to_owned(), Some(LengthUnit::Mm), 1.0)),
            Just(("length_m".to_owned(), Some(LengthUnit::M), 1.0)),
            Just(("position [L0]".to_owned(), Some(LengthUnit::L0), 1.0)),
            Just(("length (um)".to_owned(), Some(LengthUnit::Mm), 1000.0)),
        ]
    }
    fn force_col() -> impl Strategy<Value = (String, Option<ForceUnit>)> {
        prop_oneof![
            Just(("force".to_owned(), None)),
            Just(("Force (N)".to_owned(), Some(ForceUnit::N))),
            Just(("force_n".to_owned(), Some(ForceUnit::N))),
            Just(("FORCE [mN]".to_owned(), Some(ForceUnit::MN))),
            Just(("force_MN".to_owned(), Some(ForceUnit::MN))),
            Just(("force (p0)".to_owned(), Some(ForceUnit::P0))),
        ]
    }

    proptest! {
        #![proptest_config(seeded())]

        /// The header sniffer: spellings, order, extra columns, delimiter, padding, BOM
        /// and comments; the units and values come out as written.
        #[test]
        fn sniffed_headers_give_their_units(
            t in time_col(), l in length_col(), f in force_col(),
            extra in proptest::collection::vec("[a-z]{1,6}( \\([a-z]{1,3}\\))?", 0..3),
            order in Just(()).prop_perturb(|_, mut rng| { let mut v: Vec<usize> = (0..6).collect(); for i in (1..6).rev() { v.swap(i, rng.random_range(0..=i)); } v }),
            delim in prop_oneof![Just(','), Just(';'), Just('\t')],
            pad in "[ ]{0,2}", bom in any::<bool>(), comments in 0usize..3,
            values in proptest::collection::vec(-1e6f64..1e6, 3),
        ) {
            // Columns 0..3 are ours, 3.. are extras (unknown names).
            let extra: Vec<String> = extra.into_iter().filter(|e| !["t", "time", "length", "position", "force", "stim"].contains(&e.split(' ').next().unwrap_or(""))).collect();
            let mut cols: Vec<(String, String)> = vec![
                (t.0.clone(), format!("{}", 0.25 * t.1)),
                (l.0.clone(), format!("{}", values[1] * l.2)),
                (f.0.clone(), format!("{}", values[2])),
            ];
            for e in &extra { cols.push((e.clone(), "7".to_owned())); }
            let idx: Vec<usize> = order.into_iter().filter(|&i| i < cols.len()).collect();
            let d = delim.to_string();
            let head: Vec<String> = idx.iter().map(|&i| format!("{pad}{}{pad}", cols[i].0)).collect();
            let row: Vec<String> = idx.iter().map(|&i| cols[i].1.clone()).collect();
            let mut text = String::new();
            if bom { text.push('\u{feff}'); }
            for c in 0..comments { text += &format!("# comment {c}\n"); }
            text += &format!("{}\n{}\n", head.join(&d), row.join(&d));
            let tr = hillfit_data::read_csv(&scratch("sniff.csv", text.as_bytes()));
            let tr = tr.map_err(|e| TestCaseError::fail(format!("{text:?}: {e}")))?;
            prop_assert!((tr.time_s[0] - 0.25).abs() < 1e-15, "{text:?}");
            prop_assert!((tr.length[0] - values[1]).abs() <= 1e-9 * values[1].abs().max(1.0), "{text:?}");
            prop_assert_eq!(tr.force[0], values[2]);
            prop_assert_eq!(tr.length_unit, l.1);
            prop_assert_eq!(tr.force_unit, f.1);
        }

        /// Random header lines never panic the sniffer.
        #[test]
        fn random_headers_never_panic(head in "[\\PC]{0,40}", row in "[-0-9.,;\t e]{0,30}") {
            let _ = hillfit_data::read_csv(&scratch("randhead.csv", format!("{head}\n{row}\n").as_bytes()));
        }

        /// The fast number path gives exactly what the standard parser gives.
        #[test]
        fn numbers_parse_as_the_standard_parser_does(
            sign in prop_oneof![Just(""), Just("-"), Just("+")],
            int in "[0-9]{0,20}", frac in proptest::option::of("[0-9]{0,24}"),
            x in any::<f64>().prop_filter("finite", |x| x.is_finite()),
        ) {
            let lit = format!("{sign}{int}{}", frac.map_or(String::new(), |f| format!(".{f}")));
            for cell in [lit, format!("{x}"), format!("{x:e}"), format!("{x:.17}")] {
                let text = format!("time,length,force\n0,{cell},1\n");
                let r = hillfit_data::read_csv(&scratch("num.csv", text.as_bytes()));
                match cell.parse::<f64>() {
                    Ok(v) if v.is_finite() => {
                        let tr = r.map_err(|e| TestCaseError::fail(format!("{cell}: {e}")))?;
                        prop_assert_eq!(tr.length[0].to_bits(), v.to_bits(), "{}", cell);
                    }
                    _ => prop_assert!(r.is_err(), "{} accepted", cell),
                }
            }
        }
    }
}
