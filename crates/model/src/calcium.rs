//! Activation with a memory of the train, MODEL.md §11.1–11.2: a release compartment
//! `q`, the activator `c` and a slow buffer `b`, with the available release `R`.
//!
//! ```text
//! q(t_k + d⁺) = q(t_k + d⁻) + r_k        dq/dt = −q/τ_r
//! dc/dt = q/τ_r − c·(1 + ρ·(1 − b))/τ_d    db/dt = c·(1 − b)/τ_on − b/τ_off
//! ```
//!
//! `q, c, b` do not depend on the mechanics (§11.3), so a run integrates them ahead of
//! the force ODE, into a [`Track`]: between releases, a chain of Taylor polynomials of
//! degree [`ORDER`] in time, whose coefficients follow exactly from the ODE (it is
//! quadratic, so each coefficient is a Cauchy product of the lower ones). A step's
//! length keeps the polynomial's last two terms below `1e-15` of the state, so `c` is
//! accurate to rounding over a run (a step spans about 1.5 of the fastest active time
//! constant); the polynomial is also the dense output, evaluated on dual numbers by the
//! force ODE (`Act = cⁿ/(cⁿ + Kⁿ)` and `dAct/dt = n·Act·(1 − Act)·(dc/dt)/c`).
//!
//! The available release (§11.2) is exact: `R` recovers as `1 − (1 − R)·e^(−Δt/τ_rec)`
//! between pulses, each pulse releases `r_k = R(t_k⁻)` and leaves `R·(1 − u)`.

use crate::params::Activation;
use crate::real::Real;

/// Degree of the Taylor polynomials.
pub const ORDER: usize = 20;

/// Truncation allowance per step, relative to `|q| + |c| + |b|` at the step's start.
const TOL: f64 = 1e-15;

/// Samples per step at which `c − c*` is tested for a sign change.
const SCAN: usize = 8;

/// One Taylor step: `c(t₀ + u·h) = Σ c[k]·uᵏ` for `u ∈ [0, 1]`, `b` likewise.
#[derive(Clone, Debug)]
pub struct Step {
    /// Start of the step, s.
    pub t0: f64,
    /// End of the step, s.
    pub t1: f64,
    inv_h: f64,
    c: [f64; ORDER + 1],
    /// `dc/du`'s coefficients, `(k + 1)·c[k + 1]`.
    dc: [f64; ORDER],
    b: [f64; ORDER + 1],
}

/// `Σ c[k]·uᵏ` by Estrin's scheme: pairs `c[2i] + c[2i+1]·u`, then pairs of those with
/// `u²`, `u⁴`, …; the same terms as Horner's rule in a tree of depth `log₂ n` instead of
/// a chain of `n` dependent multiply-adds (the force ODE evaluates it at every stage).
#[inline(always)]
fn estrin<T: Real, const M: usize>(c: &[f64; M], u: T) -> T {
    let mut buf = [T::cst(0.0); ORDER.div_ceil(2) + 1];
    let mut m = M.div_ceil(2);
    for (i, slot) in buf.iter_mut().enumerate().take(m) {
        *slot = if 2 * i + 1 < M { u * c[2 * i + 1] + c[2 * i] } else { T::cst(c[2 * i]) };
    }
    let mut p = u * u;
    while m > 1 {
        let next = m.div_ceil(2);
        for i in 0..next {
            buf[i] = if 2 * i + 1 < m { buf[2 * i + 1] * p + buf[2 * i] } else { buf[2 * i] };
        }
        m = next;
        p = p * p;
    }
    buf[0]
}

/// The derivative's coefficients of `Σ c[k]·uᵏ`.
fn derivative(c: &[f64; ORDER + 1]) -> [f64; ORDER] {
    std::array::from_fn(|k| (k + 1) as f64 * c[k + 1])
}

