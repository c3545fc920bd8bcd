//! Hostile and careless input. No run may lose a user's file, panic, hang or
//! allocate without bound; bad input exits 2 with a message a person can act on. Every
//! process runs under a timeout.

use std::fs;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use crate::{scratch, stderr, workspace};

/// Run `hillfit` in `dir` with a time limit; a run that takes longer is a hang.
fn run_limited(dir: &Path, args: &[&str], limit_s: u64) -> Output {
    let child = Command::new(env!("CARGO_BIN_EXE_hillfit"))
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_limited(child, args, limit_s)
}

fn wait_limited(mut child: std::process::Child, args: &[&str], limit_s: u64) -> Output {
    let start = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return child.wait_with_output().unwrap();
        }
        if start.elapsed() > Duration::from_secs(limit_s) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("hillfit {args:?} ran longer than {limit_s} s");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Exit status 2, a message containing `needle`, and no panic.
fn refused(o: &Output, needle: &str) {
    let msg = stderr(o);
    assert_eq!(o.status.code(), Some(2), "expected exit 2 ({needle}): {msg}");
    assert!(msg.contains(needle), "message lacks {needle:?}: {msg}");
    assert!(!msg.contains("panicked"), "{msg}");
}

fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into()).collect();
    v.sort();
    v
}

#[test]
fn out_that_is_the_current_folder_an_ancestor_root_or_home_is_refused() {
    let dir = scratch("safety-cwd");
    let cfg = workspace("configs/fig2_block.toml");
    fs::write(dir.join("precious.txt"), "keep me").unwrap();
    let inner = dir.join("a/b");
    fs::create_dir_all(&inner).unwrap();
    fs::write(inner.join("also.txt"), "keep me too").unwrap();
    for (cwd, out, needle) in [
        (&dir, ".", "current folder"),
        (&inner, "..", "ancestor"),
        (&inner, "../..", "ancestor"),
        (&dir, "/", "root"),
        (&dir, "a/b/../..", "current folder"),
    ] {
        let o = run_limited(cwd, &["simulate", &cfg, "--out", out, "--force"], 60);
        refused(&o, needle);
    }
    // The home folder, whatever HOME says.
    let home = dir.join("home");
    fs::create_dir_all(&home).unwrap();
    fs::write(home.join("notes"), "mine").unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_hillfit"))
        .args(["simulate", &cfg, "--out", home.to_str().unwrap(), "--force"])
        .current_dir(&dir)
        .env("HOME", &home)
        .output()
        .unwrap();
    refused(&o, "home folder");
    assert_eq!(fs::read_to_string(home.join("notes")).unwrap(), "mine");
    assert_eq!(fs::read_to_string(dir.join("precious.txt")).unwrap(), "keep me");
    assert_eq!(fs::read_to_string(inner.join("also.txt")).unwrap(), "keep me too");
}

