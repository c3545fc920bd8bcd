//! Isovelocity ramps (MODEL.md §12) through the commands: `simulate` reports the ramp's
//! force and CE velocity (power null, no cycles), `synth` writes a measured-looking ramp,
//! and `fit` takes ramps as trials (an explicit group, no cycles) and recovers the
//! force–velocity constants from three speeds.

use std::fs;
use std::path::Path;

use crate::{csv_records, hillfit, scratch, stderr};

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&fs::read_to_string(path).unwrap()).unwrap()
}

fn ramp_config(dir: &Path, name: &str, v: f64) -> String {
    let file = format!("{name}.toml");
    let text = format!("[muscle]\nname = \"{name}\"\n[protocol]\nkind = \"isovelocity\"\nramp_velocity = {v:?}\n");
    fs::write(dir.join(&file), text).unwrap();
    file
}

#[test]
fn simulate_reports_the_ramp() {
    let dir = scratch("ramps-simulate");
    let cfg = ramp_config(&dir, "release", 2.0);
    let o = hillfit(&dir, &["simulate", &cfg, "--out", "out"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("isovelocity ramp of 2 L0/s") && out.contains("ramp force") && !out.contains("power"),
        "{out}"
    );
    let s = json(&dir.join("out/summary.json"));
    assert!(s["power"].is_null() && s["si"]["power_w"].is_null());
    assert_eq!(s["cycles"].as_array().unwrap().len(), 0);
    assert_eq!(s["n_pulses"].as_u64(), Some(40));
    let (f, v) = (s["ramp_force"].as_f64().unwrap(), s["ramp_ce_velocity"].as_f64().unwrap());
    assert!(f > 0.0 && f < 1.0 && v > 0.0 && v < 2.0, "{f} {v}");
    // The trace's row at the ramp's end (t = 0.25 s) has that force.
    let rec = csv_records(&dir.join("out/trace.csv"));
    let col = |n: &str| rec[0].iter().position(|h| h == n).unwrap();
    let row = rec[1..].iter().find(|r| r[0].parse::<f64>().unwrap() == 0.25).unwrap();
    assert!((row[col("force")].parse::<f64>().unwrap() - f).abs() < 1e-9);

    // A sinusoid's key in a ramp config is refused, naming the file and key.
    fs::write(dir.join("mixed.toml"), "[protocol]\nkind = \"isovelocity\"\nduty = 0.2\n").unwrap();
    let o = hillfit(&dir, &["simulate", "mixed.toml", "--out", "mixed"]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("mixed.toml") && e.contains("protocol.duty") && e.contains("refused"), "{e}");
}

/// Ramps at 0.5, 2 and 4 L0/s, synthesised with noise and fitted from 20 % off: `vmax`
/// and `g` come back within three standard errors of the truth (3.8, 4).
#[test]
fn three_ramps_pin_vmax_and_g() {
    let dir = scratch("ramps-fit");
    let mut fit = String::from(
        "[muscle]\nname = \"ramps\"\n[fit]\nfree = [\"vmax\", \"g\"]\nloss = \"sse\"\n\
         [fit.start.ramps]\nvmax = 3.04\ng = 4.8\n",
    );
    for (i, v) in [0.5, 2.0, 4.0].into_iter().enumerate() {
        let cfg = ramp_config(&dir, &format!("ramp{i}"), v);
        let o =
            hillfit(&dir, &["synth", &cfg, "--noise", "0.005", "--seed", &i.to_string(), "--out", &format!("s{i}")]);
        assert!(o.status.success(), "{}", stderr(&o));
        fit += &format!("[[trial]]\ndata = \"s{i}/synth.csv\"\nname = \"ramp {v}\"\ngroup = \"ramps\"\n");
    }
    fs::write(dir.join("fit.toml"), &fit).unwrap();
    let o = hillfit(&dir, &["fit", "fit.toml", "--out", "fit"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j = json(&dir.join("fit/fit.json"));
    let g = &j["groups"][0];
    assert!(g["frequency"].is_null(), "a group of ramps has no cycle frequency");
    for (p, truth) in [("vmax", 3.8), ("g", 4.0)] {
        let (v, se) = (g["values"][p].as_f64().unwrap(), g["se"][p].as_f64().unwrap());
        assert!((v - truth).abs() < 3.0 * se && se < 0.01 * truth, "{p} = {v} ± {se}, truth {truth}");
    }
    let table = fs::read_to_string(dir.join("fit/table.csv")).unwrap();
    assert!(table.lines().nth(1).unwrap().starts_with("ramps,,"), "{table}");

    // A trial without frequency must name its group.
    fs::write(dir.join("nogroup.toml"), fit.replace("group = \"ramps\"\n", "")).unwrap();
    let o = hillfit(&dir, &["fit", "nogroup.toml", "--out", "nogroup"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("needs an explicit `group`"), "{}", stderr(&o));
}

/// `sweep` over `ramp_velocity`: MODEL.md §12's columns, each row the `simulate` of its
/// ramp to the last digit, the force–velocity figure; shards and the other kind's axes
/// refused.
#[test]
fn a_sweep_over_ramp_velocity_is_simulate_per_ramp() {
    let dir = scratch("ramps-sweep");
    let base = "[protocol]\nkind = \"isovelocity\"\nramp_duration = 0.04\n";
    fs::write(dir.join("s.toml"), format!("{base}[sweep]\nramp_velocity = [-1.0, 0.5, 3.0]\n")).unwrap();
    let o = hillfit(&dir, &["sweep", "s.toml", "--out", "sw"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rec = csv_records(&dir.join("sw/sweep.csv"));
    assert_eq!(rec[0].join(","), "ramp_velocity,ramp_force,ramp_ce_velocity,work,heat,energy");
    assert_eq!(rec.len(), 4);
    for (row, v) in rec[1..].iter().zip(["-1.0", "0.5", "3.0"]) {
        fs::write(dir.join("one.toml"), format!("{base}ramp_velocity = {v}\n")).unwrap();
        let o = hillfit(&dir, &["simulate", "one.toml", "--out", "one", "--force"]);
        assert!(o.status.success(), "{}", stderr(&o));
        let s = json(&dir.join("one/summary.json"));
        for (k, key) in [(1, "ramp_force"), (2, "ramp_ce_velocity"), (3, "work"), (4, "heat"), (5, "energy")] {
            assert_eq!(row[k].parse::<f64>().unwrap(), s[key].as_f64().unwrap(), "{v} {key}");
        }
    }
    for f in ["force_velocity.png", "force_velocity.svg", "run.json"] {
        assert!(dir.join("sw").join(f).is_file(), "{f}");
    }
    let o = hillfit(&dir, &["sweep", "s.toml", "--out", "sh", "--shard", "0/2"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("runs whole"), "{}", stderr(&o));
    fs::write(dir.join("mixed.toml"), format!("{base}[sweep]\nramp_velocity = [1.0]\nduty = [0.1]\n")).unwrap();
    let o = hillfit(&dir, &["sweep", "mixed.toml", "--out", "mx"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("sweep.duty is an axis of the other protocol kind"), "{}", stderr(&o));
    fs::write(
        dir.join("sine.toml"),
        "[sweep]\nfrequency = [1.0]\nduty = [0.1]\nphase = [0.0]\nramp_velocity = [1.0]\n",
    )
    .unwrap();
    let o = hillfit(&dir, &["sweep", "sine.toml", "--out", "si"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("sweep.ramp_velocity"), "{}", stderr(&o));
}

/// `design` with `[design.isovelocity]` candidates: ramps are ranked with the work
/// loops, the chosen ramp pins vmax and g to 1 % (configs/design_ramps.toml), its FIT
/// skeleton trial has no frequency, and a speed out of the ramp's range is refused.
#[test]
fn design_offers_ramps_and_chooses_one_for_the_force_velocity_constants() {
    let dir = scratch("ramps-design");
    let o = hillfit(&dir, &["design", &crate::workspace("configs/design_ramps.toml"), "--out", "d"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rec = csv_records(&dir.join("d/design.csv"));
    let kind = rec[0].iter().position(|h| h == "kind").unwrap();
    assert!(rec[1..].iter().any(|r| r[kind] == "ramp:3"), "{rec:?}");
    let cmp = csv_records(&dir.join("d/compare.csv"));
    for (p, prior) in [("vmax", 3.8), ("g", 4.0)] {
        let row = cmp.iter().find(|r| r[0] == p).unwrap();
        let (chosen, base) = (row[1].parse::<f64>().unwrap(), row[2].parse::<f64>().unwrap());
        assert!(chosen < 0.01 * prior && chosen < 0.2 * base, "{p}: {chosen} vs baseline {base}");
    }
    let skeleton = fs::read_to_string(dir.join("d/design.toml")).unwrap();
    let ramp = skeleton.split("[[trial]]").find(|t| t.contains("ramp3")).unwrap();
    let table = ramp.split("\n#").next().unwrap();
    assert!(!table.contains("frequency") && table.contains("group = \"design\""), "{table}");

    let text = fs::read_to_string(crate::workspace("configs/design_ramps.toml")).unwrap();
    fs::write(dir.join("bad.toml"), text.replace("speeds = [-2.0,", "speeds = [10.0, -2.0,")).unwrap();
    let o = hillfit(&dir, &["design", "bad.toml", "--out", "bad"]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("design.isovelocity") && e.contains("ramp:10") && e.contains("0.3 L0"), "{e}");
}
