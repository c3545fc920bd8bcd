//! `[protocol]`'s schema (MODEL.md §5, §12): the sinusoidal work loop or the isovelocity
//! ramp, each kind's keys refused with the other, written back with its own keys only,
//! and checked against their ranges.

use serde::{Deserialize, Serialize};

use crate::error::{ConfigError, check};
use crate::ramp::{ProtocolKind, RAMP_STIM_FREQUENCY, RampKeys};

/// Cycles that carry a stimulus train: a list of cycle indices or `"all"`.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum StimulatedCycles {
    List(Vec<u32>),
    Keyword(String),
}

impl Default for StimulatedCycles {
    fn default() -> Self {
        StimulatedCycles::List(vec![0])
    }
}

impl StimulatedCycles {
    /// The stimulated cycle indices for a run of `cycles` cycles, sorted.
    pub fn indices(&self, cycles: u32) -> Vec<u32> {
        match self {
            StimulatedCycles::List(v) => {
                let mut v = v.clone();
                v.sort_unstable();
                v
            }
            StimulatedCycles::Keyword(_) => (0..cycles).collect(),
        }
    }
}

/// The protocol (`[protocol]`): the sinusoidal work loop of MODEL.md §5, or with
/// `kind = "isovelocity"` the ramp of §12. Each kind refuses the other's keys; a config
/// written back holds only its own kind's keys.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "ProtocolToml", into = "ProtocolToml")]
pub struct Protocol {
    /// `"sine"` (default) or `"isovelocity"`.
    pub kind: ProtocolKind,
    /// Cycle frequency `f`, Hz. Range: > 0.
    pub frequency: f64,
    /// Peak-to-peak MTU length change `A`, `L0`. Range: ≥ 0 (0 is isometric).
    pub amplitude_pp: f64,
    /// Phase `φ`, % of the cycle: train onset relative to the start of shortening.
    /// Range: [−50, 50) (the train starts within the cycle it belongs to; 50 is the
    /// next cycle's −50).
    pub phase: f64,
    /// Duty `D`: fraction of the cycle the train lasts. Range: (0, 1].
    pub duty: f64,
    /// Pulse frequency within a train, Hz. Range: > 0. Default 22 Hz for the sinusoid,
    /// 100 Hz for a ramp (§12).
    pub stim_frequency: f64,
    /// Whole cycles simulated. Range: 1 ..= 100000.
    pub cycles: u32,
    /// Cycles carrying a train. Range: non-empty, distinct, each `< cycles`; or `"all"`.
    pub stimulated_cycles: StimulatedCycles,
    /// The ramp's keys (MODEL.md §12), used with `kind = "isovelocity"`.
    pub ramp: RampKeys,
}

impl Default for Protocol {
    fn default() -> Self {
        Self {
            kind: ProtocolKind::Sine,
            frequency: 1.25,
            amplitude_pp: 0.12,
            phase: 5.0,
            duty: 0.121,
            stim_frequency: 22.0,
            cycles: 2,
            stimulated_cycles: StimulatedCycles::default(),
            ramp: RampKeys::default(),
        }
    }
}

impl Protocol {
    /// The default isovelocity protocol (MODEL.md §12): a 100 Hz tetanus of 0.4 s with
    /// a 1 L0/s release of 50 ms from 0.2 s, run for 0.6 s.
    pub fn isovelocity() -> Self {
        Self { kind: ProtocolKind::Isovelocity, stim_frequency: RAMP_STIM_FREQUENCY, ..Self::default() }
    }

    /// Whether this is an isovelocity ramp (MODEL.md §12).
    pub fn is_ramp(&self) -> bool {
        self.kind == ProtocolKind::Isovelocity
    }

    /// Length of the run, s: `cycles/f` for the sinusoid, `duration` for a ramp.
    pub fn run_duration(&self) -> f64 {
        match self.kind {
            ProtocolKind::Sine => self.cycles as f64 / self.frequency,
            ProtocolKind::Isovelocity => self.ramp.run_duration,
        }
    }

    /// Stimulus pulses in the run (an upper bound for the sinusoid: every cycle
    /// counted as stimulated).
    pub fn max_pulses(&self) -> f64 {
        match self.kind {
            ProtocolKind::Sine => (self.duty / self.frequency * self.stim_frequency).ceil() * self.cycles as f64,
            ProtocolKind::Isovelocity => (self.ramp.stim_duration * self.stim_frequency).ceil(),
        }
    }
}

/// `[protocol]` as written: every key optional, so that each kind can refuse the
/// other's keys and a written config holds only its own.
#[derive(Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ProtocolToml {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    kind: Option<ProtocolKind>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    frequency: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    amplitude_pp: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    phase: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    duty: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    stim_frequency: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none", deserialize_with = "crate::whole::cycles_some")]
    cycles: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none", deserialize_with = "crate::whole::stimulated_some")]
    stimulated_cycles: Option<StimulatedCycles>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    ramp_velocity: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    ramp_start: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    ramp_duration: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    stim_duration: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    duration: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    length_start: Option<f64>,
}

