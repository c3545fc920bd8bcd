//! Every message a user can cause by a bad value in a TOML file (config, FIT.toml,
//! SWEEP.toml, DESIGN.toml) says the key, the value and the rule in plain words: exit 2,
//! no Rust or serde wording, a choice's valid values, an integer key's documented range,
//! at most a short quote of the input.

use std::fs;
use std::path::Path;

use crate::run_env;
use crate::{scratch, stderr, workspace};

/// Words of Rust and serde that no message may carry.
const FORBIDDEN: [&str; 14] = [
    "invalid type",
    "invalid value",
    "expected f64",
    "expected u",
    "expected i",
    "expected a sequence",
    "expected struct",
    "struct ",
    "i128",
    "sequence",
    "untagged",
    "wanted string or table",
    "4294967295",
    "BackendError",
];

/// `text` with `key = value` in `[section]` (replacing the key's line there, or adding
/// the section at the end).
fn set(text: &str, section: &str, key: &str, value: &str) -> String {
    let mut out = Vec::new();
    let (mut current, mut done) = (String::new(), false);
    for line in text.lines() {
        let t = line.trim();
        if t.starts_with('[') {
            current = t.trim_matches(|c| c == '[' || c == ']').trim().to_string();
            out.push(line.to_string());
            if current == section && !done {
                out.push(format!("{key} = {value}"));
                done = true;
            }
            continue;
        }
        let is_key = t.split('=').next().is_some_and(|k| k.trim() == key) && t.contains('=');
        if current == section && is_key {
            continue;
        }
        out.push(line.to_string());
    }
    if !done {
        out.push(format!("[{section}]\n{key} = {value}"));
    }
    out.join("\n") + "\n"
}

/// Run `args` on a file holding `text`, and check the message: exit 2, each `needle`,
/// none of [`FORBIDDEN`], at most one OS error, short.
fn check(dir: &Path, file: &str, text: &str, args: &[&str], needles: &[&str]) {
    fs::write(dir.join(file), text).unwrap();
    let o = run_env(dir, args, &[], 120);
    let msg = stderr(&o);
    let case = text.lines().filter(|l| !l.starts_with('#')).take(3).collect::<Vec<_>>().join(" / ");
    assert_eq!(o.status.code(), Some(2), "{file} [{needles:?}]: {msg}");
    assert!(msg.contains(file), "{file}: the file is not named: {msg}");
    for n in needles {
        assert!(msg.contains(n), "{file} ({needles:?}): lacks {n:?}: {msg}\n(case: {case})");
    }
    for w in FORBIDDEN {
        assert!(!msg.contains(w), "{file} ({needles:?}): {w:?} in {msg}");
    }
    assert!(msg.matches("os error").count() <= 1, "{msg}");
    assert!(!msg.contains("panicked"), "{msg}");
    assert!(msg.lines().count() <= 3 && msg.chars().count() < 600, "{file}: a long message: {msg}");
}

