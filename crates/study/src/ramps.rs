//! A sweep of isovelocity ramps (MODEL.md §12): the base config's ramp at each
//! `ramp_velocity` (and each `stim_frequency`, when that axis is given), its force and
//! CE velocity at the ramp's end, and its work, heat and energy over the run.

use hillfit_data::csvout::CsvWriter;
use hillfit_model::Config;
use hillfit_model::ode::{self, Model, Sampling};
use hillfit_model::simulate::{ramp_drive, summarise};
use rayon::prelude::*;

use crate::{Axis, StudyError};

/// The columns of a ramp sweep's `sweep.csv` (MODEL.md §12), after `stim_frequency` when
/// that axis is swept.
pub const RAMP_HEADER: &str = "ramp_velocity,ramp_force,ramp_ce_velocity,work,heat,energy";

/// Most ramps in one sweep, whatever `--max-conditions` says: a ramp sweep's results are
/// held in memory for its figure (about 80 bytes each).
pub const MAX_RAMPS: u64 = 1_000_000;

/// A checked sweep of ramps; conditions are made on demand.
pub struct RampSweep {
    /// `L0/s`.
    pub velocities: Axis,
    /// Hz; `None` keeps the base config's.
    pub stim_frequencies: Option<Axis>,
    base: Config,
}

/// One ramp's results.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RampPoint {
    pub stim_frequency: f64,
    pub ramp_velocity: f64,
    /// `P` at `t_r + T_r`, `P0`.
    pub ramp_force: f64,
    /// `V_CE` at `t_r + T_r`, `L0/s`.
    pub ramp_ce_velocity: f64,
    pub work: f64,
    pub heat: f64,
    pub energy: f64,
    /// `Act` at the ramp's start (the tetanic plateau it starts from).
    pub plateau_act: f64,
    /// `Act·f(v_r/Vmax)` at that `Act`: the steady force of a long ramp.
    pub steady_force: f64,
}

impl RampSweep {
    /// Check the axes against the config ranges (every condition, before any runs) and
    /// the count against `max_conditions`.
    pub fn new(
        base: Config,
        velocities: Axis,
        stim_frequencies: Option<Axis>,
        max_conditions: u64,
    ) -> Result<Self, StudyError> {
        let n_stim = stim_frequencies.as_ref().map_or(1, Axis::len);
        let count = velocities.len() as u128 * n_stim as u128;
        let max = max_conditions.min(MAX_RAMPS);
        if count > max as u128 {
            return Err(StudyError::TooManyRamps { count, max });
        }
        let s = RampSweep { velocities, stim_frequencies, base };
        // Each axis against the config ranges with the other at its first value: a
        // ramp's limits involve the speed (|v_r·T_r| ≤ 0.3) and the pulse frequency
        // (pulses per run) separately.
        let nv = s.velocities.len();
        let firsts = (0..nv).chain((1..n_stim).map(|k| k * nv));
        for i in firsts {
            s.config(i).validate().map_err(|source| StudyError::Ramp { condition: s.condition_name(i), source })?;
        }
        Ok(s)
    }

    /// Number of conditions.
    pub fn len(&self) -> u64 {
        self.velocities.len() * self.stim_frequencies.as_ref().map_or(1, Axis::len)
    }

    /// Whether the sweep has no condition (a checked one never is).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The base config.
    pub fn base(&self) -> &Config {
        &self.base
    }

    /// `sweep.csv`'s header.
    pub fn header(&self) -> String {
        if self.stim_frequencies.is_some() { format!("stim_frequency,{RAMP_HEADER}") } else { RAMP_HEADER.into() }
    }

    /// `(stim_frequency index, velocity index)` of condition `i` (stimulus-major).
    fn index(&self, i: u64) -> (u64, u64) {
        let nv = self.velocities.len();
        (i / nv, i % nv)
    }

    /// The config of condition `i`.
    pub fn config(&self, i: u64) -> Config {
        let (s, v) = self.index(i);
        let mut c = self.base.clone();
        c.protocol.ramp.velocity = self.velocities.get(v);
        if let Some(a) = &self.stim_frequencies {
            c.protocol.stim_frequency = a.get(s);
        }
        c
    }

