//! A measured trace as read from a file, and its conversion to the model's normalised
//! units (INTERFACE.md "Measured data").

use hillfit_model::activation::Train;
use hillfit_model::params::Muscle;

use crate::options::{DataOptions, ForceUnit, LengthUnit, Offset};

use crate::error::ReadError;
use crate::protocol::{Action, ProtocolStep};
use crate::pulses;

/// Samples of time, MTU length and force with the stimulus channel, in the file's units.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trace {
    /// File the trace came from (for messages).
    pub source: String,
    /// Time, s, strictly increasing.
    pub time_s: Vec<f64>,
    /// Length (position) in `length_unit`.
    pub length: Vec<f64>,
    /// Force in `force_unit`.
    pub force: Vec<f64>,
    /// Stimulus channel (empty when the file has none); each rising edge is a pulse.
    pub stim: Vec<bool>,
    /// Units the file states (`.ddf` channels, CSV header units such as `Force (mN)`),
    /// if any.
    pub length_unit: Option<LengthUnit>,
    pub force_unit: Option<ForceUnit>,
    /// The muscle's `L0` (mm) and `P0` (N) a file in normalised units states (hillfit's
    /// own `# hillfit synth` line), so that it can be converted to SI without a config.
    pub l0_mm: Option<f64>,
    pub p0_n: Option<f64>,
    /// The `.ddf` protocol array, if any.
    pub protocol: Vec<ProtocolStep>,
    /// How the file was read, for the caller to tell the user (e.g. "decimal commas
    /// read as decimal points"; INTERFACE.md "Additions (second round)"). Empty for a
    /// plain file.
    pub notes: Vec<String>,
    /// Trailing rows that are a `.ddf` file's end-of-record artefact (every channel
    /// exactly 0 V; INTERFACE.md "Measured data"), still in the samples: workloopR reads
    /// them, so `analyze`'s and `isometric`'s figures keep them; fits, estimates and
    /// plots leave them out ([`Trace::drop_artefact`]).
    pub artefact_rows: usize,
}

/// A trace in the model's units: `L0`, `P0`, s, with its pulses grouped into trains.
#[derive(Clone, Debug, PartialEq)]
pub struct Measured {
    pub time_s: Vec<f64>,
    /// `L_MTU`, `L0` (after gear ratio and offset).
    pub length_l0: Vec<f64>,
    /// Force, `P0` (after gear ratio and offset).
    pub force_p0: Vec<f64>,
    /// Pulse times (rising edges of the stimulus channel), s.
    pub pulses: Vec<f64>,
    /// Pulses grouped into trains (MODEL.md §8).
    pub trains: Vec<Train>,
}

/// A length unit a front end's option may give a CSV column that states none.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LengthFlag {
    Mm,
    M,
    /// µm, stored as mm.
    Um,
}

/// A force unit a front end's option may give a CSV column that states none.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ForceFlag {
    MN,
    N,
    /// Grams-force, stored as mN (× 9.80665).
    Gf,
}

impl LengthFlag {
    fn name(self) -> &'static str {
        match self {
            LengthFlag::Mm => "mm",
            LengthFlag::M => "m",
            LengthFlag::Um => "um",
        }
    }
}

impl ForceFlag {
    fn name(self) -> &'static str {
        match self {
            ForceFlag::MN => "mN",
            ForceFlag::N => "N",
            ForceFlag::Gf => "g",
        }
    }
}