#[test]
fn out_that_is_or_contains_an_input_is_refused() {
    let dir = scratch("safety-inputs");
    fs::copy(workspace("configs/fig2_block.toml"), dir.join("c.toml")).unwrap();
    fs::create_dir_all(dir.join("cfgs")).unwrap();
    fs::copy(workspace("configs/fig2_block.toml"), dir.join("cfgs/c.toml")).unwrap();
    let before = fs::read(dir.join("c.toml")).unwrap();
    refused(&run_limited(&dir, &["simulate", "c.toml", "--out", "c.toml", "--force"], 60), "input");
    refused(&run_limited(&dir, &["simulate", "cfgs/c.toml", "--out", "cfgs", "--force"], 60), "contains an input");
    refused(&run_limited(&dir, &["synth", "c.toml", "--out", "c.toml", "--force"], 60), "input");
    assert_eq!(fs::read(dir.join("c.toml")).unwrap(), before);
    assert!(dir.join("cfgs/c.toml").is_file());
    // merge A B --out A must not destroy shard A.
    fs::write(
        dir.join("s.toml"),
        "[sweep]\nfrequency = [1.25]\nduty = [0.1, 0.2]\nphase = [0.0]\n[protocol]\ncycles = 1\n",
    )
    .unwrap();
    for i in 0..2 {
        let o = run_limited(
            &dir,
            &["sweep", "s.toml", "--quiet", "--shard", &format!("{i}/2"), "--out", &format!("p{i}")],
            60,
        );
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let shard = fs::read(dir.join("p0/sweep.csv")).unwrap();
    refused(&run_limited(&dir, &["merge", "p0", "p1", "--out", "p0", "--force"], 60), "input");
    assert_eq!(fs::read(dir.join("p0/sweep.csv")).unwrap(), shard);
    // A fit's trial data are inputs too.
    let fix = workspace("fixtures/synth/fit_dogfish_clean/dogfish_5_c2.csv");
    fs::copy(&fix, dir.join("trial.csv")).unwrap();
    fs::write(
        dir.join("f.toml"),
        "[fit]\nfree = [\"k\"]\nstarts = 1\n[[trial]]\ndata = \"trial.csv\"\nfrequency = 5\n",
    )
    .unwrap();
    refused(&run_limited(&dir, &["fit", "f.toml", "--out", "trial.csv", "--force", "--quiet"], 60), "input");
    assert_eq!(fs::read(dir.join("trial.csv")).unwrap(), fs::read(&fix).unwrap());
}

#[test]
fn force_replaces_only_folders_hillfit_wrote() {
    let dir = scratch("safety-marker");
    let cfg = workspace("configs/fig2_block.toml");
    fs::write(dir.join("file.txt"), "data").unwrap();
    refused(&run_limited(&dir, &["simulate", &cfg, "--out", "file.txt", "--force"], 60), "not a folder");
    assert_eq!(fs::read_to_string(dir.join("file.txt")).unwrap(), "data");
    fs::create_dir_all(dir.join("mine")).unwrap();
    fs::write(dir.join("mine/thesis.tex"), "chapter 1").unwrap();
    refused(&run_limited(&dir, &["simulate", &cfg, "--out", "mine", "--force"], 60), ".hillfit-output");
    assert_eq!(fs::read_to_string(dir.join("mine/thesis.tex")).unwrap(), "chapter 1");
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(dir.join("mine"), dir.join("link")).unwrap();
        refused(&run_limited(&dir, &["simulate", &cfg, "--out", "link", "--force"], 60), "symbolic link");
        assert!(dir.join("mine/thesis.tex").exists());
        if Path::new("/dev/null").exists() {
            refused(&run_limited(&dir, &["simulate", &cfg, "--out", "/dev/null", "--force"], 60), "not a folder");
            use std::os::unix::fs::FileTypeExt;
            assert!(fs::metadata("/dev/null").unwrap().file_type().is_char_device(), "/dev/null is intact");
        }
    }
    // An empty folder holds nothing to lose; hillfit's own output is replaced.
    fs::create_dir_all(dir.join("empty")).unwrap();
    let o = run_limited(&dir, &["simulate", &cfg, "--out", "empty", "--force"], 60);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(dir.join("empty/.hillfit-output").is_file() && dir.join("empty/summary.json").is_file());
    let o = run_limited(&dir, &["simulate", &cfg, "--out", "empty", "--force"], 60);
    assert!(o.status.success(), "{}", stderr(&o));
    // A long but legal name works: the temporary name does not grow with it.
    let long = "o".repeat(250);
    let o = run_limited(&dir, &["simulate", &cfg, "--out", &long], 60);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(dir.join(&long).join("summary.json").is_file());
}

/// A temporary folder as another run would have left it.
fn fake_temp(parent: &Path, name: &str, owner: Option<&str>) {
    let d = parent.join(name);
    fs::create_dir_all(&d).unwrap();
    fs::write(d.join("half-written.csv"), "1,2,3").unwrap();
    if let Some(o) = owner {
        fs::write(d.join(".hillfit-owner"), o).unwrap();
    }
}

fn this_host() -> (String, String) {
    let host = fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default().trim().to_owned();
    let boot = fs::read_to_string("/proc/sys/kernel/random/boot_id").unwrap_or_default().trim().to_owned();
    (host, boot)
}

