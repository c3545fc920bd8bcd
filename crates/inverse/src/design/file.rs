//! DESIGN.toml's candidates (its schema is `hillfit_config::design`) (work loops of the grid and isometric trials)
//! and the checked plan.

pub use hillfit_config::design::*;
use hillfit_model::params::{Protocol, RampKeys};
use hillfit_study::Axis;
use serde::Serialize;

use super::error::{Criterion, DesignError, MAX_CANDIDATES, bad};
use crate::fit::{ModelParams, Param};

/// What a candidate trial is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    WorkLoop,
    Twitch,
    Tetanus,
    /// An isometric train of this many pulses at the base stimulus frequency
    /// (`"train:N"` in `design.isometric`).
    Train(u32),
    /// An isovelocity ramp at this speed (`[design.isovelocity]`, MODEL.md §12).
    Ramp(Speed),
}

/// A ramp's speed, `L0/s`, compared by its bits (so that [`Kind`] is `Eq`).
#[derive(Clone, Copy, Debug)]
pub struct Speed(pub f64);

impl PartialEq for Speed {
    fn eq(&self, other: &Self) -> bool {
        self.0.to_bits() == other.0.to_bits()
    }
}

impl Eq for Speed {}

impl Serialize for Speed {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_f64(self.0)
    }
}

/// Most pulses of a `"train:N"` candidate.
pub const MAX_TRAIN: u32 = 1000;

impl Kind {
    /// The name in tables and in `design.isometric`: `work_loop`, `twitch`, `tetanus`,
    /// `train:4`.
    pub fn name(self) -> String {
        match self {
            Kind::WorkLoop => "work_loop".into(),
            Kind::Twitch => "twitch".into(),
            Kind::Tetanus => "tetanus".into(),
            Kind::Train(n) => format!("train:{n}"),
            Kind::Ramp(v) => format!("ramp:{}", short(v.0)),
        }
    }

    /// [`Kind::name`] as a file name may carry it (`train4`).
    pub fn file_name(self) -> String {
        self.name().replace(':', "")
    }

    /// Whether the trial is isometric.
    pub fn is_isometric(self) -> bool {
        matches!(self, Kind::Twitch | Kind::Tetanus | Kind::Train(_))
    }

    /// A `design.isometric` entry: `"twitch"`, `"tetanus"` or `"train:N"` with N in
    /// 1..=[`MAX_TRAIN`].
    ///
    /// # Errors
    ///
    /// An [`IsometricEntry`] naming the entry (and whether its pulse count is at fault).
    pub fn parse_isometric(s: &str) -> Result<Kind, IsometricEntry> {
        match s {
            "twitch" => Ok(Kind::Twitch),
            "tetanus" => Ok(Kind::Tetanus),
            _ => match s.strip_prefix("train:").map(|n| n.trim().parse::<u32>()) {
                Some(Ok(n)) if (1..=MAX_TRAIN).contains(&n) => Ok(Kind::Train(n)),
                Some(_) => Err(IsometricEntry { entry: s.to_owned(), pulse_count: true }),
                None => Err(IsometricEntry { entry: s.to_owned(), pulse_count: false }),
            },
        }
    }
}

/// A `design.isometric` entry that is not `"twitch"`, `"tetanus"` or `"train:N"`.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "{entry:?}: {}must be \"twitch\", \"tetanus\" or \"train:N\" with N in 1..={MAX_TRAIN}",
    if *pulse_count { "the pulse count " } else { "" }
)]
pub struct IsometricEntry {
    /// The entry as written.
    pub entry: String,
    /// Whether it is a `train:` entry whose count is not a whole number in range.
    pub pulse_count: bool,
}

/// One candidate trial. Isometric trials carry the base frequency (for tables) and
/// `NaN` duty and phase.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Candidate {
    pub kind: Kind,
    pub frequency: f64,
    pub duty: f64,
    pub phase: f64,
    pub stim_frequency: f64,
}

impl Candidate {
    /// A short label: `loop f=1.25 D=0.121 phi=5 fs=22`, `twitch`, `tetanus`, `train:4`.
    pub fn label(&self) -> String {
        match self.kind {
            Kind::WorkLoop => {
                let (f, d, p, s) =
                    (short(self.frequency), short(self.duty), short(self.phase), short(self.stim_frequency));
                format!("loop f={f} D={d} phi={p} fs={s}")
            }
            k => k.name(),
        }
    }
}

/// A grid value for labels: rounded to 9 decimals so that `0.44999999999999996` reads
/// `0.45` (the CSV files keep the exact values).
pub(crate) fn short(v: f64) -> f64 {
    (v * 1e9).round() / 1e9
}

/// Delay of the isometric trials' first pulse after the start of the record, s.
pub const ISO_ONSET: f64 = 0.02;

