//! Measured data as the commands read it: a `.ddf`'s end-of-record row left out of fits,
//! estimates and plots (and kept in workloopR's figures), header numbers out of range,
//! smoothing an absolute length, a negative R², a time jump.

use std::collections::BTreeMap;
use std::fs;
use std::path::Path;
use std::process::Output;

use crate::{run_within as run, scratch, stderr, workspace};

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn ok(o: &Output) -> String {
    assert!(o.status.success(), "{}", stderr(o));
    stdout(o)
}

/// Exit status 2 with every one of `needles` in the message, no panic.
fn refused(o: &Output, needles: &[&str]) {
    let msg = stderr(o);
    assert_eq!(o.status.code(), Some(2), "expected exit 2: {msg}");
    for n in needles {
        assert!(msg.contains(n), "message lacks {n:?}: {msg}");
    }
    assert!(!msg.contains("panicked"), "{msg}");
}

/// The rows of a CSV as maps from column to text.
fn table(path: &Path) -> Vec<BTreeMap<String, String>> {
    let text = fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    lines.map(|l| head.iter().map(|h| h.to_string()).zip(l.split(',').map(String::from)).collect()).collect()
}

fn num(row: &BTreeMap<String, String>, key: &str) -> f64 {
    row[key].parse().unwrap()
}

/// A data row of `path` whose first cell (time) is the last one.
fn last_time(path: &Path) -> f64 {
    let text = fs::read_to_string(path).unwrap();
    text.lines().last().unwrap().split(',').next().unwrap().parse().unwrap()
}

#[test]
fn fits_estimates_and_plots_leave_out_the_ddf_end_of_record_row_and_say_so() {
    let dir = scratch("artefact");
    let ddf = workspace("fixtures/workloopR/workloop.ddf");
    let muscle = workspace("configs/workloopR_muscle.toml");
    // estimate: 3243 samples of the file's 3244, the last at 0.3242 s.
    let out = ok(&run(&dir, &["--out", "e", "estimate", &ddf, "--config", &muscle], 60));
    assert!(out.contains("3243 samples") && out.contains("artefact") && out.contains("left out"), "{out}");
    assert_eq!(last_time(&dir.join("e/estimate.csv")), 0.3242);
    assert_eq!(fs::read_to_string(dir.join("e/estimate.csv")).unwrap().lines().count(), 1 + 3243);
    // fit: the same samples, with a note.
    let fit = format!(
        "[muscle]\np0 = 4.97\nl0 = 30.0\n[fit]\nfree = [\"k\"]\nstarts = 1\nmax_iters = 8\n\n[[trial]]\nname = \"wl\"\n\
         frequency = 28.0\nsmooth_length = 0.05\n[trial.data]\npath = \"{ddf}\"\ngear_ratio = 2.0\nlength_offset = \"mean\"\n"
    );
    fs::write(dir.join("fit.toml"), fit).unwrap();
    let out = ok(&run(&dir, &["--quiet", "--out", "f", "fit", "fit.toml"], 120));
    assert!(out.contains("note:") && out.contains("workloop.ddf") && out.contains("artefact"), "{out}");
    let samples = fs::read_to_string(dir.join("f/trial_wl.csv")).unwrap();
    assert_eq!(samples.lines().count(), 1 + 3243);
    assert_eq!(last_time(&dir.join("f/trial_wl.csv")), 0.3242);
    // analyze: workloopR's cycles from every row (the parity tests hold the figures),
    // the plot without the row, and a note.
    for cycles in ["lo", "p2p", "t2t"] {
        let out = ok(&run(&dir, &["--out", cycles, "analyze", &ddf, "--gear-ratio", "2", "--cycles", cycles], 60));
        assert!(out.contains("artefact") && out.contains("plot leaves it out"), "{out}");
        let svg = fs::read_to_string(dir.join(cycles).join("workloop.svg")).unwrap();
        assert!(!svg.is_empty());
    }
    // isometric: the timing as workloopR's, the plot without the row, a note.
    let tw = workspace("fixtures/workloopR/twitch.ddf");
    let out = ok(&run(&dir, &["--out", "i", "isometric", &tw], 60));
    assert!(out.contains("artefact") && out.contains("plot"), "{out}");
    // A file without the row gets no note.
    let text = fs::read_to_string(&ddf).unwrap();
    let last = text.trim_end().rsplit('\n').next().unwrap().to_owned();
    fs::write(dir.join("kept.ddf"), text.replacen(&last, &last.replacen("0.000000", "0.000001", 1), 1)).unwrap();
    let out = ok(&run(&dir, &["--out", "k", "estimate", "kept.ddf", "--config", &muscle], 60));
    assert!(out.contains("3244 samples") && !out.contains("artefact"), "{out}");
}

