//! Every output key that docs/INTERFACE.md documents is written. The section "Output
//! keys" lists, per file, the JSON keys (as paths) and CSV columns; this runs the
//! commands that write those files (simulate with and without `[passive]` and with the
//! calcium activation model, estimate,
//! fit with `[[predict]]` trials and `start_from_twitch`, design with `--verify`,
//! sweep, synth, analyze, isometric) and checks each entry against what they wrote.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::run_within;
use crate::{scratch, stderr, workspace};

/// The documented entries per file name (`summary.json`, `trial_<name>.csv`, …), from
/// the bullets of docs/INTERFACE.md's "Output keys": `FILE, FILE (remark): entries`,
/// each a backticked word; text in parentheses is left out.
fn documented() -> BTreeMap<String, Vec<String>> {
    let doc = fs::read_to_string(workspace("docs/INTERFACE.md")).unwrap();
    let section = doc.split("\n## Output keys\n").nth(1).expect("docs/INTERFACE.md has an \"Output keys\" section");
    let section = section.split("\n## ").next().unwrap();
    let mut out = BTreeMap::new();
    for bullet in section.split("\n* ").skip(1) {
        let mut text = String::new();
        let mut depth = 0;
        for c in bullet.chars() {
            match c {
                '(' => depth += 1,
                ')' => depth -= 1,
                c if depth == 0 => text.push(c),
                _ => {}
            }
        }
        let words = |s: &str| s.split('`').skip(1).step_by(2).map(String::from).collect::<Vec<_>>();
        let (files, keys) = text.split_once(':').unwrap_or_else(|| panic!("a bullet without `FILE: keys`: {bullet}"));
        let (files, keys) = (words(files), words(keys));
        assert!(!files.is_empty() && !keys.is_empty(), "a bullet without files or keys: {bullet}");
        // A file may have several bullets (e.g. a ramp's summary.json): their keys add up.
        for f in files {
            out.entry(f).or_insert_with(Vec::new).extend(keys.iter().cloned());
        }
    }
    out
}

/// Whether JSON path `path` (`a.b`, `a[]` = every element, at least one; `a[1]`)
/// resolves in `v`; `<free>` is each of `free`.
fn resolves(v: &Value, path: &str, free: &[String]) -> bool {
    if path.contains("<free>") {
        return !free.is_empty() && free.iter().all(|f| resolves(v, &path.replace("<free>", f), free));
    }
    let (head, rest) = match path.find(['.', '[']) {
        Some(0) if path.starts_with('[') => {
            let close = path.find(']').unwrap();
            let rest = path[close + 1..].trim_start_matches('.');
            let Some(list) = v.as_array() else { return false };
            return match &path[1..close] {
                "" => !list.is_empty() && (rest.is_empty() || list.iter().all(|e| resolves(e, rest, free))),
                i => list.get(i.parse::<usize>().unwrap()).is_some_and(|e| rest.is_empty() || resolves(e, rest, free)),
            };
        }
        Some(i) => (&path[..i], path[i..].trim_start_matches('.')),
        None => (path, ""),
    };
    match v.get(head) {
        Some(x) => rest.is_empty() || resolves(x, rest, free),
        None => false,
    }
}

/// Whether CSV column `entry` (with `<free>` for each of `free`) is in `header`.
fn has_column(header: &[&str], entry: &str, free: &[String]) -> bool {
    if entry.contains("<free>") {
        return !free.is_empty() && free.iter().all(|f| header.contains(&entry.replace("<free>", f).as_str()));
    }
    header.contains(&entry)
}

/// Files under `dir` (recursively) whose name matches `pattern` (`<name>` matches any text).
fn matching(dir: &Path, pattern: &str, found: &mut Vec<PathBuf>) {
    for e in fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            matching(&p, pattern, found);
            continue;
        }
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        let ok = match pattern.split_once("<name>") {
            Some((a, b)) => name.len() > a.len() + b.len() && name.starts_with(a) && name.ends_with(b),
            None => name == pattern,
        };
        if ok {
            found.push(p);
        }
    }
}

fn run_ok(dir: &Path, args: &[&str]) {
    let o = run_within(dir, args, 600);
    assert!(o.status.success(), "hillfit {args:?}: {}", stderr(&o));
}