impl Step {
    /// `c` and `dc/dt` at `t` (on the step, or continued a little past it).
    #[inline(always)]
    pub fn c_at<T: Real>(&self, t: T) -> (T, T) {
        let u = (t - self.t0) * self.inv_h;
        (estrin(&self.c, u), estrin(&self.dc, u) * self.inv_h)
    }

    /// `b` at `t`.
    pub fn b_at(&self, t: f64) -> f64 {
        let u = (t - self.t0) * self.inv_h;
        self.b.iter().rev().fold(0.0, |v, &bk| v * u + bk)
    }

    fn c_only(&self, t: f64) -> f64 {
        self.c_at(t).0
    }
}

/// The activator over a run: Taylor steps from `t_start` to `t_end`, with the release
/// times (each a step boundary) and the available release after each pulse.
#[derive(Clone, Debug, Default)]
pub struct Track {
    pub steps: Vec<Step>,
    /// Release times `t_k + d` inside the run, ascending, each once.
    pub releases: Vec<f64>,
    /// Stimulus times `t_k` with `R` just after the pulse (empty without depletion).
    after_pulse: Vec<(f64, f64)>,
    release_recovery: f64,
    /// Whether depletion is on (`release_use > 0`).
    pub depletion: bool,
}

impl Track {
    /// Integrate `q, c, b` over `[t_start, t_end]` for the stimulus times `pulses`
    /// (ascending), starting at rest.
    pub fn build(act: &Activation, pulses: &[f64], t_start: f64, t_end: f64) -> Track {
        let depletion = act.release_use > 0.0;
        // Amounts released (§11.2): r_k = R(t_k⁻), then R ← R·(1 − u).
        let mut after_pulse = Vec::with_capacity(if depletion { pulses.len() } else { 0 });
        let mut releases: Vec<(f64, f64)> = Vec::with_capacity(pulses.len());
        let (mut r, mut last) = (1.0f64, None::<f64>);
        for &tk in pulses {
            let amount = if depletion {
                if let Some(tp) = last {
                    r = 1.0 - (1.0 - r) * (-(tk - tp) / act.release_recovery).exp();
                }
                let amount = r;
                r *= 1.0 - act.release_use;
                last = Some(tk);
                after_pulse.push((tk, r));
                amount
            } else {
                1.0
            };
            let tr = tk + act.delay;
            if tr >= t_start && tr < t_end {
                match releases.last_mut() {
                    Some(l) if l.0 == tr => l.1 += amount,
                    _ => releases.push((tr, amount)),
                }
            }
        }
        let mut steps = Vec::with_capacity(4 * releases.len() + 4);
        let mut y = [0.0f64; 3];
        let mut next = 0;
        let mut s = t_start;
        while s < t_end {
            if next < releases.len() && releases[next].0 <= s {
                y[0] += releases[next].1;
                next += 1;
                continue;
            }
            let e = if next < releases.len() { releases[next].0 } else { t_end };
            march(act, &mut y, s, e, &mut steps);
            s = e;
        }
        Track {
            steps,
            releases: releases.into_iter().map(|r| r.0).collect(),
            after_pulse,
            release_recovery: act.release_recovery,
            depletion,
        }
    }

    /// The index of the step that holds `t` (the last one for `t` past the end).
    pub fn step_index(&self, t: f64) -> usize {
        self.steps.partition_point(|s| s.t0 <= t).saturating_sub(1)
    }

    /// `c` at `t`.
    pub fn c(&self, t: f64) -> f64 {
        self.steps.get(self.step_index(t)).map_or(0.0, |s| s.c_only(t))
    }

    /// `b` at `t`.
    pub fn b(&self, t: f64) -> f64 {
        self.steps.get(self.step_index(t)).map_or(0.0, |s| s.b_at(t))
    }

