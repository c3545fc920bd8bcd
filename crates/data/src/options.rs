//! How a measured trace is read (`[data]` of a config, and of each trial in FIT.toml;
//! INTERFACE.md "Measured data"): units, gear ratio, offsets and the train gap.

use hillfit_model::error::{ConfigError, check};
use serde::{Deserialize, Serialize};

/// Units of a measured length column.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum LengthUnit {
    /// Already normalised by `L0`.
    L0,
    #[serde(rename = "mm")]
    Mm,
    #[serde(rename = "m")]
    M,
}

/// mN per gram-force (standard gravity).
pub const MN_PER_GRAM_FORCE: f64 = 9.806_65;

/// Units of a measured force column.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum ForceUnit {
    /// Already normalised by `P0`.
    P0,
    N,
    #[serde(rename = "mN")]
    MN,
}

impl LengthUnit {
    /// The unit as configs and messages spell it: `L0`, `mm`, `m`.
    pub fn name(self) -> &'static str {
        match self {
            LengthUnit::L0 => "L0",
            LengthUnit::Mm => "mm",
            LengthUnit::M => "m",
        }
    }
}

impl ForceUnit {
    /// The unit as configs and messages spell it: `P0`, `N`, `mN`.
    pub fn name(self) -> &'static str {
        match self {
            ForceUnit::P0 => "P0",
            ForceUnit::N => "N",
            ForceUnit::MN => "mN",
        }
    }
}

/// An offset: a value in the column's units, or a keyword (`"baseline"` for force: the
/// mean before the first pulse; `"mean"` for length: the mean length).
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Offset {
    Value(f64),
    Keyword(String),
}

impl<'de> Deserialize<'de> for Offset {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = Offset;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str(
                    "a number, or a keyword in quotes: \"baseline\" for data.force_offset, \"mean\" for data.length_offset",
                )
            }
            fn visit_f64<E>(self, v: f64) -> Result<Offset, E> {
                Ok(Offset::Value(v))
            }
            fn visit_i64<E>(self, v: i64) -> Result<Offset, E> {
                Ok(Offset::Value(v as f64))
            }
            fn visit_u64<E>(self, v: u64) -> Result<Offset, E> {
                Ok(Offset::Value(v as f64))
            }
            fn visit_str<E>(self, v: &str) -> Result<Offset, E> {
                Ok(Offset::Keyword(v.to_owned()))
            }
        }
        d.deserialize_any(V)
    }
}

impl Default for Offset {
    fn default() -> Self {
        Offset::Value(0.0)
    }
}

/// How to read a measured trace (`[data]`, INTERFACE.md "Measured data").
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DataOptions {
    /// Units of the length column; default: the file's own (`.ddf`) or `L0` (CSV).
    pub length_unit: Option<LengthUnit>,
    /// Units of the force column; default: the file's own (`.ddf`) or `P0` (CSV).
    pub force_unit: Option<ForceUnit>,
    /// Lever gear ratio: position ÷ ratio, force × ratio. Range: > 0; default 1.
    pub gear_ratio: Option<f64>,
    /// Subtracted from force (after units and gear): a value in `P0`, or `"baseline"`.
    pub force_offset: Offset,
    /// Subtracted from length: a value in `L0`, or `"mean"`.
    pub length_offset: Offset,
    /// A pulse more than this after the previous one starts a new train, s
    /// (MODEL.md §8). Default: 2.5 × the shortest inter-pulse interval. Range: > 0.
    pub train_gap: Option<f64>,
}

impl DataOptions {
    /// The gear ratio (default 1).
    pub fn gear(&self) -> f64 {
        self.gear_ratio.unwrap_or(1.0)
    }

    /// Check every value against its documented range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if let Some(g) = self.gear_ratio {
            check("data.gear_ratio", g, g > 0.0, "must be > 0")?;
        }
        if let Some(g) = self.train_gap {
            check("data.train_gap", g, g > 0.0, "must be > 0 (s)")?;
        }
        for (key, off, word) in
            [("data.force_offset", &self.force_offset, "baseline"), ("data.length_offset", &self.length_offset, "mean")]
        {
            match off {
                Offset::Value(v) => check(key, *v, true, "must be finite")?,
                Offset::Keyword(k) if k == word => {}
                Offset::Keyword(k) => {
                    return Err(ConfigError::Invalid {
                        key: key.into(),
                        value: format!("{k:?}"),
                        rule: format!("must be a number or \"{word}\""),
                    });
                }
            }
        }
        Ok(())
    }
}
