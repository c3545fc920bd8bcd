//! Isovelocity ramps, MODEL.md §12: a tetanus from `t = 0`, then the MTU shortened (or
//! stretched) at a constant speed `v_r` for `T_r` seconds from `t_r`, force recorded.
//!
//! ```text
//! stimulation   pulses at t = j/f_stim for j/f_stim < stim_duration
//! MTU length    L(t) = L_start − v_r·clamp(t − t_r, 0, T_r)      (shortening-positive v_r)
//!               V_MTU(t) = v_r on [t_r, t_r + T_r), else 0
//! run           0 ≤ t ≤ duration
//! ```
//!
//! The length has corners at `t_r` and `t_r + T_r`: pieces are cut there, and on each
//! piece the velocity is the constant of that piece (so an integrator's stage at a
//! piece's end sees the piece's own velocity, not the next one's).

use serde::{Deserialize, Serialize};

use crate::activation::Train;
use crate::error::{ConfigError, check};
use crate::protocol::LengthInput;
use crate::real::Real;

/// Which protocol a config runs (`[protocol] kind`, MODEL.md §5 and §12).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ProtocolKind {
    /// The sinusoidal work loop of §5 (default).
    #[default]
    Sine,
    /// A tetanus with a constant-velocity release or stretch (§12).
    Isovelocity,
}

impl ProtocolKind {
    /// The config spelling.
    pub fn name(self) -> &'static str {
        match self {
            ProtocolKind::Sine => "sine",
            ProtocolKind::Isovelocity => "isovelocity",
        }
    }
}

/// The ramp keys of `[protocol]` with `kind = "isovelocity"` (MODEL.md §12), with their
/// defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct RampKeys {
    /// `ramp_velocity` `v_r`, `L0/s`, shortening-positive (negative stretches).
    /// Range: [−20, 20], not 0. Default 1.
    pub velocity: f64,
    /// `ramp_start` `t_r`, s. Range: > 0. Default 0.2.
    pub start: f64,
    /// `ramp_duration` `T_r`, s. Range: > 0, `t_r + T_r ≤ duration`, `|v_r·T_r| ≤ 0.3`.
    /// Default 0.05.
    pub duration: f64,
    /// `stim_duration`, s: pulses at `j/f_stim` for `j/f_stim < stim_duration`.
    /// Range: (0, duration]. Default 0.4.
    pub stim_duration: f64,
    /// `duration`, s: the run is `[0, duration]`. Range: (0, 10^5]. Default 0.6.
    pub run_duration: f64,
    /// `length_start` `L_start`, `L0` relative to the mean length; `None` is the
    /// default `v_r·T_r/2` (the ramp centred on the mean length). Range: [−1, 1].
    pub length_start: Option<f64>,
}

impl Default for RampKeys {
    fn default() -> Self {
        Self { velocity: 1.0, start: 0.2, duration: 0.05, stim_duration: 0.4, run_duration: 0.6, length_start: None }
    }
}

/// The default pulse frequency of a ramp's tetanus, Hz (MODEL.md §12: a fused tetanus).
pub const RAMP_STIM_FREQUENCY: f64 = 100.0;

impl RampKeys {
    /// `L_start`, `L0`: as given, or `v_r·T_r/2`.
    pub fn length_start(&self) -> f64 {
        self.length_start.unwrap_or(0.5 * self.velocity * self.duration)
    }

    /// The end of the ramp `t_r + T_r`, s.
    pub fn end(&self) -> f64 {
        self.start + self.duration
    }

    /// Check every value against its documented range (MODEL.md §12), and the pulses
    /// of `stim_frequency` against the run's limit.
    pub fn validate(&self, stim_frequency: f64) -> Result<(), ConfigError> {
        let v = self.velocity;
        check(
            "protocol.ramp_velocity",
            v,
            (-20.0..=20.0).contains(&v) && v != 0.0,
            "must be in [-20, 20] L0/s and not 0",
        )?;
        check(
            "protocol.duration",
            self.run_duration,
            self.run_duration > 0.0 && self.run_duration <= 1e5,
            "must be in (0, 100000] s",
        )?;
        check("protocol.ramp_start", self.start, self.start > 0.0, "must be > 0 s")?;
        check("protocol.ramp_duration", self.duration, self.duration > 0.0, "must be > 0 s")?;
        check(
            "protocol.ramp_duration",
            self.duration,
            self.end() <= self.run_duration,
            &format!("ramp_start + ramp_duration must be <= protocol.duration ({} s)", self.run_duration),
        )?;
        check(
            "protocol.ramp_duration",
            self.duration,
            (v * self.duration).abs() <= 0.3 + 1e-12,
            &format!("|ramp_velocity · ramp_duration| must be <= 0.3 L0 (ramp_velocity = {v})"),
        )?;
        check(
            "protocol.stim_duration",
            self.stim_duration,
            self.stim_duration > 0.0 && self.stim_duration <= self.run_duration,
            &format!("must be in (0, protocol.duration = {} s]", self.run_duration),
        )?;
        if let Some(l) = self.length_start {
            check("protocol.length_start", l, (-1.0..=1.0).contains(&l), "must be in [-1, 1] L0")?;
        }
        check("protocol.stim_frequency", stim_frequency, stim_frequency > 0.0, "must be > 0")?;
        check(
            "protocol.stim_frequency",
            stim_frequency,
            (self.stim_duration * stim_frequency).ceil() <= 1e7,
            "gives more than 10^7 pulses in the run",
        )
    }