/// The step of a quantised signal: `Some(q)` when every value lies on a grid of step
/// `q` (the smallest nonzero difference between neighbours, to 0.1 % of a step), the
/// signal spans at least 20 and at most 10⁷ steps, and neighbours differ by at least
/// three different numbers of steps (so that a straight ramp with holds is not taken for
/// one). A rig's or a spreadsheet's rounding; `None` for a smooth or a constant signal.
pub fn quantisation(values: &[f64]) -> Option<f64> {
    if values.len() < 100 {
        return None;
    }
    let diffs = values.windows(2).map(|w| (w[1] - w[0]).abs());
    let q = diffs.clone().filter(|d| *d > 0.0).fold(f64::INFINITY, f64::min);
    let (lo, hi) = values.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    let span = (hi - lo) / q;
    if !(q.is_finite() && (20.0..=1e7).contains(&span)) {
        return None;
    }
    let on_grid = |x: f64| (x / q - (x / q).round()).abs() < 1e-3;
    if !values.iter().all(|&v| on_grid(v - lo)) {
        return None;
    }
    let mut steps: Vec<u64> = diffs.map(|d| (d / q).round() as u64).collect();
    steps.sort_unstable();
    steps.dedup();
    (steps.len() >= 3).then_some(q)
}

impl Trace {
    /// Give the length and force columns their units for a command without a muscle
    /// config (`analyze`, a folder's analysis): the file's own (a `.ddf`'s channels, a
    /// CSV header's `Force (mN)`, a `# hillfit synth:` line), else the option's (`length`,
    /// `force`; µm and grams-force are converted to mm and mN). A column with neither is
    /// refused, as is an option that contradicts the file: a unit is never assumed.
    /// `options` names the two options in the front end's spelling for the message.
    ///
    /// # Errors
    ///
    /// A [`ReadError`] naming the file, the column and the option to give.
    pub fn resolve_units(
        &mut self,
        length: Option<LengthFlag>,
        force: Option<ForceFlag>,
        options: (&str, &str),
    ) -> Result<(), ReadError> {
        let (lo, fo) = options;
        match (self.length_unit, length) {
            (Some(u), Some(f))
                if !matches!((u, f), (LengthUnit::Mm, LengthFlag::Mm) | (LengthUnit::M, LengthFlag::M)) =>
            {
                return Err(ReadError::file(
                    &self.source,
                    format!(
                        "the file states its length in {}, {lo} says {}: leave the option out (it is for a column \
                         that states no unit)",
                        u.name(),
                        f.name()
                    ),
                ));
            }
            (Some(_), _) => {}
            (None, Some(f)) => {
                let (u, k) = match f {
                    LengthFlag::Mm => (LengthUnit::Mm, 1.0),
                    LengthFlag::M => (LengthUnit::M, 1.0),
                    LengthFlag::Um => (LengthUnit::Mm, 1e-3),
                };
                if k != 1.0 {
                    self.length.iter_mut().for_each(|x| *x *= k);
                }
                self.length_unit = Some(u);
            }
            (None, None) => {
                return Err(ReadError::file(
                    &self.source,
                    format!(
                        "the length column states no unit, and work in joules needs one: give it in the header \
                         (\"length (mm)\", \"length (um)\", \"length (m)\") or pass {lo} mm|m|um"
                    ),
                ));
            }
        }
        match (self.force_unit, force) {
            (Some(u), Some(f)) if !matches!((u, f), (ForceUnit::MN, ForceFlag::MN) | (ForceUnit::N, ForceFlag::N)) => {
                Err(ReadError::file(
                    &self.source,
                    format!(
                        "the file states its force in {}, {fo} says {}: leave the option out (it is for a column \
                         that states no unit)",
                        u.name(),
                        f.name()
                    ),
                ))
            }
            (Some(_), _) => Ok(()),
            (None, Some(f)) => {
                let (u, k) = match f {
                    ForceFlag::MN => (ForceUnit::MN, 1.0),
                    ForceFlag::N => (ForceUnit::N, 1.0),
                    ForceFlag::Gf => (ForceUnit::MN, crate::options::MN_PER_GRAM_FORCE),
                };
                if k != 1.0 {
                    self.force.iter_mut().for_each(|x| *x *= k);
                }
                self.force_unit = Some(u);
                Ok(())
            }
            (None, None) => Err(ReadError::file(
                &self.source,
                format!(
                    "the force column states no unit, and work in joules needs one: give it in the header \
                     (\"force (mN)\", \"force (N)\", \"force (g)\") or pass {fo} mN|N|g"
                ),
            )),
        }
    }

