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
