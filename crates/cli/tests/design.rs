//! `hillfit design`.

use std::fs;

use crate::{hillfit, scratch, stderr, workspace};

/// The bundled dogfish design with a small grid (the bundled grid is 400 loops).
fn small() -> String {
    let text = fs::read_to_string(workspace("configs/design_dogfish.toml")).unwrap();
    let a = text.find("[design.grid]").unwrap();
    let b = text.find("[[design.baseline]]").unwrap();
    format!(
        "{}[design.grid]\nfrequency = [1.25, 5.0]\nduty = [0.121, 0.4]\nphase = [-20.0, 5.0]\n\n{}",
        &text[..a],
        &text[b..]
    )
}

#[test]
fn the_bundled_design_runs_and_writes_every_output() {
    let dir = scratch("design-small");
    fs::write(dir.join("d.toml"), small()).unwrap();
    let o = hillfit(&dir, &["design", "d.toml", "--quiet", "--out", "out"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = dir.join("out");
    let design = fs::read_to_string(out.join("design.csv")).unwrap();
    let lines: Vec<&str> = design.lines().collect();
    assert!(lines[0].starts_with("step,candidate,kind,frequency,duty,phase,stim_frequency,log_det,info_gain,tau1_se"));
    assert_eq!(lines.len(), 1 + 3, "{design}");
    // Predicted SEs shrink (never grow) as trials are added.
    let se = |l: &str, c: usize| l.split(',').nth(c).and_then(|v| v.parse::<f64>().ok());
    for c in 9..13 {
        if let (Some(a), Some(b)) = (se(lines[2], c), se(lines[3], c)) {
            assert!(b <= a * (1.0 + 1e-9), "column {c}: {a} -> {b}");
        }
    }
    let cmp = fs::read_to_string(out.join("compare.csv")).unwrap();
    assert!(cmp.starts_with("parameter,chosen_se,baseline_se\n"), "{cmp}");
    assert_eq!(cmp.lines().count(), 5);
    // With as many trials as the baseline, the chosen design's SE is below the
    // baseline's for every parameter (MODEL.md §10's point).
    for l in cmp.lines().skip(1) {
        let v: Vec<f64> = l.split(',').skip(1).map(|x| x.parse().unwrap()).collect();
        assert!(v[0] < v[1], "{l}");
    }
    let corr = fs::read_to_string(out.join("correlations.csv")).unwrap();
    assert!(corr.starts_with("design,parameter,tau1,tau2,k,n\n"));
    assert_eq!(corr.lines().count(), 1 + 8);
    // design.toml is a FIT.toml skeleton that parses as one (data paths are placeholders).
    let skel = fs::read_to_string(out.join("design.toml")).unwrap();
    let v: toml::Value = toml::from_str(&skel).unwrap();
    assert_eq!(v["trial"].as_array().unwrap().len(), 3);
    assert_eq!(v["fit"]["free"].as_array().unwrap().len(), 4);
    for f in ["se.svg", "se.png", "traces.svg", "information.png"] {
        assert!(fs::metadata(out.join(f)).unwrap().len() > 1000, "{f}");
    }
    // Deterministic for any thread count.
    let o = hillfit(&dir, &["design", "d.toml", "--quiet", "--threads", "1", "--out", "one"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(design, fs::read_to_string(dir.join("one/design.csv")).unwrap());
}

#[test]
fn verify_at_a_small_r_writes_verify_csv() {
    let dir = scratch("design-verify");
    let text = small().replace("n_trials = 3", "n_trials = 2");
    let text = text.replace("frequency = [1.25, 5.0]", "frequency = [5.0]");
    fs::write(dir.join("d.toml"), text).unwrap();
    let o = hillfit(&dir, &["design", "d.toml", "--quiet", "--verify", "3", "--out", "out"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v = fs::read_to_string(dir.join("out/verify.csv")).unwrap();
    assert!(v.starts_with("design,parameter,predicted_se,empirical_sd,coverage"), "{v}");
    assert_eq!(v.lines().count(), 1 + 8, "{v}");
    for l in v.lines().skip(1) {
        let c: Vec<&str> = l.split(',').collect();
        let sd: f64 = c[3].parse().unwrap();
        let cov: f64 = c[4].parse().unwrap();
        assert!(sd.is_finite() && sd >= 0.0 && (0.0..=1.0).contains(&cov), "{l}");
    }
}

#[test]
fn bad_design_inputs_exit_2_and_write_nothing() {
    let dir = scratch("design-bad");
    let good = small();
    for (i, (from, to)) in [
        ("n_trials = 3", "n_trials = 0"),
        ("n_trials = 3", "n_trials = 1000000000000"),
        ("sigma = 0.01", "sigma = 0.0"),
        ("criterion = \"D\"", "criterion = \"E\""),
        ("phase = [-20.0, 5.0]", "phase = { from = -50.0, to = 50.0, steps = 1000000000000 }"),
        ("isometric = [\"twitch\", \"tetanus\"]", "isometric = [\"tremor\"]"),
        ("free = [\"tau1\", \"tau2\", \"k\", \"n\"]", "free = [\"tau1\", \"zeta\"]"),
        ("sample_rate = 2000.0", "sample_rate = 1e12"),
    ]
    .into_iter()
    .enumerate()
    {
        let text = good.replace(from, to);
        assert_ne!(text, good, "{from}");
        let f = format!("bad{i}.toml");
        fs::write(dir.join(&f), text).unwrap();
        let o = hillfit(&dir, &["design", &f, "--quiet", "--out", "out"]);
        assert_eq!(o.status.code(), Some(2), "{to}: {}", stderr(&o));
        assert!(stderr(&o).contains(&f), "{}", stderr(&o));
        assert!(!dir.join("out").exists());
    }
    fs::write(dir.join("ok.toml"), &good).unwrap();
    let o = hillfit(&dir, &["design", "ok.toml", "--quiet", "--verify", "1", "--out", "out"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let o = hillfit(&dir, &["design", "missing.toml", "--quiet", "--out", "out"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!dir.join("out").exists());
}

/// A one-group dogfish fit (1.25 Hz, the three L&W conditions) with a short
/// Nelder–Mead budget and the polish and profile options.
fn polish_fit(extra: &str) -> String {
    let mut s = format!(
        "[fit]\nfree = [\"tau1\", \"tau2\", \"k\", \"n\"]\nstarts = 1\nmax_iters = 20\n{extra}\n\n\
         [fit.start.\"1.25\"]\ntau1 = 0.0455\ntau2 = 0.07\nk = 0.247\nn = 1.96\n"
    );
    for c in 1..=3 {
        s += &format!(
            "\n[[trial]]\ndata = \"{}\"\nfrequency = 1.25\n",
            workspace(&format!("fixtures/synth/fit_dogfish/dogfish_1.25_c{c}.csv"))
        );
    }
    s
}

#[test]
fn fit_polish_and_profile_write_their_tables_and_plots() {
    let dir = scratch("design-polish");
    fs::write(dir.join("f.toml"), polish_fit("polish = true\nprofile = [\"k\"]")).unwrap();
    let o = hillfit(&dir, &["fit", "f.toml", "--quiet", "--out", "out"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let pol = fs::read_to_string(dir.join("out/polish.csv")).unwrap();
    assert!(pol.starts_with("group,start_cost,cost,iterations,solves,converged,nelder_mead_evaluations\n"));
    let row: Vec<&str> = pol.lines().nth(1).unwrap().split(',').collect();
    let (start, end): (f64, f64) = (row[1].parse().unwrap(), row[2].parse().unwrap());
    assert!(end < start && row[5] == "true", "{pol}");
    let prof = fs::read_to_string(dir.join("out/profile.csv")).unwrap();
    let row: Vec<&str> = prof.lines().nth(1).unwrap().split(',').collect();
    assert_eq!(row[1], "k");
    let v: Vec<f64> = row[2..8].iter().map(|x| x.parse().unwrap()).collect();
    // value, SE, GN interval, profile interval: both intervals hold the value.
    assert!(v[2] < v[0] && v[0] < v[3] && v[4] < v[0] && v[0] < v[5], "{prof}");
    assert!(fs::metadata(dir.join("out/profile_1.25_k.svg")).unwrap().len() > 1000);
    // Profiles of a parameter that is not free, or with loss = "sae", are refused.
    for (i, extra) in ["profile = [\"vmax\"]", "polish = true\nloss = \"sae\""].iter().enumerate() {
        let f = format!("bad{i}.toml");
        fs::write(dir.join(&f), polish_fit(extra)).unwrap();
        let o = hillfit(&dir, &["fit", &f, "--quiet", "--out", "bad"]);
        assert_eq!(o.status.code(), Some(2), "{extra}: {}", stderr(&o));
        assert!(!dir.join("bad").exists());
    }
}

/// The bundled calcium design for the workloopR muscle, cut to one loop and the given
/// isometric candidates at 2 kHz (quick).
fn calcium(isometric: &str, n_trials: usize) -> String {
    let text = fs::read_to_string(workspace("configs/design_workloopR_calcium.toml")).unwrap();
    let a = text.find("isometric = [").unwrap();
    let b = a + text[a..].find('\n').unwrap();
    let c = text.find("[design.grid]").unwrap();
    format!(
        "{}isometric = {isometric}{}[design.grid]\nfrequency = [28.0]\nduty = [0.3267]\nphase = [-20.0]\n",
        &text[..a],
        &text[b..c]
    )
    .replace("n_trials = 4", &format!("n_trials = {n_trials}"))
    .replace("sample_rate = 10000.0", "sample_rate = 2000.0")
}

#[test]
fn a_calcium_design_names_its_trains_and_its_skeleton_reads_back() {
    let dir = scratch("design-calcium");
    fs::write(dir.join("d.toml"), calcium(r#"["train:4", "twitch", "train:10"]"#, 4)).unwrap();
    let o = hillfit(&dir, &["design", "d.toml", "--out", "out"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("  train:4\n") && text.contains("  train:10\n"), "{text}");
    let design = fs::read_to_string(dir.join("out/design.csv")).unwrap();
    assert!(design.contains(",train:4,") && design.contains(",train:10,"), "{design}");
    assert!(design.lines().next().unwrap().ends_with("rho_se,tau_on_se,release_use_se"), "{design}");
    // The skeleton carries the calcium prior with that model's keys only, and its model
    // sections read back as a config (MODEL.md §11.1's writer rule).
    let skel = fs::read_to_string(dir.join("out/design.toml")).unwrap();
    let v: toml::Value = toml::from_str(&skel).unwrap();
    let act = v["activation"].as_table().unwrap();
    assert_eq!(act["model"].as_str(), Some("calcium"));
    for k in ["tau_r", "tau_d", "rho", "tau_on", "tau_off", "k", "n", "release_use", "release_recovery"] {
        assert!(act.contains_key(k), "{k}: {skel}");
    }
    let num = |v: &toml::Value| v.as_float().or(v.as_integer().map(|i| i as f64));
    assert_eq!(num(&act["rho"]), Some(3.4652));
    assert!(!act.contains_key("tau1") && !act.contains_key("gate_width"), "{skel}");
    assert_eq!(v["passive"]["k_pe"].as_float(), Some(0.0005489), "{skel}");
    assert!(skel.contains("data = \"trial1_") && skel.contains("_train4.csv\""), "{skel}");
    let model = &skel[..skel.find("[fit]").unwrap()];
    fs::write(dir.join("back.toml"), model).unwrap();
    let o = hillfit(&dir, &["simulate", "back.toml", "--quiet", "--out", "sim"]);
    assert!(o.status.success(), "{}\n{model}", stderr(&o));
    // A prior at the bound of rho and release_use (switches off) is designed for: the
    // sensitivities there are one-sided.
    let off = calcium(r#"["train:4", "tetanus"]"#, 2)
        .replace("rho = 3.4652", "rho = 0.0")
        .replace("release_use = 0.27468", "release_use = 0.0")
        .replace(", \"tau_on\"", "");
    assert!(off.contains("rho = 0.0") && off.contains("release_use = 0.0"), "the prior's switches are off: {off}");
    fs::write(dir.join("off.toml"), off).unwrap();
    let o = hillfit(&dir, &["design", "off.toml", "--quiet", "--out", "off"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let cmp = fs::read_to_string(dir.join("off/compare.csv")).unwrap();
    let se = |name: &str| -> f64 {
        let l = cmp.lines().find(|l| l.starts_with(&format!("{name},"))).unwrap();
        l.split(',').nth(1).unwrap().parse().unwrap()
    };
    assert!(se("rho") > 0.0 && se("release_use") > 0.0, "{cmp}");
}

#[test]
fn calcium_switches_and_act_scale_are_refused_in_design_and_fit() {
    let dir = scratch("design-calcium-refused");
    let refused = |o: &std::process::Output, f: &str, needles: &[&str]| {
        let msg = stderr(o);
        assert_eq!(o.status.code(), Some(2), "{needles:?}: {msg}");
        assert!(msg.contains(f), "{msg}");
        for n in needles {
            assert!(msg.contains(n), "lacks {n:?}: {msg}");
        }
        assert!(!msg.contains("panicked") && !dir.join("out").exists(), "{msg}");
    };
    let free = "free = [\"tau_r\", \"tau_d\", \"k\", \"n\", \"rho\", \"tau_on\", \"release_use\"]";
    let base = calcium(r#"["twitch"]"#, 1);
    for (text, needles) in [
        (base.replace(free, r#"free = ["tau1", "k"]"#), &["tau1 carries no information", "\"calcium\""][..]),
        (
            base.replace("rho = 3.4652", "rho = 0.0").replace(free, r#"free = ["tau_on", "tau_off", "k"]"#),
            &["tau_on, tau_off carry no information", "activation.rho = 0"],
        ),
        (
            base.replace("release_use = 0.27468", "release_use = 0.0").replace(free, r#"free = ["release_recovery"]"#),
            &["release_recovery carries", "activation.release_use = 0"],
        ),
        (base.replace(free, r#"free = ["k", "act_scale"]"#), &["act_scale is not a free parameter", "[fit] per_trial"]),
        (
            fs::read_to_string(workspace("configs/design_dogfish.toml"))
                .unwrap()
                .replace("free = [\"tau1\", \"tau2\", \"k\", \"n\"]", r#"free = ["tau1", "tau_d", "rho"]"#),
            &["tau_d, rho carry no information", "an L&W gate"],
        ),
    ] {
        fs::write(dir.join("d.toml"), &text).unwrap();
        let o = hillfit(&dir, &["design", "d.toml", "--quiet", "--out", "out"]);
        refused(&o, "d.toml: design.free", needles);
    }
    // fit.free: the same rules, before any fitting.
    let data = workspace("fixtures/synth/fit_dogfish_clean/dogfish_5_c1.csv");
    let fit = |activation: &str, free: &str| {
        format!(
            "[activation]\n{activation}\n[fit]\nfree = {free}\nstarts = 1\nmax_iters = 3\n\n[[trial]]\ndata = \
             \"{data}\"\nfrequency = 5\n"
        )
    };
    for (text, needles) in [
        (fit("model = \"calcium\"", r#"["tau_r", "tau2"]"#), &["tau2 carries no information", "\"calcium\""][..]),
        (fit("model = \"calcium\"", r#"["tau_on"]"#), &["tau_on carries", "activation.rho = 0"]),
        (fit("model = \"calcium\"", r#"["release_recovery", "k"]"#), &["release_recovery", "release_use = 0"]),
        (fit("model = \"twitch\"", r#"["tau1", "release_use"]"#), &["release_use carries", "an L&W gate"]),
        (fit("model = \"calcium\"", r#"["act_scale", "k"]"#), &["act_scale is not a free parameter", "per_trial"]),
    ] {
        fs::write(dir.join("f.toml"), &text).unwrap();
        let o = hillfit(&dir, &["fit", "f.toml", "--quiet", "--out", "out"]);
        refused(&o, "f.toml: fit.free", needles);
    }
}