    /// workloopR's `invert_position`: every position sample × −1, for a rig whose length
    /// axis runs the other way. Nothing else changes (units, protocol, stimulus, and so
    /// the `.ddf` metadata taken before it, as workloopR keeps its attributes); inverting
    /// twice gives the trace back.
    pub fn invert_position(&mut self) {
        for x in &mut self.length {
            *x = -*x;
        }
    }

    /// The samples without the trailing artefact rows ([`Trace::artefact_rows`]), with a
    /// note saying so; returns how many rows were left out (0 for a file without them).
    pub fn drop_artefact(&mut self) -> usize {
        let k = self.artefact_rows.min(self.time_s.len().saturating_sub(1));
        self.artefact_rows = 0;
        if k == 0 {
            return 0;
        }
        let n = self.time_s.len() - k;
        let t = self.time_s[n];
        self.time_s.truncate(n);
        self.length.truncate(n);
        self.force.truncate(n);
        self.stim.truncate(n);
        self.notes.push(format!(
            "{}: the last row (t = {t} s, every channel 0 V) is the DMC software's end-of-record artefact, \
             not a sample: left out ({n} samples used)",
            self.source
        ));
        k
    }

    /// How many samples are real data: all but the trailing artefact rows.
    pub fn data_len(&self) -> usize {
        self.time_s.len() - self.artefact_rows.min(self.time_s.len().saturating_sub(1))
    }

    /// Pulse times: the times of the rising edges of the stimulus channel (a first
    /// sample that is already on counts as an edge).
    pub fn pulse_times(&self) -> Vec<f64> {
        let mut out = Vec::new();
        let mut prev = false;
        for (&s, &t) in self.stim.iter().zip(&self.time_s) {
            if s && !prev {
                out.push(t);
            }
            prev = s;
        }
        out
    }

    /// Cycle frequency of a sinusoidal length protocol, Hz, from the `.ddf` protocol.
    pub fn cycle_frequency(&self) -> Option<f64> {
        self.protocol.iter().find_map(|s| match s.action {
            Action::SineWave { frequency_hz, .. } if frequency_hz > 0.0 => Some(frequency_hz),
            _ => None,
        })
    }

    /// Train repetition frequency, Hz, from the `.ddf` protocol's first stimulus train.
    pub fn train_frequency(&self) -> Option<f64> {
        self.protocol.iter().find_map(|s| match s.action {
            Action::StimulusTrain { train_hz, pulses, .. } if train_hz > 0.0 && pulses > 0 => Some(train_hz),
            _ => None,
        })
    }

    /// Sampling interval, s, if the samples are uniformly spaced (to 1e-6 relative);
    /// `None` also for fewer than two samples: [`Trace::sample_interval`] tells the two
    /// apart.
    pub fn uniform_dt(&self) -> Option<f64> {
        self.sample_interval().ok()
    }