#[test]
#[cfg(target_os = "linux")]
fn stale_temporary_folders_of_this_host_are_removed_and_no_others() {
    let dir = scratch("safety-stale");
    let (host, boot) = this_host();
    let out = dir.join("runs");
    fs::create_dir_all(&out).unwrap();
    let dead = format!("host={host}\nboot_id={boot}\npid=4294967294\nresume=0\n");
    let rebooted = format!("host={host}\nboot_id=another-boot\npid=1\nresume=0\n");
    let elsewhere = format!("host={host}-node17\nboot_id={boot}\npid=4294967294\nresume=0\n");
    let resumable = format!("host={host}\nboot_id={boot}\npid=4294967294\nresume=1\n");
    let alive = format!("host={host}\nboot_id={boot}\npid={}\nresume=0\n", std::process::id());
    fake_temp(&out, ".hillfit-tmp-4294967294-0", Some(&dead));
    fake_temp(&out, ".hillfit-tmp-1-0", Some(&rebooted));
    fake_temp(&out, ".hillfit-tmp-4294967294-1", Some(&elsewhere));
    fake_temp(&out, ".hillfit-tmp-4294967294-2", Some(&resumable));
    fake_temp(&out, ".hillfit-tmp-77-0", Some(&alive));
    fake_temp(&out, ".hillfit-tmp-88-0", None);
    let o = run_limited(&dir, &["simulate", &workspace("configs/fig2_block.toml"), "--out", "runs/a"], 60);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        listing(&out),
        vec![".hillfit-tmp-4294967294-1", ".hillfit-tmp-4294967294-2", ".hillfit-tmp-77-0", ".hillfit-tmp-88-0", "a"],
        "only the dead and the rebooted runs' folders go"
    );
}

#[test]
#[cfg(target_os = "linux")]
fn a_killed_run_leaves_a_temporary_folder_the_next_run_removes() {
    let dir = scratch("safety-kill");
    fs::write(
        dir.join("long.toml"),
        "[sweep]\nfrequency = [1.25]\nduty = { from = 0.05, to = 0.6, steps = 50 }\nphase = { from = -40.0, to = 40.0, steps = 200 }\n",
    )
    .unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_hillfit"))
        .args(["sweep", "long.toml", "--quiet", "--out", "out/s"])
        .current_dir(&dir)
        .spawn()
        .unwrap();
    let start = Instant::now();
    while !fs::read_dir(dir.join("out")).is_ok_and(|mut d| d.next().is_some()) {
        assert!(start.elapsed() < Duration::from_secs(30), "the sweep never started writing");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(200));
    child.kill().unwrap(); // SIGKILL: no handler runs
    child.wait().unwrap();
    let left = listing(&dir.join("out"));
    assert!(left.iter().any(|n| n.starts_with(".hillfit-tmp-")), "SIGKILL leaves the folder: {left:?}");
    let o = run_limited(&dir, &["simulate", &workspace("configs/fig2_block.toml"), "--out", "out/next"], 60);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(listing(&dir.join("out")), vec!["next"]);
}

#[test]
fn concurrent_force_writers_each_leave_a_whole_output() {
    let dir = scratch("safety-race");
    let cfg = workspace("configs/fig2_block.toml");
    for round in 0..3 {
        let children: Vec<_> = (0..6)
            .map(|_| {
                Command::new(env!("CARGO_BIN_EXE_hillfit"))
                    .args(["simulate", &cfg, "--out", "o", "--force"])
                    .current_dir(&dir)
                    .stdout(Stdio::null())
                    .stderr(Stdio::piped())
                    .spawn()
                    .unwrap()
            })
            .collect();
        for c in children {
            let o = wait_limited(c, &["simulate (race)"], 120);
            let msg = stderr(&o);
            assert!(
                o.status.success() || (o.status.code() == Some(2) && msg.contains("at the same time")),
                "round {round}: {:?} {msg}",
                o.status
            );
            assert!(!msg.contains("os error") && !msg.contains("panicked"), "round {round}: {msg}");
        }
        let json: serde_json::Value =
            serde_json::from_str(&fs::read_to_string(dir.join("o/summary.json")).unwrap()).unwrap();
        assert!(json["work"].as_f64().is_some());
        assert!(dir.join("o/.hillfit-output").is_file() && dir.join("o/trace.csv").is_file());
        assert_eq!(listing(&dir), vec!["o"], "no temporary folder left");
    }
}

