//! A quick start for `τ1, τ2` from a measured twitch (INTERFACE.md
//! refinements, `[fit] start_from_twitch`): the twitch's time to peak and half-relaxation
//! time, located as `hillfit isometric` locates them (workloopR's `isometric_timing`,
//! [`hillfit_data::isometric`]) and refined between samples, and the `τ1, τ2` at which
//! the model's own twitch (MODEL.md §4: the gate opens for `gate_width` after `delay`,
//! `a` rises with `τ1` and falls with `τ2`, `Act = aⁿ/(aⁿ + Kⁿ)`, through the SEE and
//! force–velocity of §2–3) has the same two times, with the other parameters as they
//! start. There is no closed form: the peak comes after the gate closes, by an amount
//! that depends on both constants, so the two times are matched together by damped
//! Gauss–Newton in log space on the model driven by the twitch's own length and pulse.

use hillfit_data::isometric::{Kind, isometric_timing};
use serde::Serialize;

use crate::fit::{ModelParams, Param, Trial, model_force};

/// Twitch kinetics, s.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Kinetics {
    /// From the stimulus to the force peak.
    pub time_to_peak: f64,
    /// From the peak to the last time the force is above half the developed force.
    pub half_relaxation: f64,
}

/// The derived start and how close the model's twitch came to the measured one.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TwitchStart {
    pub trial: String,
    pub tau1: f64,
    pub tau2: f64,
    pub measured: Kinetics,
    /// The model's twitch kinetics at the derived `τ1, τ2`.
    pub model: Kinetics,
}

/// Why a twitch's kinetics, or a start from them, cannot be had.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TwitchError {
    /// A trial that is not one pulse.
    #[error("trial {trial} has {pulses} pulses: a twitch has one")]
    Pulses { trial: String, pulses: usize },
    /// The timing of the samples (no stimulus, no samples).
    #[error(transparent)]
    Timing(#[from] hillfit_data::isometric::TimingError),
    /// A force that does not relax to half its developed force within the trial.
    #[error("trial {trial}: the force does not relax to half its developed force")]
    NoRelaxation { trial: String },
    /// The model's twitch at the starting values could not be solved.
    #[error("trial {trial}: the model's twitch could not be solved")]
    Unsolved { trial: String },
}

/// The kinetics of `force` on trial `t`'s samples: the points of `isometric_timing`,
/// refined so that they vary smoothly with the parameters and stand up to noise — the
/// baseline is the mean force before the pulse, the peak the vertex of a least-squares
/// parabola through the samples above 90 % of the developed force around it, and the
/// 50 % point on the relaxation a least-squares line through the samples between 30 %
/// and 70 % on that stretch.
///
/// # Errors
///
/// A [`TwitchError`]: a trial that is not one pulse, timing that cannot be read, a
/// force that does not relax to half its developed force.
pub fn kinetics(t: &Trial, force: &[f64]) -> Result<Kinetics, TwitchError> {
    let pulses: Vec<f64> = t.trains.iter().flat_map(|tr| tr.pulses.iter().copied()).collect();
    if pulses.len() != 1 {
        return Err(TwitchError::Pulses { trial: t.name.clone(), pulses: pulses.len() });
    }
    let stim: Vec<bool> = t.time_s.iter().map(|&s| s >= pulses[0]).collect();
    let tm = isometric_timing(&t.time_s, force, &stim, Kind::Twitch, &[], &[])?;
    let half = tm.half_relaxation.as_ref().and_then(|h| h.index).filter(|&h| h + 1 < force.len());
    let Some(h) = half.filter(|_| !tm.last_row_used) else {
        return Err(TwitchError::NoRelaxation { trial: t.name.clone() });
    };
    let (p, time, n) = (tm.peak_index, &t.time_s, force.len());
    let base = if tm.stim_index > 0 {
        force[..tm.stim_index].iter().sum::<f64>() / tm.stim_index as f64
    } else {
        tm.force_stim
    };
    // The run of samples around `i` whose force satisfies `keep`.
    let run = |i: usize, keep: &dyn Fn(f64) -> bool| {
        let (mut a, mut b) = (i, i);
        while a > 0 && keep(force[a - 1]) {
            a -= 1;
        }
        while b + 1 < n && keep(force[b + 1]) {
            b += 1;
        }
        (a, b)
    };
    let dev = tm.force_peak - base;
    let (a, b) = run(p, &|f| f >= base + 0.9 * dev);
    let (t_peak, f_peak) = parabola_vertex(&time[a..=b], &force[a..=b]).unwrap_or((time[p], force[p]));
    let thr = |q: f64| base + q * (f_peak - base);
    let (lo, hi) = (thr(0.3), thr(0.7));
    let (c, d) = run(h, &|f| f >= lo && f <= hi);
    let target = thr(0.5);
    let crossing = line_crossing(&time[c..=d], &force[c..=d], target).unwrap_or_else(|| {
        let (f0, f1) = (force[h], force[h + 1]);
        let frac = if f0 > f1 { ((f0 - target) / (f0 - f1)).clamp(0.0, 1.0) } else { 0.0 };
        time[h] + frac * (time[h + 1] - time[h])
    });
    Ok(Kinetics { time_to_peak: t_peak - tm.time_stim, half_relaxation: crossing - t_peak })
}

