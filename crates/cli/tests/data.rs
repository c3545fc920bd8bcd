//! `analyze`, `estimate` and `synth` end to end, and bad data files.

use std::fs;

use crate::{hillfit, scratch, stderr, workspace};

#[test]
fn analyze_reproduces_workloopr_on_workloop_ddf() {
    let dir = scratch("analyze");
    let o = hillfit(&dir, &["analyze", &workspace("fixtures/workloopR/workloop.ddf"), "--gear-ratio", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = fs::read_to_string(dir.join("hillfit-out/analyze/cycles.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next().unwrap(), "cycle,t_start,t_end,work_j,net_power_w,mean_fv_power_w");
    let work: Vec<f64> = lines.map(|l| l.split(',').nth(3).unwrap().parse().unwrap()).collect();
    for (k, w) in [(3, 0.003007098), (4, 0.003282334), (5, 0.003601049)] {
        assert!(((work[k] - w) / w).abs() < 0.005, "cycle {}: {} vs {w}", k + 1, work[k]);
    }
    for f in ["workloop.svg", "workloop.png"] {
        assert!(fs::metadata(dir.join("hillfit-out/analyze").join(f)).unwrap().len() > 1000, "{f}");
    }
}

#[test]
fn synth_is_reproducible_and_estimate_reads_it_back() {
    let dir = scratch("synth");
    let cfg = workspace("configs/dogfish_1.25.toml");
    let run = |out: &str, seed: &str| {
        let o = hillfit(&dir, &["synth", &cfg, "--noise", "0.01", "--seed", seed, "--out", out]);
        assert!(o.status.success(), "{}", stderr(&o));
        fs::read_to_string(dir.join(out).join("synth.csv")).unwrap()
    };
    let (a, b, c) = (run("a", "3"), run("b", "3"), run("c", "4"));
    assert_eq!(a, b, "same seed, same file");
    assert_ne!(a, c, "another seed, other noise");
    // The units line, then the header INTERFACE.md gives.
    let first = a.lines().next().unwrap();
    assert!(first.starts_with("# hillfit synth:") && first.contains("L0 = 7.3 mm") && first.contains("P0 = 60 N"));
    assert_eq!(a.lines().nth(1).unwrap(), "time,length,force,stim");
    assert_eq!(a.lines().filter(|l| l.ends_with(",1")).count(), 3, "three pulses, one sample each");
    // Noise-free synth → estimate recovers the forward model's energy.
    let o = hillfit(&dir, &["synth", &cfg, "--out", "clean"]);
    assert!(o.status.success());
    let o = hillfit(&dir, &["estimate", "clean/synth.csv", "--config", &cfg, "--out", "est"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let est: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(dir.join("est/estimate.json")).unwrap()).unwrap();
    let o = hillfit(&dir, &["simulate", &cfg, "--out", "sim"]);
    assert!(o.status.success());
    let sim: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(dir.join("sim/summary.json")).unwrap()).unwrap();
    for key in ["work", "energy"] {
        let (e, s) = (est[key].as_f64().unwrap(), sim[key].as_f64().unwrap());
        assert!(((e - s) / s).abs() < 5e-3, "{key}: estimate {e} vs model {s}");
    }
    let header = fs::read_to_string(dir.join("est/estimate.csv")).unwrap();
    assert!(header.starts_with("t,l_mtu,force,x_see,l_ce,v_ce,act,heat_rate,work,heat,energy\n"));
    assert!(est["clamped_samples"].as_u64().is_some());
}

#[test]
fn bad_data_files_exit_2_naming_the_fault_and_write_nothing() {
    let dir = scratch("bad-data");
    fs::write(dir.join("ragged.csv"), "time,length,force\n0,1,2\n1,2\n").unwrap();
    fs::write(dir.join("nan.csv"), "time,length,force\n0,1,2\n1,nan,2\n").unwrap();
    fs::write(dir.join("back.csv"), "time,length,force\n0,1,2\n-1,1,2\n").unwrap();
    let cfg = workspace("configs/dogfish_1.25.toml");
    let cases: Vec<(Vec<String>, &str)> = vec![
        (vec!["analyze".into(), workspace("fixtures/workloopR/testthat/bad_units.ddf")], "units"),
        (vec!["analyze".into(), workspace("fixtures/workloopR/testthat/invalid_exp.ddf")], "Stimulus-Strange"),
        (vec!["analyze".into(), workspace("fixtures/workloopR/testthat/non-numeric.ddf")], "line 26"),
        (
            vec![
                "estimate".into(),
                workspace("fixtures/workloopR/testthat/manual_import.csv"),
                "--config".into(),
                cfg.clone(),
            ],
            "time column",
        ),
        (vec!["estimate".into(), "ragged.csv".into(), "--config".into(), cfg.clone()], "line 3"),
        (vec!["estimate".into(), "nan.csv".into(), "--config".into(), cfg.clone()], "line 3"),
        (vec!["analyze".into(), "back.csv".into(), "--frequency".into(), "1".into()], "line 3"),
        (vec!["analyze".into(), "missing.ddf".into()], "missing.ddf"),
        (vec!["analyze".into(), workspace("fixtures/workloopR/twitch.ddf")], "--frequency"),
        (
            vec!["analyze".into(), workspace("fixtures/workloopR/workloop.ddf"), "--gear-ratio".into(), "0".into()],
            "gear",
        ),
        (vec!["synth".into(), cfg.clone(), "--noise=-1".into()], "--noise"),
    ];
    for (args, needle) in cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = hillfit(&dir, &args);
        let msg = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {msg}");
        assert!(msg.contains(needle) && !msg.contains("panicked"), "{args:?}: {msg}");
        assert!(!dir.join("hillfit-out").exists(), "{args:?} wrote output");
    }
}

#[test]
fn bundled_synthetic_fixtures_regenerate_byte_for_byte() {
    let dir = scratch("fixtures");
    for (cfg, noise, seed) in [
        ("dogfish_1.25", "0", "0"),
        ("dogfish_1.25", "0.01", "1"),
        ("dogfish_5", "0.01", "2"),
        ("fig2_block", "0", "0"),
    ] {
        let name = format!("{cfg}_noise{noise}_seed{seed}");
        let o = hillfit(
            &dir,
            &["synth", &workspace(&format!("configs/{cfg}.toml")), "--noise", noise, "--seed", seed, "--out", &name],
        );
        assert!(o.status.success(), "{}", stderr(&o));
        let made = fs::read(dir.join(&name).join("synth.csv")).unwrap();
        let kept = fs::read(workspace(&format!("fixtures/synth/{name}.csv"))).unwrap();
        assert!(made == kept, "fixtures/synth/{name}.csv differs from a fresh synth run");
    }
}

#[test]
fn invert_position_analyses_as_a_file_with_the_position_negated() {
    let dir = scratch("invert");
    // workloop.ddf with its position channel (AI0: offset 0, 1 mm/V) negated as text,
    // so that each position is exactly −x.
    let text = fs::read_to_string(workspace("fixtures/workloopR/workloop.ddf")).unwrap();
    let (head, data) = text.split_at(text.find("Sample\tAI0").unwrap());
    let mut neg = head.to_owned();
    for (i, line) in data.lines().enumerate() {
        let mut f: Vec<String> = line.split('\t').map(str::to_owned).collect();
        if i > 0 && f.len() > 1 {
            f[1] = f[1].strip_prefix('-').map_or_else(|| format!("-{}", f[1]), str::to_owned);
        }
        neg += &(f.join("\t") + "\n");
    }
    for (sub, body) in [("raw", &text), ("neg", &neg)] {
        fs::create_dir_all(dir.join(sub)).unwrap();
        fs::write(dir.join(sub).join("w.ddf"), body).unwrap();
    }
    fs::write(dir.join("mt.csv"), "file_id,mtime\nw.ddf,0\n").unwrap();
    let run = |args: &[&str], out: &str, file: &str| {
        let o = hillfit(&dir, &[args, &["--gear-ratio", "2", "--out", out]].concat());
        assert!(o.status.success(), "{}", stderr(&o));
        fs::read_to_string(dir.join(out).join(file)).unwrap()
    };
    let inverted = run(&["analyze", "raw/w.ddf", "--invert-position"], "a", "cycles.csv");
    assert_eq!(inverted, run(&["analyze", "neg/w.ddf"], "b", "cycles.csv"));
    assert_ne!(inverted, run(&["analyze", "raw/w.ddf"], "c", "cycles.csv"));
    // A folder: the same cycles; the phase is read before the inversion, as workloopR's
    // read_ddf computes it and invert_position keeps it.
    let folder = |d: &str, flag: &[&str], out: &str| {
        let t =
            run(&[&["analyze", d, "--keep-cycles", "2:4", "--mtimes", "mt.csv"][..], flag].concat(), out, "trials.csv");
        let f = fs::read_to_string(dir.join(out).join("files/w.ddf/cycles.csv")).unwrap();
        (t.lines().nth(1).unwrap().split(',').map(str::to_owned).collect::<Vec<_>>(), f)
    };
    let (inv, inv_cycles) = folder("raw", &["--invert-position"], "d");
    let (neg, neg_cycles) = folder("neg", &[], "e");
    let (raw, _) = folder("raw", &[], "f");
    assert_eq!(inv_cycles, neg_cycles);
    // file_id, cycle_frequency, amplitude, phase, stimulus_pulses, stimulus_frequency,
    // mtime, mean_work, mean_power
    assert_eq!((&inv[..3], &inv[4..]), (&neg[..3], &neg[4..]));
    assert_eq!(inv[3], raw[3], "phase as read");
    assert_ne!(inv[7], raw[7], "mean work of the inverted loops");
}