    /// The available release `R` at `t` (1 at rest; the value after a pulse at `t`).
    pub fn release(&self, t: f64) -> f64 {
        let i = self.after_pulse.partition_point(|p| p.0 <= t);
        match i.checked_sub(1) {
            None => 1.0,
            Some(j) => {
                let (tp, r) = self.after_pulse[j];
                1.0 - (1.0 - r) * (-(t - tp) / self.release_recovery).exp()
            }
        }
    }

    /// The times in `(s, e)` where `c` crosses `level`, ascending (sign changes of
    /// `c − level` on `SCAN` samples per step, refined by bisection to rounding).
    pub fn crossings(&self, level: f64, s: f64, e: f64) -> Vec<f64> {
        let mut out = Vec::new();
        if self.steps.is_empty() {
            return out;
        }
        let (i0, i1) = (self.step_index(s), self.step_index(e));
        for st in &self.steps[i0..=i1] {
            let (a, b) = (st.t0.max(s), st.t1.min(e));
            if b <= a {
                continue;
            }
            let g = |t: f64| st.c_only(t) - level;
            let mut t_prev = a;
            let mut g_prev = g(a);
            for j in 1..=SCAN {
                let t = if j == SCAN { b } else { a + (b - a) * j as f64 / SCAN as f64 };
                let gt = g(t);
                if (g_prev < 0.0) != (gt < 0.0) {
                    let (mut lo, mut hi) = (t_prev, t);
                    for _ in 0..200 {
                        let mid = 0.5 * (lo + hi);
                        if mid <= lo || mid >= hi {
                            break;
                        }
                        if (g(mid) < 0.0) == (g_prev < 0.0) {
                            lo = mid;
                        } else {
                            hi = mid;
                        }
                    }
                    if hi > s && hi < e {
                        out.push(hi);
                    }
                }
                t_prev = t;
                g_prev = gt;
            }
        }
        out.dedup();
        out
    }

    /// The largest `c` over `[s, e]`: the ends, and every interior maximum (where
    /// `dc/dt` changes sign from + to − on a step, located by bisection).
    pub fn max_c(&self, s: f64, e: f64) -> f64 {
        let mut best = self.c(s).max(self.c(e));
        if self.steps.is_empty() {
            return best;
        }
        let (i0, i1) = (self.step_index(s), self.step_index(e));
        for st in &self.steps[i0..=i1] {
            let (a, b) = (st.t0.max(s), st.t1.min(e));
            if b <= a {
                continue;
            }
            let d = |t: f64| st.c_at(t).1;
            let mut t_prev = a;
            let mut d_prev = d(a);
            for j in 1..=SCAN {
                let t = if j == SCAN { b } else { a + (b - a) * j as f64 / SCAN as f64 };
                let dt = d(t);
                if d_prev > 0.0 && dt <= 0.0 {
                    let (mut lo, mut hi) = (t_prev, t);
                    for _ in 0..200 {
                        let mid = 0.5 * (lo + hi);
                        if mid <= lo || mid >= hi {
                            break;
                        }
                        if d(mid) > 0.0 {
                            lo = mid;
                        } else {
                            hi = mid;
                        }
                    }
                    best = best.max(st.c_only(lo)).max(st.c_only(hi));
                }
                t_prev = t;
                d_prev = dt;
            }
        }
        best
    }
}