    /// Sampling interval, s, of uniformly spaced samples (to 1e-6 relative). Errors,
    /// naming the file: "too few samples (N)" for fewer than two, or "samples are not
    /// uniformly spaced" with the first interval that is off.
    pub fn sample_interval(&self) -> Result<f64, ReadError> {
        let n = self.time_s.len();
        if n < 2 {
            return Err(ReadError::file(
                &self.source,
                format!("too few samples ({n}): a sampling interval needs at least 2"),
            ));
        }
        let dt = (self.time_s[n - 1] - self.time_s[0]) / (n - 1) as f64;
        if !(dt.is_finite() && dt > 0.0) {
            return Err(ReadError::file(
                &self.source,
                format!(
                    "samples are not uniformly spaced: times from {} s to {} s",
                    self.time_s[0],
                    self.time_s[n - 1]
                ),
            ));
        }
        if !self.time_s.windows(2).any(|w| ((w[1] - w[0]) - dt).abs() > 1e-6 * dt || w[1].is_nan()) {
            return Ok(dt);
        }
        // Where the times jump: the interval farthest from the typical (median) one, which
        // a jump does not move as it moves the mean.
        let gaps: Vec<f64> = self.time_s.windows(2).map(|w| w[1] - w[0]).collect();
        let mut sorted = gaps.clone();
        sorted.sort_by(f64::total_cmp);
        let typical = sorted[sorted.len() / 2];
        let off = |g: f64| if g.is_nan() { f64::INFINITY } else { (g - typical).abs() };
        let i = (0..gaps.len()).fold(0, |best, k| if off(gaps[k]) > off(gaps[best]) { k } else { best });
        Err(ReadError::file(
            &self.source,
            format!(
                "samples are not uniformly spaced: the times jump between samples {} and {} (t = {} s to {} s, {} s \
                 apart; the typical interval is {typical} s)",
                i + 1,
                i + 2,
                self.time_s[i],
                self.time_s[i + 1],
                self.time_s[i + 1] - self.time_s[i]
            ),
        ))
    }

    /// Length in metres and force in newtons after the gear ratio (position ÷ ratio,
    /// force × ratio), for the work-loop analysis. Needs physical units.
    pub fn si(&self, gear_ratio: f64) -> Result<(Vec<f64>, Vec<f64>), ReadError> {
        let lu = match (self.length_unit, self.l0_mm) {
            (Some(LengthUnit::Mm), _) => 1e-3,
            (Some(LengthUnit::M), _) => 1.0,
            (Some(LengthUnit::L0), Some(l0)) => l0 * 1e-3,
            _ => {
                return Err(ReadError::file(
                    &self.source,
                    "length in L0 without the muscle's L0: work in joules needs length in mm or m (or a file \
                     that states L0 in mm, as hillfit synth's do)",
                ));
            }
        };
        let fu = match (self.force_unit, self.p0_n) {
            (Some(ForceUnit::MN), _) => 1e-3,
            (Some(ForceUnit::N), _) => 1.0,
            (Some(ForceUnit::P0), Some(p0)) => p0,
            _ => {
                return Err(ReadError::file(
                    &self.source,
                    "force in P0 without the muscle's P0: work in joules needs force in mN or N (or a file \
                     that states P0 in N, as hillfit synth's do)",
                ));
            }
        };
        let length: Vec<f64> = self.length.iter().map(|x| x * lu / gear_ratio).collect();
        let force: Vec<f64> = self.force.iter().map(|f| f * fu * gear_ratio).collect();
        self.check_finite("length", &length, &format!("× {lu} ÷ gear ratio {gear_ratio}"))?;
        self.check_finite("force", &force, &format!("× {fu} × gear ratio {gear_ratio}"))?;
        Ok((length, force))
    }

    /// An error naming the file and the first sample of `values` that is not finite.
    fn check_finite(&self, what: &str, values: &[f64], how: &str) -> Result<(), ReadError> {
        match values.iter().position(|v| !v.is_finite()) {
            None => Ok(()),
            Some(i) => Err(ReadError::file(
                &self.source,
                format!(
                    "{what} of sample {} (t = {} s) is not a finite number after conversion ({} {how} gives {})",
                    i + 1,
                    self.time_s.get(i).copied().unwrap_or(f64::NAN),
                    if what == "length" { self.length.get(i) } else { self.force.get(i) }.copied().unwrap_or(f64::NAN),
                    values[i]
                ),
            )),
        }
    }

