//! Experiment design (MODEL.md §10, INTERFACE.md `hillfit design`): which trials pin
//! the free parameters best. Each candidate trial (a sinusoidal work loop of the
//! `[design.grid]`, an isometric twitch, tetanus or train of N pulses) gives a Fisher
//! information `I = JᵀJ/σ²` in log-parameter space from the sensitivities of
//! [`crate::sensitivity`] at the prior values; a design adds its trials' `I`.
//! Selection is greedy without replacement, then best-improvement exchange; criterion
//! D (maximise `log det I`) or A (minimise `tr I⁻¹`, the sum of relative variances).
//! While `I` is singular the greedy step maximises its rank first, then
//! `log det(I + 1e-9·tr(I)/p·𝟙)`; ties go to the earlier candidate in grid order.

use hillfit_model::activation::Train;
use hillfit_model::ode::Drive;
use hillfit_model::params::Protocol;
use hillfit_model::protocol::{self, LengthInput, SampledLength, Sinusoid};
use hillfit_study::Axis;
use nalgebra::DMatrix;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::fit::{self, FitOptions, Loss, ModelParams, Param, Trial};
use crate::sensitivity::{self, SensError, SensOptions};

/// A design that cannot be set up or evaluated.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DesignError {
    /// A bad DESIGN.toml: the message names the key.
    #[error("{0}")]
    Input(String),
    /// A candidate whose sensitivities could not be computed.
    #[error("candidate {candidate}: {source}")]
    Sensitivity { candidate: String, source: SensError },
    /// A replicate fit of `--verify` that could not be set up.
    #[error("verify: {0}")]
    Verify(String),
    /// The caller asked the evaluation to stop (its `cancelled` hook said so).
    #[error("cancelled")]
    Cancelled,
    /// Free parameters that change no candidate's force: the message names them and why.
    #[error("design.free: {0}")]
    NoInformation(String),
    /// A trial with fewer force samples than free parameters: its information has a rank
    /// below their number, so no SE would be defined.
    #[error(
        "design.sample_rate = {rate}: the {span} s record of {candidate} has {samples} sample(s), fewer than \
         the {free} free parameters, so no SE could be defined (a sample rate of at least {need} Hz gives {free})"
    )]
    TooFewSamples { candidate: String, span: f64, rate: f64, samples: usize, free: usize, need: f64 },
}

fn bad(msg: impl Into<String>) -> DesignError {
    DesignError::Input(msg.into())
}

/// Most candidates (grid conditions plus isometric trials): each costs ~16 tight solves.
pub const MAX_CANDIDATES: u64 = 100_000;
/// Most trials in a design.
pub const MAX_TRIALS: usize = 1000;

/// `design.n_trials` as read: a whole number, its range checked against the candidates.
fn whole_n_trials<'de, D: serde::Deserializer<'de>>(d: D) -> Result<i64, D::Error> {
    let rule = "must be in 1..=1000 (at most the number of candidates)";
    hillfit_model::whole::whole(d, "design.n_trials", rule, MAX_TRIALS as u64).map(|n| n as i64)
}
/// Most force samples of one trial (`sample_rate` × record length).
pub const MAX_SAMPLES: f64 = 1e7;
/// Most baseline trials.
pub const MAX_BASELINE: usize = 1000;

/// The selection criterion.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Criterion {
    /// Maximise `log det I`.
    D,
    /// Minimise `tr I⁻¹` (the sum of the relative variances).
    A,
}

// ---------------------------------------------------------------------------------------
// Linear algebra on small symmetric matrices.

fn to_dmatrix(a: &[Vec<f64>]) -> DMatrix<f64> {
    let n = a.len();
    DMatrix::from_fn(n, n, |i, j| a[i][j])
}

fn from_dmatrix(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows()).map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect()).collect()
}

/// Inverse of a symmetric positive definite matrix by Cholesky; `None` if it is not
/// (numerically) positive definite.
pub fn inverse(a: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
    let m = to_dmatrix(a);
    let inv = m.cholesky()?.inverse();
    inv.iter().all(|v| v.is_finite()).then(|| from_dmatrix(&inv))
}

/// A design's figure of merit: higher rank first, then the higher `value`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Score {
    pub rank: usize,
    /// D: `log det(I + ε𝟙)`; A: `−tr (I + ε𝟙)⁻¹`, with `ε = 1e-9·tr(I)/p`.
    pub value: f64,
}

