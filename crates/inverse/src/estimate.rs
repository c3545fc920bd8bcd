//! Activation and energy from a measured trace, MODEL.md §8 (L&W Eqs. 4, 12).

use hillfit_data::Measured;
use hillfit_model::activation;
use hillfit_model::energetics::{HeatInputs, HeatModel, interval_efficiency};
use hillfit_model::params::ForceLength;
use hillfit_model::{Model, see::See};
use serde::Serialize;
use thiserror::Error;

use crate::options::{EstimateOptions, SeeExtension};
use crate::sg;

/// An estimate that cannot be made.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum EstimateError {
    #[error("the trace has {samples} samples; the Savitzky–Golay window needs at least {window}")]
    TooShort { samples: usize, window: usize },
    #[error("the trace's columns differ in length")]
    Ragged,
    /// A window of the differentiator cannot be fitted because the sample times are
    /// too uneven there: `sample` and `sample + 1` (1-based) are the widest gap.
    #[error(
        "the times jump between samples {sample} and {} (t = {} s to {} s, {} s apart, against a typical \
         interval of {} s): the Savitzky–Golay window across the jump cannot be fitted; split the trace at the \
         jump or resample it uniformly",
        sample + 1, sig(*before), sig(*after), sig(*gap), sig(*typical)
    )]
    TimeJump { sample: usize, before: f64, after: f64, gap: f64, typical: f64 },
    /// Sample times that do not increase.
    #[error("the times do not increase at sample {sample} (t = {before} s, then {after} s)")]
    NotIncreasing { sample: usize, before: f64, after: f64 },
}

/// `v` to 6 significant digits, for a message (0.000500000000000056 reads 0.0005).
fn sig(v: f64) -> f64 {
    format!("{v:.5e}").parse().unwrap_or(v)
}

/// Why the differentiator failed on a trace with enough samples: where the times stop
/// increasing, or the widest gap against the median interval.
fn spacing_error(t: &[f64]) -> EstimateError {
    if let Some(i) = t.windows(2).position(|w| w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater)) {
        return EstimateError::NotIncreasing { sample: i + 1, before: t[i], after: t[i + 1] };
    }
    let mut gaps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    let i = gaps.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map_or(0, |(i, _)| i);
    let gap = gaps.get(i).copied().unwrap_or(f64::NAN);
    gaps.sort_by(f64::total_cmp);
    let typical = gaps.get(gaps.len() / 2).copied().unwrap_or(f64::NAN);
    EstimateError::TimeJump { sample: i + 1, before: t[i], after: t[(i + 1).min(t.len() - 1)], gap, typical }
}

/// One sample of the estimate (`estimate.csv`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct EstimateRow {
    pub t: f64,
    /// `L_MTU`, `L0`.
    pub l_mtu: f64,
    /// `P`, `P0`: the CE/SEE force, the measured force minus the passive force.
    pub force: f64,
    /// Passive force `P_PE(L_MTU, V_MTU)` subtracted from the measured force (MODEL.md
    /// §9.2), `P0`; 0 without a `[passive]` element.
    pub passive_force: f64,
    /// SEE extension, `L0`.
    pub x_see: f64,
    /// CE length `l_CE = 1 + lce_offset + L_MTU − x_SEE`, `L0` (MODEL.md §9.1).
    pub l_ce: f64,
    /// `V_CE = −dL_CE/dt`, `L0/s`.
    pub v_ce: f64,
    /// `Act = P/P′`, clamped to [0, 1].
    pub act: f64,
    /// `dH/dt`, `P0·L0/s`.
    pub heat_rate: f64,
    pub work: f64,
    pub heat: f64,
    pub energy: f64,
}

/// Totals (`estimate.json`), normalised units.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EstimateSummary {
    pub work: f64,
    pub heat: f64,
    pub energy: f64,
    /// `W/E`, `null` when `E ≤ 0` or when the trace has no pulse (MODEL.md §7).
    pub efficiency: Option<f64>,
    /// With `[passive]`: the passive element's work `−∫P_PE dL_MTU` and the total work
    /// (its heat is not estimated).
    #[serde(flatten)]
    pub passive: Option<hillfit_model::PassiveSummary>,
    /// Samples whose `P/P′` fell outside [0, 1] and were clamped.
    pub clamped_samples: usize,
    pub samples: usize,
}

/// Times where `V_CE = −dL_CE/dt` changes sign, by linear interpolation.
fn zero_crossings(t: &[f64], dl_ce: &[f64]) -> Vec<f64> {
    (1..t.len())
        .filter(|&i| (dl_ce[i - 1] > 0.0) != (dl_ce[i] > 0.0) && dl_ce[i - 1] != dl_ce[i])
        .map(|i| t[i - 1] + (t[i] - t[i - 1]) * dl_ce[i - 1] / (dl_ce[i - 1] - dl_ce[i]))
        .collect()
}

