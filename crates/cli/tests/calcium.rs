//! The calcium activation model (MODEL.md §11.1–11.3) in `simulate`, `sweep`, `synth` and
//! `estimate`: each runs on a calcium config and writes finite outputs; `trace.csv` gains
//! `buffer` (and `release` with depletion) while L&W's traces keep their columns; a file
//! that mixes the two models' keys is refused (exit 2) naming the file, a line and the
//! model.

use std::fs;
use std::path::Path;

use crate::{csv_records, hillfit, scratch, stderr, workspace};

const LW_HEADER: &str = "t,l_mtu,v_mtu,gate,a,act,force,x_see,l_ce,v_ce,work_rate,heat_rate,work,heat,energy";

/// `trace.csv` as its header and numeric rows.
fn trace(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let rec = csv_records(path);
    let rows = rec[1..].iter().map(|r| r.iter().map(|v| v.parse::<f64>().unwrap()).collect()).collect();
    (rec[0].clone(), rows)
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn simulate_writes_the_calcium_columns_and_peak_act() {
    let dir = scratch("calcium-simulate");
    let o = hillfit(&dir, &["simulate", &workspace("configs/calcium_train.toml"), "--out", "train"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("calcium activation") && out.contains("peak Act"), "{out}");
    let (head, rows) = trace(&dir.join("train/trace.csv"));
    assert_eq!(head.join(","), format!("{LW_HEADER},buffer,release"));
    assert_eq!(rows.len(), 4001, "every 0.5 ms over 2 s, both ends");
    let col = |name: &str| head.iter().position(|h| h == name).unwrap();
    let (b, r, g, a) = (col("buffer"), col("release"), col("gate"), col("a"));
    assert!(rows.iter().all(|x| x.iter().all(|v| v.is_finite())));
    assert!(rows.iter().all(|x| (0.0..1.0).contains(&x[b]) && x[r] > 0.0 && x[r] <= 1.0 && x[a] >= 0.0));
    assert!(rows.iter().all(|x| x[g] == 0.0), "the calcium model has no gate");
    // Trains of 15 pulses from 0.25 s in each 0.5 s cycle: the buffer fills over the
    // trains, and depletion lowers the available release within each.
    let at = |t: f64| &rows[(t / 0.0005).round() as usize];
    assert!(at(1.9)[b] > at(0.4)[b] + 0.2, "{} vs {}", at(1.9)[b], at(0.4)[b]);
    assert!(at(0.245)[r] == 1.0 && at(0.245)[b] == 0.0 && at(0.39)[r] < 0.5, "{}", at(0.39)[r]);
    let s = json(&dir.join("train/summary.json"));
    let peak_act = s["peak_act"].as_f64().unwrap();
    let act_max = rows.iter().map(|x| x[col("act")]).fold(0.0, f64::max);
    assert!(peak_act >= act_max && peak_act < act_max + 1e-3, "peak_act {peak_act} vs sampled {act_max}");
    for k in ["work", "heat", "energy", "power", "peak_force"] {
        assert!(s[k].as_f64().unwrap().is_finite(), "{k}");
    }

    // Without depletion: buffer, no release column.
    let text = fs::read_to_string(workspace("configs/calcium_train.toml"))
        .unwrap()
        .replace("release_use = 0.1 ", "release_use = 0.0 ");
    fs::write(dir.join("no_depletion.toml"), text).unwrap();
    let o = hillfit(&dir, &["simulate", "no_depletion.toml", "--units", "si", "--out", "nodep"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (head, _) = trace(&dir.join("nodep/trace.csv"));
    assert!(head.contains(&"buffer".to_string()) && !head.contains(&"release".to_string()), "{head:?}");
    assert_eq!(head[15], "buffer", "after energy, before the SI columns");

    // L&W's gates: the columns they always had, and the summary line as before.
    for name in ["dogfish_1.25", "fig2_block"] {
        let o = hillfit(&dir, &["simulate", &workspace(&format!("configs/{name}.toml")), "--out", name]);
        assert!(o.status.success(), "{}", stderr(&o));
        let out = String::from_utf8_lossy(&o.stdout);
        assert!(out.contains(" Twitch activation\n") || out.contains(" Block activation\n"), "{out}");
        assert!(!out.contains("peak Act"), "{out}");
        let (head, _) = trace(&dir.join(name).join("trace.csv"));
        assert_eq!(head.join(","), LW_HEADER);
        assert!(json(&dir.join(name).join("summary.json"))["peak_act"].as_f64().unwrap() > 0.0);
    }
}

#[test]
fn a_file_with_the_other_models_keys_is_refused_naming_the_model() {
    let dir = scratch("calcium-refused");
    for (name, text, key, model) in [
        (
            "calcium_tau1.toml",
            "[muscle]\nname = \"x\"\n\n[activation]\nmodel = \"calcium\"\ntau1 = 0.03\n",
            "tau1",
            "calcium",
        ),
        ("twitch_rho.toml", "[activation]\nmodel = \"twitch\"\nrho = 2.0\n", "rho", "twitch"),
    ] {
        fs::write(dir.join(name), text).unwrap();
        for args in [vec!["simulate", name], vec!["synth", name]] {
            let o = hillfit(&dir, &args);
            assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
            let e = stderr(&o);
            assert!(e.contains(name) && e.contains("line "), "{args:?}: {e}");
            assert!(e.contains(&format!("activation.{key}")), "{args:?}: {e}");
            assert!(e.contains(&format!("activation.model = \"{model}\"")), "{args:?}: {e}");
            assert!(!dir.join("hillfit-out").exists());
        }
    }
}

#[test]
fn synth_and_estimate_run_on_a_calcium_config() {
    let dir = scratch("calcium-synth");
    let cfg = workspace("configs/calcium_train.toml");
    let o = hillfit(&dir, &["synth", &cfg, "--noise", "0.002", "--seed", "3", "--out", "synth"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rec = csv_records(&dir.join("synth/synth.csv"));
    assert_eq!(rec[0], ["time", "length", "force", "stim"]);
    let rows: Vec<Vec<f64>> = rec[1..].iter().map(|r| r.iter().map(|v| v.parse().unwrap()).collect()).collect();
    assert!(rows.iter().all(|r| r.iter().all(|v| v.is_finite())));
    let pulses = rows.iter().filter(|r| r[3] == 1.0).count();
    assert_eq!(pulses, 60, "15 pulses at 100 Hz in each of four trains");
    assert!(rows.iter().map(|r| r[2]).fold(0.0, f64::max) > 0.5, "the trains develop force");
    // The estimator does not use the activation constants, but takes the calcium config.
    let o = hillfit(&dir, &["estimate", "synth/synth.csv", "--config", &cfg, "--out", "est"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let e = json(&dir.join("est/estimate.json"));
    for k in ["work", "heat", "energy"] {
        assert!(e[k].as_f64().unwrap().is_finite(), "{k}: {e}");
    }
    let rec = csv_records(&dir.join("est/estimate.csv"));
    assert!(rec.len() > 4000 && rec[1..].iter().all(|r| r.iter().all(|v| v.parse::<f64>().unwrap().is_finite())));
}

#[test]
fn sweep_runs_a_calcium_base_with_per_frequency_calcium_keys() {
    let dir = scratch("calcium-sweep");
    let base = "[activation]\nmodel = \"calcium\"\nrho = 4.0\nrelease_use = 0.1\nk = 0.3\n\n\
                [protocol]\namplitude_pp = 0.05\nstim_frequency = 100.0\ncycles = 2\nstimulated_cycles = \"all\"\n\n\
                [sweep]\nfrequency = [2.0, 4.0]\nduty = [0.2, 0.3]\nphase = [-10.0, 0.0]\n";
    let over = format!("{base}\n[sweep.activation.\"4\"]\ntau_d = 0.04\nrho = 1.0\nrelease_use = 0.3\n");
    fs::write(dir.join("plain.toml"), base).unwrap();
    fs::write(dir.join("over.toml"), &over).unwrap();
    for name in ["plain", "over"] {
        let o = hillfit(&dir, &["sweep", &format!("{name}.toml"), "--quiet", "--out", name]);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
    }
    let read = |name: &str| csv_records(&dir.join(name).join("sweep.csv"));
    let (plain, over_rows) = (read("plain"), read("over"));
    assert_eq!(plain.len(), 1 + 8);
    for r in &plain[1..] {
        assert!(r.iter().all(|v| v.is_empty() || v.parse::<f64>().unwrap().is_finite()), "{r:?}");
    }
    // The 2 Hz rows are the same; the 4 Hz rows take the overrides.
    assert_eq!(plain[1..5], over_rows[1..5]);
    for (p, q) in plain[5..].iter().zip(&over_rows[5..]) {
        assert_eq!(p[..3], q[..3]);
        assert_ne!(p[3], q[3], "the overrides change the work at 4 Hz");
    }
    // A key of L&W's gates, or the fit-only act_scale, is refused in an override.
    for (key, needle) in [("tau1", "does not apply with activation.model = \"calcium\""), ("act_scale", "unknown key")]
    {
        fs::write(dir.join("bad.toml"), format!("{base}\n[sweep.activation.\"4\"]\n{key} = 0.05\n")).unwrap();
        let o = hillfit(&dir, &["sweep", "bad.toml", "--quiet", "--out", "bad"]);
        assert_eq!(o.status.code(), Some(2), "{key}: {}", stderr(&o));
        assert!(stderr(&o).contains("bad.toml") && stderr(&o).contains(needle), "{key}: {}", stderr(&o));
    }
    // And the calcium keys over a twitch base.
    fs::write(
        dir.join("bad.toml"),
        "[sweep]\nfrequency = [1.25]\nduty = [0.1]\nphase = [0.0]\n\n[sweep.activation.\"1.25\"]\nrho = 2.0\n",
    )
    .unwrap();
    let o = hillfit(&dir, &["sweep", "bad.toml", "--quiet", "--out", "bad"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("rho does not apply with activation.model = \"twitch\""), "{}", stderr(&o));
}

/// The calcium model's pulse limit (10^6, its activator keeps a few Taylor steps per
/// release) holds for a config file as for the library: refused before anything runs.
#[test]
fn a_calcium_config_of_too_many_pulses_is_refused_before_it_runs() {
    let dir = scratch("calcium-too-many");
    let text = "[activation]\nmodel = \"calcium\"\n[protocol]\ncycles = 100000\nstim_frequency = 100.0\nduty = 0.5\n\
                [output]\ndt = 0.01\n";
    fs::write(dir.join("many.toml"), text).unwrap();
    let o = hillfit(&dir, &["simulate", "many.toml", "--out", "many"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("many.toml") && e.contains("protocol.stim_frequency") && e.contains("10^6 pulses"), "{e}");
    assert!(!dir.join("many").exists());
}