impl Score {
    /// Whether `self` beats `other` by more than `margin` (relative) in value.
    fn beats(&self, other: &Score, margin: f64) -> bool {
        self.rank > other.rank
            || (self.rank == other.rank && self.value > other.value + margin * (1.0 + other.value.abs()))
    }
}

/// Rank of a symmetric positive semidefinite matrix (eigenvalues above 1e-10 of the
/// largest).
pub fn rank(m: &DMatrix<f64>) -> usize {
    let eig = m.clone().symmetric_eigenvalues();
    let max = eig.iter().fold(0.0f64, |a, &b| a.max(b));
    if !(max > 0.0 && max.is_finite()) {
        return 0;
    }
    eig.iter().filter(|&&e| e > 1e-10 * max).count()
}

/// The score of information matrix `m` under `crit`.
pub fn score(m: &DMatrix<f64>, crit: Criterion) -> Score {
    let p = m.nrows();
    let tr = m.trace();
    if !(tr > 0.0 && tr.is_finite()) {
        return Score { rank: 0, value: f64::NEG_INFINITY };
    }
    let reg = m + DMatrix::identity(p, p) * (1e-9 * tr / p as f64);
    let value = match reg.cholesky() {
        Some(c) => match crit {
            Criterion::D => 2.0 * c.l().diagonal().iter().map(|d| d.ln()).sum::<f64>(),
            Criterion::A => -c.inverse().trace(),
        },
        None => f64::NEG_INFINITY,
    };
    Score { rank: rank(m), value }
}

/// The result of [`select`].
#[derive(Clone, Debug, PartialEq)]
pub struct Selection {
    /// The chosen candidates in order of choice (an exchanged-in trial takes the place of
    /// the one it replaced).
    pub chosen: Vec<usize>,
    /// The greedy choice before exchange.
    pub greedy: Vec<usize>,
    /// Exchanges made.
    pub swaps: usize,
    pub score: Score,
}

fn sum_of(infos: &[DMatrix<f64>], set: &[usize], p: usize) -> DMatrix<f64> {
    set.iter().fold(DMatrix::zeros(p, p), |acc, &i| acc + &infos[i])
}

/// Choose `n` of the candidates' information matrices `infos`: greedy without
/// replacement, then best-improvement exchange while the score rises. Deterministic:
/// ties go to the earlier candidate (and, in exchange, to the earlier position).
pub fn select(infos: &[DMatrix<f64>], n: usize, crit: Criterion) -> Result<Selection, DesignError> {
    if n == 0 || n > infos.len() {
        return Err(bad(format!("n_trials = {n}: must be in 1..={} (the number of candidates)", infos.len())));
    }
    let p = infos[0].nrows();
    let mut chosen: Vec<usize> = Vec::with_capacity(n);
    let mut taken = vec![false; infos.len()];
    let mut current = DMatrix::zeros(p, p);
    for _ in 0..n {
        let scores: Vec<Score> = infos
            .par_iter()
            .enumerate()
            .map(
                |(i, m)| {
                    if taken[i] { Score { rank: 0, value: f64::NEG_INFINITY } } else { score(&(&current + m), crit) }
                },
            )
            .collect();
        let mut best: Option<(usize, Score)> = None;
        for (i, s) in scores.iter().enumerate() {
            if taken[i] {
                continue;
            }
            if best.is_none_or(|(_, b)| s.beats(&b, 0.0)) {
                best = Some((i, *s));
            }
        }
        let Some((i, _)) = best else { break };
        taken[i] = true;
        chosen.push(i);
        current += &infos[i];
    }
    let greedy = chosen.clone();
    let mut now = score(&current, crit);
    let mut swaps = 0;
    // Best-improvement exchange; each swap raises the score strictly, so this ends.
    while swaps < 10_000 {
        let trials: Vec<Option<(usize, usize, Score)>> = (0..chosen.len())
            .into_par_iter()
            .map(|pos| {
                let without = &current - &infos[chosen[pos]];
                let mut best: Option<(usize, usize, Score)> = None;
                for (c, m) in infos.iter().enumerate() {
                    if taken[c] {
                        continue;
                    }
                    let s = score(&(&without + m), crit);
                    if best.is_none_or(|(_, _, b)| s.beats(&b, 0.0)) {
                        best = Some((pos, c, s));
                    }
                }
                best
            })
            .collect();
        let mut best: Option<(usize, usize, Score)> = None;
        for t in trials.into_iter().flatten() {
            if best.is_none_or(|(_, _, b)| t.2.beats(&b, 0.0)) {
                best = Some(t);
            }
        }
        match best {
            Some((pos, c, s)) if s.beats(&now, 1e-10) => {
                taken[chosen[pos]] = false;
                taken[c] = true;
                chosen[pos] = c;
                current = sum_of(infos, &chosen, p);
                now = score(&current, crit);
                swaps += 1;
            }
            _ => break,
        }
    }
    Ok(Selection { chosen, greedy, swaps, score: now })
}