/// The SEE extension per the option: exact `x(P)` or L&W's secant `P/S(P)`.
pub fn see_extension(see: &See, how: SeeExtension, force_p0: f64) -> f64 {
    match how {
        SeeExtension::Exact => see.extension(force_p0),
        SeeExtension::Secant => see.extension_secant(force_p0),
    }
}

/// The estimate's signals before the per-sample step: passive force, CE/SEE force,
/// SEE extension, CE length and the derivatives `dL_CE/dt`, `dP/dt` (MODEL.md §8 steps
/// 0–2).
struct Signals {
    passive: Vec<f64>,
    force: Vec<f64>,
    x: Vec<f64>,
    l_ce: Vec<f64>,
    dl_ce: Vec<f64>,
    dp: Vec<f64>,
}

impl Signals {
    fn of(model: &Model, m: &Measured, opts: &EstimateOptions) -> Result<Signals, EstimateError> {
        let n = m.time_s.len();
        if m.length_l0.len() != n || m.force_p0.len() != n {
            return Err(EstimateError::Ragged);
        }
        let window = opts.window as usize;
        if n < window {
            return Err(EstimateError::TooShort { samples: n, window });
        }
        let order = opts.poly_order as usize;
        // With `window` samples or more, a window that cannot be fitted has uneven times.
        let too_short = || spacing_error(&m.time_s);
        // MODEL.md §9.2: the passive element carries F − P; V_MTU for its viscous part.
        let passive: Vec<f64> = match &model.passive {
            Some(pe) => {
                let dl = sg::derivative(&m.time_s, &m.length_l0, window, order).ok_or_else(too_short)?;
                m.length_l0.iter().zip(&dl).map(|(&l, &d)| pe.force(l, -d)).collect()
            }
            None => vec![0.0; n],
        };
        let force: Vec<f64> = m.force_p0.iter().zip(&passive).map(|(f, pp)| f - pp).collect();
        let x: Vec<f64> = force.iter().map(|&p| see_extension(&model.see, opts.see_extension, p)).collect();
        let l_opt = 1.0 + model.muscle.lce_offset;
        let l_ce: Vec<f64> = m.length_l0.iter().zip(&x).map(|(l, x)| l_opt + l - x).collect();
        // Activation has kinks at the model's gate edges; derivatives are taken on each
        // side separately (off with `estimate.split_at_gate_edges = false`).
        let mut cuts: Vec<f64> = if opts.split_at_gate_edges {
            activation::gate_windows(&model.activation, &m.trains).into_iter().flat_map(|(a, b)| [a, b]).collect()
        } else {
            Vec::new()
        };
        let mut dl_ce = sg::derivative_with_cuts(&m.time_s, &l_ce, window, order, &cuts).ok_or_else(too_short)?;
        // V_CE = 0 is a kink too (the force–velocity curve's slope changes there, §3):
        // locate its crossings on the first pass and differentiate again without
        // straddling them.
        let crossings = zero_crossings(&m.time_s, &dl_ce);
        if opts.split_at_gate_edges && !crossings.is_empty() {
            let mut all = cuts.clone();
            all.extend(&crossings);
            all.sort_by(f64::total_cmp);
            cuts = all;
            dl_ce = sg::derivative_with_cuts(&m.time_s, &l_ce, window, order, &cuts).ok_or_else(too_short)?;
        }
        let dp = sg::derivative_with_cuts(&m.time_s, &force, window, order, &cuts).ok_or_else(too_short)?;
        Ok(Signals { passive, force, x, l_ce, dl_ce, dp })
    }
}

/// `Act = P/P′` clamped to [0, 1], and whether it was clamped; at and just above the
/// resting floor `act_floor` it reads 0: the forward model's force only carries
/// `Act_e = max(Act, act_min)` (§3), so there (a 0.1 % band for differentiation error)
/// the activation is not observable, and the floor is the model at rest.
fn activation_of(p: f64, p_full: f64, act_floor: f64) -> (f64, bool) {
    let raw = if p_full > 0.0 {
        p / p_full
    } else if p > 0.0 {
        f64::INFINITY
    } else {
        0.0
    };
    let act = raw.clamp(0.0, 1.0);
    let clamped = raw != act || raw.is_nan();
    (if act <= act_floor { 0.0 } else { act }, clamped)
}

