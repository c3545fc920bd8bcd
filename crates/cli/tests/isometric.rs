//! `isometric` and `analyze DIR` end to end, against the values workloopR prints.

use std::collections::HashMap;
use std::fs;
use std::path::Path;

use crate::{hillfit, scratch, stderr, workspace};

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
