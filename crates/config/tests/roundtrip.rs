//! Written configs read back (MODEL.md §11.1's writer rule): `Config::to_toml` emits only
//! the chosen activation model's keys, so every bundled config, and a calcium config with
//! the buffer and depletion on, is written and read back equal; a table that mixes the
//! two models' keys is refused with a message naming the model.

use std::path::{Path, PathBuf};

use hillfit_config::{Config, parse};
use hillfit_model::params::{CALCIUM_KEYS, GATE_KEYS, GateModel};

fn configs_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs")
}

/// Every bundled config file (not a fit, sweep or design file), under `configs/` and
/// its folders.
fn bundled_configs() -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut dirs = vec![configs_dir()];
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                dirs.push(p);
            } else if p.extension().is_some_and(|x| x == "toml") {
                let text = std::fs::read_to_string(&p).unwrap();
                let study =
                    text.lines().any(|l| ["[fit", "[sweep", "[design", "[[trial"].iter().any(|h| l.starts_with(h)));
                if !study {
                    out.push(p);
                }
            }
        }
    }
    out.sort();
    out
}

/// The `[activation]` table's keys of a written config.
fn activation_keys(text: &str) -> Vec<String> {
    let t: toml::Table = text.parse().unwrap();
    t["activation"].as_table().unwrap().keys().cloned().collect()
}

fn round_trip(name: &str, cfg: &Config) -> String {
    let text = cfg.to_toml().unwrap_or_else(|e| panic!("{name}: {e}"));
    let back = parse(&text).unwrap_or_else(|e| panic!("{name}: the written config does not read back: {e}\n{text}"));
    assert_eq!(&back, cfg, "{name}: written and read back differ\n{text}");
    text
}

#[test]
fn every_bundled_config_is_written_and_read_back_equal() {
    let files = bundled_configs();
    assert!(files.iter().any(|p| p.ends_with("calcium_train.toml")), "{files:?}");
    assert!(files.len() >= 8, "{files:?}");
    let mut models = Vec::new();
    for p in &files {
        let name = p.display().to_string();
        let cfg = parse(&std::fs::read_to_string(p).unwrap()).unwrap_or_else(|e| panic!("{name}: {e}"));
        let text = round_trip(&name, &cfg);
        let keys = activation_keys(&text);
        let (own, other): (&[&str], &[&str]) =
            if cfg.activation.model.is_gate() { (&GATE_KEYS, &CALCIUM_KEYS) } else { (&CALCIUM_KEYS, &GATE_KEYS) };
        for k in own {
            assert!(keys.iter().any(|x| x == k), "{name}: the written [activation] lacks {k}: {keys:?}");
        }
        for k in other {
            assert!(!keys.iter().any(|x| x == k), "{name}: the written [activation] has {k}: {keys:?}");
        }
        models.push(cfg.activation.model);
    }
    for m in [GateModel::Twitch, GateModel::Block, GateModel::Calcium] {
        assert!(models.contains(&m), "no bundled config uses {m:?}");
    }
}

#[test]
fn a_calcium_config_with_buffer_and_depletion_reads_back() {
    let mut cfg = Config::default();
    let a = &mut cfg.model.activation;
    a.model = GateModel::Calcium;
    (a.tau_r, a.tau_d, a.rho, a.tau_on, a.tau_off) = (0.003, 0.025, 6.5, 0.08, 3.0);
    (a.release_use, a.release_recovery) = (0.2, 0.4);
    (a.k, a.n, a.delay, a.k_velocity) = (0.6, 3.1, 0.012, 1.5);
    cfg.model.passive = Some(hillfit_model::params::Passive { k_pe: 0.05, ..Default::default() });
    let text = round_trip("calcium", &cfg);
    let keys = activation_keys(&text);
    assert!(!keys.iter().any(|k| GATE_KEYS.contains(&k.as_str())), "{keys:?}");
    assert!(text.contains("model = \"calcium\""), "{text}");
    assert!(text.contains("release_use = 0.2"), "{text}");
}

#[test]
fn keys_of_the_other_model_are_refused_naming_the_model() {
    for (table, key, model) in [
        ("model = \"calcium\"\ntau1 = 0.03", "activation.tau1", "\"calcium\""),
        ("model = \"calcium\"\ngate_width = 0.01", "activation.gate_width", "\"calcium\""),
        ("model = \"twitch\"\nrho = 2.0", "activation.rho", "\"twitch\""),
        ("model = \"block\"\ntau_r = 0.002", "activation.tau_r", "\"block\""),
        // Depletion belongs to the calcium model (MODEL.md §11.2), and twitch is the default.
        ("release_use = 0.2", "activation.release_use", "\"twitch\""),
    ] {
        let e = parse(&format!("[activation]\n{table}\n")).unwrap_err().to_string();
        assert!(e.contains(key) && e.contains(&format!("activation.model = {model}")), "{table}: {e}");
        assert!(e.contains("line "), "{table}: the message names no line: {e}");
    }
}