/// A checked design file: everything the evaluation needs.
#[derive(Debug, Clone)]
pub struct DesignPlan {
    pub prior: ModelParams,
    pub protocol: Protocol,
    pub free: Vec<Param>,
    pub sigma: f64,
    pub sample_rate: f64,
    pub n_trials: usize,
    pub criterion: Criterion,
    /// The isometric candidates in `design.isometric`'s order (each once).
    pub isometric: Vec<Kind>,
    pub tetanus_duration: f64,
    pub frequency: Axis,
    pub duty: Axis,
    pub phase: Axis,
    pub stim_frequency: Axis,
    pub baseline: Vec<Candidate>,
    /// The ramp candidates' speeds in listed order, `L0/s`, and their shared keys and
    /// pulse frequency (MODEL.md §12).
    pub speeds: Vec<f64>,
    pub ramp: RampKeys,
    pub ramp_stim_frequency: f64,
}

/// `design.free` as parameters, each once, with the prior inside its bounds.
pub(crate) fn free_of(d: &DesignTable, prior: &ModelParams) -> Result<Vec<Param>, DesignError> {
    if d.free.is_empty() {
        return Err(bad("design.free is empty"));
    }
    let mut free = Vec::new();
    for n in &d.free {
        let q = Param::parse(n).map_err(|e| bad(format!("design.free: {e}")))?;
        if free.contains(&q) {
            return Err(bad(format!("design.free: {n:?} appears twice")));
        }
        free.push(q);
    }
    let mut unused = hillfit_model::registry::unused_free(prior, &free);
    if free.contains(&Param::P0) {
        unused.push((Param::P0, "a force scale only, and a design's force is in units of P0 (MODEL.md §9.5)"));
    }
    if !unused.is_empty() {
        return Err(DesignError::NoInformation(hillfit_model::registry::unused_message(&unused)));
    }
    for &q in &free {
        let v = q.get(prior);
        let (lo, hi) = q.bounds();
        if !(v >= lo && v <= hi) {
            return Err(bad(format!("design.free: the prior {} = {v} is outside its bounds [{lo}, {hi}]", q.name())));
        }
    }
    Ok(free)
}

/// Candidates of the grid (work loops × stimulus frequencies, plus the isometric
/// trials), at most [`MAX_CANDIDATES`].
pub(crate) fn candidate_count(g: &GridTable, stim: &Axis, isometric: usize) -> Result<u128, DesignError> {
    // `isometric` counts every candidate beyond the grid (isometric trials and ramps).
    let count = g.frequency.len() as u128 * g.duty.len() as u128 * g.phase.len() as u128 * stim.len() as u128
        + isometric as u128;
    if count > MAX_CANDIDATES as u128 {
        return Err(bad(format!(
            "design.grid has {count} candidates ({} frequencies × {} duties × {} phases × {} stimulus \
             frequencies, plus isometric trials), more than the limit of {MAX_CANDIDATES}",
            g.frequency.len(),
            g.duty.len(),
            g.phase.len(),
            stim.len()
        )));
    }
    Ok(count)
}

/// `design.isometric`: the isometric candidates, in listed order, each once.
pub(crate) fn isometric_of(d: &DesignTable) -> Result<Vec<Kind>, DesignError> {
    let mut out = Vec::new();
    for s in &d.isometric {
        let k = Kind::parse_isometric(s).map_err(|e| bad(format!("design.isometric: {e}")))?;
        if out.contains(&k) {
            return Err(bad(format!("design.isometric: {s:?} appears twice")));
        }
        out.push(k);
    }
    Ok(out)
}

/// `[design]`'s noise, rate and duration ranges; the criterion.
pub(crate) fn check_table(d: &DesignTable) -> Result<Criterion, DesignError> {
    if !(d.sigma > 0.0 && d.sigma.is_finite() && d.sigma <= 10.0) {
        return Err(bad(format!("design.sigma = {}: must be in (0, 10] (force noise SD, P0)", d.sigma)));
    }
    if !(d.sample_rate > 0.0 && d.sample_rate <= 1e6) {
        return Err(bad(format!("design.sample_rate = {}: must be in (0, 1e6] Hz", d.sample_rate)));
    }
    if !(d.tetanus_duration > 0.0 && d.tetanus_duration <= 10.0) {
        return Err(bad(format!("design.tetanus_duration = {}: must be in (0, 10] s", d.tetanus_duration)));
    }
    match d.criterion.as_str() {
        "D" | "d" => Ok(Criterion::D),
        "A" | "a" => Ok(Criterion::A),
        other => Err(bad(format!("design.criterion = {other:?}: must be \"D\" or \"A\""))),
    }
}

pub(crate) fn axis(a: &Axis, key: &str) -> Result<(), DesignError> {
    a.check().map_err(|e| bad(format!("design.grid.{key}: {e}")))
}
