//! Free parameters that carry no information: `fit` and `design` refuse a free
//! parameter the model does not use (MODEL.md §9's switches) and a design whose trials
//! have fewer samples than free parameters, naming them, before any long work.

use std::fs;
use std::path::Path;
use std::process::Output;
use std::time::{Duration, Instant};

use crate::{run_within, scratch, stderr, workspace};

/// Exit 2 with a message holding every needle, no panic, no output folder.
fn refused(dir: &Path, o: &Output, needles: &[&str]) {
    let msg = stderr(o);
    assert_eq!(o.status.code(), Some(2), "{needles:?}: {msg}");
    for n in needles {
        assert!(msg.contains(n), "message lacks {n:?}: {msg}");
    }
    assert!(!msg.contains("panicked"), "{msg}");
    assert!(!dir.join("out").exists(), "{needles:?}: an output folder was written");
}

/// A one-trial fit of a clean 5 Hz dogfish trace with `free`, extra `[muscle]`,
/// `[activation]` and top-level tables, a few iterations.
fn fit_file(free: &str, muscle: &str, activation: &str, tables: &str) -> String {
    let data = workspace("fixtures/synth/fit_dogfish_clean/dogfish_5_c1.csv");
    format!(
        "[muscle]\n{muscle}\n[activation]\n{activation}\n{tables}\n[fit]\nfree = {free}\nstarts = 1\nmax_iters = 3\n\n\
         [[trial]]\ndata = \"{data}\"\nfrequency = 5\n"
    )
}

