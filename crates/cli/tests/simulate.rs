use std::fs;

use crate::{hillfit, scratch, stderr, workspace};

#[test]
fn simulate_writes_summary_and_trace() {
    let dir = scratch("sim-ok");
    let o = hillfit(&dir, &["simulate", &workspace("configs/dogfish_1.25.toml")]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    for word in ["work", "heat", "efficiency", "power", "P0·L0", "mJ", "mW"] {
        assert!(out.contains(word), "summary lacks {word}: {out}");
    }
    // The README and the guide's first tutorial show this very summary
    // (scripts/readme-figures.sh prints it anew).
    for page in ["README.md", "docs/guide/src/first-simulation.md"] {
        let text = fs::read_to_string(workspace(page)).unwrap();
        for line in out.lines().filter(|l| !l.starts_with("wrote")) {
            assert!(text.contains(&format!("    {line}\n")), "{page} lacks the summary line {line:?}");
        }
    }
    let base = dir.join("hillfit-out/simulate");
    let json: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(base.join("summary.json")).unwrap()).unwrap();
    for key in ["work", "heat", "energy", "efficiency", "power", "peak_force", "n_pulses", "cycles", "si"] {
        assert!(json.get(key).is_some(), "summary.json lacks {key}");
    }
    for key in ["work_j", "heat_j", "energy_j", "power_w"] {
        assert!(json["si"].get(key).is_some(), "si lacks {key}");
    }
    let (w, h, e) = (json["work"].as_f64().unwrap(), json["heat"].as_f64().unwrap(), json["energy"].as_f64().unwrap());
    assert!((w + h - e).abs() < 1e-15);
    // SI: P0 = 60 N, L0 = 7.3 mm.
    assert!((json["si"]["work_j"].as_f64().unwrap() - w * 60.0 * 7.3e-3).abs() < 1e-15);
    assert_eq!(json["cycles"].as_array().unwrap().len(), 2);
    // Provenance: the version, the config's SHA-256 and the energetics contract.
    assert_eq!(json["hillfit_version"].as_str(), Some(env!("CARGO_PKG_VERSION")));
    let sha = json["config_sha256"].as_str().unwrap();
    assert_eq!(sha.len(), 64);
    assert!(json["energetics"].is_object());
    let o = hillfit(&dir, &["synth", &workspace("configs/dogfish_1.25.toml"), "--out", "syn"]);
    assert!(o.status.success());
    let run: serde_json::Value = serde_json::from_str(&fs::read_to_string(dir.join("syn/run.json")).unwrap()).unwrap();
    assert_eq!(run["config_sha256"].as_str(), Some(sha), "the same config, the same hash");
    assert_eq!(run["inputs"][0]["sha256"].as_str(), Some(sha));
    assert!((json["si"]["peak_force_n"].as_f64().unwrap() - json["peak_force"].as_f64().unwrap() * 60.0).abs() < 1e-12);
    // --units si appends SI columns, from p0 (N) and l0 (mm).
    let o = hillfit(&dir, &["simulate", &workspace("configs/dogfish_1.25.toml"), "--units", "si", "--out", "si"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = fs::read_to_string(dir.join("si/trace.csv")).unwrap();
    let head: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    assert_eq!(head.len(), 26);
    let row: Vec<f64> = text.lines().nth(1500).unwrap().split(',').map(|v| v.parse().unwrap()).collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    assert!((row[col("force_n")] - row[col("force")] * 60.0).abs() < 1e-12);
    assert!((row[col("work_j")] - row[col("work")] * 60.0 * 7.3e-3).abs() < 1e-15);
    let trace = fs::read_to_string(base.join("trace.csv")).unwrap();
    let mut lines = trace.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t,l_mtu,v_mtu,gate,a,act,force,x_see,l_ce,v_ce,work_rate,heat_rate,work,heat,energy"
    );
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    assert_eq!(rows.len(), 3201, "every 0.5 ms over 1.6 s, both ends");
    assert!(rows.iter().all(|r| r.len() == 15 && r.iter().all(|v| v.is_finite())));
    assert!((rows[3200][12] - w).abs() < 1e-15, "trace ends at the summary's work");
    // No temporary folder left behind.
    let leftovers: Vec<_> = fs::read_dir(dir.join("hillfit-out")).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(leftovers, vec!["simulate"]);
}

#[test]
fn existing_output_needs_force() {
    let dir = scratch("sim-force");
    let cfg = workspace("configs/fig2_block.toml");
    assert!(hillfit(&dir, &["simulate", &cfg, "--out", "o"]).status.success());
    fs::write(dir.join("o/marker"), "old").unwrap();
    let o = hillfit(&dir, &["simulate", &cfg, "--out", "o"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--force"), "{}", stderr(&o));
    assert!(dir.join("o/marker").exists(), "the old folder is untouched");
    let o = hillfit(&dir, &["simulate", &cfg, "--out", "o", "--force"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!dir.join("o/marker").exists() && dir.join("o/summary.json").exists());
}

#[test]
fn bad_configs_exit_2_naming_the_key_and_write_nothing() {
    let dir = scratch("sim-bad");
    for (text, needle) in [
        ("[activation]\ntau1 = 0\n", "activation.tau1"),
        ("[protocol]\nduty = 1.2\n", "protocol.duty"),
        ("[protocol]\ncycles = 0\n", "protocol.cycles"),
        ("[protocol]\ncycles = 2\nstimulated_cycles = [3]\n", "protocol.stimulated_cycles"),
        ("[activation]\ntau1 = 0.03\ntaux = 1\n", "taux"),
        ("[protocol\n", "line 1"),
    ] {
        let path = dir.join("bad.toml");
        fs::write(&path, text).unwrap();
        let o = hillfit(&dir, &["simulate", path.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{text}: {}", stderr(&o));
        let msg = stderr(&o);
        assert!(msg.contains(needle) && msg.contains("bad.toml"), "{text}: {msg}");
        assert!(!msg.contains("panicked"), "{msg}");
        assert!(!dir.join("hillfit-out").exists(), "{text}: output written");
    }
    let o = hillfit(&dir, &["simulate", "missing.toml"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("missing.toml"));
    let o = hillfit(&dir, &["simulate"]);
    assert_eq!(o.status.code(), Some(2), "usage error");
}

#[test]
fn every_bundled_config_runs_as_is() {
    let dir = scratch("sim-all");
    for name in ["dogfish_0.71", "dogfish_1.25", "dogfish_5", "mouse_3", "fig2_twitch", "fig2_block", "calcium_train"] {
        let o = hillfit(&dir, &["simulate", &workspace(&format!("configs/{name}.toml")), "--out", name]);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        assert!(dir.join(name).join("summary.json").exists());
    }
}

/// `--format pdf` writes each figure as a PDF alone (svg2pdf, the embedded fonts);
/// `--format png,svg,pdf` all three.
#[test]
fn figures_come_as_pdf_for_papers() {
    let dir = scratch("format-pdf");
    let cfg = workspace("configs/dogfish_1.25.toml");
    let o = hillfit(&dir, &["simulate", &cfg, "--plot", "--format", "pdf", "--out", "pdf"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("time.pdf, workloop.pdf"));
    let pdf = fs::read(dir.join("pdf/time.pdf")).unwrap();
    assert!(pdf.starts_with(b"%PDF-") && pdf.len() > 5_000, "{} bytes", pdf.len());
    assert!(!dir.join("pdf/time.png").exists() && !dir.join("pdf/time.svg").exists());
    let o = hillfit(&dir, &["simulate", &cfg, "--plot", "--format", "png,svg,pdf", "--out", "all"]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["time.png", "time.svg", "time.pdf", "workloop.pdf"] {
        assert!(dir.join("all").join(f).is_file(), "{f}");
    }
    let o = hillfit(&dir, &["simulate", &cfg, "--plot", "--format", "gif", "--out", "gif"]);
    assert_eq!(o.status.code(), Some(2));
}
