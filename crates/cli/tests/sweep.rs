//! `hillfit sweep` and `hillfit merge`.

use std::fs;

use crate::{hillfit, scratch, stderr, workspace};

const SMALL: &str = "[protocol]\ncycles = 2\n\n[sweep]\nfrequency = [1.25, 5.0]\nduty = { from = 0.1, to = 0.4, steps = 4 }\nphase = [-10.0, 0.0, 10.0]\n\n[sweep.activation.\"5\"]\nk = 0.25\nn = 6.0\n";

#[test]
fn shards_merge_to_the_unsharded_file_byte_for_byte() {
    let dir = scratch("sweep-shards");
    fs::write(dir.join("s.toml"), SMALL).unwrap();
    let o = hillfit(&dir, &["sweep", "s.toml", "--quiet", "--out", "whole"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let whole = fs::read(dir.join("whole/sweep.csv")).unwrap();
    assert_eq!(String::from_utf8_lossy(&whole).lines().count(), 1 + 2 * 4 * 3);
    for i in [2, 0, 1] {
        let o =
            hillfit(&dir, &["sweep", "s.toml", "--quiet", "--shard", &format!("{i}/3"), "--out", &format!("part{i}")]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let o = hillfit(&dir, &["merge", "part1", "part0", "part2", "--quiet", "--out", "merged"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(whole, fs::read(dir.join("merged/sweep.csv")).unwrap());
    assert_eq!(fs::read(dir.join("whole/optima.csv")).unwrap(), fs::read(dir.join("merged/optima.csv")).unwrap());
    // A missing shard is refused.
    let o = hillfit(&dir, &["merge", "part0", "part2", "--quiet", "--out", "bad"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!dir.join("bad").exists());
    for f in ["heatmap_power_1.25Hz.png", "heatmap_efficiency_5Hz.svg", "fig7_power.png", "fig7_efficiency.svg"] {
        assert!(fs::metadata(dir.join("whole").join(f)).unwrap().len() > 1000, "{f}");
    }
}

#[test]
fn merge_refuses_shards_of_another_sweep() {
    let dir = scratch("sweep-foreign");
    let other_amplitude = SMALL.replace("[protocol]\ncycles = 2\n", "[protocol]\ncycles = 2\namplitude_pp = 0.1\n");
    let other_freqs = SMALL.replace("frequency = [1.25, 5.0]", "frequency = [2.5, 5.0]");
    let comment = format!("# the same sweep, another file\n{SMALL}");
    for (name, text) in [("s", SMALL), ("amp", &other_amplitude), ("freq", &other_freqs), ("comment", &comment)] {
        fs::write(dir.join(format!("{name}.toml")), text).unwrap();
        for i in 0..2 {
            let (file, out) = (format!("{name}.toml"), format!("{name}{i}"));
            let o = hillfit(&dir, &["sweep", &file, "--quiet", "--shard", &format!("{i}/2"), "--out", &out]);
            assert!(o.status.success(), "{}", stderr(&o));
        }
    }
    let run: serde_json::Value = serde_json::from_slice(&fs::read(dir.join("s0/run.json")).unwrap()).unwrap();
    assert_eq!(run["shard"], "0/2");
    assert_eq!(run["grid"]["frequency"], serde_json::json!([1.25, 5.0]));
    assert_eq!(run["grid"]["duty"], serde_json::json!({"from": 0.1, "to": 0.4, "steps": 4}));
    assert_eq!(run["config_sha256"].as_str().unwrap().len(), 64);
    for (second, needles) in [
        ("amp1", &["amp1", "s0", "protocol.amplitude_pp = 0.1 here, 0.12 there"][..]),
        ("freq1", &["freq1", "frequency = [2.5, 5.0] here, [1.25, 5.0] there"]),
        ("comment1", &["comment1", "SHA-256"]),
    ] {
        let o = hillfit(&dir, &["merge", "s0", second, "--quiet", "--out", "mixed"]);
        assert_eq!(o.status.code(), Some(2), "{second}: {}", stderr(&o));
        for n in needles {
            assert!(stderr(&o).contains(n), "{second}: {n}: {}", stderr(&o));
        }
        assert!(!dir.join("mixed").exists());
    }
    // A shard.txt without the sweep's identity (an older hillfit's) is refused too.
    let txt = fs::read_to_string(dir.join("s1/shard.txt")).unwrap();
    let old: String = txt.lines().take(4).map(|l| format!("{l}\n")).collect();
    fs::write(dir.join("s1/shard.txt"), old).unwrap();
    let o = hillfit(&dir, &["merge", "s0", "s1", "--quiet", "--out", "mixed"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("does not record which sweep"), "{}", stderr(&o));
    fs::write(dir.join("s1/shard.txt"), txt).unwrap();
    let o = hillfit(&dir, &["merge", "s0", "s1", "--quiet", "--out", "same"]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn a_sweep_point_equals_simulate_on_the_same_condition() {
    let dir = scratch("sweep-point");
    fs::write(dir.join("s.toml"), SMALL).unwrap();
    assert!(hillfit(&dir, &["sweep", "s.toml", "--quiet"]).status.success());
    let csv = fs::read_to_string(dir.join("hillfit-out/sweep/sweep.csv")).unwrap();
    let row: Vec<String> = csv
        .lines()
        .find(|l| l.starts_with("5,0.30000000000000004,0,"))
        .expect("row 5 Hz duty 0.3 phase 0")
        .split(',')
        .map(String::from)
        .collect();
    fs::write(
        dir.join("c.toml"),
        "[activation]\nk = 0.25\nn = 6.0\n[protocol]\nfrequency = 5.0\nduty = 0.30000000000000004\nphase = 0.0\ncycles = 2\n",
    )
    .unwrap();
    let o = hillfit(&dir, &["simulate", "c.toml", "--out", "sim"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(dir.join("sim/summary.json")).unwrap()).unwrap();
    for (col, key) in [(3, "work"), (4, "heat"), (7, "power"), (8, "peak_force")] {
        assert_eq!(row[col].parse::<f64>().unwrap(), s[key].as_f64().unwrap(), "{key}");
    }
    assert_eq!(row[9].parse::<u64>().unwrap(), s["n_pulses"].as_u64().unwrap());
}

/// A sweep file takes every model section: with `[passive]`, each condition carries the
/// passive element (MODEL.md §9.2) and `sweep.csv` gains `passive_work` and `total_work`,
/// equal to `simulate`'s on the same condition; shards of it merge byte for byte.
#[test]
fn a_sweep_with_a_passive_element_matches_simulate_and_merges() {
    let dir = scratch("sweep-passive");
    let passive = "[passive]\nk_pe = 0.1\ns_pe = 20.0\nl_slack = -0.02\nc_pe = 0.001\n\n";
    fs::write(dir.join("s.toml"), format!("{passive}{SMALL}")).unwrap();
    let o = hillfit(&dir, &["sweep", "s.toml", "--quiet", "--out", "whole"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = fs::read_to_string(dir.join("whole/sweep.csv")).unwrap();
    assert_eq!(
        csv.lines().next().unwrap(),
        "frequency,duty,phase,work,heat,energy,efficiency,power,peak_force,n_pulses,passive_work,total_work"
    );
    let row: Vec<f64> = csv
        .lines()
        .find(|l| l.starts_with("1.25,0.2,-10,"))
        .expect("row 1.25 Hz duty 0.2 phase -10")
        .split(',')
        .map(|c| c.parse().unwrap())
        .collect();
    fs::write(
        dir.join("c.toml"),
        format!("{passive}[protocol]\nfrequency = 1.25\nduty = 0.2\nphase = -10.0\ncycles = 2\n"),
    )
    .unwrap();
    let o = hillfit(&dir, &["simulate", "c.toml", "--out", "sim"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(dir.join("sim/summary.json")).unwrap()).unwrap();
    for (col, key) in [(3, "work"), (4, "heat"), (7, "power"), (10, "passive_work"), (11, "total_work")] {
        assert_eq!(row[col], s[key].as_f64().unwrap(), "{key}");
    }
    assert!(row[10] != 0.0 && row[11] == row[3] + row[10], "{row:?}");
    // Shards of it merge to the whole file.
    for i in [1, 0] {
        let o = hillfit(&dir, &["sweep", "s.toml", "--quiet", "--shard", &format!("{i}/2"), "--out", &format!("p{i}")]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let o = hillfit(&dir, &["merge", "p0", "p1", "--quiet", "--out", "merged"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(csv, fs::read_to_string(dir.join("merged/sweep.csv")).unwrap());
    assert_eq!(fs::read(dir.join("whole/optima.csv")).unwrap(), fs::read(dir.join("merged/optima.csv")).unwrap());
    // A plain shard and a passive one are two sweeps.
    fs::write(dir.join("plain.toml"), SMALL).unwrap();
    let o = hillfit(&dir, &["sweep", "plain.toml", "--quiet", "--shard", "1/2", "--out", "plain1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = hillfit(&dir, &["merge", "p0", "plain1", "--quiet", "--out", "mixed"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("passive"), "{}", stderr(&o));
}

#[test]
fn bad_sweeps_exit_2() {
    let dir = scratch("sweep-bad");
    for (text, needle) in [
        (
            SMALL.replace("duty = { from = 0.1, to = 0.4, steps = 4 }", "duty = { from = 0.1, to = 1.4, steps = 4 }"),
            "protocol.duty",
        ),
        (SMALL.replace("phase = [-10.0, 0.0, 10.0]", "phase = []"), "sweep.phase"),
        (SMALL.replace("[sweep.activation.\"5\"]", "[sweep.activation.\"7\"]"), "\"7\""),
        (SMALL.replace("[sweep]", "[sweap]"), "sweap"),
    ] {
        fs::write(dir.join("b.toml"), text).unwrap();
        let o = hillfit(&dir, &["sweep", "b.toml", "--quiet"]);
        assert_eq!(o.status.code(), Some(2), "{needle}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{needle}: {}", stderr(&o));
    }
    let o = hillfit(&dir, &["sweep", "b.toml", "--shard", "3/3"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!dir.join("hillfit-out").exists());
}

#[test]
fn reproduce_writes_every_figure_and_the_report() {
    let dir = scratch("reproduce");
    // From a folder without configs/: the bundled configs of the source tree are found.
    let o = hillfit(&dir, &["reproduce", "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = dir.join("hillfit-out/reproduce");
    for f in [
        "fig2.png",
        "fig2.svg",
        "fig2.csv",
        "fig5.png",
        "fig5.csv",
        "fig7_power.png",
        "fig7_efficiency.svg",
        "fig8b.png",
        "fig8b.csv",
        "fig7/sweep.csv",
        "fig7/optima.csv",
        "table1/table.csv",
        "report.md",
        "report.html",
    ] {
        assert!(fs::metadata(out.join(f)).map(|m| m.len() > 100).unwrap_or(false), "{f} missing or empty");
    }
    let html = fs::read_to_string(out.join("report.html")).unwrap();
    // Every figure embedded (the page alone shows them), linked to its file; the fit's
    // work loops among them; none missing.
    for img in ["fig2.png", "fig5.png", "fig7_power.png", "fig8b.png", "table1/trial_dogfish_1.25_c1_loops.png"] {
        assert!(
            html.contains(&format!("<a href=\"{img}\"><img src=\"data:image/png;base64,")),
            "report.html lacks {img}"
        );
    }
    assert!(!html.contains("is missing)"), "a figure of the report is missing");
    assert!(html.contains("<table") && html.contains("Table 1"));
    let o = hillfit(&dir, &["reproduce", "--configs", ".", "--quiet", "--out", "elsewhere"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--configs"), "{}", stderr(&o));
}

#[test]
fn simulate_plot_writes_time_and_work_loop_figures() {
    let dir = scratch("sim-plot");
    let o = hillfit(&dir, &["simulate", &workspace("configs/dogfish_1.25.toml"), "--plot"]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["time.svg", "time.png", "workloop.svg", "workloop.png"] {
        assert!(fs::metadata(dir.join("hillfit-out/simulate").join(f)).unwrap().len() > 1000, "{f}");
    }
}

#[test]
fn an_interrupted_sweep_exits_nonzero_and_leaves_no_output() {
    let dir = scratch("sigint");
    fs::write(
        dir.join("long.toml"),
        "[sweep]\nfrequency = [1.25]\nduty = { from = 0.05, to = 0.6, steps = 50 }\nphase = { from = -40.0, to = 40.0, steps = 200 }\n",
    )
    .unwrap();
    let before = fs::read(dir.join("long.toml")).unwrap();
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_hillfit"))
        .args(["sweep", "long.toml", "--quiet"])
        .current_dir(&dir)
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(700));
    let status = std::process::Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(status.success());
    let out = child.wait_with_output().unwrap();
    assert!(!out.status.success(), "interrupted run must fail");
    let left: Vec<_> =
        fs::read_dir(dir.join("hillfit-out")).map(|r| r.map(|e| e.unwrap().file_name()).collect()).unwrap_or_default();
    assert!(left.is_empty(), "left behind: {left:?}");
    assert_eq!(fs::read(dir.join("long.toml")).unwrap(), before, "inputs untouched");
}

/// Peak resident memory of a running process, bytes (Linux), if still readable.
fn peak_rss(pid: u32) -> Option<u64> {
    let s = fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let kb: u64 = s.lines().find(|l| l.starts_with("VmHWM:"))?.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

#[test]
fn a_large_sweep_streams_in_bounded_memory() {
    // 200 000 quick conditions: holding every result would take ~80 MB; streaming in
    // chunks keeps the process near its baseline.
    let dir = scratch("sweep-memory");
    fs::write(
        dir.join("big.toml"),
        "[protocol]\ncycles = 1\namplitude_pp = 0.0\n[sweep]\nfrequency = [10.0, 12.0]\nduty = { from = 0.05, to = 0.5, steps = 100 }\nphase = { from = -40.0, to = 40.0, steps = 1000 }\n",
    )
    .unwrap();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_hillfit"))
        .args(["sweep", "big.toml", "--quiet"])
        .current_dir(&dir)
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let mut peak = 0;
    let status = loop {
        if let Some(p) = peak_rss(child.id()) {
            peak = peak.max(p);
        }
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    assert!(status.success());
    let rows = fs::read_to_string(dir.join("hillfit-out/sweep/sweep.csv")).unwrap().lines().count();
    assert_eq!(rows, 200_001);
    assert!(peak > 0 && peak < 40 << 20, "peak resident memory {peak} bytes");
}