// ---------------------------------------------------------------------------------------
// DESIGN.toml

hillfit_model::config_sections! {
    /// DESIGN.toml: the prior's config sections (with the passive element of MODEL.md
    /// §9.2 when `[passive]` is present; no `[output]`: a design's traces are sampled at
    /// `sample_rate`) and `[design]`.
    pub struct DesignFile
    sections [muscle, activation, protocol, energetics, passive, solver]
    {
        pub design: DesignTable,
    }
}

fn default_criterion() -> String {
    "D".into()
}
fn default_tetanus() -> f64 {
    0.5
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignTable {
    pub free: Vec<String>,
    /// Force noise SD, `P0`.
    pub sigma: f64,
    /// Samples per second.
    pub sample_rate: f64,
    #[serde(deserialize_with = "whole_n_trials")]
    pub n_trials: i64,
    #[serde(default = "default_criterion")]
    pub criterion: String,
    #[serde(default)]
    pub isometric: Vec<String>,
    #[serde(default = "default_tetanus")]
    pub tetanus_duration: f64,
    pub grid: GridTable,
    #[serde(default)]
    pub baseline: Vec<BaselineTable>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridTable {
    pub frequency: Axis,
    pub duty: Axis,
    pub phase: Axis,
    pub stim_frequency: Option<Axis>,
}

/// A baseline trial: a work loop (`frequency`, `duty`, `phase`, optional
/// `stim_frequency`) or an isometric trial (`isometric = "twitch"`, `"tetanus"`,
/// `"train:N"`, as the candidates).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaselineTable {
    pub frequency: Option<f64>,
    pub duty: Option<f64>,
    pub phase: Option<f64>,
    pub stim_frequency: Option<f64>,
    pub isometric: Option<String>,
}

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
        }
    }

    /// [`Kind::name`] as a file name may carry it (`train4`).
    pub fn file_name(self) -> String {
        self.name().replace(':', "")
    }

    /// Whether the trial is isometric.
    pub fn is_isometric(self) -> bool {
        self != Kind::WorkLoop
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
fn short(v: f64) -> f64 {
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
}

/// `design.free` as parameters, each once, with the prior inside its bounds.
fn free_of(d: &DesignTable, prior: &ModelParams) -> Result<Vec<Param>, DesignError> {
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
fn candidate_count(g: &GridTable, stim: &Axis, isometric: usize) -> Result<u128, DesignError> {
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
fn isometric_of(d: &DesignTable) -> Result<Vec<Kind>, DesignError> {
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

impl DesignTable {
    /// The noise, rate and duration ranges; the criterion.
    fn check(&self) -> Result<Criterion, DesignError> {
        let d = self;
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
}

fn axis(a: &Axis, key: &str) -> Result<(), DesignError> {
    a.check(key).map_err(|e| bad(e.to_string().replacen("sweep.", "design.grid.", 1)))
}

impl DesignPlan {
    /// Parse and check a DESIGN.toml text; every count is range-checked before anything
    /// is allocated. Messages name the key (the caller adds the file).
    ///
    /// ```
    /// use hillfit_inverse::design::DesignPlan;
    ///
    /// let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/design_dogfish.toml");
    /// let plan = DesignPlan::parse(&std::fs::read_to_string(path).unwrap())?;
    /// assert_eq!(plan.free.len(), 4); // tau1, tau2, k, n
    /// assert!(plan.n_candidates() > 100);
    /// # Ok::<(), hillfit_inverse::design::DesignError>(())
    /// ```
    ///
    /// # Errors
    ///
    /// A [`DesignError`] naming the key: text that is not TOML or has an unknown key, a
    /// value of the prior outside its range, a free parameter the prior makes inert, a
    /// count or grid out of range, a candidate with too few samples for its free
    /// parameters.
    pub fn parse(text: &str) -> Result<DesignPlan, DesignError> {
        let f: DesignFile = hillfit_data::toml_file::parse(text).map_err(|e| bad(e.message))?;
        let cfg = |e: hillfit_model::ConfigError| bad(e.to_string());
        f.muscle.validate().map_err(cfg)?;
        f.activation.validate().map_err(cfg)?;
        f.protocol.validate().map_err(cfg)?;
        f.solver.validate().map_err(cfg)?;
        if let Some(p) = &f.passive {
            p.validate().map_err(cfg)?;
        }
        let d = &f.design;
        let prior = ModelParams {
            muscle: f.muscle.clone(),
            activation: f.activation.clone(),
            energetics: f.energetics.clone(),
            solver: f.solver.clone(),
            passive: f.passive.clone(),
        };
        let free = free_of(d, &prior)?;
        let criterion = d.check()?;
        let isometric = isometric_of(d)?;
        let g = &d.grid;
        axis(&g.frequency, "frequency")?;
        axis(&g.duty, "duty")?;
        axis(&g.phase, "phase")?;
        let stim = g.stim_frequency.clone().unwrap_or(Axis::List(vec![f.protocol.stim_frequency]));
        axis(&stim, "stim_frequency")?;
        let count = candidate_count(g, &stim, isometric.len())?;
        if !(1..=MAX_TRIALS as i64).contains(&d.n_trials) || d.n_trials as u128 > count {
            return Err(bad(format!(
                "design.n_trials = {}: must be in 1..={} (at most the {count} candidates and {MAX_TRIALS})",
                d.n_trials,
                count.min(MAX_TRIALS as u128)
            )));
        }
        if d.baseline.len() > MAX_BASELINE {
            return Err(bad(format!("design.baseline: {} trials, more than {MAX_BASELINE}", d.baseline.len())));
        }
        let mut plan = DesignPlan {
            prior,
            protocol: f.protocol.clone(),
            free,
            sigma: d.sigma,
            sample_rate: d.sample_rate,
            n_trials: d.n_trials as usize,
            criterion,
            isometric,
            tetanus_duration: d.tetanus_duration,
            frequency: g.frequency.clone(),
            duty: g.duty.clone(),
            phase: g.phase.clone(),
            stim_frequency: stim,
            baseline: Vec::new(),
        };
        plan.baseline = d
            .baseline
            .iter()
            .enumerate()
            .map(|(i, b)| {
                let at = |e: String| bad(format!("design.baseline {}: {e}", i + 1));
                match (&b.isometric, b.frequency, b.duty, b.phase) {
                    (None, Some(frequency), Some(duty), Some(phase)) => Ok(Candidate {
                        kind: Kind::WorkLoop,
                        frequency,
                        duty,
                        phase,
                        stim_frequency: b.stim_frequency.unwrap_or(f.protocol.stim_frequency),
                    }),
                    (Some(s), None, None, None) if b.stim_frequency.is_none() => {
                        Ok(plan
                            .isometric_candidate(Kind::parse_isometric(s).map_err(|e| at(format!("isometric: {e}")))?))
                    }
                    (Some(_), ..) => Err(at(
                        "isometric takes no frequency, duty, phase or stim_frequency (it runs at the base protocol's)"
                            .into(),
                    )),
                    _ => Err(at(
                        "a work loop needs frequency, duty and phase (or give isometric = \"twitch\", …)".into()
                    )),
                }
            })
            .collect::<Result<_, _>>()?;
        for (i, b) in plan.baseline.clone().iter().enumerate() {
            plan.check(b).map_err(|e| bad(format!("design.baseline {}: {e}", i + 1)))?;
        }
        plan.check_grid()?;
        Ok(plan)
    }

    /// Every grid value against the protocol ranges (axes are independent, and the
    /// sample and pulse counts are largest at the lowest frequencies, longest duties
    /// and highest stimulus frequencies).
    fn check_grid(&self) -> Result<(), DesignError> {
        let plan = self;
        let ext = |a: &Axis, hi: bool| {
            a.values().fold(if hi { f64::MIN } else { f64::MAX }, if hi { f64::max } else { f64::min })
        };
        let (fmin, dmax, smax, p0) =
            (ext(&plan.frequency, false), ext(&plan.duty, true), ext(&plan.stim_frequency, true), plan.phase.get(0));
        let mk = |f: f64, d: f64, p: f64, s: f64| Candidate {
            kind: Kind::WorkLoop,
            frequency: f,
            duty: d,
            phase: p,
            stim_frequency: s,
        };
        for f in plan.frequency.values() {
            plan.check(&mk(f, dmax, p0, smax))?;
        }
        for d in plan.duty.values() {
            plan.check(&mk(fmin, d, p0, smax))?;
        }
        for p in plan.phase.values() {
            plan.check(&mk(fmin, dmax, p, smax))?;
        }
        for s in plan.stim_frequency.values() {
            plan.check(&mk(fmin, dmax, p0, s))?;
        }
        if !plan.isometric.is_empty() {
            plan.check(&plan.isometric_candidate(Kind::Tetanus))?;
        }
        for &k in &plan.isometric {
            plan.check(&plan.isometric_candidate(k))?;
        }
        Ok(())
    }

    fn check(&self, c: &Candidate) -> Result<(), DesignError> {
        let at = |e: String| bad(format!("{}: {e}", c.label()));
        if c.kind == Kind::WorkLoop {
            self.protocol_of(c).validate().map_err(|e| at(e.to_string()))?;
        } else if !(c.stim_frequency > 0.0 && c.stim_frequency * self.tetanus_duration <= 1e7) {
            return Err(at("stim_frequency × tetanus_duration must be in (0, 1e7] pulses".into()));
        } else if let Kind::Train(n) = c.kind {
            // The train's pulses lie inside its record (which lasts the tetanus's).
            let last = ISO_ONSET + f64::from(n - 1) / c.stim_frequency;
            if last >= self.span(c) {
                return Err(bad(format!(
                    "design.isometric: \"train:{n}\": {n} pulses at {} Hz end at {last} s, after the {} s record \
                     (tetanus_duration {} s plus 0.5 s of relaxation)",
                    c.stim_frequency,
                    self.span(c),
                    self.tetanus_duration
                )));
            }
        }
        let span = self.span(c);
        if span * self.sample_rate > MAX_SAMPLES || span.is_nan() {
            return Err(at(format!(
                "a record of {span} s at {} Hz has more than {MAX_SAMPLES} samples",
                self.sample_rate
            )));
        }
        let (samples, free) = (self.samples(span), self.free.len());
        if samples < free {
            // `samples(span)` counts `floor(span · rate) + 1` sample times.
            let need = (free - 1) as f64 / span;
            let need = (need * 1e3).ceil() / 1e3;
            return Err(DesignError::TooFewSamples {
                candidate: c.label(),
                span,
                rate: self.sample_rate,
                samples,
                free,
                need,
            });
        }
        Ok(())
    }

    /// Number of candidates: grid conditions, then the isometric trials.
    pub fn n_candidates(&self) -> u64 {
        self.n_grid() + self.isometric.len() as u64
    }

    fn n_grid(&self) -> u64 {
        self.frequency.len() * self.duty.len() * self.phase.len() * self.stim_frequency.len()
    }

    /// Candidate `i` in grid order (frequency-major, then duty, phase, stimulus
    /// frequency), then the isometric trials in `design.isometric`'s order.
    pub fn candidate(&self, i: u64) -> Candidate {
        let n = self.n_grid();
        if i >= n {
            return self.isometric_candidate(self.isometric[(i - n) as usize]);
        }
        let (nd, np, ns) = (self.duty.len(), self.phase.len(), self.stim_frequency.len());
        Candidate {
            kind: Kind::WorkLoop,
            frequency: self.frequency.get(i / (nd * np * ns)),
            duty: self.duty.get((i / (np * ns)) % nd),
            phase: self.phase.get((i / ns) % np),
            stim_frequency: self.stim_frequency.get(i % ns),
        }
    }

    fn isometric_candidate(&self, kind: Kind) -> Candidate {
        Candidate {
            kind,
            frequency: self.protocol.frequency,
            duty: f64::NAN,
            phase: f64::NAN,
            stim_frequency: self.protocol.stim_frequency,
        }
    }

    fn protocol_of(&self, c: &Candidate) -> Protocol {
        Protocol {
            frequency: c.frequency,
            duty: c.duty,
            phase: c.phase,
            stim_frequency: c.stim_frequency,
            ..self.protocol.clone()
        }
    }

    /// Record length of a candidate, s: `cycles` periods for a work loop; for the
    /// isometric trials (twitch, tetanus, every train) the base protocol's record, or the
    /// tetanus plus 0.5 s of relaxation if longer (MODEL.md §12: a train records
    /// `tetanus_duration`).
    pub fn span(&self, c: &Candidate) -> f64 {
        match c.kind {
            Kind::WorkLoop => self.protocol.cycles as f64 / c.frequency,
            _ => (self.protocol.cycles as f64 / self.protocol.frequency).max(ISO_ONSET + self.tetanus_duration + 0.5),
        }
    }

    /// The drive and sample times of a candidate.
    pub fn drive(&self, c: &Candidate) -> (Drive<Sinusoid>, Vec<f64>) {
        let span = self.span(c);
        let drive = match c.kind {
            Kind::WorkLoop => {
                let p = self.protocol_of(c);
                let t = protocol::period(&p);
                Drive {
                    length: Sinusoid { amplitude_pp: p.amplitude_pp, frequency: p.frequency },
                    trains: protocol::protocol_trains(&p),
                    t_start: 0.0,
                    t_end: span,
                    boundaries: (1..p.cycles).map(|k| k as f64 * t).collect(),
                }
            }
            kind => {
                let dur = match kind {
                    Kind::Tetanus => self.tetanus_duration,
                    Kind::Train(n) => f64::from(n) / c.stim_frequency,
                    _ => 1.0 / c.stim_frequency,
                };
                let mut pulses = vec![ISO_ONSET];
                match kind {
                    Kind::Tetanus => {
                        let mut j = 1u64;
                        while (j as f64) / c.stim_frequency < dur {
                            pulses.push(ISO_ONSET + j as f64 / c.stim_frequency);
                            j += 1;
                        }
                    }
                    Kind::Train(n) => pulses.extend((1..n).map(|j| ISO_ONSET + f64::from(j) / c.stim_frequency)),
                    _ => {}
                }
                Drive {
                    length: Sinusoid { amplitude_pp: 0.0, frequency: c.frequency },
                    trains: vec![Train { onset: ISO_ONSET, duration: dur, pulses }],
                    t_start: 0.0,
                    t_end: span,
                    boundaries: vec![],
                }
            }
        };
        (drive, self.times(span))
    }

    /// The sample times of a record of `span` seconds: every `1/sample_rate` from 0.
    fn times(&self, span: f64) -> Vec<f64> {
        let n = (span * self.sample_rate + 1e-9).floor() as usize;
        (0..=n).map(|i| i as f64 / self.sample_rate).filter(|&t| t <= span).collect()
    }

    /// How many samples a record of `span` seconds has ([`DesignPlan::drive`]'s times).
    fn samples(&self, span: f64) -> usize {
        let mut n = (span * self.sample_rate + 1e-9).floor() as usize + 1;
        while n > 0 && (n - 1) as f64 / self.sample_rate > span {
            n -= 1;
        }
        n
    }

    /// The Fisher information of candidate `c` in log-parameter space, `JᵀJ/σ²`.
    pub fn information(&self, c: &Candidate, opts: &SensOptions) -> Result<DMatrix<f64>, DesignError> {
        let (drive, times) = self.drive(c);
        let j = sensitivity::log_jacobian(&self.prior, &self.free, &drive, &times, opts)
            .map_err(|source| DesignError::Sensitivity { candidate: c.label(), source })?;
        let g = sensitivity::gram(&j);
        Ok(to_dmatrix(&g) / (self.sigma * self.sigma))
    }

    /// Predicted SEs (parameters' own units) and correlations of a design's summed
    /// information; `None` where it is singular.
    pub fn predict(&self, info: &DMatrix<f64>) -> (Vec<Option<f64>>, Option<Vec<Vec<f64>>>) {
        let k = self.free.len();
        let Some(c) = inverse(&from_dmatrix(info)) else { return (vec![None; k], None) };
        let se = (0..k)
            .map(|i| {
                let q = self.free[i];
                (c[i][i] > 0.0).then(|| q.search_slope(q.get(&self.prior)) * c[i][i].sqrt())
            })
            .collect();
        let corr = (0..k).map(|a| (0..k).map(|b| c[a][b] / (c[a][a] * c[b][b]).sqrt()).collect()).collect();
        (se, Some(corr))
    }

    /// The prior model's force at a candidate's sample times (for plots and synthesis).
    pub fn force(&self, c: &Candidate) -> Option<(Vec<f64>, Vec<f64>)> {
        let (drive, times) = self.drive(c);
        sensitivity::forces(&self.prior, &drive, &times).map(|f| (times, f))
    }

    /// A synthetic measured trial of candidate `c`: prior force plus Gaussian noise σ.
    pub fn synth_trial(&self, c: &Candidate, name: &str, rng: &mut ChaCha8Rng) -> Result<Trial, DesignError> {
        let (drive, times) = self.drive(c);
        let f = sensitivity::forces(&self.prior, &drive, &times)
            .ok_or_else(|| DesignError::Verify(format!("{}: the prior model could not be solved", c.label())))?;
        let noise = Normal::new(0.0, self.sigma).map_err(|e| DesignError::Verify(e.to_string()))?;
        let force_p0: Vec<f64> = f.iter().map(|v| v + noise.sample(rng)).collect();
        let lengths: Vec<f64> = times.iter().map(|&t| drive.length.length(t)).collect();
        let length = SampledLength::new(times.clone(), lengths).map_err(|e| DesignError::Verify(e.to_string()))?;
        Ok(Trial {
            name: name.to_owned(),
            group: "design".into(),
            frequency: c.frequency,
            time_s: times,
            force_p0,
            length,
            trains: drive.trains,
            p0_ref: None,
        })
    }
}

/// Evaluate every candidate's information in parallel (in candidate order, whatever the
/// thread count); `tick` is called once per candidate evaluated, `cancelled` before each:
/// once it returns true, no further candidate is started and the evaluation ends with
/// [`DesignError::Cancelled`] (a candidate takes ~16 tight solves, so an interactive
/// caller is answered within about one candidate's time).
pub fn evaluate(
    plan: &DesignPlan,
    cands: &[Candidate],
    opts: &SensOptions,
    tick: &(dyn Fn() + Sync),
    cancelled: &(dyn Fn() -> bool + Sync),
) -> Result<Vec<DMatrix<f64>>, DesignError> {
    cands
        .par_iter()
        .map(|c| {
            if cancelled() {
                return Err(DesignError::Cancelled);
            }
            let r = plan.information(c, opts);
            tick();
            r
        })
        .collect()
}

/// One row of the selection: the design after each addition.
#[derive(Clone, Debug)]
pub struct Step {
    pub candidate: usize,
    pub score: Score,
    /// `log det` of the regularised information after the addition.
    pub log_det: f64,
    pub se: Vec<Option<f64>>,
}

/// SEs and scores after each addition of `order`.
pub fn steps(plan: &DesignPlan, infos: &[DMatrix<f64>], order: &[usize]) -> Vec<Step> {
    let p = plan.free.len();
    let mut acc = DMatrix::zeros(p, p);
    order
        .iter()
        .map(|&i| {
            acc += &infos[i];
            Step {
                candidate: i,
                score: score(&acc, plan.criterion),
                log_det: score(&acc, Criterion::D).value,
                se: plan.predict(&acc).0,
            }
        })
        .collect()
}

/// Sum of information matrices.
pub fn total(infos: &[DMatrix<f64>], p: usize) -> DMatrix<f64> {
    infos.iter().fold(DMatrix::zeros(p, p), |a, m| a + m)
}

/// Refuse free parameters whose sensitivity is zero at every sample of every candidate
/// (a zero diagonal of the candidates' summed information): no design could say
/// anything about them, so none is chosen. Beyond the rules of
/// [`hillfit_model::registry::unused_by_model`], checked before any candidate is
/// evaluated, this catches a parameter that the candidates of this grid leave
/// untouched for any other reason.
pub fn check_informed(plan: &DesignPlan, infos: &[DMatrix<f64>]) -> Result<(), DesignError> {
    let t = total(infos, plan.free.len());
    let blind: Vec<&str> =
        (0..plan.free.len()).filter(|&i| t[(i, i)].is_nan() || t[(i, i)] <= 0.0).map(|i| plan.free[i].name()).collect();
    if blind.is_empty() {
        return Ok(());
    }
    let (verb, them) = if blind.len() == 1 { ("carries", "its") } else { ("carry", "their") };
    Err(DesignError::NoInformation(format!(
        "{} {verb} no information: {them} sensitivity is zero at every sample of every candidate trial; free only \
         parameters the candidates can pin",
        blind.join(", ")
    )))
}

// ---------------------------------------------------------------------------------------
// --verify

/// What `--verify` measured for one design and parameter.
#[derive(Clone, Debug, Serialize)]
pub struct VerifyRow {
    pub design: String,
    pub parameter: String,
    pub predicted_se: Option<f64>,
    pub empirical_sd: f64,
    /// Fraction of replicates whose `θ̂ ± 1.96·SE` (the replicate fit's own Gauss–Newton
    /// SE) holds the true value.
    pub coverage: f64,
    /// Mean of `θ̂ − θ0`.
    pub bias: f64,
    /// Replicates whose fit succeeded.
    pub replicates: usize,
}

/// One replicate fit: values and Gauss–Newton SEs.
type Replicate = (Vec<f64>, Vec<Option<f64>>);

/// Fit options of the verify replicates.
#[derive(Clone, Copy, Debug)]
pub struct VerifyOptions {
    pub replicates: usize,
    pub seed: u64,
    /// Half-width of the start perturbation in log units.
    pub spread: f64,
    pub max_iters: u64,
}

/// `R` synthetic replicates of a design: synthetic force with noise σ at the sample
/// rate, fitted from perturbed starts with Nelder–Mead ([`fit::fit`]); returns each
/// parameter's empirical SD and coverage beside the predicted SE. Replicate `r` draws from
/// stream `r` of the seed's ChaCha8 generator, so results do not depend on the thread
/// count and different seeds give independent replicates.
pub fn verify(
    plan: &DesignPlan,
    name: &str,
    design: &[Candidate],
    predicted: &[Option<f64>],
    opts: &VerifyOptions,
    tick: &(dyn Fn() + Sync),
) -> Result<Vec<VerifyRow>, DesignError> {
    if opts.replicates < 2 {
        return Err(DesignError::Verify("--verify needs at least 2 replicates".into()));
    }
    let k = plan.free.len();
    let truth: Vec<f64> = plan.free.iter().map(|q| q.get(&plan.prior)).collect();
    let fits: Vec<Result<Option<Replicate>, DesignError>> = (0..opts.replicates)
        .into_par_iter()
        .map(|r| {
            // Replicate r is stream r of the seed's generator: seeds 1 and 2 share no
            // replicate (seed + r would), and no thread count changes a replicate.
            let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
            rng.set_stream(r as u64);
            let trials: Vec<Trial> = design
                .iter()
                .enumerate()
                .map(|(i, c)| plan.synth_trial(c, &format!("{name}{i}"), &mut rng))
                .collect::<Result<_, _>>()?;
            let start: Vec<f64> = truth
                .iter()
                .zip(&plan.free)
                .map(|(v, q)| {
                    let (lo, hi) = q.bounds();
                    q.from_search(q.to_search(*v) + rng.random_range(-1.0..=1.0) * opts.spread).clamp(lo, hi)
                })
                .collect();
            let base = plan.prior.with(&plan.free, &start);
            let fo = FitOptions {
                free: plan.free.clone(),
                loss: Loss::Sse,
                starts: 1,
                seed: opts.seed.wrapping_add(r as u64),
                max_iters: opts.max_iters,
                spread: 0.0,
            };
            let refs: Vec<&Trial> = trials.iter().collect();
            let out = fit::fit(&base, &fo, &refs, &|_| {}).ok().map(|f| (f.values, f.se));
            tick();
            Ok(out)
        })
        .collect();
    let fits: Vec<Replicate> = fits.into_iter().collect::<Result<Vec<_>, _>>()?.into_iter().flatten().collect();
    let n = fits.len();
    Ok((0..k)
        .map(|j| {
            let vals: Vec<f64> = fits.iter().map(|f| f.0[j]).collect();
            let mean = vals.iter().sum::<f64>() / n.max(1) as f64;
            let var = vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n.max(2) - 1) as f64;
            let covered = fits
                .iter()
                .filter(|f| {
                    let se = f.1[j].or(predicted[j]).unwrap_or(0.0);
                    (f.0[j] - truth[j]).abs() <= 1.96 * se
                })
                .count();
            VerifyRow {
                design: name.to_owned(),
                parameter: plan.free[j].name().to_owned(),
                predicted_se: predicted[j],
                empirical_sd: var.sqrt(),
                coverage: covered as f64 / n.max(1) as f64,
                bias: mean - truth[j],
                replicates: n,
            }
        })
        .collect())
}
