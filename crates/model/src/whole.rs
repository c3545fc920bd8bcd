//! Whole-number config values with messages a person can act on ("`cycles` must be a
//! whole number ≥ 1" rather than serde's "expected u32"), and the cycle list of
//! `stimulated_cycles`.

use serde::de::{self, Deserializer, Visitor};

/// A whole number for `key`, at most `max` (the field's type); anything else is refused
/// with `rule`, the key's documented range (`must be in 1..=100000`), never the type's
/// limit. Values the type holds pass on to the key's range check, which gives the same
/// rule.
pub fn whole<'de, D: Deserializer<'de>>(
    d: D,
    key: &'static str,
    rule: &'static str,
    max: u64,
) -> Result<u64, D::Error> {
    struct V {
        key: &'static str,
        rule: &'static str,
        max: u64,
    }
    impl V {
        fn out<E: de::Error>(&self, v: impl std::fmt::Display) -> E {
            E::custom(format!("{} = {v}: {} (a whole number)", self.key, self.rule))
        }
    }
    impl<'de> Visitor<'de> for V {
        type Value = u64;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            write!(f, "{}: a whole number; {}", self.key, self.rule)
        }
        fn visit_i64<E: de::Error>(self, v: i64) -> Result<u64, E> {
            u64::try_from(v).ok().filter(|&n| n <= self.max).ok_or_else(|| self.out(v))
        }
        fn visit_u64<E: de::Error>(self, v: u64) -> Result<u64, E> {
            if v <= self.max { Ok(v) } else { Err(self.out(v)) }
        }
        fn visit_i128<E: de::Error>(self, v: i128) -> Result<u64, E> {
            u64::try_from(v).ok().filter(|&n| n <= self.max).ok_or_else(|| self.out(v))
        }
        fn visit_u128<E: de::Error>(self, v: u128) -> Result<u64, E> {
            u64::try_from(v).ok().filter(|&n| n <= self.max).ok_or_else(|| self.out(v))
        }
        fn visit_f64<E: de::Error>(self, v: f64) -> Result<u64, E> {
            Err(E::custom(format!("{} = {v}: {} (a whole number: no decimal point)", self.key, self.rule)))
        }
        fn visit_str<E: de::Error>(self, v: &str) -> Result<u64, E> {
            Err(E::custom(format!("{} = {v:?}: {} (a whole number, not text)", self.key, self.rule)))
        }
        fn visit_bool<E: de::Error>(self, v: bool) -> Result<u64, E> {
            Err(self.out(v))
        }
    }
    d.deserialize_any(V { key, rule, max })
}

fn whole_u32<'de, D: Deserializer<'de>>(d: D, key: &'static str, rule: &'static str) -> Result<u32, D::Error> {
    // `whole` keeps to `u32::MAX`.
    whole(d, key, rule, u32::MAX.into()).map(|n| n as u32)
}

/// `protocol.cycles`.
pub fn cycles<'de, D: Deserializer<'de>>(d: D) -> Result<u32, D::Error> {
    whole_u32(d, "protocol.cycles", "must be in 1..=100000")
}

/// `protocol.cycles`, when given (a key of the sinusoidal protocol only).
pub fn cycles_some<'de, D: Deserializer<'de>>(d: D) -> Result<Option<u32>, D::Error> {
    cycles(d).map(Some)
}

/// `protocol.stimulated_cycles`, when given.
pub fn stimulated_some<'de, D: Deserializer<'de>>(d: D) -> Result<Option<crate::params::StimulatedCycles>, D::Error> {
    stimulated(d).map(Some)
}

/// `estimate.window`.
pub fn window<'de, D: Deserializer<'de>>(d: D) -> Result<u32, D::Error> {
    whole_u32(d, "estimate.window", "must be odd, >= 3 and > poly_order")
}

/// `estimate.poly_order`.
pub fn poly_order<'de, D: Deserializer<'de>>(d: D) -> Result<u32, D::Error> {
    whole_u32(d, "estimate.poly_order", "must be in 1..=8")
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
            super::whole_u32(d, "a cycle index of protocol.stimulated_cycles", "must be >= 0 and < protocol.cycles")
                .map(Index)
        }
    }
}