#[test]
fn huge_counts_are_refused_at_once() {
    let dir = scratch("safety-counts");
    for (text, needle) in [
        (
            "[sweep]\nfrequency = [1.25]\nduty = [0.1]\nphase = { from = -40.0, to = 40.0, steps = 10000000000 }\n",
            "more than the limit",
        ),
        (
            "[sweep]\nfrequency = { from = 1.0, to = 5.0, steps = 1000 }\nduty = { from = 0.05, to = 0.5, steps = 1000 }\nphase = { from = -40.0, to = 40.0, steps = 1000 }\n",
            "1000000000 conditions",
        ),
        (
            "[sweep]\nfrequency = [1.25]\nduty = [0.1]\nphase = { from = -40.0, to = 40.0, steps = 1000000000 }\n",
            "--max-conditions",
        ),
        ("[sweep]\nfrequency = [1.25]\nduty = [0.1]\nphase = { from = -40.0, to = 40.0, steps = 1 }\n", "steps = 1"),
        ("[sweep]\nfrequency = [1.25]\nduty = [0.1]\nphase = { from = -40.0, to = 40.0, steps = 0 }\n", "steps"),
        (
            "[sweep]\nfrequency = [1.25]\nduty = [0.1]\nphase = { from = -40.0, to = 40.0, steps = 2.5 }\n",
            "whole number",
        ),
        ("[sweep]\nfrequency = [1.25, 1.25]\nduty = [0.1]\nphase = [0.0]\n", "twice"),
    ] {
        fs::write(dir.join("s.toml"), text).unwrap();
        refused(&run_limited(&dir, &["sweep", "s.toml", "--quiet"], 20), needle);
    }
    fs::write(dir.join("s.toml"), "[sweep]\nfrequency = [1.25]\nduty = [0.1, 0.2]\nphase = [0.0, 5.0]\n").unwrap();
    refused(&run_limited(&dir, &["sweep", "s.toml", "--quiet", "--max-conditions", "3"], 20), "4 conditions");
    // Frequencies are matched as numbers: "5.0" names the swept 5 Hz.
    fs::write(
        dir.join("s.toml"),
        "[protocol]\ncycles = 1\n[sweep]\nfrequency = [5]\nduty = [0.1]\nphase = [0.0]\n[sweep.activation.\"5.0\"]\nk = 0.25\nn = 6.0\n",
    )
    .unwrap();
    let o = run_limited(&dir, &["sweep", "s.toml", "--quiet", "--out", "ok"], 60);
    assert!(o.status.success(), "{}", stderr(&o));
    // Threads and fit starts.
    let cfg = workspace("configs/fig2_block.toml");
    for n in ["18446744073709551615", "5000", "0"] {
        refused(&run_limited(&dir, &["simulate", &cfg, "--threads", n], 20), "--threads");
    }
    let fix = workspace("fixtures/synth/fit_dogfish_clean/dogfish_5_c2.csv");
    for (fit, needle) in [
        ("starts = 1000000000000", "fit.starts"),
        ("max_iters = 100000000000", "fit.max_iters"),
        ("spread = 1e300", "fit.spread"),
    ] {
        fs::write(
            dir.join("f.toml"),
            format!("[fit]\nfree = [\"k\"]\n{fit}\n[[trial]]\ndata = \"{fix}\"\nfrequency = 5\n"),
        )
        .unwrap();
        refused(&run_limited(&dir, &["fit", "f.toml", "--quiet"], 20), needle);
    }
    assert!(!dir.join("hillfit-out").exists(), "nothing written");
}

#[test]
fn closed_or_full_output_streams_do_not_panic() {
    let dir = scratch("safety-pipes");
    let cfg = workspace("configs/fig2_block.toml");
    // `hillfit simulate … | head -0`: the reader is gone before the summary is printed.
    let mut child = Command::new(env!("CARGO_BIN_EXE_hillfit"))
        .args(["simulate", &cfg, "--out", "a"])
        .current_dir(&dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let o = wait_limited(child, &["simulate | closed"], 60);
    assert_eq!(o.status.code(), Some(0), "a closed pipe ends the run quietly: {}", stderr(&o));
    assert!(stderr(&o).is_empty(), "{}", stderr(&o));
    if Path::new("/dev/full").exists() {
        let full = || fs::OpenOptions::new().write(true).open("/dev/full").unwrap();
        let o = Command::new(env!("CARGO_BIN_EXE_hillfit"))
            .args(["simulate", &cfg, "--out", "b"])
            .current_dir(&dir)
            .stdout(full())
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        assert!(stderr(&o).contains("standard output") && !stderr(&o).contains("panicked"));
        let o = Command::new(env!("CARGO_BIN_EXE_hillfit"))
            .args(["simulate", "missing.toml"])
            .current_dir(&dir)
            .stderr(full())
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "an error with stderr on /dev/full still exits 2");
    }
}

