//! Config parsing: unknown keys and out-of-range values are errors naming the key.

use hillfit_model::{Config, ConfigError};

fn err(text: &str) -> String {
    match hillfit_config::parse(text) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("accepted: {text}"),
    }
}

#[test]
fn an_empty_config_is_the_default_dogfish_row() {
    let c = hillfit_config::parse("").unwrap();
    assert_eq!(c, hillfit_config::Config::default());
    assert_eq!(c.model, Config::default());
    assert_eq!(c.activation.tau1, 0.035);
    assert_eq!(c.protocol.duty, 0.121);
}

#[test]
fn unknown_keys_are_errors_with_their_line() {
    let e = err("[activation]\ntau1 = 0.03\ntua2 = 0.1\n");
    assert!(e.contains("tua2") && e.contains("line 3"), "{e}");
    let e = err("[muscel]\nvmax = 3\n");
    assert!(e.contains("muscel"), "{e}");
    let e = err("[protocol]\ncycles = \"two\"\n");
    assert!(e.contains("cycles") || e.contains("line 2"), "{e}");
}

#[test]
fn out_of_range_values_name_the_key() {
    for (text, key) in [
        ("[activation]\ntau1 = 0.0", "activation.tau1"),
        ("[activation]\ntau2 = -1", "activation.tau2"),
        ("[activation]\nn = nan", "activation.n"),
        ("[protocol]\nduty = 0", "protocol.duty"),
        ("[protocol]\nduty = 1.5", "protocol.duty"),
        ("[protocol]\ncycles = 0", "protocol.cycles"),
        ("[protocol]\ncycles = 2\nstimulated_cycles = [0, 2]", "protocol.stimulated_cycles"),
        ("[protocol]\nstimulated_cycles = []", "protocol.stimulated_cycles"),
        ("[protocol]\nstimulated_cycles = [0, 0]", "protocol.stimulated_cycles"),
        ("[protocol]\nstimulated_cycles = \"some\"", "protocol.stimulated_cycles"),
        ("[protocol]\nphase = 60", "protocol.phase"),
        ("[protocol]\nphase = 50", "protocol.phase"),
        ("[protocol]\nfrequency = inf", "protocol.frequency"),
        ("[muscle]\ns_l = 30", "muscle.s_h"),
        ("[muscle]\nx0 = -0.1", "muscle.x0"),
        ("[muscle]\nact_min = 0", "muscle.act_min"),
        ("[muscle]\necc_force_max = 1.0", "muscle.ecc_force_max"),
        ("[solver]\nrtol = 0", "solver.rtol"),
        ("[output]\ndt = 0", "output.dt"),
    ] {
        let e = hillfit_config::parse(text).unwrap_err();
        assert!(matches!(&e, ConfigError::Invalid { key: k, .. } if k == key), "{text}: {e}");
        assert!(e.to_string().starts_with(key), "{e}");
    }
}

#[test]
fn all_is_accepted_for_stimulated_cycles() {
    let c = hillfit_config::parse("[protocol]\ncycles = 3\nstimulated_cycles = \"all\"").unwrap();
    assert_eq!(c.protocol.stimulated_cycles.indices(3), vec![0, 1, 2]);
}

#[test]
fn the_removed_energetics_key_is_refused_naming_its_replacements() {
    for value in ["true", "false"] {
        let e = err(&format!("[energetics]\nlengthening_adds_labile_thermoelastic = {value}\n"));
        for name in ["lengthening_adds_labile_thermoelastic", "thermoelastic = ", "lengthening_adds_labile = "] {
            assert!(e.contains(name), "{e}");
        }
        assert!(e.contains("line 1") || e.contains("line 2"), "{e}");
    }
    let c =
        hillfit_config::parse("[energetics]\nthermoelastic = \"shortening\"\nlengthening_adds_labile = true").unwrap();
    assert_eq!(c.energetics.thermoelastic, hillfit_model::params::Thermoelastic::Shortening);
    assert!(c.energetics.lengthening_adds_labile);
    assert!(hillfit_config::parse("[energetics]\nthermoelastic = \"never\"").is_err());
    assert!(hillfit_config::parse("[protocol]\nphase = -50").is_ok());
}
