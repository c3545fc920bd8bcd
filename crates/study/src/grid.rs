//! The sweep grid (INTERFACE.md `hillfit sweep`): axes of frequency, duty and phase
//! around a base config, with per-frequency activation. A grid is never expanded:
//! conditions are made on demand, so its size costs no memory.

use std::collections::BTreeMap;

pub use hillfit_config::sweep::{Axis, SweepFile, SweepTable};
use hillfit_model::params::{CALCIUM_KEYS, Config, GATE_KEYS};
use hillfit_model::registry::{ModelParams, Param};

use crate::StudyError;

/// Default limit on the conditions of one sweep (`--max-conditions` raises it): at
/// ~0.2 ms per condition and core, 10⁸ conditions take days.
pub const MAX_CONDITIONS: u64 = 100_000_000;

/// A whole grid: its axes, the base config and the per-frequency activation overrides.
/// Conditions are made on demand, so the grid's size costs no memory.
pub struct Grid {
    pub freqs: Axis,
    pub duties: Axis,
    pub phases: Axis,
    base: Config,
    /// `(frequency, overrides)` from `[sweep.activation."F"]`.
    overrides: Vec<(f64, BTreeMap<String, f64>)>,
}

/// The leaves of `v` as `(dotted key, TOML value)` pairs under `prefix`.
fn flatten(prefix: &str, v: &toml::Value, out: &mut Vec<(String, String)>) {
    match v {
        toml::Value::Table(t) => {
            for (k, v) in t {
                let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                flatten(&key, v, out);
            }
        }
        leaf => out.push((prefix.to_owned(), leaf.to_string())),
    }
}

/// Whether a `[sweep.activation."F"]` key names frequency `f` (numerically, so `"5"`
/// and `"5.0"` are the same frequency).
fn same_frequency(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs())
}

impl Grid {
    /// Number of conditions.
    pub fn len(&self) -> u64 {
        self.freqs.len() * self.duties.len() * self.phases.len()
    }

    /// Whether the grid has no condition (a checked grid never is).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// `(frequency index, duty index, phase index)` of condition `i` (frequency-major).
    pub fn index(&self, i: u64) -> (u64, u64, u64) {
        let (nd, np) = (self.duties.len(), self.phases.len());
        (i / (nd * np), (i / np) % nd, i % np)
    }

    /// The base config at frequency `f`, with its activation overrides.
    fn at_frequency(&self, f: f64) -> Result<Config, StudyError> {
        let mut c = self.base.clone();
        c.protocol.frequency = f;
        if let Some((_, over)) = self.overrides.iter().find(|(g, _)| same_frequency(*g, f)) {
            for (k, v) in over {
                set_activation(&mut c, k, *v)?;
            }
        }
        Ok(c)
    }

    /// What identifies the grid among shards, as `(key, value)` pairs in TOML's
    /// spelling: the three axes (`frequency`, `duty`, `phase`, a list or a range as
    /// given), every key of the base config (`protocol.amplitude_pp`, …) and each
    /// per-frequency activation override (`sweep.activation."1.25".k`). Two shards of one
    /// sweep have the same pairs; the first that differ say how two sweeps differ.
    pub fn identity(&self) -> Vec<(String, String)> {
        let mut out = Vec::new();
        for (key, axis) in [("frequency", &self.freqs), ("duty", &self.duties), ("phase", &self.phases)] {
            let v = toml::Value::try_from(axis).map_or_else(|e| e.to_string(), |v| v.to_string());
            out.push((key.to_owned(), v));
        }
        if let Ok(toml::Value::Table(t)) = toml::Value::try_from(&self.base) {
            flatten("", &toml::Value::Table(t), &mut out);
        }
        for (f, over) in &self.overrides {
            for (k, v) in over {
                out.push((format!("sweep.activation.\"{f}\".{k}"), toml::Value::Float(*v).to_string()));
            }
        }
        out
    }

    /// The base config (before frequency, duty, phase and per-frequency activation).
    pub fn base(&self) -> &Config {
        &self.base
    }

    /// The config of condition `i`.
    pub fn config(&self, i: u64) -> Result<Config, StudyError> {
        let (f, d, p) = self.index(i);
        let mut c = self.at_frequency(self.freqs.get(f))?;
        c.protocol.duty = self.duties.get(d);
        c.protocol.phase = self.phases.get(p);
        Ok(c)
    }

    /// Check every condition's config against the config ranges without visiting every
    /// condition: the ranges of duty and phase do not depend on each other, and the one
    /// coupled limit (pulses per run) is largest at the longest duty and the lowest
    /// frequency, so each axis is checked with the other axes at their extremes.
    fn validate(&self) -> Result<(), StudyError> {
        let (f_min, d_max, p0) = (self.freqs.min(), self.duties.max(), self.phases.get(0));
        let check = |f: f64, d: f64, p: f64| -> Result<(), StudyError> {
            let mut c = self.at_frequency(f)?;
            c.protocol.duty = d;
            c.protocol.phase = p;
            c.validate().map_err(|source| StudyError::Condition { frequency: f, duty: d, phase: p, source })
        };
        for f in self.freqs.values() {
            check(f, d_max, p0)?;
        }
        for d in self.duties.values() {
            check(f_min, d, p0)?;
        }
        for p in self.phases.values() {
            check(f_min, d_max, p)?;
        }
        Ok(())
    }
}

