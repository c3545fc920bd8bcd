//! A folder of work-loop trials against the tables workloopR prints for its
//! `wl_duration_trials` (summarize_wl_trials, time_correct).

use std::fs;

use hillfit_data::batch::{Keep, list_dir, parse_mtimes, summarize, time_correct, trial_meta};
use hillfit_data::read_ddf;
use hillfit_data::workloop::{CycleDef, analyze};

use crate::fixture;

const FILES: [&str; 4] = ["01_4pulse.ddf", "02_2pulse.ddf", "03_6pulse.ddf", "04_4pulse.ddf"];

/// (mean work J, mean power W, phase %, amplitude, pulses) of one trial.
fn trial(file: &str, def: CycleDef, keep: Keep, gear: f64) -> (f64, f64, f64, f64, u32) {
    let tr = read_ddf(&fixture(&format!("workloopR/wl_duration_trials/{file}"))).unwrap();
    let fs = 1.0 / tr.uniform_dt().unwrap();
    let (l, f) = tr.si(gear).unwrap();
    let meta = trial_meta(&tr, fs, gear, true);
    let cyc = analyze(&tr.time_s, &l, &f, fs, meta.cycle_frequency.unwrap(), def);
    let (w, p, _) = summarize(&cyc, keep).unwrap();
    assert_eq!(meta.stimulus_frequency, Some(300.0));
    assert_eq!(meta.cycle_frequency, Some(28.0));
    (w, p, meta.phase.unwrap(), meta.amplitude.unwrap(), meta.stimulus_pulses.unwrap())
}

fn rel(what: &str, got: f64, want: f64, tol: f64) {
    assert!(((got - want) / want).abs() < tol, "{what}: hillfit {got} vs workloopR {want}");
}

#[test]
fn p2p_cycles_2_to_4_and_time_correction_match_the_time_correct_example() {
    // workloopR reference page of time_correct() (its @examples, as printed by pkgdown):
    // read_analyze_wl_dir(wl_duration_trials, phase_from_peak = TRUE, cycle_def = "p2p",
    // keep_cycles = 2:4) |> summarize_wl_trials(), mtime from ddfmtimes.csv, then
    // time_correct(). Work and power do not depend on the gear ratio (L ÷ G, F × G), so
    // the same figures hold at gear ratio 2; the amplitude halves.
    let want = [
        (-24.36, 4, 0.0028362363, 0.078967198, 0.0028362363, 0.078967198),
        (-24.64, 2, 0.0009686570, 0.026247519, 0.0010905501, 0.029667538),
        (-24.92, 6, -0.0001310863, -0.004017894, 0.0001749861, 0.004569734),
        (-24.64, 4, 0.0024082708, 0.066959552, 0.0028362363, 0.078967198),
    ];
    let text = fs::read_to_string(fixture("workloopR/wl_duration_trials/ddfmtimes.csv")).unwrap();
    let mt = parse_mtimes(&text).unwrap();
    assert_eq!(mt.iter().map(|m| m.0.as_str()).collect::<Vec<_>>(), FILES);
    let mtime: Vec<f64> = mt.iter().map(|m| m.1).collect();
    assert_eq!(mtime, [1409014596.0, 1409014778.0, 1409015053.0, 1409015235.0]);
    let (mut works, mut powers) = (Vec::new(), Vec::new());
    for gear in [1.0, 2.0] {
        works.clear();
        powers.clear();
        for (file, w) in FILES.iter().zip(&want) {
            let (work, power, phase, amp, pulses) = trial(file, CycleDef::P2p, Keep { first: 2, last: 4 }, gear);
            rel(&format!("{file} Mean_Work"), work, w.2, 1e-6);
            rel(&format!("{file} Mean_Power"), power, w.3, 1e-6);
            assert!((phase - w.0).abs() < 0.005, "{file}: phase {phase} vs {}", w.0);
            assert_eq!(pulses, w.1);
            assert!((amp - 3.15 / gear).abs() < 1e-12);
            works.push(work);
            powers.push(power);
        }
    }
    let (cw, cp) = (time_correct(&works, &mtime), time_correct(&powers, &mtime));
    for (i, w) in want.iter().enumerate() {
        rel(&format!("{} Time_Corrected_Work", FILES[i]), cw[i], w.4, 1e-6);
        rel(&format!("{} Time_Corrected_Power", FILES[i]), cp[i], w.5, 1e-6);
    }
    assert_eq!(cw[0], works[0], "the first trial is the reference");
    assert!((cw[3] - works[0]).abs() < 1e-15, "the last is brought back to the first");
}

#[test]
fn lo_cycle_3_matches_the_batch_processing_vignette() {
    // workloopR vignette "Batch processing": read_analyze_wl_dir(sort_by = "file_id",
    // phase_from_peak = TRUE, cycle_def = "lo", keep_cycles = 3) |> summarize_wl_trials().
    let want = [
        (-24.36, 0.0027387056, 0.078427135),
        (-24.64, 0.0009849216, 0.027832717),
        (-24.92, -0.0002192395, 0.004323004),
        (-24.64, 0.0022793831, 0.065468837),
    ];
    for (file, w) in FILES.iter().zip(want) {
        let (work, power, phase, amp, _) = trial(file, CycleDef::Lo, Keep { first: 3, last: 3 }, 1.0);
        rel(&format!("{file} Mean_Work"), work, w.1, 1e-6);
        rel(&format!("{file} Mean_Power"), power, w.2, 1e-6);
        assert!((phase - w.0).abs() < 0.005, "{file}: phase {phase}");
        assert_eq!(amp, 3.15);
    }
}

#[test]
fn the_folder_lists_only_ddf_files_by_name() {
    let files = list_dir(&fixture("workloopR/wl_duration_trials"), "*.ddf").unwrap();
    let names: Vec<String> = files.iter().map(|p| p.file_name().unwrap().to_string_lossy().into_owned()).collect();
    assert_eq!(names, FILES);
    assert_eq!(list_dir(&fixture("workloopR/wl_duration_trials"), "*").unwrap().len(), 5);
}

#[test]
fn mtimes_in_seconds_or_iso_8601() {
    let m = parse_mtimes("file_id,mtime\na.ddf,2014-08-26T00:56:36Z\nb.ddf,1409014778.5\n").unwrap();
    assert_eq!(m, vec![("a.ddf".to_owned(), 1409014596.0), ("b.ddf".to_owned(), 1409014778.5)]);
    assert!(parse_mtimes("name,when\na,1\n").unwrap_err().contains("file_id"));
    assert!(parse_mtimes("file_id,mtime\na,soon\n").unwrap_err().contains("line 2"));
}