#[test]
fn fit_refuses_free_parameters_the_model_does_not_use_naming_them() {
    let dir = scratch("inform-fit");
    let gaussian = "force_length = \"gaussian\"";
    let passive = "[passive]\nk_pe = 0.0\n";
    for (text, needles) in [
        // The force–length curve is off: its width and the CE offset do nothing.
        (fit_file(r#"["tau1", "fl_gamma", "lce_offset"]"#, "", "", ""), &["fl_gamma, lce_offset", "force_length"][..]),
        // Passive constants without a passive element, all of them named.
        (fit_file(r#"["k_pe", "tau1", "c_pe", "s_pe"]"#, "", "", ""), &["k_pe, c_pe, s_pe", "[passive]"]),
        (fit_file(r#"["l_slack"]"#, gaussian, "", ""), &["l_slack carries no information", "[passive]"]),
        // The block gate has no width.
        (fit_file(r#"["gate_width", "k"]"#, "", "model = \"block\"", ""), &["gate_width", "block"]),
        // The elastic part is off (k_pe = 0, not free): its shape constants do nothing.
        (fit_file(r#"["s_pe", "l_slack", "c_pe"]"#, "", "", passive), &["s_pe, l_slack", "k_pe = 0"]),
    ] {
        fs::write(dir.join("f.toml"), &text).unwrap();
        let o = run_within(&dir, &["fit", "f.toml", "--quiet", "--out", "out"], 60);
        refused(&dir, &o, needles);
        assert!(stderr(&o).contains("f.toml: fit.free"), "{}", stderr(&o));
        assert!(!stderr(&o).contains("tau1") && !stderr(&o).contains(", k,"), "only the unused: {}", stderr(&o));
    }
    // The same parameters where the model uses them fit (a few iterations).
    for text in [
        fit_file(r#"["tau1", "fl_gamma", "lce_offset"]"#, gaussian, "", ""),
        fit_file(r#"["k_pe", "s_pe", "l_slack", "c_pe"]"#, "", "", passive),
        fit_file(r#"["gate_width"]"#, "", "model = \"twitch\"", ""),
    ] {
        fs::write(dir.join("f.toml"), &text).unwrap();
        let o = run_within(&dir, &["fit", "f.toml", "--quiet", "--out", "ok", "--force"], 120);
        assert!(o.status.success(), "{}\n{text}", stderr(&o));
    }
    // A later stage may free what an earlier one brought into play: s_pe after k_pe ...
    let staged = |first: &str, second: &str| {
        fit_file(r#"["k"]"#, "", "", passive).replace(
            "[fit]\nfree = [\"k\"]",
            &format!("[[fit.stage]]\nfree = [\"{first}\"]\n\n[[fit.stage]]\nfree = [\"{second}\"]\n\n[fit]"),
        )
    };
    fs::write(dir.join("s.toml"), staged("k_pe", "s_pe")).unwrap();
    let o = run_within(&dir, &["fit", "s.toml", "--quiet", "--out", "staged"], 120);
    assert!(o.status.success(), "{}\n{}", stderr(&o), staged("k_pe", "s_pe"));
    // ... but not before: the first stage would run with the elastic part off.
    fs::write(dir.join("r.toml"), staged("s_pe", "k_pe")).unwrap();
    let o = run_within(&dir, &["fit", "r.toml", "--quiet", "--out", "out"], 60);
    refused(&dir, &o, &["stage 1: free", "s_pe carries no information"]);
}

/// The bundled dogfish design with `free` and a small grid.
fn design_file(free: &str) -> String {
    let text = fs::read_to_string(workspace("configs/design_dogfish.toml")).unwrap();
    let a = text.find("[design.grid]").unwrap();
    let b = text.find("[[design.baseline]]").unwrap();
    let text = format!(
        "{}[design.grid]\nfrequency = [1.25, 5.0]\nduty = [0.121]\nphase = [5.0]\n\n{}",
        &text[..a],
        &text[b..]
    );
    text.replace("free = [\"tau1\", \"tau2\", \"k\", \"n\"]", &format!("free = {free}"))
}

#[test]
fn design_refuses_parameters_without_information_and_too_few_samples() {
    let dir = scratch("inform-design");
    for (text, needles) in [
        (design_file(r#"["tau1", "lce_offset", "fl_gamma"]"#), &["lce_offset, fl_gamma", "force_length"][..]),
        (
            design_file(r#"["gate_width", "k"]"#).replace("model = \"twitch\"", "model = \"block\""),
            &["gate_width carries no information", "block"],
        ),
        (design_file(r#"["k_pe", "tau2", "p0"]"#), &["k_pe, p0", "[passive]", "units of P0"]),
        // 1 Hz over the 0.4 s of two 5 Hz cycles: one sample, four free parameters.
        (
            design_file(r#"["tau1", "tau2", "k", "n"]"#).replace("sample_rate = 2000.0", "sample_rate = 1.0"),
            &["design.sample_rate = 1", "sample(s), fewer than the 4 free parameters"],
        ),
    ] {
        fs::write(dir.join("d.toml"), &text).unwrap();
        // Refused before the candidates are evaluated: well within a second's work.
        let t = Instant::now();
        let o = run_within(&dir, &["design", "d.toml", "--quiet", "--out", "out"], 60);
        refused(&dir, &o, needles);
        assert!(stderr(&o).contains("d.toml: "), "{}", stderr(&o));
        assert!(t.elapsed() < Duration::from_secs(20), "{needles:?}: refused only after {:?}", t.elapsed());
    }
    // Where the force–length curve is on, the same free set is designed for.
    let text = design_file(r#"["tau1", "lce_offset", "fl_gamma"]"#)
        .replace("x0 = 0.15", "x0 = 0.15\nforce_length = \"gaussian\"\nlce_offset = 0.05");
    fs::write(dir.join("d.toml"), &text).unwrap();
    let o = run_within(&dir, &["design", "d.toml", "--quiet", "--out", "ok"], 300);
    assert!(o.status.success(), "{}", stderr(&o));
    let cmp = fs::read_to_string(dir.join("ok/compare.csv")).unwrap();
    assert!(cmp.contains("\nfl_gamma,") && cmp.contains("\nlce_offset,"), "{cmp}");
}
