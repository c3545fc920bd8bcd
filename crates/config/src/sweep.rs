//! SWEEP.toml's schema (INTERFACE.md `hillfit sweep`): the base config's sections and
//! `[sweep]`, whose axes are lists or ranges that are never expanded.

use std::collections::BTreeMap;

use serde::Deserialize;
use thiserror::Error;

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
    pub fn check(&self) -> Result<(), AxisError> {
        let bad = Err;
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

    /// The values in order.
    pub fn values(&self) -> impl Iterator<Item = f64> + '_ {
        (0..self.len()).map(|i| self.get(i))
    }

    /// The smallest value.
    pub fn min(&self) -> f64 {
        self.values().fold(f64::INFINITY, f64::min)
    }

    /// The largest value.
    pub fn max(&self) -> f64 {
        self.values().fold(f64::NEG_INFINITY, f64::max)
    }
}

/// `[sweep]`: the axes frequency × duty × phase of a work-loop sweep, or, for a base
/// config of `kind = "isovelocity"`, `ramp_velocity` (and `stim_frequency`, MODEL.md §12).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepTable {
    pub frequency: Option<Axis>,
    pub duty: Option<Axis>,
    pub phase: Option<Axis>,
    /// A ramp sweep's speeds, `L0/s` (MODEL.md §12).
    pub ramp_velocity: Option<Axis>,
    /// A ramp sweep's pulse frequencies, Hz.
    pub stim_frequency: Option<Axis>,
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

/// What is wrong with a sweep axis (the message after `sweep.{key}: `).
#[derive(Debug, Error, Clone, PartialEq)]
pub enum AxisError {
    /// A list of no values.
    #[error("needs at least one value")]
    Empty,
    /// A list value that is not finite.
    #[error("{0} is not a finite number")]
    NotFinite(f64),
    /// A list value given twice.
    #[error("{0} appears twice")]
    Twice(f64),
    /// A range with an end that is not finite.
    #[error("from = {from}, to = {to} must be finite")]
    RangeNotFinite { from: f64, to: f64 },
    /// A range of one step between two different ends.
    #[error("steps = 1 with from = {from} != to = {to}: give steps >= 2, or from = to for one value")]
    OneStep { from: f64, to: f64 },
    /// A range of several steps between equal ends.
    #[error("from = to = {from} with steps = {steps} repeats one value")]
    Repeats { from: f64, steps: u64 },
}