#[test]
fn ddf_header_numbers_out_of_range_are_refused_by_every_command_naming_file_and_value() {
    let dir = scratch("ddf-range");
    let text = fs::read_to_string(workspace("fixtures/workloopR/workloop.ddf")).unwrap();
    let muscle = workspace("configs/workloopR_muscle.toml");
    for (name, rate) in [("huge.ddf", "1e308"), ("tiny.ddf", "1e-300")] {
        let bad = text.replacen("Sample Frequency (Hz): 10000", &format!("Sample Frequency (Hz): {rate}"), 1);
        fs::write(dir.join(name), bad).unwrap();
        let fit = format!("[fit]\nfree = [\"k\"]\n[[trial]]\nfrequency = 28.0\ndata = \"{name}\"\n");
        fs::write(dir.join("fit.toml"), fit).unwrap();
        let needles = [name, "line 2", "Sample Frequency (Hz)", rate, "out of range"];
        refused(&run(&dir, &["--out", "a", "analyze", name], 30), &needles);
        refused(&run(&dir, &["--out", "e", "estimate", name, "--config", &muscle], 30), &needles);
        refused(&run(&dir, &["--out", "i", "isometric", name], 30), &needles);
        refused(&run(&dir, &["--out", "f", "fit", "fit.toml"], 30), &needles);
        fs::create_dir_all(dir.join("folder")).unwrap();
        fs::copy(dir.join(name), dir.join("folder/w.ddf")).unwrap();
        refused(&run(&dir, &["--out", "d", "analyze", "folder"], 30), &["w.ddf", rate]);
        for out in ["a", "e", "i", "f", "d"] {
            assert!(!dir.join(out).exists(), "{out} left behind");
        }
    }
}

#[test]
fn smoothing_an_absolute_length_fits_as_the_offset_removed_length_does() {
    // A noise-free dogfish trial at 5 Hz with its length in mm about 7.3 mm (L0), not
    // about 0: R's filtfilt started the smoothed length at 0, the model at 4.3 P0.
    let dir = scratch("smooth-absolute");
    let text = fs::read_to_string(workspace("fixtures/synth/fit_dogfish_clean/dogfish_5_c2.csv")).unwrap();
    let mut csv = String::from("time,length,force,stim\n");
    for l in text.lines().filter(|l| !l.starts_with('#')).skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        let mm = (f[1].parse::<f64>().unwrap() + 1.0) * 7.3;
        csv.push_str(&format!("{},{mm},{},{}\n", f[0], f[2], f[3]));
    }
    fs::write(dir.join("abs.csv"), csv).unwrap();
    let mut fits = Vec::new();
    for (out, offset) in [("abs", ""), ("mean", "length_offset = \"mean\"\n")] {
        let fit = format!(
            "[muscle]\nname = \"dogfish\"\n[fit]\nfree = [\"k\", \"n\"]\nstarts = 1\nmax_iters = 200\n\n[[trial]]\n\
             frequency = 5\nsmooth_length = 0.05\n[trial.data]\npath = \"abs.csv\"\nlength_unit = \"mm\"\n{offset}"
        );
        fs::write(dir.join("fit.toml"), fit).unwrap();
        let o = ok(&run(&dir, &["--quiet", "--out", out, "fit", "fit.toml"], 120));
        assert!(!o.contains("warning"), "{o}");
        fits.push(table(&dir.join(out).join("table.csv")).remove(0));
        // The smoothed length that drove the model starts where the trace does.
        let samples = table(&dir.join(out).join("trial_abs.csv"));
        let (model, measured) = (num(&samples[0], "model_p0"), num(&samples[0], "measured_p0"));
        assert!((model - measured).abs() < 0.01, "{out}: {:?}", samples[0]);
    }
    let (a, b) = (&fits[0], &fits[1]);
    for k in ["k", "n"] {
        assert!((num(a, k) / num(b, k) - 1.0).abs() < 1e-5, "{k}: {} against {}", a[k], b[k]);
    }
    assert!(num(a, "r2") > 0.999 && num(b, "r2") > 0.999, "{a:?} {b:?}");
}

