//! The sweep grid (INTERFACE.md `hillfit sweep`): axes of frequency, duty and phase
//! around a base config, with per-frequency activation. A grid is never expanded:
//! conditions are made on demand, so its size costs no memory.

use std::collections::BTreeMap;

use hillfit_model::params::{CALCIUM_KEYS, Config, GATE_KEYS};
use hillfit_model::registry::{ModelParams, Param};
use serde::Deserialize;

use crate::{AxisError, StudyError};

/// Default limit on the conditions of one sweep (`--max-conditions` raises it): at
/// ~0.2 ms per condition and core, 10⁸ conditions take days.
pub const MAX_CONDITIONS: u64 = 100_000_000;

/// A list of values, or `{ from, to, steps }` (`steps` values, both ends included). A
/// range is never expanded: its values are computed when needed, so a long axis costs
/// no memory.
#[derive(Debug, Clone, serde::Serialize)]
#[serde(untagged)]
pub enum Axis {
    List(Vec<f64>),
    Range { from: f64, to: f64, steps: u64 },
}

impl<'de> Deserialize<'de> for Axis {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Axis;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a list of numbers or a table { from = …, to = …, steps = … }")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Axis, A::Error> {
                let mut v = Vec::new();
                while let Some(x) = seq.next_element::<f64>()? {
                    v.push(x);
                }
                Ok(Axis::List(v))
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<Axis, A::Error> {
                use serde::de::Error;
                let (mut from, mut to, mut steps) = (None, None, None);
                while let Some(key) = map.next_key::<String>()? {
                    match key.as_str() {
                        "from" => from = Some(map.next_value::<f64>()?),
                        "to" => to = Some(map.next_value::<f64>()?),
                        "steps" => {
                            let n = map.next_value::<i64>().map_err(|_| {
                                A::Error::custom(
                                    "steps must be a whole number >= 1 (the count of values, both ends included)",
                                )
                            })?;
                            if n < 1 {
                                return Err(A::Error::custom(format!("steps = {n}: must be a whole number >= 1")));
                            }
                            steps = Some(n as u64);
                        }
                        other => {
                            return Err(A::Error::custom(format!(
                                "unknown key {other:?} in a range (expected from, to, steps)"
                            )));
                        }
                    }
                }
                match (from, to, steps) {
                    (Some(from), Some(to), Some(steps)) => Ok(Axis::Range { from, to, steps }),
                    _ => Err(A::Error::custom("a range needs from, to and steps")),
                }
            }
        }
        d.deserialize_any(V)
    }
}

impl Axis {
    /// Whether the axis has no value (a checked axis never is).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Number of values.
    pub fn len(&self) -> u64 {
        match self {
            Axis::List(v) => v.len() as u64,
            Axis::Range { steps, .. } => *steps,
        }
    }

    /// Value `i` (`i < len`).
    pub fn get(&self, i: u64) -> f64 {
        match self {
            Axis::List(v) => v[i as usize],
            Axis::Range { from, steps: 1, .. } => *from,
            Axis::Range { from, to, steps } => from + (to - from) * i as f64 / (*steps - 1) as f64,
        }
    }

    /// Check the axis: at least one value, all finite, a range with `from == to` or at
    /// least two steps, and no value twice (in a list).
    pub fn check(&self, key: &str) -> Result<(), StudyError> {
        let bad = |problem: AxisError| Err(StudyError::SweepKey { key: key.to_owned(), problem });
        match self {
            Axis::List(v) => {
                if v.is_empty() {
                    return bad(AxisError::Empty);
                }
                if let Some(x) = v.iter().find(|x| !x.is_finite()) {
                    return bad(AxisError::NotFinite(*x));
                }
                let mut sorted = v.clone();
                sorted.sort_by(f64::total_cmp);
                if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
                    return bad(AxisError::Twice(w[0]));
                }
            }
            Axis::Range { from, to, steps } => {
                if !(from.is_finite() && to.is_finite()) {
                    return bad(AxisError::RangeNotFinite { from: *from, to: *to });
                }
                if *steps == 1 && from != to {
                    return bad(AxisError::OneStep { from: *from, to: *to });
                }
                if *steps >= 2 && from == to {
                    return bad(AxisError::Repeats { from: *from, steps: *steps });
                }
            }
        }
        Ok(())
    }

    pub fn values(&self) -> impl Iterator<Item = f64> + '_ {
        (0..self.len()).map(|i| self.get(i))
    }

    fn min(&self) -> f64 {
        self.values().fold(f64::INFINITY, f64::min)
    }

    fn max(&self) -> f64 {
        self.values().fold(f64::NEG_INFINITY, f64::max)
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepTable {
    pub frequency: Axis,
    pub duty: Axis,
    pub phase: Axis,
    /// Activation per frequency (L&W fit K, n per frequency): `[sweep.activation."1.25"]`.
    #[serde(default)]
    pub activation: BTreeMap<String, BTreeMap<String, f64>>,
}

hillfit_model::config_sections! {
    /// A sweep file: the base config's sections (every one, `[passive]` included) and
    /// `[sweep]`.
    pub struct SweepFile {
        pub sweep: SweepTable,
    }
}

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
    let f: SweepFile = hillfit_data::toml_file::parse(text).map_err(|e| StudyError::Parse(e.message))?;
    f.sweep.frequency.check("frequency")?;
    f.sweep.duty.check("duty")?;
    f.sweep.phase.check("phase")?;
    let count = f.sweep.frequency.len() as u128 * f.sweep.duty.len() as u128 * f.sweep.phase.len() as u128;
    if count > max_conditions as u128 {
        return Err(StudyError::TooManyConditions {
            count,
            frequencies: f.sweep.frequency.len(),
            duties: f.sweep.duty.len(),
            phases: f.sweep.phase.len(),
            max: max_conditions,
        });
    }
    let mut overrides = Vec::new();
    for (key, over) in &f.sweep.activation {
        let fr: f64 = key.trim().parse().map_err(|_| StudyError::OverrideKey { key: key.clone() })?;
        if !f.sweep.frequency.values().any(|x| same_frequency(x, fr)) {
            return Err(StudyError::NoSuchFrequency { key: key.clone() });
        }
        overrides.push((fr, over.clone()));
    }
    let base = Config {
        muscle: f.muscle,
        activation: f.activation,
        protocol: f.protocol,
        energetics: f.energetics,
        passive: f.passive,
        solver: f.solver,
        output: f.output,
    };
    let g = Grid { freqs: f.sweep.frequency, duties: f.sweep.duty, phases: f.sweep.phase, base, overrides };
    g.validate()?;
    Ok(g)
}
