//! Twitch and tetanus kinetics against the values workloopR prints for its own files.

use hillfit_data::isometric::{Kind, analyze_trace, workloopr_times};
use hillfit_data::{read_ddf, read_trace};

use crate::fixture;

/// workloopR's tolerance in its tests (`expect_equal(..., tolerance = 1e-4)`, relative).
fn close(what: &str, got: f64, want: f64) {
    assert!(((got - want) / want).abs() < 1e-4, "{what}: hillfit {got} vs workloopR {want}");
}

/// `(percent, time, force)` of each set point.
type Points<'a> = &'a [(f64, f64, f64)];

fn check(file: &str, kind: Kind, gear: f64, rising: Points, relaxing: Points, main: [f64; 4]) {
    let tr = read_trace(&fixture(file)).unwrap();
    let r: Vec<f64> = rising.iter().map(|p| p.0).collect();
    let x: Vec<f64> = relaxing.iter().map(|p| p.0).collect();
    let t = analyze_trace(&tr, Some(kind), gear, &r, &x).unwrap();
    assert_eq!(t.kind, kind);
    close("time_stim", t.time_stim, main[0]);
    close("force_stim", t.force_stim, main[1]);
    close("time_peak", t.time_peak, main[2]);
    close("force_peak", t.force_peak, main[3]);
    assert_eq!(t.rising.len(), rising.len());
    for (s, &(p, tm, f)) in t.rising.iter().zip(rising) {
        close(&format!("time_rising_{p}"), s.time, tm);
        close(&format!("force_rising_{p}"), s.force, f);
    }
    assert_eq!(t.relaxing.len(), relaxing.len());
    for (s, &(p, tm, f)) in t.relaxing.iter().zip(relaxing) {
        close(&format!("time_relaxing_{p}"), s.time, tm);
        close(&format!("force_relaxing_{p}"), s.force, f);
    }
    assert!(!t.last_row_used);
}

#[test]
fn twitch_ddf_defaults_match_the_workloopr_vignette() {
    // workloopR vignette "Working with isometric experiments" (Calculating-twitch-kinetics),
    // `read_ddf(twitch.ddf) %>% isometric_timing()`.
    check(
        "workloopR/twitch.ddf",
        Kind::Twitch,
        1.0,
        &[(10.0, 0.1048, 244.389), (90.0, 0.1107, 393.9015)],
        &[(90.0, 0.1198, 394.063), (50.0, 0.1311, 318.2585)],
        [0.1002, 224.067, 0.1141, 412.4495],
    );
    // Same vignette, `isometric_timing(rising = c(5, 10, 25, 50, 75, 95))`.
    check(
        "workloopR/twitch.ddf",
        Kind::Twitch,
        1.0,
        &[
            (5.0, 0.1044, 234.712),
            (10.0, 0.1048, 244.389),
            (25.0, 0.1057, 273.743),
            (50.0, 0.107, 321.0),
            (75.0, 0.1087, 366.1605),
            (95.0, 0.1118, 403.579),
        ],
        &[(90.0, 0.1198, 394.063), (50.0, 0.1311, 318.2585)],
        [0.1002, 224.067, 0.1141, 412.4495],
    );
}

#[test]
fn twitch_ddf_custom_set_points_match_workloopr_tests() {
    // workloopR tests/testthat/test-isometric-timing.R: isometric_timing(twitch, 43, 34).
    check(
        "workloopR/twitch.ddf",
        Kind::Twitch,
        1.0,
        &[(43.0, 0.1066, 307.1295)],
        &[(34.0, 0.1375, 288.4205)],
        [0.1002, 224.067, 0.1141, 412.4495],
    );
}

#[test]
fn tetanus_ddf_matches_workloopr_tests_and_has_no_relaxation() {
    // workloopR tests/testthat/test-isometric-timing.R: isometric_timing(tetanus) with
    // the default set points; the relaxing ones are dropped for a tetanus.
    let main = [0.1002, 141.0045, 0.1364, 2626.289];
    check(
        "workloopR/tetanus.ddf",
        Kind::Tetanus,
        1.0,
        &[(10.0, 0.1097, 395.9985), (90.0, 0.1282, 2383.387)],
        &[],
        main,
    );
    // Vignette "Working with isometric experiments": rising = c(25, 50, 75).
    check(
        "workloopR/tetanus.ddf",
        Kind::Tetanus,
        1.0,
        &[(25.0, 0.1135, 763.4095), (50.0, 0.1184, 1391.462), (75.0, 0.1236, 2013.873)],
        &[],
        main,
    );
    let tr = read_ddf(&fixture("workloopR/tetanus.ddf")).unwrap();
    let t = analyze_trace(&tr, None, 1.0, &[10.0], &[90.0, 50.0]).unwrap();
    assert_eq!(t.kind, Kind::Tetanus, "the protocol's Stimulus-Tetanus decides");
    assert!(t.relaxing.is_empty() && t.half_relaxation_time().is_none());
}

#[test]
fn twitch_csvs_after_gear_ratio_2_match_the_batch_vignette() {
    // workloopR vignette "Batch processing": read.csv, as_muscle_stim(type = "twitch"),
    // fix_GR(2), isometric_timing(); the CSVs keep their own Time column.
    let rows: [(&str, [f64; 12]); 2] = [
        (
            "twitch001.ddf.csv",
            [0.1002, 480.391, 0.1153, 654.258, 0.1049, 497.810, 0.1118, 637.484, 0.1216, 637.807, 0.1348, 567.486],
        ),
        (
            "twitch004.ddf.csv",
            [0.1002, 448.134, 0.1141, 824.899, 0.1048, 488.778, 0.1107, 787.803, 0.1198, 788.126, 0.1311, 636.517],
        ),
    ];
    for (file, v) in rows {
        check(
            &format!("workloopR/twitch_csv/{file}"),
            Kind::Twitch,
            2.0,
            &[(10.0, v[4], v[5]), (90.0, v[6], v[7])],
            &[(90.0, v[8], v[9]), (50.0, v[10], v[11])],
            [v[0], v[1], v[2], v[3]],
        );
    }
}

#[test]
fn ddf_times_are_one_sample_later_than_the_reader_s() {
    let tr = read_ddf(&fixture("workloopR/twitch.ddf")).unwrap();
    let t = workloopr_times(&tr).unwrap();
    assert_eq!(t.len(), 4001);
    assert_eq!(t[0], 1e-4);
    assert_eq!(t[1000], 0.1001);
    assert!((t[4000] - tr.time_s[4000] - 1e-4).abs() < 1e-15);
    // The twitch's half-relaxation time: peak 0.1141 s to 50 % relaxation 0.1311 s.
    let k = analyze_trace(&tr, None, 1.0, &[10.0, 90.0], &[90.0, 50.0]).unwrap();
    assert!((k.half_relaxation_time().unwrap() - 0.0170).abs() < 1e-9);
    assert!((k.time_to_peak() - 0.0139).abs() < 1e-9, "the vignette's time to peak force");
}

#[test]
fn a_work_loop_file_is_not_isometric() {
    let tr = read_ddf(&fixture("workloopR/workloop.ddf")).unwrap();
    let e = analyze_trace(&tr, None, 1.0, &[10.0], &[]).unwrap_err();
    assert!(e.to_string().contains("work loop"), "{e}");
}
