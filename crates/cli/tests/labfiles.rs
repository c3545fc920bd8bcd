//! A lab's own files, exported the way rigs and spreadsheets write them: each gives the
//! right answer or a clear refusal (exit 2, naming the file and what to give), never a
//! silently wrong one.

use std::fs;
use std::path::Path;

use crate::{csv_records, hillfit, scratch, stderr, workspace};

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&fs::read_to_string(path).unwrap()).unwrap()
}

/// Work of the cycles in `cycles.csv`, J.
fn cycle_work(path: &Path) -> Vec<f64> {
    let rec = csv_records(path);
    let k = rec[0].iter().position(|h| h == "work_j").unwrap();
    rec[1..].iter().map(|r| r[k].parse().unwrap()).collect()
}

/// hillfit's own synth.csv (normalised columns) analyses in joules through its units
/// line: the loop's work is the simulation's, ~13 mJ (it read 3.0e-8 J as mm and mN).
#[test]
fn analyze_reads_a_synth_files_units_from_its_first_line() {
    let dir = scratch("lab-synth-units");
    let cfg = workspace("configs/dogfish_1.25.toml");
    let o = hillfit(&dir, &["synth", &cfg, "--out", "s"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = hillfit(&dir, &["simulate", &cfg, "--out", "sim"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let want = json(&dir.join("sim/summary.json"))["cycles"][0]["work"].as_f64().unwrap() * 60.0 * 7.3e-3;
    let o = hillfit(&dir, &["analyze", "s/synth.csv", "--frequency", "1.25", "--out", "a"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let w = cycle_work(&dir.join("a/cycles.csv"));
    assert!((w[0] - want).abs() < 2e-3 * want.abs(), "analysed {} J, simulated {want} J", w[0]);
    // A flag against the file's own unit is refused, not obeyed or ignored.
    let o = hillfit(&dir, &["analyze", "s/synth.csv", "--frequency", "1.25", "--length-unit", "mm", "--out", "b"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("states its length in L0, --length-unit says mm"), "{}", stderr(&o));
}

/// A CSV whose columns state no unit is refused by `analyze` (file and folder) naming
/// both options; with them it is read in those units, µm and grams-force converted.
#[test]
fn unit_less_columns_are_refused_unless_the_units_are_given() {
    let dir = scratch("lab-unitless");
    // Five 28 Hz cycles of a work loop in mm and mN.
    let mut plain = String::from("time,length,force,stim\n");
    let mut scaled = String::from("time,Length (um),Force (g),stim\n");
    for i in 0..1000 {
        let t = i as f64 / 5000.0;
        let l = 1.0 + 0.5 * (std::f64::consts::TAU * 28.0 * t).sin();
        let f = 100.0 + 50.0 * (std::f64::consts::TAU * 28.0 * t + 0.7).sin();
        let s = u8::from(i % 179 == 3);
        plain += &format!("{t},{l},{f},{s}\n");
        scaled += &format!("{t},{},{},{s}\n", l * 1000.0, f / 9.806_65);
    }
    fs::create_dir_all(dir.join("folder")).unwrap();
    fs::write(dir.join("plain.csv"), &plain).unwrap();
    fs::write(dir.join("folder/plain.csv"), &plain).unwrap();
    fs::write(dir.join("scaled.csv"), &scaled).unwrap();
    let o = hillfit(&dir, &["analyze", "plain.csv", "--frequency", "28", "--out", "x"]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("plain.csv") && e.contains("states no unit") && e.contains("--length-unit"), "{e}");
    assert!(!dir.join("x").exists());
    let o = hillfit(&dir, &["analyze", "folder", "--pattern", "*.csv", "--frequency", "28", "--out", "y"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("states no unit"), "{}", stderr(&o));
    let given = ["--length-unit", "mm", "--force-unit", "mN"];
    let o = hillfit(&dir, &[&["analyze", "plain.csv", "--frequency", "28", "--out", "mm"][..], &given].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    let o = hillfit(&dir, &["analyze", "scaled.csv", "--frequency", "28", "--out", "um"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (a, b) = (cycle_work(&dir.join("mm/cycles.csv")), cycle_work(&dir.join("um/cycles.csv")));
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert!((x - y).abs() < 1e-12 * x.abs().max(1e-9), "{x} vs {y}");
    }
    // The same file given in µm and g by the options.
    let o = hillfit(
        &dir,
        &["analyze", "plain.csv", "--frequency", "28", "--length-unit", "um", "--force-unit", "g", "--out", "opt"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let c = cycle_work(&dir.join("opt/cycles.csv"));
    assert!((c[0] - a[0] * 1e-3 * 9.806_65).abs() < 1e-9 * a[0].abs(), "{} vs {}", c[0], a[0]);
    // A folder of CSVs gives each trial its pulses and phase from the stim column, and
    // the run time in UTC.
    let o = hillfit(
        &dir,
        &[&["analyze", "folder", "--pattern", "*.csv", "--frequency", "28", "--out", "f"][..], &given].concat(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let rec = csv_records(&dir.join("f/trials.csv"));
    let col = |n: &str| rec[0].iter().position(|h| h == n).unwrap();
    assert_eq!(rec[1][col("stimulus_pulses")], "1");
    assert!(!rec[1][col("phase")].is_empty());
    let utc = &rec[1][col("mtime_utc")];
    assert!(utc.len() >= 20 && utc.ends_with('Z') && utc.as_bytes()[10] == b'T', "{utc}");
}

/// `estimate` on a tab file whose stimulus column is headed `Stimulus` reads its pulses
/// (the same energy as `stim`) and says which column it took; a stimulus-like heading it
/// cannot take is refused; without any stimulus column, the efficiency gives the true
/// reason.
#[test]
fn a_stimulus_column_is_found_by_its_usual_headings() {
    let dir = scratch("lab-stimulus");
    let cfg = workspace("configs/dogfish_1.25.toml");
    let text = fs::read_to_string(workspace("fixtures/synth/dogfish_1.25_noise0_seed0.csv")).unwrap();
    let rows: Vec<&str> = text.lines().filter(|l| !l.starts_with('#')).skip(1).collect();
    let write = |name: &str, head: &str, keep_stim: bool| {
        let mut s = format!("{head}\n");
        for r in &rows {
            let f: Vec<&str> = r.split(',').collect();
            let cells = if keep_stim { f.clone() } else { f[..3].to_vec() };
            s += &cells.join("\t");
            s.push('\n');
        }
        fs::write(dir.join(name), s).unwrap();
    };
    write("stim.tsv", "time\tlength\tforce\tstim", true);
    write("stimulus.tsv", "Time (s)\tLength\tForce\tStimulus", true);
    write("ttl.tsv", "time\tlength\tforce\tTTL (V)", true);
    write("stimv.tsv", "time\tlength\tforce\tStim_V", true);
    write("none.tsv", "time\tlength\tforce", false);
    let energy = |name: &str| {
        let out_dir = format!("{name}.out");
        let o = hillfit(&dir, &["estimate", name, "--config", &cfg, "--out", &out_dir]);
        assert!(o.status.success(), "{}", stderr(&o));
        let out = String::from_utf8_lossy(&o.stdout).into_owned();
        (json(&dir.join(&out_dir).join("estimate.json"))["energy"].as_f64().unwrap(), out)
    };
    let (want, _) = energy("stim.tsv");
    for name in ["stimulus.tsv", "ttl.tsv"] {
        let (e, out) = energy(name);
        assert_eq!(e, want, "{name}");
        assert!(out.contains("columns read as") && out.contains("stim = "), "{out}");
        assert!(out.contains("efficiency 0."), "{out}");
    }
    let o = hillfit(&dir, &["estimate", "stimv.tsv", "--config", &cfg, "--out", "v"]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("stimv.tsv") && e.contains("\"Stim_V\"") && e.contains("looks like the stimulus"), "{e}");
    let (_, out) = energy("none.tsv");
    assert!(out.contains("efficiency undefined: the file has no stimulus column"), "{out}");
}

/// `estimate --gear-ratio` is the config's `[data] gear_ratio`.
#[test]
fn estimate_takes_the_gear_ratio_as_analyze_does() {
    let dir = scratch("lab-gear");
    let base = fs::read_to_string(workspace("configs/dogfish_1.25.toml")).unwrap();
    fs::write(dir.join("geared.toml"), format!("{base}\n[data]\ngear_ratio = 2.0\n")).unwrap();
    let data = workspace("fixtures/synth/dogfish_1.25_noise0_seed0.csv");
    let cfg = workspace("configs/dogfish_1.25.toml");
    let o = hillfit(&dir, &["estimate", &data, "--config", &cfg, "--gear-ratio", "2", "--out", "flag"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = hillfit(&dir, &["estimate", &data, "--config", "geared.toml", "--out", "table"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (a, b) = (json(&dir.join("flag/estimate.json")), json(&dir.join("table/estimate.json")));
    assert_eq!(a["energy"], b["energy"]);
    let o = hillfit(&dir, &["estimate", &data, "--config", &cfg, "--gear-ratio", "0", "--out", "zero"]);
    assert_eq!(o.status.code(), Some(2));
}

/// A length rounded to 1e-5 mm (a rig's resolution) makes the spline's velocity swing at
/// every step, and a fit 15× slower: `fit` says so with the remedy, and is quiet once
/// the trial smooths its length.
#[test]
fn a_quantised_length_is_named_with_its_remedy() {
    let dir = scratch("lab-quantised");
    let text = fs::read_to_string(workspace("fixtures/synth/fit_dogfish/dogfish_1.25_c1.csv")).unwrap();
    let mut csv = String::from("time,length (mm),force,stim\n");
    for r in text.lines().filter(|l| !l.starts_with('#')).skip(1) {
        let f: Vec<&str> = r.split(',').collect();
        let mm = (f[1].parse::<f64>().unwrap() * 7.3 / 1e-5).round() * 1e-5;
        csv += &format!("{},{mm:.5},{},{}\n", f[0], f[2], f[3]);
    }
    fs::write(dir.join("q.csv"), csv).unwrap();
    let fit = "[muscle]\np0 = 60.0\nl0 = 7.3\n[fit]\nfree = [\"k\"]\nstarts = 1\nmax_iters = 5\npolish = false\n\
               [[trial]]\ndata = \"q.csv\"\nfrequency = 1.25\n";
    fs::write(dir.join("fit.toml"), fit).unwrap();
    let o = hillfit(&dir, &["fit", "fit.toml", "--out", "a"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("the length is quantised (steps of 1.000e-5") && out.contains("smooth_length = 0.05"),
        "{out}"
    );
    fs::write(dir.join("smooth.toml"), fit.replace("frequency = 1.25\n", "frequency = 1.25\nsmooth_length = 0.05\n"))
        .unwrap();
    let o = hillfit(&dir, &["fit", "smooth.toml", "--out", "b"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!String::from_utf8_lossy(&o.stdout).contains("quantised"));
}