/// Vertex of the least-squares parabola through `(x, y)` (at least 3 points, concave).
fn parabola_vertex(x: &[f64], y: &[f64]) -> Option<(f64, f64)> {
    if x.len() < 3 {
        return None;
    }
    let x0 = x.iter().sum::<f64>() / x.len() as f64;
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    let mut r = nalgebra::Vector3::<f64>::zeros();
    for (&xi, &yi) in x.iter().zip(y) {
        let u = xi - x0;
        let v = nalgebra::Vector3::new(1.0, u, u * u);
        m += v * v.transpose();
        r += v * yi;
    }
    let c = m.lu().solve(&r)?;
    if c[2] >= 0.0 {
        return None;
    }
    let u = -c[1] / (2.0 * c[2]);
    let (xa, xb) = (x[0] - x0, x[x.len() - 1] - x0);
    (u >= xa && u <= xb).then(|| (x0 + u, c[0] + c[1] * u + c[2] * u * u))
}

/// Where the least-squares line through `(x, y)` (at least 2 points, falling) meets `level`.
fn line_crossing(x: &[f64], y: &[f64], level: f64) -> Option<f64> {
    let k = x.len() as f64;
    if x.len() < 2 {
        return None;
    }
    let (mx, my) = (x.iter().sum::<f64>() / k, y.iter().sum::<f64>() / k);
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    let slope = sxy / sxx;
    (slope < 0.0).then(|| mx + (level - my) / slope)
}

/// `τ1, τ2` at which the model's twitch on trial `t` has the trial's measured kinetics,
/// the other parameters as in `p` (start the search at `p`'s `τ1, τ2`).
///
/// # Errors
///
/// A [`TwitchError`]: the measured twitch's kinetics cannot be read, or no `τ1, τ2` in
/// their ranges gives them.
pub fn start_from_twitch(p: &ModelParams, t: &Trial) -> Result<TwitchStart, TwitchError> {
    let target = kinetics(t, &t.force_p0)?;
    let goal = [target.time_to_peak.ln(), target.half_relaxation.ln()];
    let (b1, b2) = (Param::Tau1.bounds(), Param::Tau2.bounds());
    let clamp = |x: [f64; 2]| [x[0].clamp(b1.0.ln(), b1.1.ln()), x[1].clamp(b2.0.ln(), b2.1.ln())];
    let at = |x: [f64; 2]| -> Option<(Kinetics, [f64; 2])> {
        let mut q = p.clone();
        (q.activation.tau1, q.activation.tau2) = (x[0].exp(), x[1].exp());
        let k = kinetics(t, &model_force(&q, t)?).ok()?;
        Some((k, [k.time_to_peak.ln() - goal[0], k.half_relaxation.ln() - goal[1]]))
    };
    let norm = |r: [f64; 2]| r[0] * r[0] + r[1] * r[1];
    let mut x = clamp([p.activation.tau1.ln(), p.activation.tau2.ln()]);
    let (mut kin, mut r) = at(x).ok_or_else(|| TwitchError::Unsolved { trial: t.name.clone() })?;
    let h = 1e-3;
    for _ in 0..40 {
        if norm(r) < 1e-10 {
            break;
        }
        // Jacobian of the log-times by central differences in ln τ.
        let mut jac = [[0.0; 2]; 2];
        for j in 0..2 {
            let (mut up, mut dn) = (x, x);
            up[j] += h;
            dn[j] -= h;
            let (Some((_, ru)), Some((_, rd))) = (at(up), at(dn)) else { break };
            for i in 0..2 {
                jac[i][j] = (ru[i] - rd[i]) / (2.0 * h);
            }
        }
        // Levenberg–Marquardt step, halved until the mismatch falls.
        let mut lambda = 1e-6;
        let mut improved = false;
        for _ in 0..30 {
            let a = |i: usize, j: usize| jac[0][i] * jac[0][j] + jac[1][i] * jac[1][j];
            let (a11, a12, a22) = (a(0, 0) + lambda, a(0, 1), a(1, 1) + lambda);
            let g = [jac[0][0] * r[0] + jac[1][0] * r[1], jac[0][1] * r[0] + jac[1][1] * r[1]];
            let det = a11 * a22 - a12 * a12;
            let step = [-(a22 * g[0] - a12 * g[1]) / det, -(a11 * g[1] - a12 * g[0]) / det];
            let trial = clamp([x[0] + step[0].clamp(-1.0, 1.0), x[1] + step[1].clamp(-1.0, 1.0)]);
            if let Some((k, rt)) = at(trial).filter(|(_, rt)| norm(*rt) < norm(r)) {
                (x, kin, r, improved) = (trial, k, rt, true);
                break;
            }
            lambda = (lambda * 10.0).max(1e-3);
        }
        if !improved {
            break;
        }
    }
    Ok(TwitchStart { trial: t.name.clone(), tau1: x[0].exp(), tau2: x[1].exp(), measured: target, model: kin })
}