/// Taylor steps from state `y = [q, c, b]` at `s` to `e`, appended to `steps`; `y` is
/// left at `e`.
fn march(act: &Activation, y: &mut [f64; 3], s: f64, e: f64, steps: &mut Vec<Step>) {
    let (itr, itd, iton, itoff, rho) = (1.0 / act.tau_r, 1.0 / act.tau_d, 1.0 / act.tau_on, 1.0 / act.tau_off, act.rho);
    let mut t0 = s;
    while t0 < e {
        let scale = y[0].abs() + y[1].abs() + y[2].abs();
        if scale == 0.0 {
            // At rest nothing moves until the next release.
            steps.push(Step {
                t0,
                t1: e,
                inv_h: 1.0 / (e - t0),
                c: [0.0; ORDER + 1],
                dc: [0.0; ORDER],
                b: [0.0; ORDER + 1],
            });
            return;
        }
        let (mut q, mut c, mut b) = ([0.0; ORDER + 1], [0.0; ORDER + 1], [0.0; ORDER + 1]);
        (q[0], c[0], b[0]) = (y[0], y[1], y[2]);
        for k in 0..ORDER {
            let cb: f64 = (0..=k).map(|j| c[j] * b[k - j]).sum();
            let kk = 1.0 / (k + 1) as f64;
            q[k + 1] = -q[k] * itr * kk;
            c[k + 1] = (q[k] * itr - (c[k] * (1.0 + rho) - rho * cb) * itd) * kk;
            b[k + 1] = ((c[k] - cb) * iton - b[k] * itoff) * kk;
        }
        // The step at which the last two terms of every component are below TOL·scale.
        let tol = TOL * scale;
        let mut h = e - t0;
        for comp in [&q, &c, &b] {
            for (k, a) in [(ORDER - 1, comp[ORDER - 1]), (ORDER, comp[ORDER])] {
                if a != 0.0 {
                    h = h.min((tol / a.abs()).powf(1.0 / k as f64));
                }
            }
        }
        let t1 = if t0 + h >= e || e - (t0 + h) < 1e-12 * (e - s) { e } else { t0 + h };
        let h = t1 - t0;
        let mut pow = 1.0;
        for k in 0..=ORDER {
            c[k] *= pow;
            b[k] *= pow;
            pow *= h;
        }
        let step = Step { t0, t1, inv_h: 1.0 / h, c, dc: derivative(&c), b };
        y[0] *= (-h * itr).exp();
        y[1] = step.c.iter().sum();
        y[2] = step.b.iter().sum();
        steps.push(step);
        t0 = t1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn calcium(rho: f64) -> Activation {
        Activation { model: crate::params::GateModel::Calcium, rho, ..Activation::default() }
    }

    /// `c` after one release of 1 at 0, `ρ = 0`: `τ_d/(τ_r − τ_d)·(e^(−t/τ_r) − e^(−t/τ_d))`,
    /// and `t/τ·e^(−t/τ)` when `τ_r = τ_d`.
    fn one_release(tr: f64, td: f64, t: f64) -> f64 {
        if tr == td { t / td * (-t / td).exp() } else { td / (tr - td) * ((-t / tr).exp() - (-t / td).exp()) }
    }

    #[test]
    fn without_the_buffer_the_activator_is_a_sum_of_exponentials() {
        for (tr, td) in [(0.002, 0.02), (0.01, 0.01), (0.0005, 0.3)] {
            let act = Activation { tau_r: tr, tau_d: td, delay: 0.0, ..calcium(0.0) };
            // Three releases: c is the superposition of one-release responses.
            let pulses = [0.0, 0.004, 0.05];
            let tr_ = Track::build(&act, &pulses, 0.0, 0.4);
            for i in 0..400 {
                let t = i as f64 * 1e-3 + 3.3e-4;
                let exact: f64 = pulses.iter().filter(|&&p| p <= t).map(|&p| one_release(tr, td, t - p)).sum();
                let c = tr_.c(t);
                assert!((c - exact).abs() <= 1e-13 * exact.max(1e-3), "τr {tr} τd {td} t {t}: {c} vs {exact}");
                assert!(tr_.b(t) > 0.0, "the buffer fills even when ρ = 0");
            }
        }
    }

    #[test]
    fn the_available_release_recovers_in_closed_form() {
        let act = Activation { release_use: 0.3, release_recovery: 0.1, ..calcium(0.0) };
        let tr = Track::build(&act, &[0.0, 0.01, 0.2], 0.0, 0.5);
        assert_eq!(tr.release(-1e-9), 1.0);
        assert!((tr.release(0.0) - 0.7).abs() < 1e-15);
        // Just before the second pulse: 1 − 0.3·e^(−0.1).
        let r1 = 1.0 - 0.3 * (-0.1f64).exp();
        assert!((tr.release(0.01 - 1e-15) - r1).abs() < 1e-12);
        assert!((tr.release(0.01) - 0.7 * r1).abs() < 1e-15);
        let r2 = 1.0 - (1.0 - 0.7 * r1) * (-1.9f64).exp();
        assert!((tr.release(0.2 - 1e-15) - r2).abs() < 1e-12);
        // Released amounts: c after each release is the sum of the responses scaled by r_k.
        let t = 0.3;
        let exact = [(0.0, 1.0), (0.01, r1), (0.2, r2)]
            .iter()
            .map(|&(p, r)| r * one_release(act.tau_r, act.tau_d, t - p - act.delay))
            .sum::<f64>();
        assert!((tr.c(t) - exact).abs() < 1e-13 * exact, "{} vs {exact}", tr.c(t));
    }

    #[test]
    fn the_buffer_fills_as_a_fine_explicit_march_says() {
        let act = Activation { rho: 4.0, tau_on: 0.03, tau_off: 0.5, ..calcium(4.0) };
        let pulses: Vec<f64> = (0..10).map(|j| j as f64 * 0.004).collect();
        let track = Track::build(&act, &pulses, 0.0, 0.3);
        // Classical RK4 at 1e-7 s, with the releases on the grid.
        let rate = |y: [f64; 3]| {
            let [q, c, b] = y;
            [
                -q / act.tau_r,
                q / act.tau_r - c * (1.0 + act.rho * (1.0 - b)) / act.tau_d,
                c * (1.0 - b) / act.tau_on - b / act.tau_off,
            ]
        };
        let add = |y: [f64; 3], k: [f64; 3], h: f64| [y[0] + h * k[0], y[1] + h * k[1], y[2] + h * k[2]];
        let h = 1e-7;
        let mut y = [0.0; 3];
        let mut next = 0;
        let mut checked = 0;
        for i in 0..3_000_000usize {
            let t = i as f64 * h;
            while next < pulses.len() && ((pulses[next] + act.delay) / h).round() as usize == i {
                y[0] += 1.0;
                next += 1;
            }
            if i % 100_000 == 50_000 {
                let (c, b) = (track.c(t), track.b(t));
                assert!((c - y[1]).abs() < 1e-11 * y[1].max(1e-3), "t {t}: c {c} vs {}", y[1]);
                assert!((b - y[2]).abs() < 1e-11, "t {t}: b {b} vs {}", y[2]);
                checked += 1;
            }
            let k1 = rate(y);
            let k2 = rate(add(y, k1, 0.5 * h));
            let k3 = rate(add(y, k2, 0.5 * h));
            let k4 = rate(add(y, k3, h));
            for j in 0..3 {
                y[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
            }
        }
        assert_eq!(checked, 30);
        // The buffer slows relaxation: after the train c falls more slowly than with ρ = 0
        // at the same peak-normalised level... and b is in [0, 1).
        assert!((0.0..1.0).contains(&track.b(0.05)));
    }

    #[test]
    fn crossings_and_the_maximum_are_located() {
        let act = Activation { delay: 0.0, ..calcium(0.0) };
        let track = Track::build(&act, &[0.0], 0.0, 0.3);
        let (tr, td) = (act.tau_r, act.tau_d);
        // The peak of one release: t* = ln(τd/τr)·τr·τd/(τd − τr).
        let tp = (td / tr).ln() * tr * td / (td - tr);
        assert!((track.max_c(0.0, 0.3) - one_release(tr, td, tp)).abs() < 1e-14);
        let level = 0.1;
        let x = track.crossings(level, 0.0, 0.3);
        assert_eq!(x.len(), 2, "{x:?}");
        for t in x {
            assert!((one_release(tr, td, t) - level).abs() < 1e-13, "{t}");
        }
    }
}