#[test]
fn bad_values_that_used_to_pass_are_refused() {
    let dir = scratch("safety-values");
    let fix = workspace("fixtures/synth/fit_dogfish_clean/dogfish_5_c2.csv");
    for (start, needle) in [("k = -1.0", "activation.k"), ("s_l = 100.0", "muscle.s_h")] {
        fs::write(
            dir.join("f.toml"),
            format!("[fit]\nfree = [\"tau1\"]\nstarts = 1\n[fit.start.\"5\"]\n{start}\n[[trial]]\ndata = \"{fix}\"\nfrequency = 5\n"),
        )
        .unwrap();
        let o = run_limited(&dir, &["fit", "f.toml", "--quiet"], 30);
        refused(&o, needle);
        assert!(stderr(&o).contains("fit.start"), "{}", stderr(&o));
    }
    for (text, needle) in [
        ("[solver]\natol = 1e300\n", "solver.atol"),
        ("[solver]\natol = 1e-300\n", "solver.atol"),
        ("[protocol]\ncycles = 2.5\n", "protocol.cycles"),
        ("[protocol]\nstimulated_cycles = { a = 1 }\n", "list of cycle indices"),
        ("[protocol]\nstimulated_cycles = [0.5]\n", "list of cycle indices"),
    ] {
        fs::write(dir.join("c.toml"), text).unwrap();
        let o = run_limited(&dir, &["simulate", "c.toml"], 20);
        refused(&o, needle);
        assert!(!stderr(&o).contains("untagged") && !stderr(&o).contains("expected u32"), "{}", stderr(&o));
    }
    // Not UTF-8: the file and the line of the first bad byte.
    fs::write(dir.join("latin1.toml"), b"[muscle]\nname = \"M\xfcller\"\n").unwrap();
    refused(&run_limited(&dir, &["simulate", "latin1.toml"], 20), "latin1.toml, line 2: not UTF-8");
    #[cfg(unix)]
    if Path::new("/dev/zero").exists() {
        refused(&run_limited(&dir, &["simulate", "/dev/zero"], 20), "not a config file");
    }
    // Devices and binary files as data fail at once (bounded lines, NUL bytes).
    #[cfg(unix)]
    if Path::new("/dev/zero").exists() {
        refused(&run_limited(&dir, &["analyze", "/dev/zero", "--frequency", "1"], 20), "/dev/zero");
        let cfg = workspace("configs/dogfish_1.25.toml");
        refused(&run_limited(&dir, &["estimate", "/dev/zero", "--config", &cfg], 20), "/dev/zero");
    }
    // A CSV as a spreadsheet writes it: units in the header, semicolons, a comment.
    fs::write(dir.join("rig.csv"), "# rig 3\nTime (s);Length [mm];Force (mN)\n0;1;2\n0,001;1;2\n").unwrap();
    let o = run_limited(&dir, &["analyze", "rig.csv", "--frequency", "1"], 20);
    assert!(!stderr(&o).contains("header has no"), "{}", stderr(&o));
    // A cycle frequency the sampling cannot resolve.
    let ddf = workspace("fixtures/workloopR/workloop.ddf");
    refused(&run_limited(&dir, &["analyze", &ddf, "--frequency", "1e6"], 30), "samples per cycle");
    fs::write(dir.join("one.csv"), "time,length,force\n0,1,2\n").unwrap();
    let units = ["--length-unit", "mm", "--force-unit", "mN"];
    refused(
        &run_limited(&dir, &[&["analyze", "one.csv", "--frequency", "1"][..], &units].concat(), 20),
        "too few samples",
    );
    // Units are case-insensitive on the command line, as in configs.
    fs::write(dir.join("n.csv"), "time,length,force\n0,1,2\n0.001,1,2\n").unwrap();
    let o = run_limited(&dir, &["analyze", "n.csv", "--frequency", "1", "--force-unit", "N"], 20);
    assert!(!stderr(&o).contains("possible values"), "{}", stderr(&o));
    assert!(!dir.join("hillfit-out").exists(), "nothing written");
}