impl TryFrom<ProtocolToml> for Protocol {
    type Error = String;
    fn try_from(t: ProtocolToml) -> Result<Self, String> {
        let kind = t.kind.unwrap_or_default();
        let sine_keys = [
            ("frequency", t.frequency.is_some()),
            ("amplitude_pp", t.amplitude_pp.is_some()),
            ("phase", t.phase.is_some()),
            ("duty", t.duty.is_some()),
            ("cycles", t.cycles.is_some()),
            ("stimulated_cycles", t.stimulated_cycles.is_some()),
        ];
        let ramp_keys = [
            ("ramp_velocity", t.ramp_velocity.is_some()),
            ("ramp_start", t.ramp_start.is_some()),
            ("ramp_duration", t.ramp_duration.is_some()),
            ("stim_duration", t.stim_duration.is_some()),
            ("duration", t.duration.is_some()),
            ("length_start", t.length_start.is_some()),
        ];
        let (foreign, other) = match kind {
            ProtocolKind::Sine => (ramp_keys, "kind = \"isovelocity\" (MODEL.md §12)"),
            ProtocolKind::Isovelocity => (sine_keys, "the sinusoidal protocol (kind = \"sine\", MODEL.md §5)"),
        };
        if let Some((key, _)) = foreign.iter().find(|(_, given)| *given) {
            return Err(format!("protocol.{key} is a key of {other}, refused with kind = \"{}\"", kind.name()));
        }
        let d = Protocol::default();
        let r = RampKeys::default();
        let default_stim = if kind == ProtocolKind::Isovelocity { RAMP_STIM_FREQUENCY } else { d.stim_frequency };
        Ok(Protocol {
            kind,
            frequency: t.frequency.unwrap_or(d.frequency),
            amplitude_pp: t.amplitude_pp.unwrap_or(d.amplitude_pp),
            phase: t.phase.unwrap_or(d.phase),
            duty: t.duty.unwrap_or(d.duty),
            stim_frequency: t.stim_frequency.unwrap_or(default_stim),
            cycles: t.cycles.unwrap_or(d.cycles),
            stimulated_cycles: t.stimulated_cycles.unwrap_or(d.stimulated_cycles),
            ramp: RampKeys {
                velocity: t.ramp_velocity.unwrap_or(r.velocity),
                start: t.ramp_start.unwrap_or(r.start),
                duration: t.ramp_duration.unwrap_or(r.duration),
                stim_duration: t.stim_duration.unwrap_or(r.stim_duration),
                run_duration: t.duration.unwrap_or(r.run_duration),
                length_start: t.length_start,
            },
        })
    }
}

impl From<Protocol> for ProtocolToml {
    fn from(p: Protocol) -> Self {
        match p.kind {
            ProtocolKind::Sine => ProtocolToml {
                frequency: Some(p.frequency),
                amplitude_pp: Some(p.amplitude_pp),
                phase: Some(p.phase),
                duty: Some(p.duty),
                stim_frequency: Some(p.stim_frequency),
                cycles: Some(p.cycles),
                stimulated_cycles: Some(p.stimulated_cycles),
                ..ProtocolToml::default()
            },
            ProtocolKind::Isovelocity => ProtocolToml {
                kind: Some(p.kind),
                stim_frequency: Some(p.stim_frequency),
                ramp_velocity: Some(p.ramp.velocity),
                ramp_start: Some(p.ramp.start),
                ramp_duration: Some(p.ramp.duration),
                stim_duration: Some(p.ramp.stim_duration),
                duration: Some(p.ramp.run_duration),
                length_start: p.ramp.length_start,
                ..ProtocolToml::default()
            },
        }
    }
}

impl Protocol {
    /// Check every value against its documented range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.is_ramp() {
            return self.ramp.validate(self.stim_frequency);
        }
        check("protocol.frequency", self.frequency, self.frequency > 0.0, "must be > 0")?;
        check("protocol.amplitude_pp", self.amplitude_pp, self.amplitude_pp >= 0.0, "must be >= 0")?;
        check("protocol.phase", self.phase, (-50.0..50.0).contains(&self.phase), "must be in [-50, 50) (% of cycle)")?;
        check("protocol.duty", self.duty, self.duty > 0.0 && self.duty <= 1.0, "must be in (0, 1]")?;
        check("protocol.stim_frequency", self.stim_frequency, self.stim_frequency > 0.0, "must be > 0")?;
        let c = self.cycles;
        check("protocol.cycles", c as f64, (1..=100_000).contains(&c), "must be in 1..=100000")?;
        let pulses_per_train = (self.duty / self.frequency * self.stim_frequency).ceil();
        check(
            "protocol.stim_frequency",
            self.stim_frequency,
            pulses_per_train * c as f64 <= 1e7,
            "gives more than 10^7 pulses in the run",
        )?;
        match &self.stimulated_cycles {
            StimulatedCycles::Keyword(k) if k == "all" => Ok(()),
            StimulatedCycles::Keyword(k) => Err(ConfigError::Invalid {
                key: "protocol.stimulated_cycles".into(),
                value: format!("{k:?}"),
                rule: "must be a list of cycle indices (0-based) or \"all\"".into(),
            }),
            StimulatedCycles::List(list) => {
                let bad = |v: String, rule: &str| ConfigError::Invalid {
                    key: "protocol.stimulated_cycles".into(),
                    value: v,
                    rule: rule.into(),
                };
                if list.is_empty() {
                    return Err(bad("[]".into(), "must name at least one cycle"));
                }
                if let Some(&i) = list.iter().find(|&&i| i >= c) {
                    return Err(bad(i.to_string(), &format!("cycle index must be < protocol.cycles ({c})")));
                }
                let mut sorted = list.clone();
                sorted.sort_unstable();
                if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
                    return Err(bad(w[0].to_string(), "cycle indices must be distinct"));
                }
                Ok(())
            }
        }
    }
}
