//! A config's run and its summary (INTERFACE.md `summary.json`): the sinusoidal work
//! loop (MODEL.md §5, §7) or the isovelocity ramp (§12).

use serde::Serialize;

use crate::energetics::interval_efficiency;
use crate::error::SimError;
use crate::ode::{self, Drive, Model, Outcome, Sampling, TraceRow};
use crate::params::{Config, ProtocolKind};
use crate::protocol::{self, Sinusoid};
use crate::ramp::Ramp;

/// Work, heat, energy and efficiency of one cycle, `P0·L0`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CycleSummary {
    pub index: u32,
    pub work: f64,
    pub heat: f64,
    pub energy: f64,
    /// `W/E`, `null` when `E ≤ 0` or when no pulse falls in the cycle (MODEL.md §7).
    pub efficiency: Option<f64>,
    /// With a `[passive]` element (MODEL.md §9.2): its totals over the cycle.
    #[serde(flatten)]
    pub passive: Option<PassiveSummary>,
}

/// A passive element's totals (MODEL.md §9.2), `P0·L0`: in `summary.json` (the run and
/// each cycle) and `estimate.json` with a `[passive]` table, absent without one.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PassiveSummary {
    /// `∫P_PE·V_MTU dt`, the element's work (`−∫P_PE dL_MTU`).
    pub passive_work: f64,
    /// `∫c_pe·V_MTU² dt`, dissipated by the element's viscosity (not added to the
    /// muscle's `heat`); an estimate (MODEL.md §8) has none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub passive_heat: Option<f64>,
    /// `work + passive_work`.
    pub total_work: f64,
}

impl PassiveSummary {
    /// The totals beside the muscle's `work`.
    pub fn new(work: f64, passive_work: f64, passive_heat: Option<f64>) -> Self {
        PassiveSummary { passive_work, passive_heat, total_work: work + passive_work }
    }
}

/// Whole-run figures in SI units (`P0` in N, `L0` in m).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SiSummary {
    pub work_j: f64,
    pub heat_j: f64,
    pub energy_j: f64,
    /// `null` for an isovelocity ramp (MODEL.md §12).
    pub power_w: Option<f64>,
    /// Peak force, N (`peak_force · P0`).
    pub peak_force_n: f64,
}

/// Solver effort, for the curious and for benchmarks.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SolverSummary {
    /// `"radau5"` or `"rodas5p"`.
    pub method: &'static str,
    pub steps: usize,
    pub rejected: usize,
    pub evaluations: usize,
    pub rtol: f64,
    pub atol: f64,
}

/// `summary.json` of INTERFACE.md (normalised units unless under `si`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// Net MTU work `W`, `P0·L0`.
    pub work: f64,
    /// Heat `H`, `P0·L0`.
    pub heat: f64,
    /// `E = W + H`, `P0·L0`.
    pub energy: f64,
    /// `W/E`, `null` when `E ≤ 0` or when no pulse is delivered in the run (MODEL.md §7).
    pub efficiency: Option<f64>,
    /// `W/(stimulated cycles · T)`, `P0·L0/s`; `null` for an isovelocity ramp (MODEL.md §12).
    pub power: Option<f64>,
    /// Largest force, `P0`.
    pub peak_force: f64,
    /// Largest crossbridge activation `Act` over the run (MODEL.md §11.3).
    pub peak_act: f64,
    /// Pulses delivered inside the run, `t_k < cycles·T` (MODEL.md §7).
    pub n_pulses: usize,
    /// With a `[passive]` element (MODEL.md §9.2): its totals over the run.
    #[serde(flatten)]
    pub passive: Option<PassiveSummary>,
    /// With `[passive]`: `total_work/(stimulated cycles · T)`, `P0·L0/s` (not for a ramp).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub total_power: Option<f64>,
    /// For an isovelocity ramp (MODEL.md §12): `P`, the SEE force, at the ramp's end
    /// `t_r + T_r`, `P0`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ramp_force: Option<f64>,
    /// For an isovelocity ramp: `V_CE` at `t_r + T_r`, `L0/s`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ramp_ce_velocity: Option<f64>,
    /// Per cycle (empty for a ramp, which has no cycles).
    pub cycles: Vec<CycleSummary>,
    pub si: SiSummary,
    pub solver: SolverSummary,
}

impl Summary {
    /// The first figure of the summary that is not finite, by name, if any (outputs are
    /// finite or refused): the normalised totals, then the SI ones.
    pub fn first_non_finite(&self) -> Option<(&'static str, f64)> {
        let si = &self.si;
        [
            ("work", Some(self.work)),
            ("heat", Some(self.heat)),
            ("power", self.power),
            ("peak_force", Some(self.peak_force)),
            ("peak_act", Some(self.peak_act)),
            ("ramp_force", self.ramp_force),
            ("ramp_ce_velocity", self.ramp_ce_velocity),
            ("si.work_j", Some(si.work_j)),
            ("si.heat_j", Some(si.heat_j)),
            ("si.energy_j", Some(si.energy_j)),
            ("si.power_w", si.power_w),
            ("si.peak_force_n", Some(si.peak_force_n)),
        ]
        .into_iter()
        .filter_map(|(k, v)| v.map(|v| (k, v)))
        .find(|(_, v)| !v.is_finite())
    }
}