#[test]
fn bad_config_values_name_key_value_and_rule() {
    let dir = scratch("messages-config");
    let base = fs::read_to_string(workspace("configs/dogfish_1.25.toml")).unwrap();
    let cases: &[(&str, &str, &str, &[&str])] = &[
        ("solver", "rtol", "\"fast\"", &["solver.rtol = \"fast\"", "must be a number"]),
        ("muscle", "vmax", "\"fast\"", &["muscle.vmax", "must be a number, not text"]),
        ("muscle", "p0", "[1, 2]", &["muscle.p0", "must be a number, not a list"]),
        ("muscle", "name", "3", &["muscle.name = 3", "text in quotes"]),
        ("muscle", "vmaxx", "3.8", &["unknown key \"vmaxx\" in [muscle]", "vmax"]),
        ("muscle", "force_length", "3", &["muscle.force_length", "\"none\" or \"gaussian\""]),
        ("muscle", "force_length", "\"cosine\"", &["muscle.force_length = \"cosine\"", "\"none\" or \"gaussian\""]),
        ("activation", "model", "3", &["activation.model", "\"twitch\", \"block\" or \"calcium\""]),
        ("activation", "model", "\"fast\"", &["activation.model = \"fast\"", "\"twitch\", \"block\" or \"calcium\""]),
        ("protocol", "cycles", "99999999999", &["protocol.cycles = 99999999999", "1..=100000"]),
        ("protocol", "cycles", "-1", &["protocol.cycles = -1", "1..=100000"]),
        ("protocol", "cycles", "2.5", &["protocol.cycles = 2.5", "1..=100000", "no decimal point"]),
        ("protocol", "cycles", "\"two\"", &["protocol.cycles", "1..=100000", "not text"]),
        ("protocol", "stimulated_cycles", "[99999999999]", &["protocol.stimulated_cycles"]),
        ("protocol", "frequency", "true", &["protocol.frequency = true", "must be a number"]),
        ("energetics", "thermoelastic", "\"sometimes\"", &["energetics.thermoelastic", "\"always\" or \"shortening\""]),
        ("energetics", "thermoelastic", "1", &["energetics.thermoelastic", "\"always\" or \"shortening\""]),
        ("energetics", "lengthening_adds_labile", "\"yes\"", &["energetics.lengthening_adds_labile", "true or false"]),
        ("solver", "method", "\"euler\"", &["solver.method = \"euler\"", "\"radau5\" or \"rodas5p\""]),
        ("solver", "method", "[1]", &["solver.method", "\"radau5\" or \"rodas5p\""]),
        ("data", "length_unit", "\"cm\"", &["data.length_unit = \"cm\"", "\"L0\", \"mm\" or \"m\""]),
        ("data", "force_unit", "true", &["data.force_unit", "\"P0\", \"N\" or \"mN\""]),
        ("data", "force_offset", "true", &["data.force_offset = true", "\"baseline\""]),
        ("data", "length_offset", "[0.1]", &["data.length_offset", "\"mean\""]),
        ("estimate", "window", "-1", &["estimate.window = -1", "odd"]),
        ("estimate", "poly_order", "99999999999", &["estimate.poly_order", "1..=8"]),
        ("estimate", "see_extension", "3", &["estimate.see_extension", " or "]),
        ("output", "dt", "\"small\"", &["output.dt", "must be a number"]),
    ];
    for (section, key, value, needles) in cases {
        check(&dir, "c.toml", &set(&base, section, key, value), &["simulate", "c.toml", "--quiet"], needles);
    }
    // Tables where values belong, and values where tables belong.
    check(&dir, "c.toml", "muscle = 3\n", &["simulate", "c.toml"], &["[muscle] must be a table"]);
    check(
        &dir,
        "c.toml",
        "[[muscle]]\np0 = 1.0\n",
        &["simulate", "c.toml"],
        &["[[muscle]] makes a list of tables", "write [muscle]"],
    );
    check(
        &dir,
        "c.toml",
        "[solver.rtol]\nx = 1\n",
        &["simulate", "c.toml"],
        &["solver.rtol", "must be a number, not a table"],
    );
    // Deep nesting and long lines are quoted short; the line and column stay.
    let deep = format!("[muscle]\nname = {}\n", "[".repeat(5000));
    check(&dir, "c.toml", &deep, &["simulate", "c.toml"], &["line 2, column"]);
    let long = format!("[solver]\nrtol = \"{}\"\n", "y".repeat(5000));
    check(&dir, "c.toml", &long, &["simulate", "c.toml"], &["line 2, column 8", "solver.rtol", "must be a number"]);
    // The same rules for `estimate --config` and `synth`.
    let bad = set(&base, "energetics", "thermoelastic", "\"x\"");
    let data = workspace("fixtures/synth/dogfish_1.25_noise0_seed0.csv");
    check(&dir, "c.toml", &bad, &["estimate", &data, "--config", "c.toml"], &["\"always\" or \"shortening\""]);
    check(&dir, "c.toml", &bad, &["synth", "c.toml", "--noise", "0", "--seed", "1"], &["\"always\" or \"shortening\""]);
}