/// Run every command of the list into `dir/<run>`; returns each run's free parameters.
fn write_outputs(dir: &Path) -> BTreeMap<&'static str, Vec<String>> {
    let cfg = |name: &str| workspace(&format!("configs/{name}"));
    let fix = |name: &str| workspace(&format!("fixtures/{name}"));
    run_ok(dir, &["simulate", &cfg("dogfish_1.25.toml"), "--quiet", "--out", "simulate"]);
    let passive = fs::read_to_string(cfg("dogfish_1.25.toml")).unwrap() + "\n[passive]\nk_pe = 0.05\nc_pe = 0.01\n";
    fs::write(dir.join("passive.toml"), passive).unwrap();
    run_ok(dir, &["simulate", "passive.toml", "--quiet", "--out", "simulate-passive"]);
    // The calcium model with depletion: trace.csv's `buffer` and `release`.
    run_ok(dir, &["simulate", &cfg("calcium_train.toml"), "--quiet", "--out", "simulate-calcium"]);
    let (ddf, muscle) = (fix("workloopR/workloop.ddf"), cfg("workloopR_muscle.toml"));
    run_ok(dir, &["estimate", &ddf, "--config", &muscle, "--quiet", "--out", "estimate"]);
    // The real-recordings fit at its start (one iteration), with the twitch start and
    // held-out work loops.
    let fit = fs::read_to_string(cfg("fit_workloopR.toml"))
        .unwrap()
        .replace("max_iters = 20000", "max_iters = 1\nstart_from_twitch = \"twitch\"")
        .replace("\"../fixtures", &format!("\"{}", fix("")));
    fs::write(dir.join("fit.toml"), fit).unwrap();
    run_ok(dir, &["fit", "fit.toml", "--quiet", "--out", "fit"]);
    let design = fs::read_to_string(cfg("design_dogfish.toml")).unwrap();
    let (a, b) = (design.find("[design.grid]").unwrap(), design.find("[[design.baseline]]").unwrap());
    let design = format!(
        "{}[design.grid]\nfrequency = [5.0]\nduty = [0.121, 0.4]\nphase = [-20.0, 5.0]\n\n{}",
        &design[..a].replace("n_trials = 3", "n_trials = 2"),
        &design[b..]
    );
    fs::write(dir.join("design.toml"), design).unwrap();
    run_ok(dir, &["design", "design.toml", "--quiet", "--verify", "2", "--out", "design"]);
    let sweep = fs::read_to_string(cfg("sweep_dogfish.toml"))
        .unwrap()
        .replace("steps = 20", "steps = 2")
        .replace("steps = 40", "steps = 2");
    fs::write(dir.join("sweep.toml"), sweep).unwrap();
    run_ok(dir, &["sweep", "sweep.toml", "--quiet", "--out", "sweep"]);
    let sweep = fs::read_to_string(dir.join("sweep.toml")).unwrap() + "\n[passive]\nk_pe = 0.05\n";
    fs::write(dir.join("sweep-passive.toml"), sweep).unwrap();
    run_ok(dir, &["sweep", "sweep-passive.toml", "--quiet", "--out", "sweep-passive"]);
    run_ok(dir, &["synth", &cfg("dogfish_5.toml"), "--quiet", "--out", "synth"]);
    // An isovelocity ramp (MODEL.md §12) and a sweep of ramps.
    fs::write(dir.join("ramp.toml"), "[protocol]\nkind = \"isovelocity\"\n").unwrap();
    run_ok(dir, &["simulate", "ramp.toml", "--quiet", "--out", "simulate-ramp"]);
    fs::write(dir.join("ramps.toml"), "[protocol]\nkind = \"isovelocity\"\n[sweep]\nramp_velocity = [0.5, 2.0]\n")
        .unwrap();
    run_ok(dir, &["sweep", "ramps.toml", "--quiet", "--out", "sweep-ramps"]);
    run_ok(dir, &["analyze", &ddf, "--quiet", "--out", "analyze"]);
    run_ok(dir, &["isometric", &fix("workloopR/twitch.ddf"), "--quiet", "--out", "isometric"]);
    let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    BTreeMap::from([
        ("fit", names(&["tau1", "tau2", "k", "n", "delay", "vmax", "k_pe", "s_pe", "l_slack", "c_pe"])),
        ("design", names(&["tau1", "tau2", "k", "n"])),
    ])
}

#[test]
fn every_output_key_that_the_interface_documents_is_written() {
    let doc = documented();
    for f in ["summary.json", "estimate.json", "fit.json", "run.json", "design.csv", "compare.csv"] {
        assert!(doc.contains_key(f), "docs/INTERFACE.md's Output keys lists no {f}");
    }
    let dir = scratch("keys");
    let free = write_outputs(&dir);
    let mut missing = Vec::new();
    for (file, keys) in &doc {
        let mut found = Vec::new();
        matching(&dir, file, &mut found);
        assert!(!found.is_empty(), "no run wrote a {file}");
        for key in keys {
            // Found in at least one of the files of that name (a key written only with
            // `[passive]` is in the passive run's file).
            let ok = found.iter().any(|p| {
                let run = p.strip_prefix(&dir).unwrap().components().next().unwrap();
                let run = run.as_os_str().to_string_lossy();
                let free = free.get(run.as_ref()).map_or(&[][..], |v| v.as_slice());
                let text = fs::read_to_string(p).unwrap();
                if file.ends_with(".json") {
                    resolves(&serde_json::from_str(&text).unwrap(), key, free)
                } else {
                    // The header is the first line that is not a `#` comment (synth.csv's units).
                    let head = text.lines().find(|l| !l.starts_with('#')).unwrap_or("");
                    has_column(&head.split(',').collect::<Vec<_>>(), key, free)
                }
            });
            if !ok {
                missing.push(format!("{file}: {key}"));
            }
        }
    }
    assert!(missing.is_empty(), "documented in docs/INTERFACE.md but not written:\n{}", missing.join("\n"));
}

#[test]
fn paths_resolve_as_the_interface_defines_them() {
    let v: Value = serde_json::json!({"a": {"b": 1}, "l": [{"x": [1, {"y": 2}]}, {"x": [3, {"y": 4}]}], "e": []});
    let free = ["p".to_string()];
    for (path, ok) in [
        ("a.b", true),
        ("a.c", false),
        ("l[].x", true),
        ("l[].x[1].y", true),
        ("l[].x[0].y", false),
        ("l[].x[2]", false),
        ("e", true),
        ("e[]", false),
        ("e[].z", false),
        ("a.<free>", false),
    ] {
        assert_eq!(resolves(&v, path, &free), ok, "{path}");
    }
    assert!(resolves(&serde_json::json!({"a": {"p": null}}), "a.<free>", &free));
    assert!(has_column(&["x", "p_se"], "<free>_se", &free) && !has_column(&["x"], "<free>_se", &free));
}