    /// The ramp's length input.
    pub fn length(&self) -> Ramp {
        Ramp { velocity: self.velocity, start: self.start, duration: self.duration, length_start: self.length_start() }
    }

    /// The tetanus: one train from `t = 0` lasting `stim_duration`, pulses at
    /// `j/f_stim` for every `j ≥ 0` with `j/f_stim < stim_duration` (at least one).
    pub fn train(&self, stim_frequency: f64) -> Train {
        let mut pulses = vec![0.0];
        let mut j = 1u64;
        while (j as f64) / stim_frequency < self.stim_duration {
            pulses.push(j as f64 / stim_frequency);
            j += 1;
        }
        Train { onset: 0.0, duration: self.stim_duration, pulses }
    }
}

/// The ramp's MTU length: `L(t) = L_start − v_r·clamp(t − t_r, 0, T_r)` (MODEL.md §12).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ramp {
    /// `v_r`, `L0/s`, shortening-positive.
    pub velocity: f64,
    /// `t_r`, s.
    pub start: f64,
    /// `T_r`, s.
    pub duration: f64,
    /// `L_start`, `L0`.
    pub length_start: f64,
}

impl LengthInput for Ramp {
    fn length(&self, t_s: f64) -> f64 {
        self.length_start - self.velocity * (t_s - self.start).clamp(0.0, self.duration)
    }
    /// `v_r` on `[t_r, t_r + T_r)`, else 0.
    #[inline]
    fn velocity<T: Real>(&self, t_s: T) -> T {
        let t = t_s.value();
        T::cst(if t >= self.start && t < self.start + self.duration { self.velocity } else { 0.0 })
    }
    fn corners(&self) -> Vec<f64> {
        vec![self.start, self.start + self.duration]
    }
    /// The velocity of the part of the ramp a piece between corners lies in, judged at
    /// its middle.
    fn piece_velocity(&self, s: f64, e: f64) -> Option<f64> {
        Some(self.velocity(0.5 * (s + e)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ramp_is_centred_on_the_mean_length_and_has_its_velocity_between_the_corners() {
        let k = RampKeys::default();
        let r = k.length();
        assert_eq!(r.length(0.0), 0.025);
        assert_eq!(r.length(0.2), 0.025);
        assert!((r.length(0.25) + 0.025).abs() < 1e-15);
        assert!((r.length(0.6) + 0.025).abs() < 1e-15);
        assert!((r.length(0.225) - 0.0).abs() < 1e-15);
        assert_eq!(r.velocity(0.1999), 0.0);
        assert_eq!(r.velocity(0.2), 1.0);
        assert_eq!(r.velocity(0.2499), 1.0);
        assert_eq!(r.velocity(0.25), 0.0);
        assert_eq!(r.piece_velocity(0.2, 0.25), Some(1.0));
        assert_eq!(r.piece_velocity(0.0, 0.2), Some(0.0));
        assert_eq!(r.piece_velocity(0.25, 0.6), Some(0.0));
        // V = −dL/dt on the ramp.
        assert!((-(r.length(0.23) - r.length(0.22)) / 0.01 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn the_tetanus_has_its_pulses_before_stim_duration() {
        let k = RampKeys::default();
        let tr = k.train(100.0);
        assert_eq!(tr.pulses.len(), 40);
        assert_eq!(tr.pulses[0], 0.0);
        assert!((tr.pulses[39] - 0.39).abs() < 1e-15);
        let one = RampKeys { stim_duration: 1e-6, ..RampKeys::default() }.train(100.0);
        assert_eq!(one.pulses, vec![0.0]);
    }

    #[test]
    fn ramp_keys_are_range_checked() {
        let ok = RampKeys::default();
        assert!(ok.validate(100.0).is_ok());
        let bad = |k: RampKeys, key: &str| {
            let e = k.validate(100.0).unwrap_err().to_string();
            assert!(e.starts_with(key), "{e}");
        };
        bad(RampKeys { velocity: 0.0, ..ok.clone() }, "protocol.ramp_velocity");
        bad(RampKeys { velocity: 21.0, ..ok.clone() }, "protocol.ramp_velocity");
        bad(RampKeys { velocity: 10.0, ..ok.clone() }, "protocol.ramp_duration");
        bad(RampKeys { start: 0.0, ..ok.clone() }, "protocol.ramp_start");
        bad(RampKeys { start: 0.58, ..ok.clone() }, "protocol.ramp_duration");
        bad(RampKeys { stim_duration: 0.7, ..ok.clone() }, "protocol.stim_duration");
        bad(RampKeys { length_start: Some(2.0), ..ok.clone() }, "protocol.length_start");
        bad(RampKeys { run_duration: f64::NAN, ..ok.clone() }, "protocol.duration");
        assert!(RampKeys { velocity: -6.0, ..ok.clone() }.validate(100.0).is_ok());
        assert!(ok.validate(0.0).is_err());
    }
}