    fn condition_name(&self, i: u64) -> String {
        let c = self.config(i);
        format!("ramp_velocity {}, stim_frequency {}", c.protocol.ramp.velocity, c.protocol.stim_frequency)
    }

    /// Condition `i`, solved.
    pub fn point(&self, i: u64) -> Result<RampPoint, StudyError> {
        let c = self.config(i);
        let model = Model::from_config(&c);
        let out = ode::run(&model, &ramp_drive(&c), &c.solver, Sampling::None, &mut |_| {})
            .map_err(|source| StudyError::Solve { condition: self.condition_name(i), source })?;
        let s = summarise(&c, &out);
        let plateau_act = out.corners.first().map_or(f64::NAN, |r| r.act);
        let v = c.protocol.ramp.velocity;
        let p = RampPoint {
            stim_frequency: c.protocol.stim_frequency,
            ramp_velocity: v,
            ramp_force: s.ramp_force.unwrap_or(f64::NAN),
            ramp_ce_velocity: s.ramp_ce_velocity.unwrap_or(f64::NAN),
            work: s.work,
            heat: s.heat,
            energy: s.energy,
            plateau_act,
            steady_force: plateau_act * model.fv.force(v / c.muscle.vmax),
        };
        let checks = [
            ("ramp_force", p.ramp_force),
            ("ramp_ce_velocity", p.ramp_ce_velocity),
            ("work", p.work),
            ("heat", p.heat),
            ("plateau Act", p.plateau_act),
        ];
        if let Some((what, value)) = checks.into_iter().find(|(_, v)| !v.is_finite()) {
            return Err(StudyError::NonFinite { condition: self.condition_name(i), what, value });
        }
        Ok(p)
    }

    /// Every condition, in parallel, in order; `tick` after each.
    pub fn run(&self, tick: &(dyn Fn(u64) + Sync)) -> Result<Vec<RampPoint>, StudyError> {
        (0..self.len())
            .into_par_iter()
            .map(|i| {
                let p = self.point(i);
                tick(1);
                p
            })
            .collect()
    }

    /// The steady force `Act·f(v/Vmax)` over the swept speeds, 200 points per pulse
    /// frequency, at that frequency's plateau `Act` (the first ramp's): what long ramps
    /// tend to (MODEL.md §12). `(stim_frequency, [(v, force)])`.
    pub fn steady_curves(&self, points: &[RampPoint]) -> Vec<(f64, Vec<(f64, f64)>)> {
        let fv = Model::from_config(&self.base).fv;
        let (lo, hi) = (
            self.velocities.values().fold(f64::INFINITY, f64::min),
            self.velocities.values().fold(f64::NEG_INFINITY, f64::max),
        );
        let vmax = self.base.muscle.vmax;
        let mut out: Vec<(f64, Vec<(f64, f64)>)> = Vec::new();
        for p in points {
            if out.iter().any(|(s, _)| *s == p.stim_frequency) {
                continue;
            }
            let curve = (0..200)
                .map(|k| {
                    let v = lo + (hi - lo) * k as f64 / 199.0;
                    (v, p.plateau_act * fv.force(v / vmax))
                })
                .collect();
            out.push((p.stim_frequency, curve));
        }
        out
    }

    /// `sweep.csv`'s text for `points`.
    pub fn csv(&self, points: &[RampPoint]) -> std::io::Result<String> {
        let mut w = CsvWriter::with_header(Vec::new(), self.header().split(','))?;
        for p in points {
            let row = [p.ramp_velocity, p.ramp_force, p.ramp_ce_velocity, p.work, p.heat, p.energy];
            if self.stim_frequencies.is_some() {
                w.row_of(std::iter::once(p.stim_frequency).chain(row))?;
            } else {
                w.row_of(row)?;
            }
        }
        String::from_utf8(w.into_inner()?).map_err(std::io::Error::other)
    }
}