/// Set activation key `key` of `c` to `v`, by the parameter registry (MODEL.md §9.5):
/// any numeric key of `[activation]` that the base's model uses (a key of the other
/// activation model is refused naming the model, as in `[activation]`, §11.1).
fn set_activation(c: &mut Config, key: &str, v: f64) -> Result<(), StudyError> {
    let unknown = || StudyError::UnknownOverride { key: key.to_owned() };
    let q = Param::parse(key).map_err(|_| unknown())?;
    // `act_scale` is set by a fit (§11.4–11.5), never written in a file.
    if q.info().section != "activation" || q == Param::ActScale {
        return Err(unknown());
    }
    let model = c.activation.model;
    let other = if model.is_gate() { &CALCIUM_KEYS[..] } else { &GATE_KEYS[..] };
    if other.contains(&key) {
        return Err(StudyError::OverrideModel { key: key.to_owned(), model: model.name() });
    }
    let mut p = ModelParams::of(c);
    q.set(&mut p, v);
    c.activation = p.activation;
    Ok(())
}

/// Parse and check a sweep file's text: axes, the grid's size against
/// `max_conditions` (before anything is allocated or run), and every grid value against
/// the config ranges. Messages name the key or the condition (the caller adds the file).
pub fn load_str(text: &str, max_conditions: u64) -> Result<Grid, StudyError> {
    match load_sweep(text, max_conditions)? {
        Sweep::Grid(g) => Ok(g),
        Sweep::Ramps(_) => Err(StudyError::RampSweep),
    }
}

/// A checked sweep: a work-loop grid, or a sweep of isovelocity ramps (MODEL.md §12).
pub enum Sweep {
    Grid(Grid),
    Ramps(crate::ramps::RampSweep),
}

/// [`load_str`] for either kind of sweep, by the base config's `protocol.kind`.
pub fn load_sweep(text: &str, max_conditions: u64) -> Result<Sweep, StudyError> {
    let f: SweepFile = hillfit_data::toml_file::parse(text).map_err(|e| StudyError::Parse(e.message))?;
    let s = &f.sweep;
    let ramp = f.protocol.is_ramp();
    let (theirs, kind) = if ramp {
        let given = [("frequency", s.frequency.is_some()), ("duty", s.duty.is_some()), ("phase", s.phase.is_some())];
        let over = ("activation", !s.activation.is_empty());
        (given.into_iter().chain([over]).find(|k| k.1).map(|k| k.0), "isovelocity")
    } else {
        let given = [("ramp_velocity", s.ramp_velocity.is_some()), ("stim_frequency", s.stim_frequency.is_some())];
        (given.into_iter().find(|k| k.1).map(|k| k.0), "sine")
    };
    if let Some(key) = theirs {
        return Err(StudyError::AxisOfOtherKind { key: key.to_owned(), kind });
    }
    let need = |a: &Option<Axis>, key: &str| -> Result<Axis, StudyError> {
        let a = a.clone().ok_or_else(|| StudyError::MissingAxis { key: key.to_owned(), kind })?;
        a.check().map_err(|problem| StudyError::SweepKey { key: key.to_owned(), problem })?;
        Ok(a)
    };
    let base = Config {
        muscle: f.muscle.clone(),
        activation: f.activation.clone(),
        protocol: f.protocol.clone(),
        energetics: f.energetics.clone(),
        passive: f.passive.clone(),
        solver: f.solver.clone(),
        output: f.output.clone(),
    };
    if ramp {
        let velocities = need(&s.ramp_velocity, "ramp_velocity")?;
        let stim = s
            .stim_frequency
            .clone()
            .map(|a| a.check().map(|()| a))
            .transpose()
            .map_err(|problem| StudyError::SweepKey { key: "stim_frequency".into(), problem })?;
        return crate::ramps::RampSweep::new(base, velocities, stim, max_conditions).map(Sweep::Ramps);
    }
    let (frequency, duty, phase) = (need(&s.frequency, "frequency")?, need(&s.duty, "duty")?, need(&s.phase, "phase")?);
    let count = frequency.len() as u128 * duty.len() as u128 * phase.len() as u128;
    if count > max_conditions as u128 {
        return Err(StudyError::TooManyConditions {
            count,
            frequencies: frequency.len(),
            duties: duty.len(),
            phases: phase.len(),
            max: max_conditions,
        });
    }
    let mut overrides = Vec::new();
    for (key, over) in &f.sweep.activation {
        let fr: f64 = key.trim().parse().map_err(|_| StudyError::OverrideKey { key: key.clone() })?;
        if !frequency.values().any(|x| same_frequency(x, fr)) {
            return Err(StudyError::NoSuchFrequency { key: key.clone() });
        }
        overrides.push((fr, over.clone()));
    }
    let g = Grid { freqs: frequency, duties: duty, phases: phase, base, overrides };
    g.validate()?;
    Ok(Sweep::Grid(g))
}
