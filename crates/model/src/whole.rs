//! Whole-number config values with messages a person can act on ("`cycles` must be a
//! whole number ≥ 1" rather than serde's "expected u32"), and the cycle list of
//! `stimulated_cycles`.

use serde::de::{self, Deserializer, Visitor};

/// A whole number in `[min, u32::MAX]`, or an error naming what was expected.
fn whole<'de, D: Deserializer<'de>>(d: D, min: u32, what: &'static str) -> Result<u32, D::Error> {
    struct V(u32, &'static str);
    impl<'de> Visitor<'de> for V {
        type Value = u32;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            write!(f, "{} must be a whole number >= {}", self.1, self.0)
        }
        fn visit_i64<E: de::Error>(self, v: i64) -> Result<u32, E> {
            match u32::try_from(v) {
                Ok(n) if n >= self.0 => Ok(n),
                _ => Err(E::custom(format!(
                    "{} = {v}: must be a whole number >= {} (at most {})",
                    self.1,
                    self.0,
                    u32::MAX
                ))),
            }
        }
        fn visit_u64<E: de::Error>(self, v: u64) -> Result<u32, E> {
            self.visit_i64(i64::try_from(v).unwrap_or(i64::MAX))
        }
        fn visit_f64<E: de::Error>(self, v: f64) -> Result<u32, E> {
            Err(E::custom(format!("{} = {v}: must be a whole number >= {} (no decimal point)", self.1, self.0)))
        }
        fn visit_str<E: de::Error>(self, v: &str) -> Result<u32, E> {
            Err(E::custom(format!("{} = {v:?}: must be a whole number >= {}, not text", self.1, self.0)))
        }
        fn visit_bool<E: de::Error>(self, v: bool) -> Result<u32, E> {
            Err(E::custom(format!("{} = {v}: must be a whole number >= {}", self.1, self.0)))
        }
    }
    d.deserialize_any(V(min, what))
}

/// `protocol.cycles`.
pub fn cycles<'de, D: Deserializer<'de>>(d: D) -> Result<u32, D::Error> {
    whole(d, 0, "protocol.cycles")
}

/// `estimate.window`.
pub fn window<'de, D: Deserializer<'de>>(d: D) -> Result<u32, D::Error> {
    whole(d, 0, "estimate.window")
}

/// `estimate.poly_order`.
pub fn poly_order<'de, D: Deserializer<'de>>(d: D) -> Result<u32, D::Error> {
    whole(d, 0, "estimate.poly_order")
}

/// `stimulated_cycles`: a list of cycle indices (0-based) or the keyword `"all"`.
pub fn stimulated<'de, D: Deserializer<'de>>(d: D) -> Result<crate::params::StimulatedCycles, D::Error> {
    use crate::params::StimulatedCycles;
    const MSG: &str = "protocol.stimulated_cycles must be a list of cycle indices (0-based whole numbers) or \"all\"";
    struct V;
    impl<'de> Visitor<'de> for V {
        type Value = StimulatedCycles;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str(MSG)
        }
        fn visit_str<E: de::Error>(self, v: &str) -> Result<StimulatedCycles, E> {
            Ok(StimulatedCycles::Keyword(v.to_owned()))
        }
        fn visit_seq<A: de::SeqAccess<'de>>(self, mut seq: A) -> Result<StimulatedCycles, A::Error> {
            let mut out = Vec::new();
            while let Some(v) = seq.next_element::<toml_free::Index>().map_err(|_| de::Error::custom(MSG))? {
                out.push(v.0);
            }
            Ok(StimulatedCycles::List(out))
        }
        fn visit_i64<E: de::Error>(self, v: i64) -> Result<StimulatedCycles, E> {
            Err(E::custom(format!("{MSG}; got {v} (write [{v}])")))
        }
    }
    d.deserialize_any(V)
}

mod toml_free {
    /// One cycle index.
    pub struct Index(pub u32);
    impl<'de> serde::Deserialize<'de> for Index {
        fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            super::whole(d, 0, "a cycle index of protocol.stimulated_cycles").map(Index)
        }
    }
}
