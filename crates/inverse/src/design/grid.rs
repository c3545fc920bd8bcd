//! A plan's candidates as trials, their information, and the steps of a selection.

use hillfit_model::activation::Train;
use hillfit_model::ode::Drive;
use hillfit_model::params::{Protocol, RampKeys};
use hillfit_model::protocol::{self, LengthInput, SampledLength, Sinusoid};
use hillfit_model::ramp::Ramp;
use hillfit_model::real::Real;
use hillfit_study::Axis;
use nalgebra::DMatrix;

use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;

use super::criterion::{Score, from_dmatrix, inverse, score, to_dmatrix};
use super::error::*;
use super::file::*;
use crate::fit::{ModelParams, Trial};
use crate::sensitivity::{self, SensOptions};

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
        let criterion = check_table(d)?;
        let isometric = isometric_of(d)?;
        let g = &d.grid;
        axis(&g.frequency, "frequency")?;
        axis(&g.duty, "duty")?;
        axis(&g.phase, "phase")?;
        let stim = g.stim_frequency.clone().unwrap_or(Axis::List(vec![f.protocol.stim_frequency]));
        axis(&stim, "stim_frequency")?;
        let (speeds, (ramp, ramp_stim_frequency)) = match &d.isovelocity {
            Some(t) => {
                if t.speeds.is_empty() || t.speeds.len() > MAX_RAMPS {
                    return Err(bad(format!(
                        "design.isovelocity.speeds: {} speeds; give 1..={MAX_RAMPS}",
                        t.speeds.len()
                    )));
                }
                let mut seen = t.speeds.clone();
                seen.sort_by(f64::total_cmp);
                if let Some(w) = seen.windows(2).find(|w| w[0] == w[1]) {
                    return Err(bad(format!("design.isovelocity.speeds: {} appears twice", w[0])));
                }
                (t.speeds.clone(), t.keys())
            }
            None => (Vec::new(), (hillfit_model::params::RampKeys::default(), 0.0)),
        };
        let count = candidate_count(g, &stim, isometric.len() + speeds.len())?;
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
            speeds,
            ramp,
            ramp_stim_frequency,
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
        for &v in &plan.speeds {
            plan.check(&plan.ramp_candidate(v))?;
        }
        Ok(())
    }

    fn check(&self, c: &Candidate) -> Result<(), DesignError> {
        let at = |e: String| bad(format!("{}: {e}", c.label()));
        if c.kind == Kind::WorkLoop {
            self.protocol_of(c).validate().map_err(|e| at(e.to_string()))?;
        } else if let Kind::Ramp(v) = c.kind {
            let p = self.ramp_protocol(v.0);
            p.validate().map_err(|e| bad(format!("design.isovelocity ({}): {e}", c.label())))?;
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

    /// Number of candidates: grid conditions, then the isometric trials, then the ramps.
    pub fn n_candidates(&self) -> u64 {
        self.n_grid() + self.isometric.len() as u64 + self.speeds.len() as u64
    }

    fn n_grid(&self) -> u64 {
        self.frequency.len() * self.duty.len() * self.phase.len() * self.stim_frequency.len()
    }

    /// Candidate `i` in grid order (frequency-major, then duty, phase, stimulus
    /// frequency), then the isometric trials in `design.isometric`'s order, then the
    /// ramps in `design.isovelocity.speeds`' order.
    pub fn candidate(&self, i: u64) -> Candidate {
        let n = self.n_grid();
        let iso = self.isometric.len() as u64;
        if i >= n + iso {
            return self.ramp_candidate(self.speeds[(i - n - iso) as usize]);
        }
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

    /// A ramp candidate: the base frequency for tables, `NaN` duty and phase.
    fn ramp_candidate(&self, v: f64) -> Candidate {
        Candidate {
            kind: Kind::Ramp(Speed(v)),
            frequency: self.protocol.frequency,
            duty: f64::NAN,
            phase: f64::NAN,
            stim_frequency: self.ramp_stim_frequency,
        }
    }

    /// The isovelocity protocol of a ramp at speed `v` (MODEL.md §12).
    pub fn ramp_protocol(&self, v: f64) -> Protocol {
        Protocol {
            stim_frequency: self.ramp_stim_frequency,
            ramp: RampKeys { velocity: v, ..self.ramp.clone() },
            ..Protocol::isovelocity()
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
            Kind::Ramp(_) => self.ramp.run_duration,
            _ => (self.protocol.cycles as f64 / self.protocol.frequency).max(ISO_ONSET + self.tetanus_duration + 0.5),
        }
    }

    /// The drive and sample times of a candidate.
    pub fn drive(&self, c: &Candidate) -> (Drive<CandidateLength>, Vec<f64>) {
        let span = self.span(c);
        let drive = match c.kind {
            Kind::Ramp(v) => {
                let p = self.ramp_protocol(v.0);
                Drive {
                    length: CandidateLength::Ramp(p.ramp.length()),
                    trains: vec![p.ramp.train(p.stim_frequency)],
                    t_start: 0.0,
                    t_end: span,
                    boundaries: vec![],
                }
            }
            Kind::WorkLoop => {
                let p = self.protocol_of(c);
                let t = protocol::period(&p);
                Drive {
                    length: CandidateLength::Sine(Sinusoid { amplitude_pp: p.amplitude_pp, frequency: p.frequency }),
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
                    length: CandidateLength::Sine(Sinusoid { amplitude_pp: 0.0, frequency: c.frequency }),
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
            // A ramp has no cycles (MODEL.md §12).
            frequency: if matches!(c.kind, Kind::Ramp(_)) { f64::NAN } else { c.frequency },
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

/// A candidate's MTU length: a work loop's (or an isometric trial's) sinusoid, or a
/// ramp (MODEL.md §12).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CandidateLength {
    Sine(Sinusoid),
    Ramp(Ramp),
}

impl LengthInput for CandidateLength {
    fn length(&self, t_s: f64) -> f64 {
        match self {
            CandidateLength::Sine(s) => s.length(t_s),
            CandidateLength::Ramp(r) => r.length(t_s),
        }
    }
    #[inline]
    fn velocity<T: Real>(&self, t_s: T) -> T {
        match self {
            CandidateLength::Sine(s) => s.velocity(t_s),
            CandidateLength::Ramp(r) => r.velocity(t_s),
        }
    }
    fn corners(&self) -> Vec<f64> {
        match self {
            CandidateLength::Sine(s) => s.corners(),
            CandidateLength::Ramp(r) => r.corners(),
        }
    }
    fn piece_velocity(&self, s: f64, e: f64) -> Option<f64> {
        match self {
            CandidateLength::Sine(x) => x.piece_velocity(s, e),
            CandidateLength::Ramp(r) => r.piece_velocity(s, e),
        }
    }
}