#[test]
fn a_negative_r2_is_a_warning_in_the_terminal_and_marked_in_table_md() {
    // A flat measured force against a stimulated model: any fit is worse than the mean.
    let dir = scratch("negative-r2");
    let text = fs::read_to_string(workspace("fixtures/synth/fit_dogfish_clean/dogfish_5_c2.csv")).unwrap();
    let mut csv = String::from("time,length,force,stim\n");
    for (i, l) in text.lines().filter(|l| !l.starts_with('#')).skip(1).enumerate() {
        let f: Vec<&str> = l.split(',').collect();
        csv.push_str(&format!("{},{},{},{}\n", f[0], f[1], if i % 2 == 0 { 0.299 } else { 0.301 }, f[3]));
    }
    fs::write(dir.join("flat.csv"), csv).unwrap();
    let fit = "[muscle]\nname = \"dogfish\"\n[fit]\nfree = [\"k\"]\nstarts = 1\nmax_iters = 40\n\n[[trial]]\n\
               frequency = 5\ndata = \"flat.csv\"\n\n[[predict]]\nname = \"again\"\nfrequency = 5\ndata = \"flat.csv\"\n";
    fs::write(dir.join("fit.toml"), fit).unwrap();
    let out = ok(&run(&dir, &["--quiet", "--out", "n", "fit", "fit.toml"], 60));
    let r2 = num(&table(&dir.join("n/table.csv"))[0], "r2");
    assert!(r2 < 0.0, "{r2}");
    assert!(out.contains("warning: group 5: R²") && out.contains("is negative"), "{out}");
    assert!(out.contains("warning: predicted again with group 5: R²"), "{out}");
    let md = fs::read_to_string(dir.join("n/table.md")).unwrap();
    assert!(md.contains(&format!("{r2:.4} ⚠")) && md.contains("⚠ R² < 0"), "{md}");
    // A good fit carries no mark.
    let good = fs::read_to_string(workspace("fixtures/synth/fit_dogfish_clean/dogfish_5_c2.csv")).unwrap();
    fs::write(dir.join("flat.csv"), good).unwrap();
    let out = ok(&run(&dir, &["--quiet", "--out", "g", "fit", "fit.toml"], 60));
    assert!(!out.contains("warning") && !fs::read_to_string(dir.join("g/table.md")).unwrap().contains('⚠'), "{out}");
}

#[test]
fn a_time_jump_is_named_where_the_times_jump() {
    let dir = scratch("time-jump");
    let text = fs::read_to_string(workspace("fixtures/synth/dogfish_1.25_noise0.01_seed1.csv")).unwrap();
    let mut csv = String::from("time,length,force,stim\n");
    for (i, l) in text.lines().filter(|l| !l.starts_with('#')).skip(1).enumerate() {
        let (t, rest) = l.split_once(',').unwrap();
        let t: f64 = t.parse::<f64>().unwrap() + if i >= 1600 { 1e6 } else { 0.0 };
        csv.push_str(&format!("{t},{rest}\n"));
    }
    fs::write(dir.join("jump.csv"), csv).unwrap();
    let cfg = workspace("configs/dogfish_1.25.toml");
    let o = run(&dir, &["--out", "e", "estimate", "jump.csv", "--config", &cfg], 60);
    refused(&o, &["jump.csv", "between samples 1600 and 1601", "t = 0.7995 s", "typical interval of 0.0005 s"]);
    assert!(!stderr(&o).contains("needs at least"), "{}", stderr(&o));
}