    /// Convert to the model's units with `[data]` options and the muscle's `p0` (N) and
    /// `l0` (mm). Every converted value must be finite: an error names the file and the
    /// first sample that is not (INTERFACE.md "Measured data"). Units given
    /// in `opts` override the file's (a `.ddf`'s channels, a CSV header's `Force (mN)`;
    /// INTERFACE.md "Additions (second round)"); without either, columns are taken as
    /// already normalised. Offsets are in the column's units as recorded (before the
    /// gear ratio), or the keywords `"baseline"` and `"mean"`.
    pub fn normalise(&self, opts: &DataOptions, muscle: &Muscle, gate_width_s: f64) -> Result<Measured, ReadError> {
        let gear = opts.gear();
        let lu = opts.length_unit.or(self.length_unit).unwrap_or(LengthUnit::L0);
        let fu = opts.force_unit.or(self.force_unit).unwrap_or(ForceUnit::P0);
        let l_scale = match lu {
            LengthUnit::L0 => 1.0,
            LengthUnit::Mm => 1.0 / muscle.l0,
            LengthUnit::M => 1e3 / muscle.l0,
        } / gear;
        let f_scale = match fu {
            ForceUnit::P0 => 1.0,
            ForceUnit::N => 1.0 / muscle.p0,
            ForceUnit::MN => 1e-3 / muscle.p0,
        } * gear;
        let pulses = self.pulse_times();
        let l_off = match &opts.length_offset {
            Offset::Value(v) => *v,
            Offset::Keyword(_) => self.length.iter().sum::<f64>() / self.length.len().max(1) as f64,
        };
        let f_off = match &opts.force_offset {
            Offset::Value(v) => *v,
            Offset::Keyword(_) => {
                let first = *pulses.first().ok_or_else(|| {
                    ReadError::file(
                        &self.source,
                        "force_offset = \"baseline\" needs a stimulus pulse to end the baseline",
                    )
                })?;
                let before: Vec<f64> =
                    self.time_s.iter().zip(&self.force).filter(|(t, _)| **t < first).map(|(_, f)| *f).collect();
                if before.is_empty() {
                    return Err(ReadError::file(
                        &self.source,
                        "no samples before the first pulse for the force baseline",
                    ));
                }
                before.iter().sum::<f64>() / before.len() as f64
            }
        };
        let gap = opts.train_gap;
        let trains =
            pulses::group_trains(&pulses, gap, if gap.is_some() { None } else { self.train_frequency() }, gate_width_s);
        let length_l0: Vec<f64> = self.length.iter().map(|x| (x - l_off) * l_scale).collect();
        let force_p0: Vec<f64> = self.force.iter().map(|f| (f - f_off) * f_scale).collect();
        self.check_finite("length", &length_l0, &format!("− offset {l_off}, × {l_scale}"))?;
        self.check_finite("force", &force_p0, &format!("− offset {f_off}, × {f_scale}"))?;
        if let Some(i) = self.time_s.iter().position(|t| !t.is_finite()) {
            return Err(ReadError::file(&self.source, format!("time of sample {} is not a finite number", i + 1)));
        }
        Ok(Measured { time_s: self.time_s.clone(), length_l0, force_p0, pulses, trains })
    }
}

#[cfg(test)]
mod quantisation_tests {
    use super::quantisation;

    #[test]
    fn a_rounded_sinusoid_is_quantised_and_smooth_or_linear_signals_are_not() {
        let sine: Vec<f64> = (0..2000).map(|i| 0.438 * (i as f64 * 0.004).sin()).collect();
        let rounded: Vec<f64> = sine.iter().map(|x| (x / 1e-5).round() * 1e-5).collect();
        let q = quantisation(&rounded).unwrap();
        assert!((q - 1e-5).abs() < 1e-12, "{q}");
        assert_eq!(quantisation(&sine), None);
        let ramp: Vec<f64> = (0..2000).map(|i| if i < 500 { 0.0 } else { (i - 500) as f64 * 0.001 }).collect();
        assert_eq!(quantisation(&ramp), None);
        assert_eq!(quantisation(&[1.0; 500]), None);
    }
}