/// MODEL.md §8 on a measured trace:
/// 0. with a `[passive]` element (§9.2), `P = F − P_PE(L_MTU, V_MTU)` (`V_MTU = −dL/dt`
///    by the same differentiator), so the steps below see the CE/SEE force;
/// 1. `x = x(P)` (or `P/S(P)`), `L_CE = L_MTU − x`;
/// 2. `V_CE = −dL_CE/dt` and `dP/dt` by Savitzky–Golay differentiation, windows not
///    straddling the gate edges of the config's activation model (kinks of `Act`);
/// 3. `P′ = f_L(l_CE)·f(V_CE/Vmax)` (`f_L = 1` without §9.1; `l_CE = 1 + lce_offset +
///    L_MTU − x`), `Act = P/P′` clamped to [0, 1] (clamps counted); values
///    within 0.1 % of `act_min` or below are the model's resting floor and read as 0;
/// 4. heat rate by §7 with this `Act` (times `f_L`, §9.1; `τ` from the trains'
///    onsets), work `−∫P dL_MTU`
///    and heat by the trapezoid rule.
///
/// ```
/// use hillfit_inverse::{EstimateOptions, estimate};
/// use hillfit_model::Model;
///
/// let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
/// let cfg = hillfit_config::parse(&std::fs::read_to_string(root.join("configs/workloopR_muscle.toml")).unwrap())?;
/// let tr = hillfit_data::read_trace(&root.join("fixtures/workloopR/workloop.ddf"))?;
/// let m = tr.normalise(&cfg.data, &cfg.muscle, cfg.activation.gate_width)?;
/// let (rows, summary) = estimate(&Model::from_config(&cfg), &m, &cfg.estimate)?;
/// assert_eq!(rows.len(), m.time_s.len());
/// assert!(summary.work > 0.0 && summary.efficiency.is_some());
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
///
/// # Errors
///
/// An [`EstimateError`] for a trace the differentiator cannot take: shorter than its
/// window, columns of unequal length, times that do not increase or that jump across a
/// window.
pub fn estimate(
    model: &Model,
    m: &Measured,
    opts: &EstimateOptions,
) -> Result<(Vec<EstimateRow>, EstimateSummary), EstimateError> {
    let d = Signals::of(model, m, opts)?;
    let n = m.time_s.len();
    let fl = |l: f64| match model.muscle.force_length {
        ForceLength::None => 1.0,
        ForceLength::Gaussian => (-(l - 1.0) * (l - 1.0) / model.muscle.fl_gamma).exp(),
    };
    let Signals { passive, force, x, l_ce, dl_ce, dp } = d;
    let mut onsets: Vec<f64> = m.trains.iter().map(|t| t.onset).collect();
    onsets.sort_by(f64::total_cmp);
    let vmax = model.muscle.vmax;
    let act_floor = model.fv.act_min * (1.0 + 1e-3);
    let mut rows = Vec::with_capacity(n);
    let mut clamped = 0;
    let (mut work, mut heat, mut passive_work) = (0.0, 0.0, 0.0);
    let mut prev: Option<EstimateRow> = None;
    let mut k = 0;
    for i in 0..n {
        let (t, p) = (m.time_s[i], force[i]);
        let v_ce = -dl_ce[i];
        let f_l = fl(l_ce[i]);
        // Force at full activation at this speed and length (§8 step 3, §9.1).
        let p_full = f_l * model.fv.force(v_ce / vmax);
        let (act, was_clamped) = activation_of(p, p_full, act_floor);
        clamped += usize::from(was_clamped);
        while k < onsets.len() && onsets[k] <= t {
            k += 1;
        }
        let tau = k.checked_sub(1).map(|j| t - onsets[j]);
        let heat_rate = model.heat.rate(
            &model.fv,
            // §9.1: heat terms that scale with Act use Act·f_L.
            HeatInputs { act: act * f_l, v_ce, force: p, dforce: dp[i], labile_factor: HeatModel::labile_factor(tau) },
        );
        if let Some(q) = prev {
            work -= 0.5 * (p + q.force) * (m.length_l0[i] - q.l_mtu);
            passive_work -= 0.5 * (passive[i] + q.passive_force) * (m.length_l0[i] - q.l_mtu);
            heat += if (q.v_ce >= 0.0) != (v_ce >= 0.0) {
                // The heat rate jumps where V_CE changes sign (§7): each side's rate up to
                // the interpolated crossing.
                let tc = q.t + (t - q.t) * q.v_ce / (q.v_ce - v_ce);
                q.heat_rate * (tc - q.t) + heat_rate * (t - tc)
            } else {
                0.5 * (heat_rate + q.heat_rate) * (t - q.t)
            };
        }
        let row = EstimateRow {
            t,
            l_mtu: m.length_l0[i],
            force: p,
            passive_force: passive[i],
            x_see: x[i],
            l_ce: l_ce[i],
            v_ce,
            act,
            heat_rate,
            work,
            heat,
            energy: work + heat,
        };
        rows.push(row);
        prev = Some(row);
    }
    let summary = EstimateSummary {
        work,
        heat,
        energy: work + heat,
        efficiency: interval_efficiency(work, work + heat, m.pulses.len()),
        passive: model.passive.as_ref().map(|_| hillfit_model::PassiveSummary::new(work, passive_work, None)),
        clamped_samples: clamped,
        samples: n,
    };
    Ok((rows, summary))
}
