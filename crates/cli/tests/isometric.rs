//! `isometric` and `analyze DIR` end to end, against the values workloopR prints.

use std::collections::HashMap;
use std::fs;
use std::path::Path;

use crate::{csv_records, hillfit, scratch, stderr, workspace};

/// A CSV as (header, rows of cells).
fn table(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let head = lines.next().unwrap().split(',').map(str::to_owned).collect();
    (head, lines.map(|l| l.split(',').map(str::to_owned).collect()).collect())
}

fn rows_by(head: &[String], rows: &[Vec<String>]) -> Vec<HashMap<String, String>> {
    rows.iter().map(|r| head.iter().cloned().zip(r.iter().cloned()).collect()).collect()
}

fn num(row: &HashMap<String, String>, col: &str) -> f64 {
    row.get(col)
        .unwrap_or_else(|| panic!("no column {col}"))
        .parse()
        .unwrap_or_else(|_| panic!("{col}: {:?}", row[col]))
}

fn rel(what: &str, got: f64, want: f64, tol: f64) {
    assert!(((got - want) / want).abs() < tol, "{what}: hillfit {got} vs {want}");
}

#[test]
fn isometric_reproduces_workloopr_for_the_bundled_twitch_and_tetanus() {
    let dir = scratch("isometric");
    let o = hillfit(
        &dir,
        &[
            "isometric",
            &workspace("fixtures/workloopR/twitch.ddf"),
            &workspace("fixtures/workloopR/tetanus.ddf"),
            "--rising",
            "10,90",
            "--relaxing",
            "90,50",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let out = dir.join("hillfit-out/isometric");
    let (head, rows) = table(&out.join("isometric.csv"));
    assert_eq!(
        head.join(","),
        "file_id,time_stim,force_stim,time_peak,force_peak,time_rising_10,force_rising_10,time_rising_90,\
         force_rising_90,time_relaxing_90,force_relaxing_90,time_relaxing_50,force_relaxing_50,type,time_to_peak,\
         half_relaxation_time,developed_force"
    );
    let rows = rows_by(&head, &rows);
    // twitch.ddf: workloopR vignette "Working with isometric experiments",
    // read_ddf() %>% isometric_timing() with the default set points.
    let twitch = [
        ("time_stim", 0.1002),
        ("force_stim", 224.067),
        ("time_peak", 0.1141),
        ("force_peak", 412.4495),
        ("time_rising_10", 0.1048),
        ("force_rising_10", 244.389),
        ("time_rising_90", 0.1107),
        ("force_rising_90", 393.9015),
        ("time_relaxing_90", 0.1198),
        ("force_relaxing_90", 394.063),
        ("time_relaxing_50", 0.1311),
        ("force_relaxing_50", 318.2585),
    ];
    assert_eq!(rows[0]["file_id"], "twitch.ddf");
    assert_eq!(rows[0]["type"], "twitch");
    for (c, v) in twitch {
        rel(&format!("twitch {c}"), num(&rows[0], c), v, 1e-4);
    }
    // tetanus.ddf: workloopR tests/testthat/test-isometric-timing.R, default set points;
    // a tetanus has no relaxing points.
    let tetanus = [
        ("time_stim", 0.1002),
        ("force_stim", 141.0045),
        ("time_peak", 0.1364),
        ("force_peak", 2626.289),
        ("time_rising_10", 0.1097),
        ("force_rising_10", 395.9985),
        ("time_rising_90", 0.1282),
        ("force_rising_90", 2383.387),
    ];
    assert_eq!(rows[1]["file_id"], "tetanus.ddf");
    assert_eq!(rows[1]["type"], "tetanus");
    for (c, v) in tetanus {
        rel(&format!("tetanus {c}"), num(&rows[1], c), v, 1e-4);
    }
    for c in ["time_relaxing_90", "force_relaxing_90", "time_relaxing_50", "force_relaxing_50", "half_relaxation_time"]
    {
        assert_eq!(rows[1][c], "", "tetanus {c}");
    }
    rel("time to peak", num(&rows[0], "time_to_peak"), 0.0139, 1e-9);
    rel("half-relaxation", num(&rows[0], "half_relaxation_time"), 0.0170, 1e-9);
    let (rh, rr) = table(&out.join("ratio.csv"));
    let r = &rows_by(&rh, &rr)[0];
    let want = (412.4495 - 224.067) / (2626.289 - 141.0045);
    rel("twitch/tetanus ratio", num(r, "twitch_tetanus_ratio"), want, 1e-4);
    for f in ["twitch.ddf.svg", "twitch.ddf.png", "tetanus.ddf.svg", "tetanus.ddf.png"] {
        assert!(fs::metadata(out.join(f)).unwrap().len() > 1000, "{f}");
    }
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("twitch/tetanus force ratio"), "{stdout}");
}

#[test]
fn isometric_custom_set_points_match_workloopr_tests() {
    // workloopR tests/testthat/test-isometric-timing.R: isometric_timing(twitch, 43, 34).
    let dir = scratch("isometric-43");
    let o = hillfit(
        &dir,
        &["isometric", &workspace("fixtures/workloopR/twitch.ddf"), "--rising", "43", "--relaxing", "34"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let (head, rows) = table(&dir.join("hillfit-out/isometric/isometric.csv"));
    let row = &rows_by(&head, &rows)[0];
    for (c, v) in [
        ("time_rising_43", 0.1066),
        ("force_rising_43", 307.1295),
        ("time_relaxing_34", 0.1375),
        ("force_relaxing_34", 288.4205),
    ] {
        rel(c, num(row, c), v, 1e-4);
    }
    assert!(!dir.join("hillfit-out/isometric/ratio.csv").exists(), "no tetanus, no ratio");
}

#[test]
fn isometric_refuses_set_points_outside_0_100_with_exit_2() {
    let dir = scratch("isometric-bad");
    let twitch = workspace("fixtures/workloopR/twitch.ddf");
    for (flag, v) in [("--rising", "0,90"), ("--rising", "10,100"), ("--relaxing", "-1"), ("--relaxing", "150,50")] {
        let o = hillfit(&dir, &["isometric", &twitch, flag, v]);
        assert_eq!(o.status.code(), Some(2), "{flag} {v}: {}", stderr(&o));
        assert!(stderr(&o).contains("set point"), "{flag} {v}: {}", stderr(&o));
    }
    let o = hillfit(&dir, &["isometric", &workspace("fixtures/workloopR/workloop.ddf")]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("work loop"), "{}", stderr(&o));
    assert!(!dir.join("hillfit-out").exists(), "nothing written");
}

const FILES: [&str; 4] = ["01_4pulse.ddf", "02_2pulse.ddf", "03_6pulse.ddf", "04_4pulse.ddf"];

/// Mean work and mean F·v power of cycles 2–4 from the per-file analysis.
fn per_file(dir: &Path, file: &str) -> (f64, f64) {
    let out = format!("single-{file}");
    let o = hillfit(
        dir,
        &[
            "analyze",
            &workspace(&format!("fixtures/workloopR/wl_duration_trials/{file}")),
            "--cycles",
            "p2p",
            "--gear-ratio",
            "2",
            "--out",
            &out,
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let (head, rows) = table(&dir.join(out).join("cycles.csv"));
    let rows = rows_by(&head, &rows);
    let kept: Vec<_> = rows.iter().filter(|r| (2..=4).contains(&(num(r, "cycle") as usize))).collect();
    assert_eq!(kept.len(), 3);
    let mean = |c: &str| kept.iter().map(|r| num(r, c)).sum::<f64>() / 3.0;
    (mean("work_j"), mean("mean_fv_power_w"))
}

#[test]
fn isometric_suite_analyze_dir_matches_per_file_analysis_and_workloopr_time_correct() {
    let dir = scratch("analyze-dir");
    let folder = workspace("fixtures/workloopR/wl_duration_trials");
    let mtimes = workspace("fixtures/workloopR/wl_duration_trials/ddfmtimes.csv");
    let args =
        ["analyze", &folder, "--keep-cycles", "2:4", "--cycles", "p2p", "--gear-ratio", "2", "--mtimes", &mtimes];
    let o = hillfit(&dir, &[&args[..], &["--out", "plain"]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    let (head, rows) = table(&dir.join("plain/trials.csv"));
    assert_eq!(
        head.join(","),
        "file_id,cycle_frequency,amplitude,phase,stimulus_pulses,stimulus_frequency,mtime,mean_work,mean_power,\
         mtime_utc"
    );
    let rows = rows_by(&head, &rows);
    assert_eq!(rows.len(), 4);
    assert_eq!(rows.iter().map(|r| r["file_id"].as_str()).collect::<Vec<_>>(), FILES, "run order by mtime");
    for r in &rows {
        let (w, p) = per_file(&dir, &r["file_id"]);
        rel(&format!("{} mean_work", r["file_id"]), num(r, "mean_work"), w, 1e-12);
        rel(&format!("{} mean_power", r["file_id"]), num(r, "mean_power"), p, 1e-12);
        assert_eq!(num(r, "amplitude"), 1.575, "3.15 mm ÷ gear ratio 2, as fix_GR");
        assert_eq!((num(r, "cycle_frequency"), num(r, "stimulus_frequency")), (28.0, 300.0));
        assert!(fs::metadata(dir.join("plain/files").join(&r["file_id"]).join("cycles.csv")).is_ok());
    }
    assert_eq!(rows.iter().map(|r| num(r, "stimulus_pulses")).collect::<Vec<_>>(), [4.0, 2.0, 6.0, 4.0]);

    // --time-correct: workloopR's time_correct() reference page prints, for the same
    // trials (p2p, cycles 2:4, ddfmtimes.csv; work and power do not depend on the gear
    // ratio), Mean_Work, Mean_Power, Time_Corrected_Work, Time_Corrected_Power:
    let printed = [
        (0.0028362363, 0.078967198, 0.0028362363, 0.078967198),
        (0.0009686570, 0.026247519, 0.0010905501, 0.029667538),
        (-0.0001310863, -0.004017894, 0.0001749861, 0.004569734),
        (0.0024082708, 0.066959552, 0.0028362363, 0.078967198),
    ];
    let o = hillfit(
        &dir,
        &[&args[..], &["--time-correct", "--mass-mg", "50", "--phase-from-peak", "--out", "tc"]].concat(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let (head, rows) = table(&dir.join("tc/trials.csv"));
    assert!(head.join(",").ends_with(
        "mean_work,mean_power,time_corrected_work,time_corrected_power,mean_power_w_per_kg,time_corrected_power_w_per_kg,\
         mtime_utc"
    ));
    let rows = rows_by(&head, &rows);
    let t: Vec<f64> = rows.iter().map(|r| num(r, "mtime")).collect();
    assert_eq!(t, [1409014596.0, 1409014778.0, 1409015053.0, 1409015235.0]);
    let (w, p): (Vec<f64>, Vec<f64>) = rows.iter().map(|r| (num(r, "mean_work"), num(r, "mean_power"))).unzip();
    for (i, r) in rows.iter().enumerate() {
        let f = &r["file_id"];
        rel(&format!("{f} Mean_Work"), w[i], printed[i].0, 1e-6);
        rel(&format!("{f} Mean_Power"), p[i], printed[i].1, 1e-6);
        rel(&format!("{f} Time_Corrected_Work"), num(r, "time_corrected_work"), printed[i].2, 1e-6);
        rel(&format!("{f} Time_Corrected_Power"), num(r, "time_corrected_power"), printed[i].3, 1e-6);
        // The rule, independently: y − (y_last − y_first)/(t_last − t_first)·(t − t_first).
        let lin = |y: &[f64]| y[i] - (y[3] - y[0]) / (t[3] - t[0]) * (t[i] - t[0]);
        rel(&format!("{f} corrected work"), num(r, "time_corrected_work"), lin(&w), 1e-12);
        rel(&format!("{f} corrected power"), num(r, "time_corrected_power"), lin(&p), 1e-12);
        rel(&format!("{f} W/kg"), num(r, "mean_power_w_per_kg"), p[i] / 50e-6, 1e-12);
    }
    // Phases as workloopR prints them with phase_from_peak = TRUE.
    let ph: Vec<f64> = rows.iter().map(|r| num(r, "phase")).collect();
    for (got, want) in ph.iter().zip([-24.36, -24.64, -24.92, -24.64]) {
        assert!((got - want).abs() < 0.005, "phase {got} vs {want}");
    }
}

#[test]
fn isometric_suite_analyze_dir_reports_bad_files_and_carries_on() {
    let dir = scratch("analyze-dir-bad");
    let folder = dir.join("trials");
    fs::create_dir_all(&folder).unwrap();
    for f in FILES {
        fs::copy(workspace(&format!("fixtures/workloopR/wl_duration_trials/{f}")), folder.join(f)).unwrap();
    }
    fs::copy(workspace("fixtures/workloopR/testthat/non-numeric.ddf"), folder.join("05_broken.ddf")).unwrap();
    fs::copy(workspace("fixtures/workloopR/twitch.ddf"), folder.join("06_twitch.ddf")).unwrap();
    fs::write(folder.join("notes.txt"), "not matched by *.ddf").unwrap();
    let mt = "file_id,mtime\n01_4pulse.ddf,2014-08-26T00:56:36Z\n02_2pulse.ddf,2014-08-26T00:59:38Z\n\
              03_6pulse.ddf,2014-08-26T01:04:13Z\n04_4pulse.ddf,2014-08-26T01:07:15Z\n";
    fs::write(dir.join("mt.csv"), mt).unwrap();
    let o = hillfit(
        &dir,
        &["analyze", "trials", "--cycles", "p2p", "--keep-cycles", "2:4", "--mtimes", "mt.csv", "--sort-by", "file_id"],
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("05_broken.ddf") && err.contains("06_twitch.ddf"), "{err}");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("FAILED 05_broken.ddf") && stdout.contains("FAILED 06_twitch.ddf"), "{stdout}");
    let (head, rows) = table(&dir.join("hillfit-out/analyze/trials.csv"));
    let rows = rows_by(&head, &rows);
    assert_eq!(rows.iter().map(|r| r["file_id"].as_str()).collect::<Vec<_>>(), FILES);
    assert_eq!(num(&rows[0], "mtime"), 1409014596.0, "ISO 8601 mtimes");
    // Folder-only flags on a single file are refused.
    let o = hillfit(&dir, &["analyze", "trials/01_4pulse.ddf", "--keep-cycles", "2:4", "--out", "x"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("folder"), "{}", stderr(&o));
}

#[test]
fn file_names_with_commas_quotes_or_newlines_stay_one_csv_field() {
    let dir = scratch("isometric-names");
    let (tw, te, wl) = ("tw,1 \"a\".ddf", "te;2\nb.ddf", "wl,\"3\".ddf");
    fs::copy(workspace("fixtures/workloopR/twitch.ddf"), dir.join(tw)).unwrap();
    fs::copy(workspace("fixtures/workloopR/tetanus.ddf"), dir.join(te)).unwrap();
    let o = hillfit(&dir, &["isometric", tw, te, "--quiet", "--out", "iso"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let iso = csv_records(&dir.join("iso/isometric.csv"));
    assert_eq!((iso[0][0].as_str(), iso[1][0].as_str(), iso[2][0].as_str()), ("file_id", tw, te));
    let ratio = csv_records(&dir.join("iso/ratio.csv"));
    assert_eq!(ratio[1][..2], [tw, te]);
    // The same file twice is refused.
    let o = hillfit(&dir, &["isometric", tw, &format!("./{tw}"), "--quiet", "--out", "twice"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("is given twice"), "{}", stderr(&o));
    assert!(!dir.join("twice").exists());
    // analyze DIR: trials.csv's file_id.
    let folder = dir.join("loops");
    fs::create_dir_all(&folder).unwrap();
    for name in [wl, "plain.ddf"] {
        fs::copy(workspace("fixtures/workloopR/workloop.ddf"), folder.join(name)).unwrap();
    }
    let o = hillfit(&dir, &["analyze", "loops", "--quiet", "--out", "an"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let trials = csv_records(&dir.join("an/trials.csv"));
    let mut ids: Vec<&str> = trials[1..].iter().map(|r| r[0].as_str()).collect();
    ids.sort();
    assert_eq!(ids, ["plain.ddf", wl]);
    assert!(trials.iter().all(|r| r.len() == trials[0].len()));
}