#[test]
fn non_finite_results_are_refused_naming_the_input() {
    let dir = scratch("safety-finite");
    let cfg = workspace("configs/dogfish_1.25.toml");
    refused(&run_limited(&dir, &["synth", &cfg, "--noise", "1e308", "--seed", "1"], 60), "not finite");
    // Forces of 1e300 P0: every energy would be infinite.
    let mut csv = String::from("time,length,force,stim\n");
    for i in 0..400 {
        let t = i as f64 * 5e-4;
        csv += &format!("{t},{},{},{}\n", 0.06 * (t * 7.0).sin(), 1e300 * (1.0 + (t * 9.0).sin()), (i == 20) as u8);
    }
    fs::write(dir.join("huge.csv"), csv).unwrap();
    refused(&run_limited(&dir, &["estimate", "huge.csv", "--config", &cfg], 60), "huge.csv");
    // Forces near ±f64::MAX used to hang the work-loop plot.
    let mut csv = String::from("time,length,force\n");
    for i in 0..2000 {
        let t = i as f64 * 1e-4;
        csv += &format!("{t},{},{}\n", (t * 60.0).sin(), if i % 2 == 0 { 1.7e308 } else { -1.7e308 });
    }
    fs::write(dir.join("max.csv"), csv).unwrap();
    refused(&run_limited(&dir, &["analyze", "max.csv", "--frequency", "9.5"], 60), "max.csv");
    refused(&run_limited(&dir, &["estimate", "max.csv", "--config", &cfg], 60), "max.csv");
    assert!(!dir.join("hillfit-out").exists(), "nothing written");
}

#[test]
#[cfg(target_os = "linux")]
fn an_interrupted_sweep_resumes_to_the_same_file() {
    let dir = scratch("safety-resume");
    // 5 × 4096-condition chunks and a bit of quick, isometric conditions.
    fs::write(
        dir.join("r.toml"),
        "[protocol]\ncycles = 1\namplitude_pp = 0.0\n[sweep]\nfrequency = [10.0]\nduty = { from = 0.05, to = 0.5, steps = 21 }\nphase = { from = -40.0, to = 40.0, steps = 1000 }\n",
    )
    .unwrap();
    let whole = run_limited(&dir, &["sweep", "r.toml", "--quiet", "--out", "whole"], 300);
    assert!(whole.status.success(), "{}", stderr(&whole));
    let mut child = Command::new(env!("CARGO_BIN_EXE_hillfit"))
        .args(["sweep", "r.toml", "--quiet", "--resume", "--out", "out/s"])
        .current_dir(&dir)
        .spawn()
        .unwrap();
    let chunks = || -> usize {
        fs::read_dir(dir.join("out"))
            .into_iter()
            .flatten()
            .flatten()
            .filter_map(|e| fs::read_dir(e.path().join("chunks")).ok())
            .map(|d| d.flatten().filter(|f| f.file_name().to_string_lossy().ends_with(".csv")).count())
            .sum()
    };
    let start = Instant::now();
    while chunks() < 2 {
        assert!(start.elapsed() < Duration::from_secs(120), "no chunk written");
        std::thread::sleep(Duration::from_millis(20));
    }
    Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(!child.wait().unwrap().success());
    let kept = chunks();
    assert!(kept >= 2, "the finished chunks are kept for --resume");
    // The same sweep with --resume takes the kept folder over and finishes it.
    let o = run_limited(&dir, &["sweep", "r.toml", "--quiet", "--resume", "--out", "out/s"], 300);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(fs::read(dir.join("out/s/sweep.csv")).unwrap(), fs::read(dir.join("whole/sweep.csv")).unwrap());
    assert_eq!(fs::read(dir.join("out/s/optima.csv")).unwrap(), fs::read(dir.join("whole/optima.csv")).unwrap());
    assert_eq!(listing(&dir.join("out")), vec!["s"], "the resumed folder was taken over, not copied");
    assert!(!dir.join("out/s/chunks").exists());
}

/// A full disk, simulated by a file-size limit: the write fails, the message names the
/// file being written, the exit status is 1, and no temporary folder is left.
#[test]
#[cfg(target_os = "linux")]
fn a_failing_write_names_its_file_and_leaves_nothing() {
    let dir = scratch("safety-full");
    let cfg = workspace("configs/dogfish_1.25.toml");
    let script =
        format!("trap '' XFSZ; ulimit -f 1; exec {} simulate {cfg} --out out/s", env!("CARGO_BIN_EXE_hillfit"));
    let o = Command::new("sh").args(["-c", &script]).current_dir(&dir).output().unwrap();
    let msg = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{msg}");
    assert!(msg.contains("writing trace.csv"), "{msg}");
    assert!(!dir.join("out").exists(), "left behind: {:?}", fs::read_dir(dir.join("out")).map(|d| d.count()));
}