#[test]
fn bad_fit_file_values_name_key_value_and_rule() {
    let dir = scratch("messages-fit");
    let data = workspace("fixtures/synth/dogfish_1.25_noise0_seed0.csv");
    let base = format!(
        "[muscle]\nname = \"dogfish\"\n\n[fit]\nfree = [\"k\"]\nmax_iters = 5\n\n[[trial]]\ndata = {data:?}\nfrequency = 1.25\n"
    );
    let cases: &[(&str, &str, &str, &[&str])] = &[
        ("fit", "starts", "99999999999999999", &["fit.starts = 99999999999999999", "1..=1000"]),
        ("fit", "starts", "\"many\"", &["fit.starts", "1..=1000", "not text"]),
        ("fit", "seed", "-1", &["fit.seed = -1", "0..=18446744073709551615"]),
        ("fit", "max_iters", "1.5", &["fit.max_iters = 1.5", "1..=10000000"]),
        ("fit", "max_iters", "99999999999999999999", &["fit.max_iters", "1..=10000000"]),
        ("fit", "mode", "3", &["fit.mode", "\"joint\" or \"per_trial_average\""]),
        ("fit", "mode", "\"both\"", &["fit.mode = \"both\"", "\"joint\" or \"per_trial_average\""]),
        ("fit", "free", "\"tau1\"", &["fit.free = \"tau1\"", "must be a list"]),
        ("fit", "free", "[1]", &["fit.free[0] = 1", "text in quotes"]),
        ("fit", "spread", "\"wide\"", &["fit.spread", "must be a number"]),
        ("fit", "frees", "[\"k\"]", &["unknown key \"frees\" in [fit]", "free"]),
        ("muscle", "vmax", "\"fast\"", &["muscle.vmax", "must be a number"]),
        ("activation", "model", "\"x\"", &["activation.model", "\"twitch\", \"block\" or \"calcium\""]),
    ];
    for (section, key, value, needles) in cases {
        check(&dir, "f.toml", &set(&base, section, key, value), &["fit", "f.toml", "--quiet"], needles);
    }
    let trial = base.replace("frequency = 1.25", "frequency = \"fast\"");
    check(&dir, "f.toml", &trial, &["fit", "f.toml", "--quiet"], &["trial[0].frequency", "must be a number"]);
    let trial = base.replace("frequency = 1.25", "frequency = 1.25\nunits = 3");
    check(&dir, "f.toml", &trial, &["fit", "f.toml", "--quiet"], &["unknown key \"units\"", "trial"]);
}

#[test]
fn bad_sweep_file_values_name_key_value_and_rule() {
    let dir = scratch("messages-sweep");
    let base = "[protocol]\ncycles = 1\n\n[sweep]\nfrequency = [1.0, 2.0]\nduty = [0.2]\nphase = [0.0]\n";
    let cases: &[(&str, &str, &str, &[&str])] = &[
        ("sweep", "frequency", "\"fast\"", &["sweep.frequency", "a list of numbers or a table"]),
        ("sweep", "frequency", "[\"fast\"]", &["sweep.frequency", "must be a number"]),
        ("sweep", "duty", "{ from = 0.1, to = 0.5, steps = 2.5 }", &["steps", "whole number"]),
        ("sweep", "duty", "{ from = 0.1, to = 0.5, steps = 99999999999999999999 }", &["steps", "whole number"]),
        ("sweep", "phases", "[0.0]", &["unknown key \"phases\" in [sweep]", "phase"]),
        ("protocol", "cycles", "99999999999", &["protocol.cycles", "1..=100000"]),
        ("energetics", "thermoelastic", "\"x\"", &["energetics.thermoelastic", "\"always\" or \"shortening\""]),
        ("solver", "method", "2", &["solver.method", "\"radau5\" or \"rodas5p\""]),
    ];
    for (section, key, value, needles) in cases {
        check(&dir, "s.toml", &set(base, section, key, value), &["sweep", "s.toml", "--quiet"], needles);
    }
}

#[test]
fn bad_design_file_values_name_key_value_and_rule() {
    let dir = scratch("messages-design");
    let base = fs::read_to_string(workspace("configs/design_dogfish.toml")).unwrap();
    let cases: &[(&str, &str, &str, &[&str])] = &[
        ("design", "n_trials", "99999999999999999999", &["design.n_trials", "1..=1000"]),
        ("design", "n_trials", "2.5", &["design.n_trials = 2.5", "1..=1000", "no decimal point"]),
        ("design", "n_trials", "\"three\"", &["design.n_trials", "not text"]),
        ("design", "sigma", "\"small\"", &["design.sigma = \"small\"", "must be a number"]),
        ("design", "free", "\"tau1\"", &["design.free", "must be a list"]),
        ("design", "criterion", "3", &["design.criterion = 3", "text in quotes"]),
        ("design", "isometric", "\"twitch\"", &["design.isometric", "must be a list"]),
        ("design.grid", "frequency", "true", &["design.grid.frequency", "a list of numbers or a table"]),
        ("design", "n_trial", "3", &["unknown key \"n_trial\" in [design]", "n_trials"]),
        ("protocol", "cycles", "-2", &["protocol.cycles = -2", "1..=100000"]),
        ("energetics", "thermoelastic", "2", &["energetics.thermoelastic", "\"always\" or \"shortening\""]),
    ];
    for (section, key, value, needles) in cases {
        check(&dir, "d.toml", &set(&base, section, key, value), &["design", "d.toml", "--quiet"], needles);
    }
}