/// The drive of the sinusoidal protocol: `cycles` whole cycles from `t = 0` (for a
/// config of `kind = "sine"`; [`ramp_drive`] is the isovelocity one).
pub fn protocol_drive(cfg: &Config) -> Drive<Sinusoid> {
    let p = &cfg.protocol;
    let t = protocol::period(p);
    Drive {
        length: Sinusoid { amplitude_pp: p.amplitude_pp, frequency: p.frequency },
        trains: protocol::protocol_trains(p),
        t_start: 0.0,
        t_end: p.cycles as f64 * t,
        boundaries: (1..p.cycles).map(|c| c as f64 * t).collect(),
    }
}

/// The drive of an isovelocity ramp (MODEL.md §12): the tetanus from `t = 0` and the
/// ramp's length over `[0, duration]`, one reporting interval.
pub fn ramp_drive(cfg: &Config) -> Drive<Ramp> {
    let p = &cfg.protocol;
    Drive {
        length: p.ramp.length(),
        trains: vec![p.ramp.train(p.stim_frequency)],
        t_start: 0.0,
        t_end: p.ramp.run_duration,
        boundaries: vec![],
    }
}

/// Run a config's protocol and summarise it. With `trace`, rows every `output.dt` go to
/// `sink`; the summary does not depend on whether a trace is taken.
///
/// ```
/// use hillfit_model::{Config, simulate};
///
/// // The defaults are L&W Table 1's dogfish row at 1.25 Hz, duty 0.121, phase 5 %.
/// let cfg = Config::default();
/// let mut rows = 0;
/// let s = simulate(&cfg, true, &mut |_row| rows += 1)?;
/// assert_eq!(rows, 3201); // 2 cycles of 0.8 s every 0.5 ms, both ends included
/// assert!((s.work - 0.030163).abs() < 5e-7 && s.n_pulses == 3);
/// # Ok::<(), hillfit_model::SimError>(())
/// ```
///
/// # Errors
///
/// A [`SimError`] when the solve cannot be completed (the step size at its floor, a
/// non-finite state, the step budget spent). A config is checked by
/// [`Config::validate`] before it is run by the front ends; an unchecked one may fail
/// here.
pub fn simulate(cfg: &Config, trace: bool, sink: &mut dyn FnMut(&TraceRow)) -> Result<Summary, SimError> {
    let model = Model::from_config(cfg);
    let sampling = if trace { Sampling::Every(cfg.output.dt) } else { Sampling::None };
    let out = match cfg.protocol.kind {
        ProtocolKind::Sine => ode::run(&model, &protocol_drive(cfg), &cfg.solver, sampling, sink)?,
        ProtocolKind::Isovelocity => ode::run(&model, &ramp_drive(cfg), &cfg.solver, sampling, sink)?,
    };
    Ok(summarise(cfg, &out))
}

/// [`simulate`] without a trace.
///
/// ```
/// use hillfit_model::{Config, simulate_summary};
///
/// let mut cfg = Config::default();
/// cfg.protocol.duty = 0.3;
/// cfg.validate()?;
/// let s = simulate_summary(&cfg)?;
/// assert_eq!(s.n_pulses, 6);
/// assert!((s.efficiency.unwrap() - 0.265280).abs() < 5e-7);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
///
/// # Errors
///
/// As [`simulate`].
pub fn simulate_summary(cfg: &Config) -> Result<Summary, SimError> {
    simulate(cfg, false, &mut |_| {})
}

/// Turn a protocol run's [`Outcome`] into its [`Summary`].
pub fn summarise(cfg: &Config, out: &Outcome) -> Summary {
    let p = &cfg.protocol;
    let ramp = p.is_ramp();
    let energy = out.work + out.heat;
    let n_stim = p.stimulated_cycles.indices(p.cycles).len().max(1);
    // Power is per stimulated cycle; a ramp has none (MODEL.md §12).
    let stimulated_time = (!ramp).then(|| n_stim as f64 * protocol::period(p));
    let power = stimulated_time.map(|t| out.work / t);
    let scale = cfg.muscle.p0 * cfg.muscle.l0 * 1e-3; // P0·L0 in J
    // The ramp's end is the input's second corner.
    let ramp_end = if ramp { out.corners.last() } else { None };
    let cycles = if ramp {
        Vec::new()
    } else {
        out.intervals
            .iter()
            .enumerate()
            .map(|(i, iv)| CycleSummary {
                index: i as u32,
                work: iv.work,
                heat: iv.heat,
                energy: iv.work + iv.heat,
                efficiency: interval_efficiency(iv.work, iv.work + iv.heat, iv.n_pulses),
                passive: iv.passive.map(|p| PassiveSummary::new(iv.work, p.work, Some(p.heat))),
            })
            .collect()
    };
    Summary {
        work: out.work,
        heat: out.heat,
        energy,
        efficiency: interval_efficiency(out.work, energy, out.n_pulses),
        power,
        peak_force: out.peak_force,
        peak_act: out.peak_act,
        n_pulses: out.n_pulses,
        passive: out.passive.map(|p| PassiveSummary::new(out.work, p.work, Some(p.heat))),
        total_power: out.passive.and_then(|p| stimulated_time.map(|t| (out.work + p.work) / t)),
        ramp_force: ramp_end.map(|r| r.force),
        ramp_ce_velocity: ramp_end.map(|r| r.v_ce),
        cycles,
        si: SiSummary {
            work_j: out.work * scale,
            heat_j: out.heat * scale,
            energy_j: energy * scale,
            power_w: power.map(|w| w * scale),
            peak_force_n: out.peak_force * cfg.muscle.p0,
        },
        solver: SolverSummary {
            method: cfg.solver.method.name(),
            steps: out.stats.steps,
            rejected: out.stats.rejected,
            evaluations: out.stats.evaluations,
            rtol: cfg.solver.rtol,
            atol: cfg.solver.atol,
        },
    }
}
